"""Tables 1 and 2 as numbers: the mean curves, where they and each seed cross TRPO's levels,
the Atari scores, what each run cost. Nothing here is text; `report.text` formats it last.

Table 1 method: each seed's evaluation curve (eval_return_mean against timesteps) is linearly
interpolated onto the union of all seeds' evaluation timesteps, restricted to the range every
seed covers (so the mean ends where the shortest seed ends). The mean curve is then
piecewise linear, and the timesteps at which it first reaches a TRPO score is found exactly by
interpolating inside the segment where it crosses. Each seed's own crossing (on its own whole
curve) gives the spread beside the mean's ratio and the count of seeds that reach a level.

Two Table 1s: the faithful one, of the groups trained with the paper's method, and "es beyond
the paper", of the groups trained with a departure from it (`Run.beyond`: a reward shift, top
directions, an action head other than the paper's), each environment without one repeating its
faithful row (`beyond_table1`).

Humanoid's time to a score (`humanoid`), against the paper's section 4.3: per run, the first
training evaluation at or above each of `HUMANOID_LEVELS` (the point `first_crossing` starts
from, not interpolated: the row's timesteps and wall-clock are measured ones), with its hours
and core-hours; per job, the medians over seeds where every seed reaches a level.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from escli.reporting import paper
from escli.reporting.runs import Groups, Run, machine_cores


@dataclass(frozen=True)
class Curve:
    """A group's seeds with evaluations and their mean curve (g grid points)."""

    runs: list[Run]
    t_g: np.ndarray
    mean_g: np.ndarray


def mean_curve(runs: list[Run]) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps_g, mean return_g) over the range every run covers (empty if none is)."""
    start = max(r.timesteps_k[0] for r in runs)
    end = min(r.timesteps_k[-1] for r in runs)
    grid = np.unique(np.concatenate([r.timesteps_k for r in runs]))
    grid = grid[(grid >= start) & (grid <= end)]
    mean = np.mean([np.interp(grid, r.timesteps_k, r.eval_k) for r in runs], axis=0)
    return grid, mean


def first_at_or_above(r_g: np.ndarray, score: float) -> int | None:
    """The index of the curve's first point at or above `score`, or None."""
    above = np.nonzero(r_g >= score)[0]
    return int(above[0]) if above.size else None


def first_crossing(t_g: np.ndarray, r_g: np.ndarray, score: float) -> float | None:
    """The first timestep at which the piecewise-linear curve reaches `score`, or None."""
    i = first_at_or_above(r_g, score)
    if i is None:
        return None
    if i == 0:
        return float(t_g[0])
    t0, t1, r0, r1 = t_g[i - 1], t_g[i], r_g[i - 1], r_g[i]
    return float(t0 + (score - r0) / (r1 - r0) * (t1 - t0))


def curves_of(groups: Groups, warnings: list[str]) -> dict[tuple[str, str], Curve]:
    """Per group: its runs with evaluations and their mean curve, where the seeds overlap."""
    curves = {}
    for (name, env_id), runs in groups.items():
        usable = [r for r in runs if r.timesteps_k.size]
        for r in runs:
            if not r.timesteps_k.size:
                warnings.append(f"{r.run_dir}: no evaluation rows, left out of the curves")
        if not usable:
            continue
        t_g, mean_g = mean_curve(usable)
        if not t_g.size:
            warnings.append(f"{name} ({env_id}): the seeds' evaluation ranges do not overlap; "
                            "no mean curve")
            continue
        curves[name, env_id] = Curve(usable, t_g, mean_g)
    return curves


@dataclass(frozen=True)
class LevelResult:
    """One Table 1 level of one group: where the mean curve and each seed reach TRPO's score."""

    level: paper.TrpoLevel
    hit: float | None  # timesteps at which the mean curve reaches it
    peak: float  # the mean curve's highest return ...
    peak_at: float  # ... and where
    end: float  # the mean curve's last timestep
    seed_hits: tuple[float | None, ...]  # each seed's own crossing, in seed order

    @property
    def ratio(self) -> float | None:
        return None if self.hit is None else self.hit / self.level.trpo_timesteps

    @property
    def seed_ratios(self) -> tuple[float | None, ...]:
        return tuple(None if h is None else h / self.level.trpo_timesteps for h in self.seed_hits)

    @property
    def reached(self) -> int:
        return sum(h is not None for h in self.seed_hits)

    def worse_than_paper(self) -> bool:
        """Not reached, or a ratio above the paper's at the precision the table shows."""
        return self.ratio is None or round(self.ratio, 2) > self.level.ratio


@dataclass(frozen=True)
class Table1Row:
    name: str
    env_id: str
    curve: Curve
    levels: list[LevelResult]  # 25, 50, 75, 100 %

    @property
    def pair_seeds(self) -> str:
        return "/".join(sorted({r.pair_seeds for r in self.curve.runs}))

    @property
    def reward_shifts(self) -> tuple[float, ...]:
        """The es.reward_shift values of the row's runs (0 alone: the paper's method)."""
        return tuple(sorted({r.reward_shift for r in self.curve.runs}))

    @property
    def beyond(self) -> bool:
        """Trained with a departure from the paper's method (`Run.beyond`)."""
        return any(r.beyond for r in self.curve.runs)

    @property
    def success(self) -> tuple[int, int]:
        """(seeds that reach TRPO's final score within their budget, seeds)."""
        return self.levels[-1].reached, len(self.curve.runs)


def table1(curves: dict[tuple[str, str], Curve]) -> list[Table1Row]:
    """Table 1 for the groups the paper has TRPO levels for."""
    rows = []
    for (name, env_id), c in curves.items():
        levels = paper.levels_for(env_id)
        if not levels:
            continue
        runs = sorted(c.runs, key=lambda r: r.seed)
        k = int(np.argmax(c.mean_g))
        rows.append(Table1Row(name, env_id, c, [
            LevelResult(lv, first_crossing(c.t_g, c.mean_g, lv.trpo_score), float(c.mean_g[k]),
                        float(c.t_g[k]), float(c.t_g[-1]),
                        tuple(first_crossing(r.timesteps_k, r.eval_k, lv.trpo_score) for r in runs))
            for lv in levels]))
    return rows


def faithful_table1(rows: list[Table1Row]) -> list[Table1Row]:
    """Table 1 proper: the rows trained with the paper's method."""
    return [r for r in rows if not r.beyond]


def beyond_table1(rows: list[Table1Row]) -> list[Table1Row]:
    """The second Table 1, es beyond the paper: per environment its rows trained with a
    departure from the paper's method, or, where it has none, its faithful rows again; empty
    when no row departs (then there is no second table). In the paper's row order."""
    if not any(r.beyond for r in rows):
        return []
    departed = {r.env_id for r in rows if r.beyond}
    chosen = [r for r in rows if r.beyond == (r.env_id in departed)]
    order = list(dict.fromkeys(lv.gym_id for lv in paper.table3()))
    return sorted(chosen, key=lambda r: (order.index(r.env_id) if r.env_id in order
                                         else len(order), r.name))


def curves_of_rows(rows: list[Table1Row]) -> dict[tuple[str, str], Curve]:
    """The curves of a Table 1's rows, keyed as `curves_of` keys them."""
    return {(r.name, r.env_id): r.curve for r in rows}


@dataclass(frozen=True)
class Table2Row:
    """One Atari group: our score over its evaluated seeds against the paper's."""

    name: str
    ref: paper.AtariScores
    scores: np.ndarray  # each evaluated seed's evaluation.json return_mean
    episodes: tuple[int, ...]  # episodes per evaluation, one per distinct value
    frames: float  # mean training frames of the evaluated seeds
    theta0: float | None = None  # mean over seeds of θ₀'s evaluation (progress.csv row 0)
    episodes_per_update: tuple[int, ...] = ()  # 2 × es.population, one per distinct value

    @property
    def score(self) -> float:
        return float(self.scores.mean())

    @property
    def human_normalised(self) -> float | None:
        return paper.human_normalised(self.ref.ale_id, self.score)

    @property
    def paper_human_normalised(self) -> float | None:
        return paper.human_normalised(self.ref.ale_id, self.ref.es_ff_1hour)


def median_human_normalised(rows: list[Table2Row]) -> tuple[int, float, float] | None:
    """(games, our median, the paper's ES median) over the games where both are known, one
    row per game: where a game has several (a longer run of it beside the shared budget's), the
    one trained on the fewest frames, so every game counts once and at the same budget."""
    per_game: dict[str, Table2Row] = {}
    for r in sorted(rows, key=lambda r: r.frames):
        per_game.setdefault(r.ref.ale_id, r)
    both = [(r.human_normalised, r.paper_human_normalised) for r in per_game.values()
            if r.human_normalised is not None and r.paper_human_normalised is not None]
    if not both:
        return None
    ours, theirs = zip(*both, strict=True)
    return len(both), float(np.median(ours)), float(np.median(theirs))


def table2(groups: Groups, warnings: list[str]) -> list[Table2Row]:
    rows = []
    for (name, env_id), runs in groups.items():
        ref = paper.atari_for(env_id)
        if ref is None:
            continue
        evaluated = [r for r in runs if r.evaluation is not None]
        for r in runs:
            if r.evaluation is None:
                warnings.append(f"{r.run_dir}: no evaluation.json, left out of Table 2; run "
                                f"`es evaluate --checkpoint {r.run_dir}` to score it")
        if not evaluated:
            continue
        records = [r.evaluation for r in evaluated if r.evaluation is not None]
        theta0 = [r.theta0_eval for r in evaluated if r.theta0_eval is not None]
        rows.append(Table2Row(
            name, ref, np.array([e["return_mean"] for e in records]),
            tuple(sorted({e["episodes"] for e in records}, key=str)),
            float(np.mean([e["training_frames"] for e in records])),
            float(np.mean(theta0)) if theta0 else None,
            tuple(sorted({2 * r.pairs for r in evaluated}))))
    return rows


def runs_of(groups: Groups, in_table) -> list[Run]:
    """The runs of the groups whose env id `in_table` accepts (`paper.levels_for`: Table 1's,
    `paper.atari_for`: Table 2's), by group, then seed."""
    return [r for (_, env_id), runs in groups.items() if in_table(env_id)
            for r in sorted(runs, key=lambda r: r.seed)]


HUMANOID_LEVELS = (1_000.0, 3_000.0, 5_000.0, paper.HUMANOID_SOLVED)  # issue 40's levels


@dataclass(frozen=True)
class Reached:
    """A run's first training evaluation at or above a level: that progress.csv row's
    timesteps and wall-clock, and the cores of the machine the run was made on."""

    timesteps: float
    hours: float  # time_s of the row / 3600 (summed across resumes)
    cores: int | None  # machine_cores: the newest checkpoint's

    @property
    def core_hours(self) -> float | None:
        return None if self.cores is None else self.hours * self.cores


@dataclass(frozen=True)
class HumanoidRun:
    run: Run
    cores: int | None
    reached: tuple[Reached | None, ...]  # one per HUMANOID_LEVELS; None: not reached


@dataclass(frozen=True)
class Median:
    """The medians over a job's seeds of a level's timesteps, hours and core-hours (None:
    some seed's cores are unknown)."""

    timesteps: float
    hours: float
    core_hours: float | None


@dataclass(frozen=True)
class HumanoidJob:
    """One Humanoid job (name) and its seeds, in seed order."""

    name: str
    runs: list[HumanoidRun]

    def reached(self, level: int) -> int:
        """How many seeds reach HUMANOID_LEVELS[level]."""
        return sum(r.reached[level] is not None for r in self.runs)

    def median(self, level: int) -> Median | None:
        """The medians over seeds at HUMANOID_LEVELS[level], only if every seed reaches it."""
        hits = [r.reached[level] for r in self.runs]
        if not hits or any(h is None for h in hits):
            return None
        done = [h for h in hits if h is not None]
        core_hours = [h.core_hours for h in done]
        return Median(float(np.median([h.timesteps for h in done])),
                      float(np.median([h.hours for h in done])),
                      None if any(c is None for c in core_hours)
                      else float(np.median([c for c in core_hours if c is not None])))


def reached(run: Run, cores: int | None, score: float) -> Reached | None:
    """`run`'s first training evaluation (progress.csv eval_return_mean) at or above `score`."""
    ev = run.evaluations
    i = first_at_or_above(ev.values_k, score)
    if i is None:
        return None
    return Reached(float(ev.timesteps_k[i]), float(ev.time_s_k[i]) / 3600, cores)


def humanoid(groups: Groups) -> list[HumanoidJob]:
    """The Humanoid time-to-score table's jobs: every group on `paper.HUMANOID_ID`, whatever
    its name, by name."""
    jobs = []
    for (name, env_id), runs in groups.items():
        if env_id != paper.HUMANOID_ID:
            continue
        rows = []
        for r in sorted(runs, key=lambda r: r.seed):
            cores = machine_cores(r.run_dir)
            rows.append(HumanoidRun(r, cores, tuple(reached(r, cores, lv)
                                                    for lv in HUMANOID_LEVELS)))
        jobs.append(HumanoidJob(name, rows))
    return jobs
