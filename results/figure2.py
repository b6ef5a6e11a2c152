"""The paper's Figure 2 at this machine's scale: Pong with frame skip 1, 2, 3 and 4, the same
number of weight updates each.

    python results/figure2.py run [--updates N] [--seed S]   # train (or resume) the four runs
    python results/figure2.py plot                           # results/report/figures/figure2.png

Each run is `es train jobs/pong.toml --set env.frame_skip=K --set name=pong-fs<K>` with a budget
of N updates (`budget.iterations`), so all four make the same number of updates, as in the
paper; their runs go to results/figure2/pong-fs<K>/seed-<S>/ (never given an evaluation.json, so
Table 2 leaves them out). The figure plots the evaluation return and the
population's mean return against updates, one line per frame skip.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ES = str(Path(sys.executable).with_name("es"))
OUT = ROOT / "results" / "figure2"
SKIPS = (1, 2, 3, 4)


def run_dir(k: int, seed: int) -> Path:
    return OUT / f"pong-fs{k}" / f"seed-{seed}"


def run(updates: int, seed: int) -> None:
    for k in SKIPS:
        path = run_dir(k, seed)
        if (path / "job.toml").is_file():
            args = [ES, "resume", str(path), "--iterations", str(updates), "--quiet"]
        else:
            args = [ES, "train", "jobs/pong.toml", "--seed", str(seed), "--out", str(OUT),
                    "--quiet", "--set", f"env.frame_skip={k}", "--set", f"name=pong-fs{k}",
                    "--set", "budget.timesteps=0", "--set", f"budget.iterations={updates}"]
        print(" ".join(["es", *args[1:]]), flush=True)
        subprocess.run(args, cwd=ROOT, check=True)


def _curve(path: Path, column: str) -> tuple[list[int], list[float]]:
    with open(path / "progress.csv", newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r[column]]
    return [int(r["iteration"]) for r in rows], [float(r[column]) for r in rows]


def plot(seed: int) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    for k in SKIPS:
        path = run_dir(k, seed)
        if not (path / "progress.csv").is_file():
            continue
        for ax, column in zip(axes, ("eval_return_mean", "return_mean"), strict=True):
            ax.plot(*_curve(path, column), label=f"frame skip {k}")
    for ax, title in zip(axes, ("evaluation return", "population mean return"), strict=True):
        ax.set(xlabel="weight updates", ylabel="return", title=f"Pong: {title}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("The paper's Figure 2 on this machine: frame skip at equal weight updates")
    fig.tight_layout()
    target = ROOT / "results" / "report" / "figures" / "figure2.png"
    target.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(target)
    plt.close(fig)
    return target


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["run", "plot"])
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    if a.what == "run":
        run(a.updates, a.seed)
    else:
        print(plot(a.seed))
