"""Walker2d's plateau queue (issue 41): whether a longer budget, the change that took the
second Table 1's Hopper seeds past TRPO's final score, does the same for its Walker2d job,
written up after the Hopper section of docs/ablations.md. The queue itself is
experiments/hopper.py's `Plateau`.

    python -m experiments.walker2d run     # trains (or resumes, exactly) seed 100's 12.5 M run,
                                           # scores it (`es evaluate --episodes 10`), continues
                                           # a copy of it to 25 M (base-long) and scores that;
                                           # then seeds 101 and 102
    python -m experiments.walker2d write   # prints the section; `python -m
                                           # experiments.ablations write` puts it into
                                           # docs/ablations.md

Runs: jobs/beyond/walker2d.toml as it is (continuous actions, `es.reward_shift = 1`) with
`checkpoint.keep=1`, seeds 100-102 (tuning seeds, never reported), 2 workers, in
results/ablations/walker2d/<variant>/walker2d-beyond/seed-<N>/.
"""

from __future__ import annotations

from experiments.hopper import Plateau, run_all, section
from experiments.pages import main
from experiments.paths import ABLATIONS

WALKER2D = Plateau(
    script="experiments.walker2d", job="beyond/walker2d", head={}, head_note="",
    variants={"base": {}},  # the shipped job's 12.5 M timesteps
    longer={"base": 25_000_000},  # Hopper's longer budget (its -long runs, 3 of 3 seeds past)
    out=ABLATIONS / "walker2d", title="a longer budget",
    purpose="The queue of issue 41 for Walker2d: whether a longer budget, which took the "
            "Hopper seeds above past TRPO's final score (with continuous actions, which "
            "`jobs/beyond/walker2d.toml` already has), takes more of Walker2d's seeds past it. "
            "When the queue was written, 1 of the job's 6 shipped seeds had reached it in its "
            "12.5 M timesteps. Written down before the runs: the job takes 25 M timesteps if "
            "base-long has more seeds' final θ past TRPO's final score than base.",
)

if __name__ == "__main__":
    main(WALKER2D.script, lambda: run_all(WALKER2D), lambda: "\n".join(section(WALKER2D)))
