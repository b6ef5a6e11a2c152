"""`es status`: every run below a directory, its state and how far it is.

A run is *running* only while a live process holds its lock (`runlock.holder`), *finished* once
a budget of its job is spent, *stopped* otherwise (`es resume` continues it). Everything else
comes from the run's own files: job.toml, progress.csv and its modification time.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from escli import numerics, rundir, runlock
from escli.errors import SpecError, UsageError
from escli.runlog import ProgressLog, made_on
from escli.spec import from_toml

RATE_ROWS = 10  # the ETA uses the pace of the last this-many iterations


@dataclass(frozen=True)
class RunStatus:
    """One run's state, as `es status` shows it (`--json`: these fields)."""

    run_dir: str
    job: str
    env_id: str
    seed: int
    state: str  # "running", "stopped" or "finished"
    iteration: int
    timesteps: int
    budget_timesteps: int  # 0: no timesteps budget
    budget_iterations: int  # 0: no iterations budget
    last_eval: float | None
    best_eval: float | None
    steps_per_s: float | None  # the last iteration's
    seconds_since_write: float  # since progress.csv was last written
    eta_seconds: float | None  # running runs with a timesteps or iterations budget only
    writer: dict[str, Any] | None  # the lock's holder: pid, host, since, command
    made_on: str = "native on unrecorded"  # numerics modes and CPUs (`runlog.made_on`)
    retrain_here: str = "unknown"  # what retraining it from job.toml gives on this CPU
    held_eval: float | None = None  # the best held for budget.eval_streak evaluations in a row

    @property
    def fraction(self) -> float | None:
        """How much of the budget is spent (the timesteps budget, else the iterations one)."""
        if self.budget_timesteps:
            return min(self.timesteps / self.budget_timesteps, 1.0)
        if self.budget_iterations:
            return min(self.iteration / self.budget_iterations, 1.0)
        return None

    def as_dict(self) -> dict[str, Any]:
        return {**asdict(self), "fraction": self.fraction}


def _float(row: dict[str, str], key: str) -> float | None:
    return float(row[key]) if row.get(key) else None


def run_status(run_dir: Path, now: float | None = None) -> RunStatus:
    """The state of one run directory (job.toml and progress.csv must be readable)."""
    job = rundir.job_file(run_dir)
    spec = from_toml(job.read_text(encoding="utf-8"), job)
    progress = rundir.progress_file(run_dir)
    rows = ProgressLog(progress).rows()
    last = rows[-1] if rows else {}
    evals = [v for r in rows if (v := _float(r, "eval_return_mean")) is not None
             and math.isfinite(v)]
    iteration, timesteps = int(last.get("iteration") or 0), int(last.get("timesteps") or 0)
    b = spec.budget
    spent = b.spent(timesteps, iteration, _float(last, "time_s") or 0.0, b.held(evals))
    writer = runlock.holder(run_dir)
    state = "running" if writer is not None else "finished" if spent else "stopped"
    now = time.time() if now is None else now
    made = made_on(run_dir)
    return RunStatus(
        run_dir=str(run_dir), job=spec.name, env_id=spec.env.id, seed=spec.seed, state=state,
        iteration=iteration, timesteps=timesteps, budget_timesteps=b.timesteps,
        budget_iterations=b.iterations, last_eval=evals[-1] if evals else None,
        best_eval=max(evals) if evals else None, steps_per_s=_float(last, "steps_per_s"),
        seconds_since_write=max(now - os.stat(progress).st_mtime, 0.0),
        eta_seconds=_eta(rows, b.timesteps, b.iterations) if state == "running" else None,
        writer=writer or None, made_on=str(made), retrain_here=made.retrain(numerics.host()),
        held_eval=b.held(evals))


def _eta(rows: list[dict[str, str]], budget_timesteps: int, budget_iterations: int
         ) -> float | None:
    """Seconds left at the pace of the last `RATE_ROWS` iterations (wall-clock time_s)."""
    recent = [r for r in rows[-(RATE_ROWS + 1):] if r.get("time_s")]
    if len(recent) < 2:
        return None
    first, last = recent[0], recent[-1]
    seconds = float(last["time_s"]) - float(first["time_s"])
    if seconds <= 0:
        return None
    if budget_timesteps:
        done = int(last["timesteps"]) - int(first["timesteps"])
        left = budget_timesteps - int(last["timesteps"])
    elif budget_iterations:
        done = int(last["iteration"]) - int(first["iteration"])
        left = budget_iterations - int(last["iteration"])
    else:
        return None
    return max(left, 0) * seconds / done if done > 0 else None


def statuses(root: Path, warn=lambda message: None, exclude: Sequence[str] = ()) -> list[RunStatus]:
    """Every run below `root`, sorted by path, but those below a folder an `exclude` glob
    matches; an unreadable one is skipped with a warning."""
    root = Path(root)
    if not root.is_dir():
        raise UsageError(f"{root}: no such directory")
    out = []
    now = time.time()
    for run in rundir.find_runs(root, exclude):
        try:
            out.append(run_status(run, now))
        except (OSError, ValueError, KeyError, SpecError) as e:
            warn(f"{run}: skipped, unreadable run ({e})")
    return out


def bar(fraction: float | None, width: int = 8) -> str:
    """'█████░░░  58%'."""
    if fraction is None:
        return "—"
    full = round(fraction * width)
    return "█" * full + "░" * (width - full) + f" {fraction:4.0%}"


def count(n: int) -> str:
    """12,345,678 → '12.3M', 646,942 → '647k', 950 → '950'."""
    for scale, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= scale:
            return f"{n / scale:.1f}{unit}" if unit != "k" else f"{n / scale:.0f}k"
    return str(n)


def duration(seconds: float | None) -> str:
    """'45 s', '12 min', '3.4 h', '2.1 d'."""
    if seconds is None:
        return "—"
    for limit, unit, scale in ((120, "s", 1), (7200, "min", 60), (172800, "h", 3600)):
        if seconds < limit:
            return f"{seconds / scale:.0f} {unit}" if unit != "h" else f"{seconds / scale:.1f} h"
    return f"{seconds / 86400:.1f} d"
