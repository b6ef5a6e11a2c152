"""Each benchmark script still runs (tiny sizes, nothing recorded). The figures themselves are
measured by running the scripts, never asserted here."""

import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.make_readme import ORDER

pytestmark = [pytest.mark.bench, pytest.mark.slow]

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "benchmarks"


def test_every_script_is_in_the_readme_order():
    """benchmarks/make_readme.py's ORDER: every script whose record the README shows."""
    assert {p.stem for p in BENCH.glob("*.py")} - {"__init__", "_common", "make_readme"} \
        == set(ORDER)


@pytest.mark.parametrize("name", ORDER)
def test_benchmark_smoke_run(name):
    """`python -m benchmarks.NAME --smoke`, from the repository root, as the README says."""
    r = subprocess.run([sys.executable, "-m", f"benchmarks.{name}", "--smoke"], cwd=REPO,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1].startswith("ratio ")

