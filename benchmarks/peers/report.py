"""The report: from benchmarks/results/peers.json, a figure per env of return against training
wall-clock hours (the median over seeds, and their range, one line per method) and a markdown
table of the hours and timesteps each method needed to reach each level, and its final return.

    python -m benchmarks.peers.report [--results FILE] [--out DIR]

Writes DIR/peers.md and DIR/<env>.png (default DIR: benchmarks/results/peers/). A seed's return
at time t is that of its last policy saved at or before t; the band is drawn only where every
seed has one. A seed reaches a level at its first saved policy whose mean return (the judge's 10
episodes) is at or above it; the cell gives the median over seeds and their range, with `n.r.`
for a seed that never reached it (counted as never in the median). Where several runs of one
method, env and seed were judged, the last one judged counts.
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path

from benchmarks.peers.common import ENVS, METHODS, REPO, REPORT_DIR, RESULTS, read_json

Point = dict
Curve = list[tuple[float, int, float]]  # (training hours, timesteps, mean return), by time
NEVER = math.inf
LABELS = {"es": "es", "ppo": "SB3 PPO (zoo)", "sac": "SB3 SAC (zoo)",
          "evotorch": "EvoTorch PGPE + ClipUp"}


def group(points: list[Point]) -> dict[tuple[str, str], dict[int, list[Point]]]:
    """(env, method) → seed → that seed's points, of its last judged run, by training time."""
    last_run: dict[tuple[str, str, int], str] = {}
    for p in points:
        last_run[(p["env"], p["method"], p["seed"])] = p["run_id"]
    out: dict[tuple[str, str], dict[int, list[Point]]] = defaultdict(dict)
    for (env, method, seed), run_id in last_run.items():
        mine = [p for p in points if p["run_id"] == run_id]
        out[(env, method)][seed] = sorted(mine, key=lambda p: p["train_seconds"])
    return dict(out)


def curve(points: list[Point]) -> Curve:
    return [(p["train_seconds"] / 3600, p["timesteps"], p["return_mean"])
            for p in sorted(points, key=lambda p: p["train_seconds"])]


def first_reach(c: Curve, level: float) -> tuple[float, float]:
    """(hours, timesteps) of the first point at or above `level`; (NEVER, NEVER) if none."""
    for hours, steps, ret in c:
        if ret >= level:
            return hours, float(steps)
    return NEVER, NEVER


def median_range(values: list[float]) -> tuple[float, float, float]:
    """Median, min and max; NEVER (inf) counts as the largest value."""
    return statistics.median(values), min(values), max(values)


def value_at(c: Curve, t: float) -> float | None:
    """The return of the last point at or before `t` hours; None before the first."""
    last = None
    for hours, _, ret in c:
        if hours > t:
            break
        last = ret
    return last


def band(curves: list[Curve]) -> list[tuple[float, float, float, float]]:
    """(hours, median, min, max) over seeds at every saved time at which every seed has a point."""
    times = sorted({h for c in curves for h, _, _ in c})
    out = []
    for t in times:
        values = [value_at(c, t) for c in curves]
        if all(v is not None for v in values):
            out.append((t, *median_range([v for v in values if v is not None])))
    return out


def _num(x: float, unit: str) -> str:
    if x == NEVER:
        return "n.r."
    return f"{x:.2f}" if unit == "h" else f"{x / 1e6:.2f}"


def level_cell(reaches: list[tuple[float, float]], budget_hours: float) -> str:
    """One table cell: median hours (range) and median timesteps to a level, over seeds."""
    n, hit = len(reaches), sum(h != NEVER for h, _ in reaches)
    if hit == 0:
        return f"not reached in {budget_hours:g} h (0 of {n})"
    hm, hlo, hhi = median_range([h for h, _ in reaches])
    sm = median_range([s for _, s in reaches])[0]
    rng = f" ({_num(hlo, 'h')}–{_num(hhi, 'h')})" if n > 1 else ""
    steps = f" · {_num(sm, 'M')} M" if sm != NEVER else ""
    seeds = f"; {hit} of {n}" if hit < n else ""
    median = f"{_num(hm, 'h')} h" if hm != NEVER else "n.r."
    return f"{median}{rng}{steps}{seeds}"


def final_cell(curves: list[Curve]) -> str:
    finals = [c[-1][2] for c in curves if c]
    m, lo, hi = median_range(finals)
    return f"{m:,.1f}" + (f" ({lo:,.1f} – {hi:,.1f})" if len(finals) > 1 else "")


def table(env: str, groups: dict[tuple[str, str], dict[int, list[Point]]]) -> str:
    e = ENVS[env]
    levels = [f"{lv:,g}" for lv in e.levels]
    head = ["method", "seeds", "hours", *(f"to {lv}: hours · M timesteps" for lv in levels),
            "final return"]
    rows = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for method in METHODS:
        seeds = groups.get((env, method))
        if not seeds:
            continue
        curves = [curve(ps) for _, ps in sorted(seeds.items())]
        budget = max(p["budget_hours"] for ps in seeds.values() for p in ps)
        cells = [level_cell([first_reach(c, lv) for c in curves], budget) for lv in e.levels]
        rows.append("| " + " | ".join([LABELS[method], str(len(curves)), f"{budget:g}", *cells,
                                       final_cell(curves)]) + " |")
    return "\n".join(rows)


def figure(env: str, groups: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for method in METHODS:
        seeds = groups.get((env, method))
        if not seeds:
            continue
        b = band([curve(ps) for _, ps in sorted(seeds.items())])
        if not b:
            continue
        t, med, lo, hi = zip(*b, strict=True)
        n = len(seeds)
        (line,) = ax.plot(t, med, label=f"{LABELS[method]} ({n} seed{'s' if n > 1 else ''})",
                          lw=1.6, marker="o", ms=2.5)
        ax.fill_between(t, lo, hi, color=line.get_color(), alpha=0.18, lw=0)
    for lv in ENVS[env].levels:
        ax.axhline(lv, color="0.8", lw=0.7, ls=":")
    ax.set_xlabel("training wall-clock hours (2 cores)")
    ax.set_ylabel("mean return, 10 episodes (seeds 10,000-10,009)")
    ax.set_title(f"{ENVS[env].env_id}: median over seeds, range shaded")
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown(groups: dict, points: list[Point], source: str = "benchmarks/results/peers.json") -> str:
    cpus = sorted({p["cpu"] for p in points})
    parts = ["# es against its peers on 2 cores (issue 61)", "",
             f"From {source} by `python -m benchmarks.peers.report`. "
             "Hours are each method's own training wall time (evaluation excluded); "
             "`n.r.`: a seed that never reached the level within its budget. "
             f"Trained on: {', '.join(cpus)}.", ""]
    for env in ENVS:
        if not any(k[0] == env for k in groups):
            continue
        parts += [f"## {ENVS[env].env_id}", "", table(env, groups), "", f"![{env}]({env}.png)", ""]
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.peers.report", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--out", type=Path, default=REPORT_DIR)
    args = ap.parse_args(argv)
    points = read_json(args.results)["points"]
    groups = group(points)
    args.out.mkdir(parents=True, exist_ok=True)
    for env in ENVS:
        if any(k[0] == env for k in groups):
            figure(env, groups, args.out / f"{env}.png")
    source = (args.results.resolve().relative_to(REPO).as_posix()
              if args.results.resolve().is_relative_to(REPO) else str(args.results))
    (args.out / "peers.md").write_text(markdown(groups, points, source), encoding="utf-8")
    print(f"wrote {args.out / 'peers.md'} and {len({k[0] for k in groups})} figures")


if __name__ == "__main__":
    main()
