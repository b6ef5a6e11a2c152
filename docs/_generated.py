"""What docs/make_ablations.py and docs/make_pong_tuning.py share: reading their runs' progress,
writing a generated page with its hand-written reading appended, and their `run|write` command
line."""

from __future__ import annotations

import sys
from contextlib import nullcontext
from pathlib import Path

from escli import rundir
from escli.runlog import ProgressLog, SilentReporter

DOCS = Path(__file__).resolve().parent


def rows(run: Path) -> list[dict[str, str]]:
    """The run's progress.csv, one dict per iteration."""
    return ProgressLog(rundir.progress_file(run)).rows()


def finished(run: Path, budget: int) -> bool:
    """Whether the run has trained for `budget` timesteps."""
    return rundir.progress_file(run).is_file() and int(rows(run)[-1]["timesteps"]) >= budget


def advance(job: str, seed: int, out: Path, sets: dict[str, str], timesteps: int,
            workers: int | None = None) -> Path:
    """Train, resume or leave the run of `jobs/<job>.toml` with `seed` and the `--set` items
    `sets` below `out`, to `timesteps`: `es sweep`'s own run loop (escli.sweep.advance), so a
    page's runs are started, continued and skipped exactly as a sweep's."""
    from escli.spec import load_spec, override
    from escli.sweep import advance as sweep_advance

    root = DOCS.parent
    items = [f"{k}={v}" for k, v in sets.items()] + [f"budget.timesteps={timesteps}"]
    spec = override(load_spec(root / "jobs" / f"{job}.toml", items), {"seed": seed})
    run = rundir.run_dir_for(spec.name, seed, out)
    if not finished(run, timesteps):
        print(f"{run.relative_to(root)}: {'resume' if started(run) else 'train'}", flush=True)
    return sweep_advance(spec, out, lambda: nullcontext(SilentReporter(warnings=True)), workers)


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
