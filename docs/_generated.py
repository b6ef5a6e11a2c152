"""What docs/make_ablations.py, docs/make_humanoid.py and docs/make_pong_tuning.py share:
training and evaluating their runs, reading their progress, writing a generated page with its
hand-written reading appended, and their `run|write` command line."""

from __future__ import annotations

import json
import shlex
import sys
from contextlib import nullcontext
from pathlib import Path

import escli
from escli import rundir
from escli.runlog import ProgressLog, SilentReporter

DOCS = Path(__file__).resolve().parent


def rows(run: Path) -> list[dict[str, str]]:
    """The run's progress.csv, one dict per iteration ([] before its first, or without one)."""
    path = rundir.progress_file(run)
    return ProgressLog(path).rows() if path.is_file() else []


def finished(run: Path, budget: int) -> bool:
    """Whether the run has trained for `budget` timesteps."""
    progress = rows(run)
    return bool(progress) and int(progress[-1]["timesteps"]) >= budget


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
        print(f"{shown(run)}: {'resume' if started(run) else 'train'}", flush=True)
    return sweep_advance(spec, out, lambda: nullcontext(SilentReporter(warnings=True)), workers)


def evaluate_final(run: Path, budget: int, episodes: int = 10) -> None:
    """Score a finished run's final θ with `es evaluate --episodes N` (its evaluation.json),
    unless its evaluation.json already scores that θ (not one from before a resume)."""
    if finished(run, budget) and final_evaluation(run) is None:
        print(f"{shown(run)}: es evaluate --episodes {episodes}", flush=True)
        escli.evaluate(run, episodes=episodes)


def final_evaluation(run: Path) -> dict | None:
    """The run's evaluation.json if it scores the run's newest θ (not one from before a
    resume), else None."""
    path, progress = rundir.evaluation_file(run), rows(run)
    if not (path.is_file() and progress):
        return None
    record = json.loads(path.read_text(encoding="utf-8"))
    return record if record["iteration"] == int(progress[-1]["iteration"]) else None


def train_command(job: str, seed: int, timesteps: int, out: Path, sets: dict[str, str],
                  workers: int = 2) -> str:
    """The `es train` command line of the run that `advance` trains with these arguments."""
    args = ["es", "train", f"jobs/{job}.toml", "--seed", str(seed), "--timesteps",
            str(timesteps), "--out", shown(out), "--workers", str(workers), "--quiet"]
    for key, value in sets.items():
        args += ["--set", f"{key}={value}"]
    return shlex.join(args)


def shown(path: Path) -> str:
    """`path` as a page shows it: relative to the repository when it is inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(DOCS.parent) if path.is_relative_to(DOCS.parent) else path)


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
