"""Types as part of the suite: mypy (pinned in the test extra, configured in pyproject's
[tool.mypy], with pydantic's plugin) over the package."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_mypy_is_clean():
    r = subprocess.run([sys.executable, "-m", "mypy", "escli"], cwd=REPO, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
