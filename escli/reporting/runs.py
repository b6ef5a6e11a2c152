"""The runs a report is made of: one reader of a run directory (`load_run`), finding and
grouping them, and the paper's Figure 2 sets."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from escli import rundir
from escli.errors import SpecError
from escli.reporting import paper
from escli.runlog import accepted_changes, made_on
from escli.spec import from_toml


@dataclass(frozen=True)
class Series:
    """One progress.csv column over the rows that have it: k values, their timesteps,
    iterations and wall-clock seconds (time_s, summed across resumes; NaN where a row has
    none)."""

    timesteps_k: np.ndarray
    iterations_k: np.ndarray
    values_k: np.ndarray
    time_s_k: np.ndarray = field(default_factory=lambda: np.empty(0))

    @classmethod
    def of(cls, rows: list[dict[str, str]], column: str) -> Series:
        rows = [r for r in rows if r.get(column)]
        return cls(np.array([float(r["timesteps"]) for r in rows]),
                   np.array([int(r["iteration"]) for r in rows]),
                   np.array([float(r[column]) for r in rows]),
                   np.array([float(r.get("time_s") or "nan") for r in rows]))


@dataclass(frozen=True)
class Run:
    """What the report reads of one run directory."""

    run_dir: Path
    name: str
    env_id: str
    seed: int
    evaluations: Series  # eval_return_mean rows
    population: Series  # return_mean rows: every update's population mean return
    evaluation: dict | None = None  # evaluation.json, `es evaluate` of the final θ
    pair_seeds: str = "independent"  # es.pair_seeds: like-for-like with the paper if independent
    timesteps: int = 0  # the last row's
    time_s: float = 0.0  # the last row's wall-clock seconds, summed across resumes
    budget: int = 0  # budget.timesteps of the run's job.toml (0 = none)
    spent: str | None = None  # why its budget is spent (JobSpec.budget.spent), None: it is not
    frame_skip: int = 1  # emulator frames per agent step (Atari's env.frame_skip; else 1)
    # (iteration, key) of each θ-shaping change a resume accepted (runlog.accepted_changes)
    changed: list[tuple[int, str]] = field(default_factory=list)
    pairs: int = 0  # es.population: antithetic pairs per update
    theta0_eval: float | None = None  # row 0's evaluation: θ₀, before any update
    reward_shift: float = 0.0  # es.reward_shift: 0 is the paper's method (Table 1)
    top_directions: int = 0  # es.top_directions: 0 is the paper's method (Table 1)
    action: str = "continuous"  # policy.action; the paper's for the env: paper.paper_action
    made_on: str = "native on unrecorded"  # numerics modes and CPUs (runlog.made_on)
    retrain: str = "unknown"  # where a retrain from job.toml gives its θ (MadeOn.retrain_anywhere)

    @property
    def action_departs(self) -> bool:
        """Its action head is not the paper's for its Table 1 environment (continuous where
        the paper binned, or bins where it did not)."""
        return paper.paper_action(self.env_id) not in (None, self.action)

    @property
    def beyond(self) -> bool:
        """Trained with a departure from the paper's method that the report knows of (a
        reward shift, ARS's top directions, another action head): the second Table 1's, not
        Table 1's."""
        return self.reward_shift != 0.0 or self.top_directions != 0 or self.action_departs

    @property
    def timesteps_k(self) -> np.ndarray:
        """The evaluation curve's timesteps: the evaluation rows, then `evaluation.json`'s
        training timesteps when the final θ was scored after the last evaluation row."""
        return self._curve()[0]

    @property
    def eval_k(self) -> np.ndarray:
        return self._curve()[1]

    def _curve(self) -> tuple[np.ndarray, np.ndarray]:
        t_k, r_k = self.evaluations.timesteps_k, self.evaluations.values_k
        final_t = float((self.evaluation or {}).get("training_timesteps", 0))
        if self.evaluation is not None and (not t_k.size or final_t > t_k[-1]):
            return np.append(t_k, final_t), np.append(r_k, float(self.evaluation["return_mean"]))
        return t_k, r_k


def load_run(run_dir: Path) -> Run:
    """Read `run_dir`: its job.toml, progress.csv (once), evaluation.json and history."""
    job = rundir.job_file(run_dir)
    spec = from_toml(job.read_text(encoding="utf-8"), job)
    with open(rundir.progress_file(run_dir), newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    evaluation = None
    if rundir.evaluation_file(run_dir).is_file():
        evaluation = json.loads(rundir.evaluation_file(run_dir).read_text(encoding="utf-8"))
    last = rows[-1] if rows else {"timesteps": "0", "time_s": "0"}
    made = made_on(run_dir)
    evaluations = Series.of(rows, "eval_return_mean")
    timesteps, time_s = int(last["timesteps"] or 0), float(last["time_s"] or 0.0)
    held = spec.budget.held([float(v) for v in evaluations.values_k if np.isfinite(v)])
    spent = spec.budget.spent(timesteps, int(last.get("iteration") or 0), time_s, held)
    return Run(run_dir=run_dir, name=spec.name, env_id=spec.env.id, seed=spec.seed,
               evaluations=evaluations,
               population=Series.of(rows, "return_mean"), evaluation=evaluation,
               pair_seeds=spec.es.pair_seeds, timesteps=timesteps,
               time_s=time_s, budget=spec.budget.timesteps, spent=spent,
               frame_skip=spec.env.frames_per_step, changed=accepted_changes(run_dir),
               pairs=spec.es.population,
               theta0_eval=next((float(r["eval_return_mean"]) for r in rows[:1]
                                 if r["iteration"] == "0" and r.get("eval_return_mean")), None),
               reward_shift=spec.es.reward_shift, top_directions=spec.es.top_directions,
               action=spec.policy.action,
               made_on=str(made), retrain=made.retrain_anywhere())


def find_runs(results_dir: Path, warnings: list[str], exclude: Sequence[str] = ()) -> list[Run]:
    """Every run below `results_dir` (a directory with job.toml and progress.csv), but those
    below a folder an `exclude` glob matches (`rundir.find_runs`)."""
    runs = []
    for run_dir in rundir.find_runs(results_dir, exclude):
        try:
            runs.append(load_run(run_dir))
        except (OSError, ValueError, KeyError, SpecError) as e:
            warnings.append(f"{run_dir}: skipped, unreadable run ({e})")
    return runs


Groups = dict[tuple[str, str], list[Run]]  # (job name, env id) → its seeds


def group_runs(runs: list[Run]) -> Groups:
    groups: Groups = defaultdict(list)
    for run in runs:
        groups[run.name, run.env_id].append(run)
    return dict(sorted(groups.items()))


def frame_skip_sets(runs: list[Run]) -> dict[tuple[str, int], list[Run]]:
    """The paper's Figure 2 sets: Atari runs of one game and seed that lie side by side (in
    the same directory, as `python -m experiments.figure2 run` trains them) at two or more
    frame skips. Keyed by (env id, seed), each set sorted by frame skip. Their runs are Figure 2's only: the
    tables and the videos leave them out."""
    sets: dict[tuple[Path, str, int], list[Run]] = defaultdict(list)
    for run in runs:
        if paper.atari_for(run.env_id) is not None:
            sets[run.run_dir.parent.parent, run.env_id, run.seed].append(run)
    return {(env_id, seed): sorted(group, key=lambda r: r.frame_skip)
            for (_, env_id, seed), group in sorted(sets.items())
            if len({r.frame_skip for r in group}) > 1}


def machine_cores(run_dir: Path) -> int | None:
    """The core count of the machine a run was made on, from its newest checkpoint's metadata
    (imports the checkpoint module only here)."""
    from escli.checkpoint import CheckpointError, CheckpointStore

    try:
        ckpt = CheckpointStore(rundir.checkpoint_dir(run_dir), keep=1).latest()
    except CheckpointError:
        return None
    machine = (ckpt.software or {}).get("machine") or {}
    return machine.get("cores") or None
