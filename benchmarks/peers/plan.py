"""The recorded plan of issue 61, in order, one run at a time; resumable.

    python -m benchmarks.peers.plan --out DIR            # the runs, each done / unfinished / to do
    python -m benchmarks.peers.plan --out DIR --run      # run those not done, in order
    python -m benchmarks.peers.plan --out DIR --run --judge   # and judge them after each run
    ... --threads ppo=1 --threads sac=2                  # torch threads, once measured

Hopper-v5: every method, seeds 0-2, 1 hour each. Humanoid-v5: es, SAC and EvoTorch seeds 0-1,
PPO seed 0, 4 hours each. Pong: es and PPO seed 0, 2 hours each. Seeds go round the methods
(seed 0 of each, then seed 1 of each, ...), so a plan stopped part-way still compares every
method on the same seeds. A run with done.json and the plan's hours is skipped; an unfinished one,
or one of another budget (a smoke run), is moved aside and run again (`run --restart`).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from benchmarks.peers.common import is_done, read_json, run_dir


@dataclass(frozen=True)
class Planned:
    env: str
    method: str
    seed: int
    hours: float


def plan() -> list[Planned]:
    runs = [Planned("hopper", m, s, 1.0) for s in (0, 1, 2) for m in ("es", "ppo", "sac", "evotorch")]
    runs += [Planned("humanoid", m, s, 4.0) for s in (0, 1) for m in ("es", "ppo", "sac", "evotorch")
             if not (m == "ppo" and s > 0)]
    runs += [Planned("pong", m, 0, 2.0) for m in ("es", "ppo")]
    return runs


def command(p: Planned, out: Path, threads: dict[str, int] | None = None) -> list[str]:
    extra = ["--torch-threads", str(threads[p.method])] if threads and p.method in threads else []
    return ["python", "-m", "benchmarks.peers.run", "--method", p.method, "--env", p.env,
            "--seed", str(p.seed), "--hours", f"{p.hours:g}", "--out", str(out), *extra]


def parse_threads(items: list[str]) -> dict[str, int]:
    """`--threads ppo=1 --threads sac=2` → {"ppo": 1, "sac": 2}."""
    out = {}
    for item in items:
        method, sep, n = item.partition("=")
        if not sep or method not in ("ppo", "sac", "evotorch") or not n.isdigit() or int(n) < 1:
            raise SystemExit(f"error: --threads {item!r}: expected ppo=N, sac=N or evotorch=N")
        out[method] = int(n)
    return out


def status(p: Planned, out: Path) -> str:
    """done; "other budget" (a finished run of other hours, e.g. a smoke run: run again);
    unfinished; or to do."""
    rd = run_dir(out, p.env, p.method, p.seed)
    if is_done(rd):
        info = rd / "run.json"
        return "done" if info.is_file() and read_json(info).get("hours") == p.hours else "other budget"
    return "unfinished" if rd.exists() and any(rd.iterdir()) else "to do"


def show(out: Path, threads: dict[str, int] | None = None) -> None:
    runs = plan()
    left = [p for p in runs if status(p, out) != "done"]
    print(f"{len(runs)} runs, {sum(p.hours for p in runs):g} hours of training; "
          f"{len(left)} not done ({sum(p.hours for p in left):g} hours)")
    for i, p in enumerate(runs, 1):
        print(f"{i:2d}. {status(p, out):12s} {' '.join(command(p, out, threads))}")
    print(f"then: python -m benchmarks.peers.judge {out}   and   python -m benchmarks.peers.report")


def execute(out: Path, judge: bool, threads: dict[str, int] | None = None) -> None:
    for p in plan():
        state = status(p, out)
        if state == "done":
            continue
        argv = [sys.executable, *command(p, out, threads)[1:],
                *(["--restart"] if state != "to do" else [])]
        print("+", " ".join(argv), flush=True)
        subprocess.run(argv, check=True)
        if judge:
            subprocess.run([sys.executable, "-m", "benchmarks.peers.judge",
                            str(run_dir(out, p.env, p.method, p.seed))], check=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers.plan", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True, help="runs root")
    ap.add_argument("--run", action="store_true", help="run the runs not done, in order")
    ap.add_argument("--judge", action="store_true", help="with --run: judge each run after it")
    ap.add_argument("--threads", action="append", default=[], metavar="METHOD=N",
                    help="torch threads of a method's runs, e.g. --threads ppo=1 (default: run's)")
    args = ap.parse_args(argv)
    threads = parse_threads(args.threads)
    if args.run:
        execute(args.out, args.judge, threads)
    show(args.out, threads)


if __name__ == "__main__":
    main()
