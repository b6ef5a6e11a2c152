"""What every part of the peer benchmark shares: the environments and their levels, the methods,
the evaluation seeds, a run directory's layout and files, the snapshot schedule and the training
clock. Pure Python (and escli, which imports no torch)."""

from __future__ import annotations

import datetime as dt
import importlib.metadata as md
import json
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results" / "peers.json"
REPORT_DIR = REPO / "benchmarks" / "results" / "peers"

METHODS = ("es", "ppo", "sac", "evotorch")
# The judge's episodes reset with these seeds: no method's training draws them (es draws its
# reset seeds from [0, 2**31 - 1) with its own generator, SB3 seeds its environments with the
# run seed and lets them run on, EvoTorch resets unseeded).
EVAL_SEEDS = tuple(range(10_000, 10_010))
SNAPSHOTS = 20  # policies saved per run: every 5 % of the wall-clock budget
# The 2017 Atari protocol that es trains and evaluates on (escli.envs.atari.make_atari), which
# is also rl-baselines3-zoo's PongNoFrameskip-v4: no sticky actions, frame skip done by the
# method's own preprocessing, the minimal action set, 30 minutes of play at most.
ATARI_KWARGS = {"frameskip": 1, "repeat_action_probability": 0.0, "full_action_space": False,
                "max_num_frames_per_episode": 108_000}


@dataclass(frozen=True)
class Env:
    key: str
    env_id: str  # the gymnasium id every method trains on and the judge evaluates on
    es_job: str  # the packaged es job (`es jobs`)
    levels: tuple[float, ...]  # the report's returns to reach
    methods: tuple[str, ...]
    frames_per_step: int = 1

    @property
    def atari(self) -> bool:
        return self.env_id.startswith("ALE/")


ENVS = {
    "hopper": Env("hopper", "Hopper-v5", "beyond/hopper", (1_000, 2_000, 3_000), METHODS),
    "humanoid": Env("humanoid", "Humanoid-v5", "beyond/humanoid", (1_000, 3_000, 5_000, 6_000),
                    METHODS),
    "pong": Env("pong", "ALE/Pong-v5", "atari/pong", (-20, -10, 0), ("es", "ppo"), 4),
}


def check_pair(env: str, method: str) -> None:
    if env not in ENVS:
        raise SystemExit(f"error: --env {env}: one of {', '.join(ENVS)}")
    if method not in ENVS[env].methods:
        raise SystemExit(f"error: --method {method} has no setting for --env {env} "
                         f"(there: {', '.join(ENVS[env].methods)})")


# ---- a run directory: OUT/<env>/<method>/seed-<seed>/ --------------------------------------------
#   run.json              what was run: method, env, seed, budget, settings, machine, versions
#   snapshots/NN.json     one saved policy: its file, training seconds and timesteps
#   snapshots/NN-*.{npz,zip,pkl,pickle}   the policy itself, in the method's own format
#   done.json             written last: the run finished (the plan skips it)
#   log.txt               the method's own output (es train's lines)

def run_dir(out: Path, env: str, method: str, seed: int) -> Path:
    return Path(out) / env / method / f"seed-{seed}"


def snapshot_dir(rd: Path) -> Path:
    return Path(rd) / "snapshots"


def write_json(path: Path, data: Any) -> None:
    """Write atomically: a reader never sees half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text(encoding="utf-8"))


def is_done(rd: Path) -> bool:
    return (Path(rd) / "done.json").is_file()


def snapshots(rd: Path) -> list[dict]:
    """A run's snapshot records, in order."""
    d = snapshot_dir(rd)
    return [read_json(p) for p in sorted(d.glob("[0-9][0-9].json"))] if d.is_dir() else []


def snapshot_record(index: int, budget_s: float, n: int, train_seconds: float, timesteps: int,
                    frames_per_step: int, policy: str, **extra: Any) -> dict:
    """One saved policy: `index` of `n` (the k-th mark, k/n of the budget), the method's own
    training seconds (evaluation and saving excluded) and agent steps when it was saved."""
    return {"index": index, "mark_s": budget_s * index / n, "train_seconds": round(train_seconds, 3),
            "timesteps": int(timesteps), "frames": int(timesteps) * frames_per_step,
            "policy": policy, **extra}


def save_snapshot(rd: Path, record: dict) -> None:
    write_json(snapshot_dir(rd) / f"{record['index']:02d}.json", record)
    print(f"snapshot {record['index']:2d}: {record['train_seconds']:9.1f} s, "
          f"{record['timesteps']:,} timesteps -> {record['policy']}", flush=True)


def policy_name(index: int, method: str, suffix: str) -> str:
    return f"{index:02d}-{method}{suffix}"


# ---- when to save ---------------------------------------------------------------------------------

def marks_passed(elapsed_s: float, budget_s: float, n: int = SNAPSHOTS) -> int:
    """How many of the n marks (budget k/n, k = 1..n) `elapsed_s` has reached."""
    if budget_s <= 0:
        return n
    return max(0, min(n, int(elapsed_s * n / budget_s + 1e-9)))


class TrainClock:
    """The method's own training seconds: wall time since `start`, less the paused spans
    (saving a snapshot). `now` is injectable for tests."""

    def __init__(self, now=time.monotonic):
        self._now, self._start, self._paused, self._pause_at = now, None, 0.0, None

    def start(self) -> None:
        self._start = self._now()

    def pause(self) -> None:
        self._pause_at = self._now()

    def resume(self) -> None:
        if self._pause_at is not None:
            self._paused += self._now() - self._pause_at
            self._pause_at = None

    def elapsed(self) -> float:
        if self._start is None:
            return 0.0
        end = self._pause_at if self._pause_at is not None else self._now()
        return end - self._start - self._paused


# ---- machine and versions -----------------------------------------------------------------------

PACKAGES = ("torch", "stable_baselines3", "evotorch", "gymnasium", "mujoco", "ale-py", "numpy",
            "escli")


def versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for p in PACKAGES:
        try:
            out[p] = md.version(p)
        except md.PackageNotFoundError:
            out[p] = None
    return out


def machine() -> dict[str, Any]:
    from escli.numerics import cpu_model

    return {"cpu": cpu_model(), "cores": len(os.sched_getaffinity(0)),
            "python": platform.python_version()}


def utc_now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
