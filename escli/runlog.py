"""What a run reports: `progress.csv` (one row per iteration, appended and flushed as the run
goes; its schema is `COLUMNS`, here only) and the types a `Reporter` is shown.

Floats are written with `repr`, so a row read back is bit-for-bit the value computed, and two
runs can be compared exactly (all columns but `TIME_COLUMNS`).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from escli.es import ESState, Tell, UpdateInfo
from escli.rundir import atomic_write, history_file
from escli.spec import Change, JobSpec

COLUMNS = (
    "iteration", "timesteps", "frames", "episodes", "time_s",
    "return_mean", "return_std", "return_max", "return_min",
    "eval_return_mean", "eval_return_std", "eval_len_mean", "eval_full_share",
    "episode_len_mean", "episode_cap", "grad_norm", "update_ratio", "theta_norm",
    "dropped_pairs", "obs_count", "steps_per_s", "worker_busy",
)
# wall-clock measurements: they differ between two runs that are otherwise bit-identical
TIME_COLUMNS = ("time_s", "steps_per_s", "worker_busy")


def new_row(**values: Any) -> dict[str, Any]:
    """A progress row: every column, None where not given; an unknown column is a bug."""
    unknown = set(values) - set(COLUMNS)
    if unknown:
        raise KeyError(f"not progress.csv columns: {sorted(unknown)}")
    return {c: values.get(c) for c in COLUMNS}


def progress_row(st: ESState, c: Counters, frames_per_step: int, time_s: float,
                 steps_per_s: float, told: Tell | None = None, info: UpdateInfo | None = None,
                 cap: int | None = None, evaluation: dict[str, float | None] | None = None
                 ) -> dict[str, Any]:
    """The one builder of a progress.csv row: the state after `st.iteration` updates and the
    run's totals; the update's columns from `told` and `info` (row 0, θ₀'s evaluation, has
    neither); the evaluation's columns if there was one. `worker_busy` is the loop's to add."""
    values: dict[str, Any] = {
        "iteration": st.iteration,
        "timesteps": c.timesteps,
        "frames": c.timesteps * frames_per_step,
        "episodes": c.episodes,
        "time_s": time_s,
        "theta_norm": float(np.linalg.norm(st.theta_d)),
        "obs_count": st.obstat.count,
        "steps_per_s": steps_per_s,
    }
    if told is not None and info is not None:
        r = told.returns_n2
        finite = r[np.isfinite(r)]
        values.update({
            "return_mean": float(finite.mean()) if finite.size else None,
            "return_std": float(finite.std()) if finite.size else None,
            "return_max": float(finite.max()) if finite.size else None,
            "return_min": float(finite.min()) if finite.size else None,
            "episode_len_mean": float(told.lengths_n2.mean()),
            "episode_cap": cap,
            "grad_norm": info.grad_norm,
            "update_ratio": info.update_ratio,
            "dropped_pairs": info.dropped_pairs,
        })
    return new_row(**values, **(evaluation or {}))


@dataclass
class Counters:
    """Run totals that are not strategy state. Timesteps include evaluation steps."""

    timesteps: int = 0
    episodes: int = 0
    time_s: float = 0.0
    best_eval: float | None = None
    best_iteration: int | None = None
    last_eval: float | None = None
    last_eval_iteration: int | None = None


@dataclass(frozen=True)
class RunInfo:
    run_dir: Path
    spec: JobSpec
    num_params: int
    workers: int
    resumed_at: int | None  # iteration resumed from, None for a new run
    stepping: str = "gymnasium"  # how rollouts step the environment (envs.stepping)
    numerics: str = "portable"  # the mode θ is computed in this session (escli.numerics)


@dataclass(frozen=True)
class Summary:
    run_dir: Path
    iterations: int
    counters: Counters
    stopped_by: str


class Reporter(Protocol):
    """What the train loop tells the user about (progress.py: the live display, plain lines)."""

    def start(self, info: RunInfo) -> None: ...
    def iteration(self, row: dict[str, Any], counters: Counters) -> None: ...
    def warn(self, message: str) -> None: ...
    def finish(self, summary: Summary) -> None: ...


class SilentReporter:
    """A Reporter that shows nothing (the run's progress.csv is its record): the library
    API's default, and the benchmarks' and generated pages' runs. `warnings`: still print
    each warning, one line on stdout."""

    def __init__(self, warnings: bool = False):
        self.warnings = warnings

    def start(self, info: RunInfo) -> None: ...
    def iteration(self, row: dict[str, Any], counters: Counters) -> None: ...

    def warn(self, message: str) -> None:
        if self.warnings:
            print(f"warning: {message}", flush=True)

    def finish(self, summary: Summary) -> None: ...


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


class ProgressLog:
    """Appends rows to `path`; `truncate_after(k)` drops rows of iterations > k (resume)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._header: tuple[str, ...] | None = None

    def create(self) -> None:
        atomic_write(self.path, (",".join(COLUMNS) + "\n").encode())
        self._header = COLUMNS

    def header(self) -> tuple[str, ...]:
        """The file's own columns: `COLUMNS`, or, for a run started before a column was added,
        the older list, which its rows keep (a resume never rewrites a header)."""
        if self._header is None:
            with open(self.path, newline="", encoding="utf-8") as f:
                self._header = tuple(next(csv.reader(f), COLUMNS))
        return self._header

    def append(self, row: dict[str, Any]) -> None:
        """Append one row and fsync it; if the write fails, cut the file back to its old end
        (so no half row is left) and raise the `OSError`."""
        line = (",".join(_cell(row.get(c)) for c in self.header()) + "\n").encode()
        with open(self.path, "ab", buffering=0) as f:  # unbuffered: nothing left to flush later
            end = f.tell()
            try:
                f.write(line)
                os.fsync(f.fileno())
            except OSError:
                with contextlib.suppress(OSError):
                    f.truncate(end)
                raise

    def rows(self) -> list[dict[str, str]]:
        with open(self.path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))

    def truncate_after(self, iteration: int) -> None:
        """Keep the header and rows up to `iteration` (rows beyond it are recomputed)."""
        kept = [r for r in self.rows() if int(r["iteration"]) <= iteration]
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=self.header(), lineterminator="\n")
        writer.writeheader()
        writer.writerows(kept)
        atomic_write(self.path, out.getvalue().encode())


def record_start(run_dir: Path, provenance: dict, software: dict, command: str,
                 stepping: str | None = None) -> None:
    """The first line of `RUN_DIR/history.jsonl`: where and in which numerics mode the run
    was started (`provenance`: the mode, the master's and each distinct worker host's
    kernels), the versions, the command, and how rollouts step the environment (`stepping`,
    `envs.stepping`'s words: it changes the speed, never θ)."""
    entry = {"event": "start", "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "iteration": 0,
             "provenance": provenance, "software": software, "command": command}
    if stepping is not None:
        entry["stepping"] = stepping
    _append_history(run_dir, entry)


def record_resume(run_dir: Path, iteration: int, changes: list[Change], software: dict,
                  command: str, provenance: dict | None = None,
                  accepted_numerics: str | None = None, stepping: str | None = None) -> None:
    """Add one line to `RUN_DIR/history.jsonl` for a resume from `iteration`: when, the keys
    changed (`shapes_theta` ones accepted with --accept-changes listed in `accepted`), where
    and in which numerics mode it continued (`provenance`; `accepted_numerics`, the numerics
    difference that --accept-changes let through), the versions, the command, the stepping."""
    entry = {"event": "resume", "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
             "iteration": iteration, "changes": {c.key: [c.old, c.new] for c in changes},
             "accepted": [c.key for c in changes if c.shapes_theta],
             "software": software, "command": command}
    if stepping is not None:
        entry["stepping"] = stepping
    if provenance is not None:
        entry["provenance"] = provenance
    if accepted_numerics:
        entry["accepted_numerics"] = accepted_numerics
    _append_history(run_dir, entry)


def _append_history(run_dir: Path, entry: dict[str, Any]) -> None:
    """One line more, the file rewritten whole and atomically, so it is never half a line."""
    path = history_file(run_dir)
    old = path.read_bytes() if path.is_file() else b""
    atomic_write(path, old + (json.dumps(entry, ensure_ascii=False) + "\n").encode())


def history(run_dir: Path, starts: bool = False) -> list[dict[str, Any]]:
    """The run's resumes, oldest first (none if it never was resumed by this version);
    `starts`: the start line too (runs started before it was written have none)."""
    path = history_file(run_dir)
    if not path.is_file():
        return []
    lines = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
    return [h for h in lines if starts or h.get("event", "resume") == "resume"]


def steppings(run_dir: Path) -> tuple[str, ...]:
    """How the run's sessions stepped the environment ("direct MuJoCo", "gymnasium", …), each
    once, oldest first; "unrecorded" for a start or resume written before the history
    recorded it. It changes a run's speed, never its θ."""
    out: list[str] = []
    for h in history(run_dir, starts=True):
        if h.get("event", "resume") in ("start", "resume"):
            how = h.get("stepping", "unrecorded")
            out += [how] if how not in out else []
    return tuple(out)


def accepted_changes(run_dir: Path) -> list[tuple[int, str]]:
    """(iteration, key) of every θ-shaping change a resume accepted: such a run is no longer
    the run its job.toml alone describes."""
    return [(h["iteration"], key) for h in history(run_dir) for key in h.get("accepted", [])]


@dataclass(frozen=True)
class MadeOn:
    """Where a run was computed, from its history.jsonl (`made_on`)."""

    modes: tuple[str, ...]  # the numerics modes its sessions computed in, in order
    cpus: tuple[str, ...]  # their CPU models; "unrecorded" for sessions before the records
    accepted: bool  # a resume let a numerics difference through (--accept-changes)

    def __str__(self) -> str:
        """'native on Intel Xeon @ 2.00GHz, AMD EPYC' ("(R)" and "Processor" left out)."""
        short = [" ".join(c.replace("(R)", "").replace("(TM)", "").replace(" Processor", "")
                          .split()) for c in self.cpus]
        return f"{'+'.join(self.modes)} on {', '.join(short)}"

    def retrain_anywhere(self) -> str:
        """Where retraining it from job.toml gives its θ, said without reference to this
        machine (the report's wording, the same on every CPU)."""
        if self.accepted:
            return "not from job.toml alone"
        if self.modes == ("portable",):
            return "its θ on any x86-64 CPU with AVX2"
        if "unrecorded" in self.cpus:
            return "unknown (CPU not recorded)"
        if len(self.cpus) > 1:
            return "its θ on no single CPU"
        return f"its θ on {self.cpus[0]} only"

    def retrain(self, here: dict[str, Any]) -> str:
        """What retraining the run from its job.toml on the host `here` (`numerics.host()`)
        gives: "the same θ", "another θ", or "unknown" (a CPU not recorded)."""
        if self.accepted:
            return "another θ"
        if self.modes == ("portable",):
            return "the same θ" if here.get("numerics") == "portable" else "another θ"
        if "unrecorded" in self.cpus:
            return "unknown"
        return "the same θ" if self.cpus == (here.get("cpu"),) else "another θ"


def made_on(run_dir: Path) -> MadeOn:
    """Each session's numerics mode and CPU (master and worker hosts) from history.jsonl. A
    run started before the start line was written began natively on an unrecorded CPU, unless
    `recorded` lines (written in afterwards, each for iterations `iteration`-`to_iteration`)
    cover iteration 0; a resume line from before provenance was recorded adds nothing where a
    recorded line covers the iterations it trained."""
    lines = history(run_dir, starts=True)
    spans = [(h["iteration"], h.get("to_iteration", h["iteration"])) for h in lines
             if h.get("event") == "recorded"]

    def covered(i: int) -> bool:
        return any(a <= i <= b for a, b in spans)

    modes: list[str] = []
    cpus: list[str] = []
    if not covered(0) and (not lines or lines[0].get("event") != "start"):
        modes.append("native")
        cpus.append("unrecorded")
    lines = [h for h in lines if h.get("provenance") or h.get("event") in ("start", "recorded")
             or not covered(h.get("iteration", 0) + 1)]  # a resume trains from iteration + 1
    for h in lines:
        made = h.get("provenance") or h.get("recorded")  # `recorded`: written in afterwards
        mode = made["numerics"] if made else "native"
        hosts = [made["master"], *made.get("workers", [])] if made else []
        for m, cpu in [(mode, x.get("cpu", "unrecorded")) for x in hosts] or [(mode, "unrecorded")]:
            modes += [m] if m not in modes else []
            cpus += [cpu] if cpu not in cpus else []
    return MadeOn(tuple(modes), tuple(cpus), any(h.get("accepted_numerics") for h in lines))
