"""What docs/make_ablations.py and docs/make_pong_tuning.py share: reading their runs' progress,
writing a generated page with its hand-written reading appended, and their `run|write` command
line."""

from __future__ import annotations

import sys
from pathlib import Path

from escli import rundir
from escli.runlog import ProgressLog

DOCS = Path(__file__).resolve().parent


def rows(run: Path) -> list[dict[str, str]]:
    """The run's progress.csv, one dict per iteration."""
    return ProgressLog(rundir.progress_file(run)).rows()


def finished(run: Path, budget: int) -> bool:
    """Whether the run has trained for `budget` timesteps."""
    return rundir.progress_file(run).is_file() and int(rows(run)[-1]["timesteps"]) >= budget


def started(run: Path) -> bool:
    """Whether a run was started there (`es resume` continues it)."""
    return rundir.job_file(run).is_file()


def write_page(name: str, lines: list[str], tail: list[str] = ()) -> Path:
    """docs/<name>.md from `lines`, then docs/<name>-conclusions.md if a person wrote one, then
    `tail` (a later experiment's part, with its own reading)."""
    conclusions = DOCS / f"{name}-conclusions.md"
    if conclusions.is_file():  # the reading of the table, written by a person, kept beside it
        lines = [*lines, "", conclusions.read_text(encoding="utf-8").rstrip()]
    lines = [*lines, *tail]
    path = DOCS / f"{name}.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main(script: str, run_all, write) -> None:
    if sys.argv[1:] == ["run"]:
        run_all()
    elif sys.argv[1:] == ["write"]:
        print(write())
    else:
        sys.exit(f"usage: python docs/{script} run|write")
