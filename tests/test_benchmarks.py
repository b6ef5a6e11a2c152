"""Each benchmark script still runs (tiny sizes, nothing recorded). The figures themselves are
measured by running the scripts, never asserted here."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.bench, pytest.mark.slow]

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def _scripts() -> tuple[str, ...]:
    """benchmarks/make_readme.py's ORDER: every script whose record the README shows."""
    sys.path.insert(0, str(BENCH))
    try:
        import make_readme
    finally:
        sys.path.remove(str(BENCH))
    return make_readme.ORDER


def test_every_script_is_in_the_readme_order():
    assert {p.stem for p in BENCH.glob("*.py")} - {"_common", "make_readme"} == set(_scripts())


@pytest.mark.parametrize("name", _scripts())
def test_benchmark_smoke_run(name):
    r = subprocess.run([sys.executable, str(BENCH / f"{name}.py"), "--smoke"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1].startswith("ratio ")

