"""Each benchmark script still runs (tiny sizes, nothing recorded). The figures themselves are
measured by running the scripts, never asserted here."""

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.bench, pytest.mark.slow]

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize("name", ["throughput", "scaling", "update", "memory", "atari_forward",
                                  "atari_preprocessing", "atari_throughput", "atari_step_costs",
                                  "cluster_costs", "numerics"])
def test_benchmark_smoke_run(name):
    r = subprocess.run([sys.executable, str(BENCH / f"{name}.py"), "--smoke"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip().splitlines()[-1].startswith("ratio ")

