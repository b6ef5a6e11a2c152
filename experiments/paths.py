"""Where the repository keeps things, in one place: the job files, the pages, and the run data
below results/, where the tuning runs of the generated pages sit beside the shipped runs."""

from __future__ import annotations

from pathlib import Path

from escli import rundir

ROOT = Path(__file__).resolve().parent.parent
JOBS = ROOT / "jobs"
DOCS = ROOT / "docs"
RESULTS = ROOT / "results"
REPORT = RESULTS / "report"  # `es report results --out results/report`, TUNING left out
ABLATIONS = RESULTS / "ablations"  # experiments.ablations' runs (and humanoid's, hopper's, ...)
FIGURE1 = RESULTS / "figure1"  # experiments.figure1's runs
PONG_TUNING = RESULTS / "pong-tuning"  # experiments.pong_tuning's runs
TUNING = (ABLATIONS, FIGURE1, PONG_TUNING)  # tuning runs: in no table of the report


def shipped_runs(root: Path = RESULTS) -> list[Path]:
    """Every run below `root` but the report's folder and the tuning runs (TUNING), sorted."""
    skip = [REPORT, *TUNING]
    return [run for run in rundir.find_runs(root)
            if not any(run.resolve().is_relative_to(s) for s in skip)]
