"""`es sweep`: every combination of a grid of spec values × seeds, trained as ordinary run
directories one after another, then a table of what each setting gave.

Each setting is a job of its own name, `<job>--<key>_<value>--…` (so `es report` and `es status`
see one group per setting), under `OUT/<name>/seed-<N>/`. Running the same sweep again skips
the finished runs, resumes the unfinished ones (`es resume` is exact) and starts the rest, so a
sweep survives a closed terminal, a kill or a reboot. The table (`OUT/sweep.md`, `sweep.csv`)
has one row per setting: seeds finished, the final evaluation's mean, min and max over seeds
(the last `eval_return_mean` of each run), the timesteps to `--target` where given, and the
mean wall-clock time.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
import re
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from escli import rundir
from escli.errors import UsageError
from escli.reporting.tables import first_crossing
from escli.runlog import ProgressLog, Reporter
from escli.spec import JobSpec, override
from escli.status import run_status

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Setting:
    """One point of the grid: its overrides (`key=value` items) and its job name."""

    items: tuple[str, ...]
    name: str


def parse_grid(grid: list[str]) -> list[tuple[str, list[str]]]:
    """`es.sigma=0.01,0.02` items → [(key, [values])]; commas inside brackets stay
    (`policy.hidden=[32,32],[64,64]`)."""
    out = []
    for item in grid:
        key, sep, text = item.partition("=")
        values = [v.strip() for v in _split(text)] if sep else []
        if not key.strip() or not values or not all(values):
            raise UsageError(f"--grid {item!r}: expected KEY=V1,V2,…, e.g. es.sigma=0.01,0.02")
        out.append((key.strip(), values))
    if not out:
        raise UsageError("--grid: give at least one, e.g. --grid es.learning_rate=0.003,0.01")
    return out


def _split(text: str) -> Iterator[str]:
    depth, start = 0, 0
    for i, c in enumerate(text):
        depth += (c in "[{") - (c in "]}")
        if c == "," and depth == 0:
            yield text[start:i]
            start = i + 1
    yield text[start:]


def settings(spec: JobSpec, grid: list[tuple[str, list[str]]]) -> list[tuple[Setting, JobSpec]]:
    """Every combination, checked against the spec (an unknown key names the closest one, a
    value of the wrong type names the key) before anything is trained."""
    out = []
    for combo in itertools.product(*[[f"{k}={v}" for v in vs] for k, vs in grid]):
        slug = "--".join(_UNSAFE.sub("x", item.replace("=", "_")) for item in combo)
        name = f"{spec.name}--{slug}"
        setting = override(spec, [*combo, f'name="{name}"'], source=f"--grid {' '.join(combo)}",
                           flag="--grid")
        out.append((Setting(tuple(combo), name), setting))
    return out


@dataclass(frozen=True)
class SettingResult:
    setting: Setting
    seeds: int  # runs of this setting that finished
    final: list[float]  # each finished run's last evaluation
    to_target: list[float | None]  # each finished run's timesteps to the target (None: never)
    wall_s: list[float]


def run_sweep(spec: JobSpec, grid: list[str], seeds: list[int], out: Path,
              reporter_for: Callable[[], AbstractContextManager[Reporter]],
              target: float | None = None, workers: int | None = None,
              warn: Callable[[str], None] = lambda m: None) -> list[SettingResult]:
    """Train what is missing of the sweep into `out`, then write its table."""
    parsed = parse_grid(grid)
    combos = settings(spec, parsed)
    if target is not None and not _evaluates(spec):
        raise UsageError(f"--target {target:g}: this sweep's job never evaluates (eval.every = 0, "
                         "eval.early = 0, eval.initial = false); nothing could reach it")
    for (_, setting_spec), seed in itertools.product(combos, seeds):
        advance(override(setting_spec, {"seed": seed}), out, reporter_for, workers, warn)
    results = [_result(setting, setting_spec, seeds, out, target)
               for setting, setting_spec in combos]
    write_table(results, out, parsed, len(seeds), target)
    return results


def advance(spec: JobSpec, out: Path,
            reporter_for: Callable[[], AbstractContextManager[Reporter]],
            workers: int | None = None, warn: Callable[[str], None] = lambda m: None) -> Path:
    """Bring one run of `spec` below `out` to `spec`'s budget: start it, resume it (exact,
    with this budget whatever it was started with), or leave it (finished, or another
    process is writing it). The run loop of `es sweep`, and of the docs' generated pages."""
    from escli.training import resume_run, start_run

    run = rundir.run_dir_for(spec.name, spec.seed, out)
    if not rundir.is_run(run):
        with reporter_for() as reporter:
            start_run(spec, out, reporter, workers=workers)
    elif spent(run, spec):
        pass
    elif run_status(run).state == "running":
        warn(f"{run}: another es process is writing it; left to it")
    else:
        b = spec.budget
        with reporter_for() as reporter:
            resume_run(run, reporter, timesteps=b.timesteps or None,
                       iterations=b.iterations or None, workers=workers)
    return run


def spent(run: Path, spec: JobSpec) -> bool:
    """Whether `run` has spent the sweep's budget (`spec.budget`)."""
    st = run_status(run)
    return st.state != "running" and spec.budget.spent(
        st.timesteps, st.iteration, 0.0, st.held_eval) is not None


def _evaluates(spec: JobSpec) -> bool:
    e = spec.eval
    return bool(e.every or e.early or e.initial)


def _result(setting: Setting, spec: JobSpec, seeds: list[int], out: Path,
            target: float | None) -> SettingResult:
    final, to_target, wall = [], [], []
    for seed in seeds:
        run = rundir.run_dir_for(spec.name, seed, out)
        if not rundir.is_run(run) or not spent(run, spec):
            continue
        rows = ProgressLog(rundir.progress_file(run)).rows()
        evals = [(float(r["timesteps"]), float(r["eval_return_mean"])) for r in rows
                 if r["eval_return_mean"] and math.isfinite(float(r["eval_return_mean"]))]
        if evals:
            final.append(evals[-1][1])
        if target is not None:
            t_k, r_k = np.array([t for t, _ in evals]), np.array([v for _, v in evals])
            to_target.append(first_crossing(t_k, r_k, target) if evals else None)
        wall.append(float(rows[-1]["time_s"] or 0.0))
    return SettingResult(setting, len(wall), final, to_target, wall)


COLUMNS = ["setting", "seeds finished", "final evaluation: mean", "min", "max",
           "timesteps to target", "wall-clock (s)"]


def _rows(results: list[SettingResult], n_seeds: int, target: float | None) -> list[list[str]]:
    rows = []
    for r in results:
        f = r.final
        reached = [t for t in r.to_target if t is not None]
        if target is None or not r.to_target:
            to = "—"
        else:
            to = (f"{sum(reached) / len(reached):,.0f} ({len(reached)} of {len(r.to_target)})"
                  if reached else f"not reached (0 of {len(r.to_target)})")
        rows.append([" ".join(r.setting.items), f"{r.seeds} of {n_seeds}",
                     f"{sum(f) / len(f):.1f}" if f else "—", f"{min(f):.1f}" if f else "—",
                     f"{max(f):.1f}" if f else "—", to,
                     f"{sum(r.wall_s) / len(r.wall_s):,.0f}" if r.wall_s else "—"])
    return rows


def write_table(results: list[SettingResult], out: Path, grid: list[tuple[str, list[str]]],
                n_seeds: int, target: float | None) -> tuple[Path, Path]:
    """`out/sweep.md` and `out/sweep.csv`, atomically."""
    rows = _rows(results, n_seeds, target)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    writer.writerows(rows)
    grid_text = "; ".join(f"`{k}` ∈ {{{', '.join(vs)}}}" for k, vs in grid)
    md = [f"# Sweep: {grid_text}", "",
          "Made by `es sweep`; each setting's runs are in `<setting name>/seed-<N>/` here. "
          "Final evaluation: the last evaluation of each finished run (its `eval.episodes` "
          "episodes, no noise)" + (f"; timesteps to target: the first crossing of {target:g}, "
                                   "mean over the runs that reach it" if target is not None
                                   else "") + ".", "",
          "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS),
          *["| " + " | ".join(row) + " |" for row in rows], ""]
    out.mkdir(parents=True, exist_ok=True)
    md_path, csv_path = out / "sweep.md", out / "sweep.csv"
    rundir.atomic_write(md_path, "\n".join(md).encode())
    rundir.atomic_write(csv_path, buf.getvalue().encode())
    return md_path, csv_path
