"""The paper's Figure 2 at this machine's scale: Pong with frame skip 1, 2, 3 and 4, the same
number of weight updates each.

    python -m experiments.figure2 run [--updates N] [--seed S]   # train (or resume) the four runs
    es report results --out results/report --exclude ablations --exclude figure1 \
        --exclude pong-tuning                                   # draws the figure, among the rest

Each run is `es train jobs/pong.toml --set env.frame_skip=K --set name=pong-fs<K>` with a budget
of N updates (`budget.iterations`), so all four make the same number of updates, as in the
paper, and the job's training cap scaled to the same number of emulator frames; their runs
go to results/figure2/pong-fs<K>/seed-<S>/. `es report` finds them side by side, leaves them
out of Table 2 (they are not evaluated with the paper's protocol) and draws the figure
(figures/figure2-pong-seed-<S>.png): the evaluation return and the population's mean return
against weight updates, one line per frame skip.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from escli import rundir
from escli.spec import load_spec
from experiments.paths import RESULTS, ROOT

ES = str(Path(sys.executable).with_name("es"))
OUT = RESULTS / "figure2"
SKIPS = (1, 2, 3, 4)


def run_dir(k: int, seed: int) -> Path:
    return rundir.run_dir_for(f"pong-fs{k}", seed, OUT)


def cap_at(k: int) -> list[str]:
    """A numeric training cap of jobs/pong.toml counts agent steps at its frame skip: keep the
    same game time (emulator frames) at frame skip `k`."""
    job = load_spec(ROOT / "jobs" / "pong.toml")
    cap = job.es.episode_cap
    if not isinstance(cap, int):
        return []
    return ["--set", f"es.episode_cap={cap * job.env.frame_skip // k}"]


def run(updates: int, seed: int) -> None:
    for k in SKIPS:
        path = run_dir(k, seed)
        if rundir.job_file(path).is_file():
            args = [ES, "resume", str(path), "--iterations", str(updates), "--quiet"]
        else:
            args = [ES, "train", "jobs/pong.toml", "--seed", str(seed), "--out", str(OUT),
                    "--quiet", "--set", f"env.frame_skip={k}", "--set", f"name=pong-fs{k}",
                    "--set", "budget.timesteps=0", "--set", f"budget.iterations={updates}",
                    *cap_at(k)]
        print(" ".join(["es", *args[1:]]), flush=True)
        subprocess.run(args, cwd=ROOT, check=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=["run"])
    ap.add_argument("--updates", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    run(a.updates, a.seed)
