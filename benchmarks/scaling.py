"""Scaling: es steps/s with 1 and 2 workers (speed-up), and the share of each iteration spent
outside rollouts (master update, communication, waiting for the last episode). The raw
gymnasium ceiling's own speed-up from 1 to 2 processes is measured beside it: what the
machine's two cores give at best.

The share comes from the run's own `worker_busy` column (worker seconds inside tasks over
workers × iteration seconds), weighted by iteration time. The machine's speed drifts, so each
round runs es W=1, es W=2, ceiling W=1, ceiling W=2 back to back (reversed every other round)
and the figures are medians over rounds.

    python benchmarks/scaling.py [--seconds 15] [--rounds 3] [--envs ...] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import es_run_rows, print_table, save  # noqa: E402
from throughput import ceiling  # noqa: E402


def run(env_id: str, workers: int, seconds: float, population: int) -> tuple[float, float]:
    """(steps/s, share of wall time outside rollouts), first iteration excluded."""
    rows = es_run_rows(env_id, workers, seconds, population)
    rows = rows[1:] if len(rows) > 1 else rows
    prev = None
    busy = wall = 0.0
    for r in rows:
        t = float(r["time_s"])
        dt = t - prev if prev is not None else int(r["timesteps"]) / float(r["steps_per_s"])
        prev = t
        busy += float(r["worker_busy"]) * dt
        wall += dt
    steps = int(rows[-1]["timesteps"]) - int(rows[0]["timesteps"])
    span = float(rows[-1]["time_s"]) - float(rows[0]["time_s"])
    return (steps / span if span > 0 else float("nan")), 1.0 - busy / wall


def one_round(env_id: str, seconds: float, population: int, reverse: bool) -> dict:
    """es and ceiling steps/s at W = 1 and 2, and es's outside-rollout shares."""
    jobs = [("es", 1), ("es", 2), ("ceiling", 1), ("ceiling", 2)]
    got = {}
    for kind, w in reversed(jobs) if reverse else jobs:
        got[kind, w] = (run(env_id, w, seconds, population) if kind == "es"
                        else (ceiling(env_id, w, seconds), float("nan")))
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description="es speed-up from 1 to 2 workers")
    ap.add_argument("--seconds", type=float, default=15.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--envs", nargs="+", default=["Hopper-v5", "HalfCheetah-v5"])
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    if args.smoke:
        args.seconds, args.rounds, args.population = 2.0, 1, 4
    rows, speedups = [], []
    for env_id in args.envs:
        rounds = [one_round(env_id, args.seconds, args.population, r % 2 == 1)
                  for r in range(args.rounds)]
        med = {k: statistics.median(g[k][0] for g in rounds) for k in rounds[0]}
        es_up = statistics.median(g["es", 2][0] / g["es", 1][0] for g in rounds)
        ceil_up = statistics.median(g["ceiling", 2][0] / g["ceiling", 1][0] for g in rounds)
        speedups.append(es_up)
        for w in (1, 2):
            outside = statistics.median(g["es", w][1] for g in rounds)
            rows.append({"env": env_id, "W": w, "steps/s": f"{med['es', w]:,.0f}",
                         "outside rollouts": f"{100 * outside:.2f}%",
                         "speed-up": f"{es_up if w == 2 else 1.0:.2f}",
                         "ceiling speed-up (same rounds)": f"{ceil_up if w == 2 else 1.0:.2f}"})
    print_table(rows)
    save("scaling", " ".join(["python benchmarks/scaling.py", *sys.argv[1:]]), rows,
         "speed-up W=2 / W=1 (worst env, median of rounds)", min(speedups), args.smoke)


if __name__ == "__main__":
    main()
