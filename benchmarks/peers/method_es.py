"""es: the packaged job through `es train`, with a wall-clock budget and no evaluation of its own.

The run goes to `RUN/es/<job name>/seed-<seed>/` as any es run. It checkpoints every iteration
(keeping 3); a watcher copies the newest checkpoint into `snapshots/` once es's own `time_s`
(progress.csv; training seconds, summed across resumes) passes each mark, so a snapshot's
seconds and timesteps are its checkpoint's own counters. es's evaluations are turned off
(`eval.every = 0`, no θ₀ or early ones), so its `time_s` and timesteps are training alone, as
the other methods'; the judge evaluates the snapshots.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.peers.common import (
    ENVS,
    marks_passed,
    policy_name,
    save_snapshot,
    snapshot_dir,
    snapshot_record,
)

POLL_S = 2.0


def overrides(budget_s: float) -> list[str]:
    """`--set` items: only the wall-clock budget stops the run; no evaluation; a checkpoint per
    iteration, so a snapshot is at most one iteration old."""
    items = ["budget.timesteps=0", "budget.iterations=0", f"budget.wall_seconds={budget_s:g}",
             "eval.every=0", "eval.initial=false", "eval.early=0",
             "checkpoint.every=1", "checkpoint.keep=3"]
    return [a for item in items for a in ("--set", item)]


def command(env: str, seed: int, budget_s: float, workers: int, es_out: Path) -> list[str]:
    return [sys.executable, "-m", "escli", "train", ENVS[env].es_job, "--seed", str(seed),
            "--workers", str(workers), "--out", str(es_out), "--quiet", *overrides(budget_s)]


def last_time_s(progress: Path) -> float | None:
    """progress.csv's last complete row's `time_s`."""
    try:
        lines = progress.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return None
    if len(lines) < 2:
        return None
    header = lines[0].split(",")
    row = lines[-1].split(",")
    if len(row) != len(header):  # a row being written
        row = lines[-2].split(",") if len(lines) > 2 else []
    if len(row) != len(header):
        return None
    return float(row[header.index("time_s")])


class Watcher:
    """Copies es's newest checkpoint at each mark of the budget."""

    def __init__(self, rd: Path, env: str, seed: int, budget_s: float, n: int):
        self.rd, self.env, self.seed, self.budget_s, self.n = rd, ENVS[env], seed, budget_s, n
        self.es_out, self.taken, self.last_iteration = rd / "es", 0, -1

    def es_run(self) -> Path | None:
        found = sorted(self.es_out.glob(f"*/seed-{self.seed}"))
        return found[0] if found else None

    def poll(self, final: bool = False) -> None:
        run = self.es_run()
        if run is None:
            return
        t = last_time_s(run / "progress.csv")
        due = self.n if final else marks_passed(t or 0.0, self.budget_s, self.n)
        if due > self.taken:
            self._take(run, due, final)

    def _take(self, run: Path, due: int, final: bool) -> None:
        from escli.checkpoint import load
        from escli.errors import CheckpointError

        snaps = snapshot_dir(self.rd)
        snaps.mkdir(parents=True, exist_ok=True)
        name = policy_name(due, "es", ".npz")
        for path in sorted((run / "checkpoints").glob("ckpt-*.npz"), reverse=True):
            try:
                shutil.copyfile(path, snaps / name)
                ckpt = load(snaps / name)  # verified: its own counters
            except (FileNotFoundError, CheckpointError):
                continue  # rotated away or being replaced: the next newest
            c = ckpt.counters
            if not final and float(c.get("time_s", 0.0)) < self.budget_s * due / self.n:
                return  # the iteration past the mark is not checkpointed yet: next poll
            if ckpt.state.iteration == self.last_iteration:
                (snaps / name).unlink()
                self.taken = due
                return
            self.taken, self.last_iteration = due, ckpt.state.iteration
            save_snapshot(self.rd, snapshot_record(
                due, self.budget_s, self.n, float(c.get("time_s", 0.0)), int(c.get("timesteps", 0)),
                self.env.frames_per_step, name, iteration=ckpt.state.iteration))
            return
        (snaps / name).unlink(missing_ok=True)


def train(rd: Path, env: str, seed: int, budget_s: float, n: int, workers: int) -> dict:
    watcher = Watcher(rd, env, seed, budget_s, n)
    with open(rd / "log.txt", "a", encoding="utf-8") as log:
        proc = subprocess.Popen(command(env, seed, budget_s, workers, watcher.es_out),
                                stdout=log, stderr=subprocess.STDOUT)
        try:
            while proc.poll() is None:
                time.sleep(POLL_S)
                watcher.poll()
        except KeyboardInterrupt:
            proc.send_signal(signal.SIGINT)  # es stops cleanly, checkpointed
            proc.wait()
            raise
    if proc.returncode != 0:
        raise SystemExit(f"error: es train exited {proc.returncode}; see {rd / 'log.txt'}")
    watcher.poll(final=True)
    run = watcher.es_run()
    return {"es_run": str(run.relative_to(rd)) if run else None, "stop": "es train finished"}


def load_policy(rd: Path, env: str, snap: dict):
    """(env, act, begin_episode) of a snapshot: the checkpoint's θ and observation statistics in
    es's own policy (its actions are deterministic: no action noise at evaluation), on
    gymnasium's environment for MuJoCo and on es's Atari wrapper stack (make_atari, built from
    the checkpoint's spec on ALE/Pong-v5) for Pong."""
    import gymnasium as gym
    import numpy as np

    from escli.checkpoint import load
    from escli.envs.atari import make_atari, register_atari
    from escli.policies import make_policy
    from escli.spec import from_toml

    path = snapshot_dir(rd) / snap["policy"]
    ckpt = load(path)
    spec = from_toml(ckpt.spec_toml, f"{path} (embedded job spec)")
    if ENVS[env].atari:
        register_atari()
        environment = make_atari(spec.env)
    else:
        environment = gym.make(spec.env.id)
    policy = make_policy(spec.policy, environment.observation_space, environment.action_space,
                         ckpt.reference_batch)
    policy.bind(np.array(ckpt.state.theta_d, np.float32))
    policy.set_obs_norm(ckpt.state.obstat.mean_o, ckpt.state.obstat.std(spec.policy.obs_std_floor))
    return environment, policy.act, policy.begin_episode
