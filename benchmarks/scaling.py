"""Scaling: es steps/s with 1 and 2 workers (speed-up), and the share of each iteration spent
outside rollouts (master update, communication, waiting for the last episode). The raw
gymnasium ceiling's own speed-up from 1 to 2 processes is measured beside it: what the
machine's two cores give at best, so "es / ceiling speed-up" is the part es controls.

The share comes from the run's own `worker_busy` column (worker seconds inside tasks over
workers × iteration seconds), weighted by iteration time. es at W = 2 runs exactly the
iterations es at W = 1 ran in `--seconds` (the same seed gives the same θ and episodes whatever
W), so the speed-up compares the same work, not policies that learned for different numbers
of iterations. The machine's speed drifts (a shared VM), so each round runs C1 E1 C1 C2 E2 C2
(C: ceiling, E: es): "es / ceiling speed-up" divides each es figure by the mean of its two
neighbouring ceiling runs first. Figures are medians over rounds.

    python -m benchmarks.scaling [--seconds 15] [--rounds 3] [--envs ...] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import sys

from benchmarks._common import es_run_rows, print_table, save, steady_rate
from benchmarks.throughput import ceiling


def outside_share(rows: list[dict]) -> float:
    """Share of wall time outside rollouts over the iterations after the first."""
    prev = float(rows[0]["time_s"]) if len(rows) > 1 else 0.0
    busy = wall = 0.0
    for r in rows[1:] if len(rows) > 1 else rows:
        dt, prev = float(r["time_s"]) - prev, float(r["time_s"])
        busy += float(r["worker_busy"]) * dt
        wall += dt
    return 1.0 - busy / wall


def one_round(env_id: str, seconds: float, population: int) -> dict:
    """C1 E1 C1 C2 E2 C2 (C: ceiling, E: es, at W = 1 or 2). E1 runs `seconds`; E2 runs the
    same iterations, so both do the same episodes (θ does not depend on W) and their steps/s
    compare like for like."""
    got, iterations = {}, 0
    for w in (1, 2):
        c_before = ceiling(env_id, w, seconds)
        rows = es_run_rows(env_id, w, seconds, population, iterations)
        c_after = ceiling(env_id, w, seconds)
        iterations = len(rows)
        got[w] = {"es": steady_rate(rows), "ceiling": (c_before + c_after) / 2,
                  "outside": outside_share(rows), "timesteps": int(rows[-1]["timesteps"])}
        got[w]["relative"] = got[w]["es"] / got[w]["ceiling"]
    assert got[1]["timesteps"] == got[2]["timesteps"], "W=1 and W=2 did different work"
    return got


def summarise(env_id: str, rounds: list[dict]) -> list[dict]:
    """Two table rows (W = 1, 2) of medians over rounds."""
    def med(f) -> float:
        return statistics.median(f(g) for g in rounds)

    up = {"speed-up": med(lambda g: g[2]["es"] / g[1]["es"]),
          "ceiling speed-up": med(lambda g: g[2]["ceiling"] / g[1]["ceiling"]),
          "es / ceiling speed-up": med(lambda g: g[2]["relative"] / g[1]["relative"])}
    return [{"env": env_id, "W": w, "steps/s": f"{med(lambda g, w=w: g[w]['es']):,.0f}",
             "outside rollouts": f"{100 * med(lambda g, w=w: g[w]['outside']):.2f}%",
             **{k: f"{v if w == 2 else 1.0:.2f}" for k, v in up.items()}} for w in (1, 2)]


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
        env_rows = summarise(env_id, [one_round(env_id, args.seconds, args.population)
                                      for _ in range(args.rounds)])
        speedups.append(float(env_rows[1]["speed-up"]))
        rows += env_rows
    print_table(rows)
    save("scaling", " ".join(["python -m benchmarks.scaling", *sys.argv[1:]]), rows,
         "speed-up W=2 / W=1 (worst env, median of rounds)", min(speedups), args.smoke)


if __name__ == "__main__":
    main()
