"""Lint as part of the suite: ruff, with a complexity cap (pyproject's [tool.ruff]), over all the
Python in the repository."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    paths = [p for p in ("escli", "tests", "experiments", "benchmarks", "jobs", "results", "docs",
                         "examples")
             if (REPO / p).is_dir()]
    r = subprocess.run([sys.executable, "-m", "ruff", "check", *paths],
                       cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
