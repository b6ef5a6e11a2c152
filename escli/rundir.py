"""The run directory: its file names, atomic writes, and what counts as a run.

    <out>/<name>/seed-<seed>/
      job.toml            the fully resolved spec
      progress.csv        one row per iteration (runlog)
      checkpoints/        ckpt-XXXXXXXX.npz and best.npz (checkpoint)
      evaluation.json     written by `es evaluate` (evaluate), read by `es report`
      history.jsonl       one line per `es resume`: when, from which iteration, what changed (runlog)
      .lock               while a process writes the run: names it (runlock)

Every other module asks this one for a path instead of spelling the layout out.
"""

from __future__ import annotations

import contextlib
import fnmatch
import os
from collections.abc import Sequence
from pathlib import Path

JOB_FILE = "job.toml"
PROGRESS_FILE = "progress.csv"
CHECKPOINT_DIR = "checkpoints"
EVALUATION_FILE = "evaluation.json"
HISTORY_FILE = "history.jsonl"
LOCK_FILE = ".lock"


def run_dir_for(name: str, seed: int, out_root: Path) -> Path:
    """Where a run of job `name` with `seed` lives below `out_root`."""
    return Path(out_root) / name / f"seed-{seed}"


def job_file(run_dir: Path) -> Path:
    return Path(run_dir) / JOB_FILE


def progress_file(run_dir: Path) -> Path:
    return Path(run_dir) / PROGRESS_FILE


def checkpoint_dir(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR


def evaluation_file(run_dir: Path) -> Path:
    return Path(run_dir) / EVALUATION_FILE


def history_file(run_dir: Path) -> Path:
    return Path(run_dir) / HISTORY_FILE


def lock_file(run_dir: Path) -> Path:
    return Path(run_dir) / LOCK_FILE


def is_run(path: Path) -> bool:
    """A run: a directory with job.toml and progress.csv."""
    return job_file(path).is_file() and progress_file(path).is_file()


def holds_a_run(path: Path) -> bool:
    """Whether starting a new run at `path` would overwrite one (even a half-made one)."""
    return job_file(path).exists() or checkpoint_dir(path).exists()


def find_runs(root: Path, exclude: Sequence[str] = ()) -> list[Path]:
    """Every run directory below `root`, sorted, but those below a folder that an `exclude`
    pattern matches (a glob on its path relative to `root`: `ablations`, `*/seed-1`)."""
    root = Path(root)
    return sorted(job.parent for job in root.rglob(JOB_FILE)
                  if is_run(job.parent) and not excluded(job.parent.relative_to(root), exclude))


def excluded(relative: Path, patterns: Sequence[str]) -> bool:
    """Whether `relative` or a folder above it matches one of the glob `patterns`."""
    parts = relative.parts
    prefixes = ["/".join(parts[:i]) for i in range(1, len(parts) + 1)]
    return any(fnmatch.fnmatchcase(p, pat.strip("/")) for p in prefixes for pat in patterns)


def run_dir_of(checkpoint_path: Path) -> Path | None:
    """The run directory a checkpoint file belongs to, if it lies in one's checkpoints/."""
    parent = Path(checkpoint_path).resolve().parent
    if parent.name == CHECKPOINT_DIR and job_file(parent.parent).is_file():
        return parent.parent
    return None


def atomic_write(path: Path, data: bytes) -> None:
    """Write `data` to `path` so that readers see the old file or the whole new one:
    temporary file, fsync, rename, fsync of the directory."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    dir_fd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
