"""Train one method on one env and seed within a wall-clock budget, saving its policy at every
1/N of the budget (N = 20: every 5 %) with its own training seconds and timesteps.

    python -m benchmarks.peers.run --method {es,ppo,sac,evotorch} --env {hopper,humanoid,pong}
                                   --seed S --hours H --out DIR [--snapshots N]
                                   [--torch-threads T] [--workers W] [--actors A] [--restart]

The run goes to DIR/<env>/<method>/seed-<S>/ (common.py lists its files); done.json is written
last. A directory that already holds a run is refused; --restart moves it aside
(seed-<S>.partial-<time>) and starts again: no method here resumes bit for bit, so a run is
either whole or redone. Run one at a time on an otherwise quiet machine: the budget is wall
time, so anything else running takes it from the method.

--torch-threads (default 2, this machine's cores, for PPO and SAC; EvoTorch: per Ray actor,
default 1) is torch's intra-op thread count. Whether 1 or 2 is faster for each method and env on
2 cores has not been measured yet: measure it (a few minutes of each) before the recorded runs,
and record the choice (it is in run.json).
"""

from __future__ import annotations

import argparse
import time
import uuid
from pathlib import Path

from benchmarks.peers.common import (
    ENVS,
    METHODS,
    SNAPSHOTS,
    check_pair,
    is_done,
    machine,
    run_dir,
    utc_now,
    versions,
    write_json,
)
from benchmarks.peers.hyperparams import settings


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers.run", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", required=True, choices=METHODS)
    ap.add_argument("--env", required=True, choices=list(ENVS))
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--hours", type=float, required=True, help="wall-clock budget of training")
    ap.add_argument("--out", type=Path, required=True, help="runs root")
    ap.add_argument("--snapshots", type=int, default=SNAPSHOTS, help="policies saved (default 20)")
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="torch threads (default: 2 for PPO/SAC, 1 per actor for EvoTorch)")
    ap.add_argument("--workers", type=int, default=2, help="es: rollout worker processes")
    ap.add_argument("--actors", type=int, default=2, help="EvoTorch: Ray actors (0: none)")
    ap.add_argument("--restart", action="store_true",
                    help="move an existing run directory aside and start again")
    return ap


def default_threads(method: str) -> int | None:
    return {"ppo": 2, "sac": 2, "evotorch": 1}.get(method)


def prepare(rd: Path, restart: bool) -> None:
    """An empty run directory: refuse one that holds a run, or move it aside with --restart."""
    if rd.exists() and any(rd.iterdir()):
        if not restart:
            state = "a finished run" if is_done(rd) else "an unfinished run"
            raise SystemExit(f"error: {rd} holds {state}; --restart moves it aside and starts again")
        aside = rd.with_name(f"{rd.name}.partial-{time.strftime('%Y%m%d-%H%M%S')}")
        rd.rename(aside)
        print(f"moved {rd} aside to {aside}")
    rd.mkdir(parents=True, exist_ok=True)


def es_settings(args: argparse.Namespace) -> dict:
    from benchmarks.peers.method_es import overrides

    return {"job": ENVS[args.env].es_job, "set": overrides(args.hours * 3600)[1::2]}


def run_info(args: argparse.Namespace, threads: int | None) -> dict:
    e = ENVS[args.env]
    return {"run_id": uuid.uuid4().hex, "method": args.method, "env": args.env,
            "env_id": e.env_id, "seed": args.seed, "hours": args.hours,
            "budget_seconds": args.hours * 3600, "snapshots": args.snapshots,
            "torch_threads": threads,
            "workers": args.workers if args.method == "es" else None,
            "actors": args.actors if args.method == "evotorch" else None,
            "settings": (es_settings(args) if args.method == "es" else settings(args.method, args.env)),
            "machine": machine(), "versions": versions(), "started": utc_now()}


def train(args: argparse.Namespace, rd: Path, threads: int | None) -> dict:
    budget = args.hours * 3600
    if args.method == "es":
        from benchmarks.peers import method_es
        return method_es.train(rd, args.env, args.seed, budget, args.snapshots, args.workers)
    if args.method in ("ppo", "sac"):
        from benchmarks.peers import method_sb3
        return method_sb3.train(rd, args.method, args.env, args.seed, budget, args.snapshots,
                                threads or 2)
    from benchmarks.peers import method_evotorch
    return method_evotorch.train(rd, args.env, args.seed, budget, args.snapshots, threads or 1,
                                 args.actors)


def main(argv: list[str] | None = None) -> None:
    args = parser().parse_args(argv)
    check_pair(args.env, args.method)
    if args.hours <= 0 or args.snapshots < 1:
        raise SystemExit("error: --hours must be > 0 and --snapshots >= 1")
    threads = args.torch_threads if args.torch_threads is not None else default_threads(args.method)
    rd = run_dir(args.out, args.env, args.method, args.seed)
    prepare(rd, args.restart)
    write_json(rd / "run.json", run_info(args, threads))
    t0 = time.monotonic()
    print(f"{args.method} on {ENVS[args.env].env_id}, seed {args.seed}, {args.hours:g} h -> {rd}",
          flush=True)
    outcome = train(args, rd, threads)
    write_json(rd / "done.json", {"finished": utc_now(), "wall_seconds": round(time.monotonic() - t0, 1),
                                  **outcome})
    print(f"done: {rd}")


if __name__ == "__main__":
    main()
