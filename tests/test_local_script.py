"""Local workers start from any script: docs/api.md's first example, pasted into a file with
no `if __name__ == "__main__":` guard, trains with 2 real worker processes, and its top level
runs once (spawn would otherwise run it again in every worker)."""

from __future__ import annotations

import subprocess
import sys

from conftest import tiny_job_text

SCRIPT = """\
import escli

print("top level ran", flush=True)
run = escli.train("tiny.toml", out="runs", workers=2)
print("trained", run.iterations, flush=True)
"""


def test_an_unguarded_script_trains_with_two_workers_and_runs_once(tmp_path):
    (tmp_path / "tiny.toml").write_text(tiny_job_text(workers=2))
    (tmp_path / "script.py").write_text(SCRIPT)
    r = subprocess.run([sys.executable, "script.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("top level ran") == 1 and "trained" in r.stdout, r.stdout
