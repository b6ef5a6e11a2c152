"""The report's tables as text, formatted last from the numbers of `report.tables`: the
`Table` rows and notes, markdown and CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from escli.reporting import paper, tables
from escli.reporting.runs import Run, machine_cores
from escli.reporting.tables import LevelResult, Table1Row, Table2Row, median_human_normalised
from escli.words import plural


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


T1_COLUMNS = ["environment (job)", "level", "TRPO score", "TRPO timesteps", "paper ES timesteps",
              "paper ratio", "our ES timesteps", "our ratio", "seeds", "seeds reaching",
              "seeds' ratios: median (min–max)", "pair seeds"]
T1_LAYOUT = ["environment (job)", "paper 25%", "paper 50%", "paper 75%", "paper 100%",
             "ours 25%", "ours 50%", "ours 75%", "ours 100%", "seeds reaching TRPO's final score",
             "pair seeds"]
SPREAD_NOTE = ("'ours': the ratio of the seeds' mean curve, then in brackets the range of each "
               "seed's own ratio (its own curve's first crossing of the level; 'n.r.': a seed that "
               "never reached it within its budget), so a mean that hides a split shows one. "
               "'seeds reaching TRPO's final score': how many seeds reach the 100 % level at all "
               "within the budget, k of n, as ARS (Mania et al. 2018) reports it.")
BEYOND_COLUMN = "differs from the paper"
BEYOND_TITLE = "Table 1, es beyond the paper"
BEYOND_NOTE = ("es beyond the paper: the rows trained with a departure from the paper's method "
               "that docs/ablations.md measured (its 'differs from the paper' column names it; "
               "jobs/beyond/ has the jobs, each header says why); an environment without one "
               "repeats Table 1's row. Scores are the environment's own reward throughout (a "
               "reward shift changes only how training rollouts are ranked), so the ratios "
               "compare with Table 1's and the paper's.")
RUN_COLUMNS = ["job", "env", "seed", "timesteps", "budget", "wall-clock (min)",
               "final evaluation (es evaluate)", "best training evaluation", "machine",
               "made on (numerics · CPU)", "a retrain from job.toml gives"]
T2_COLUMNS = ["game", "job", "seeds", "our score", "θ₀'s score", "eval episodes",
              "our training frames", "of the paper's frames", "episodes per update",
              "ours, human-normalised", "ES (paper), human-normalised", "DQN", "A3C FF 1 day",
              "HyperNEAT", "ES FF 1 hour (paper)", "A2C FF"]
RUNS_NOTE = ("'final evaluation': evaluation.json, written by `es evaluate --checkpoint RUN_DIR` "
             "(the newest checkpoint's θ); 'best training evaluation': the highest "
             "eval_return_mean in progress.csv. Wall-clock time is summed across resumes. A seed "
             "marked 'changed at resume' was continued with `es resume --accept-changes` and a "
             "key that shapes θ changed (history.jsonl): its job.toml alone does not retrain it.")
PAIR_SEEDS_NOTE = ("'pair seeds': es.pair_seeds of the row's runs. The paper's code reset the "
                   "two members of a pair independently ('independent'); with 'shared' (common "
                   "random numbers) the ratio is not like-for-like with the paper's.")
HUMAN_NOTE = ("'θ₀'s score': the untrained network's evaluation before the first update "
              "(progress.csv row 0), what training added to. Human-normalised: (score − random) / "
              "(human − random), with the random and human scores of DeepMind's dqn_zoo "
              "(escli/reporting/data/atari_random_human.csv); 1 is a professional tester.")
ATARI_NOTE = (f"The paper's ES trained on {paper.PAPER_ATARI_FRAMES:,} frames per game (about "
              "1 hour on 720 CPUs); 'our training frames' is what each run here used. DQN and "
              "A3C were scored from human starts, ES and A2C with up to 30 random no-ops.")


def steps(x: float) -> str:
    return f"{x:,.0f}"


def seeds(n: int) -> str:
    return plural(n, "seed")


def _ratio(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def _seed_ratio(value: float) -> str:
    return "n.r." if value == float("inf") else f"{value:.2f}"


def _spread(lr: LevelResult) -> tuple[str, str]:
    """(median, 'min–max') of the seeds' own ratios, a seed that never reached the level
    counting as +∞ ('n.r.')."""
    r = np.sort([float("inf") if x is None else x for x in lr.seed_ratios])
    return _seed_ratio(float(np.median(r))), f"{_seed_ratio(r[0])}–{_seed_ratio(r[-1])}"


def _ours_ratio(lr: LevelResult) -> str:
    """The mean curve's ratio with the seeds' range beside it: '0.58 (0.41–n.r.)'."""
    if lr.reached == 0:
        return _ratio(lr.ratio)
    return f"{_ratio(lr.ratio)} ({_spread(lr)[1]})"


def _ours(lr: LevelResult) -> str:
    if lr.hit is None:
        return f"not reached by {steps(lr.end)} (max {lr.peak:.1f} at {steps(lr.peak_at)} steps)"
    return steps(lr.hit)


def _departure(row: Table1Row) -> str:
    """The beyond table's 'differs from the paper' cell: each departure that any of the row's
    runs makes, with its values across them ("es.reward_shift = 1, policy.action = continuous
    (the paper: bins)")."""
    if not row.beyond:
        return "nothing (Table 1's row)"
    runs = row.curve.runs
    parts = []
    if any(r.reward_shift for r in runs):
        parts.append("es.reward_shift = " + "/".join(f"{x:g}" for x in row.reward_shifts))
    if any(r.top_directions for r in runs):
        parts.append("es.top_directions = " + "/".join(
            str(x) for x in sorted({r.top_directions for r in runs})))
    if any(r.action_departs for r in runs):
        parts.append("policy.action = " + "/".join(sorted({r.action for r in runs}))
                     + f" (the paper: {paper.paper_action(row.env_id)})")
    return ", ".join(parts)


def table1_detail(rows: list[Table1Row], beyond: bool = False) -> Table:
    """Every level of every row; `beyond`: the second table, with the departure named."""
    out = [[f"{lr.level.env} ({row.name})", f"{lr.level.progress_pct}%",
            f"{lr.level.trpo_score:.2f}", steps(lr.level.trpo_timesteps),
            steps(lr.level.es_timesteps), f"{lr.level.ratio:.2f}", _ours(lr), _ratio(lr.ratio),
            str(len(row.curve.runs)), f"{lr.reached} of {len(lr.seed_hits)}",
            "{} ({})".format(*_spread(lr)), row.pair_seeds, *[_departure(row)] * beyond]
           for row in rows for lr in row.levels]
    title = "(detail, as the paper's Table 3): timesteps to reach TRPO's score"
    notes = [paper.PAPER_TIMESTEPS_NOTE, SPREAD_NOTE, PAIR_SEEDS_NOTE]
    return Table(f"{BEYOND_TITLE if beyond else 'Table 1'} {title}",
                 T1_COLUMNS + [BEYOND_COLUMN] * beyond, out, [BEYOND_NOTE] * beyond + notes)


def worse_levels(rows: list[Table1Row]) -> list[str]:
    """'env level' for every Table 1 cell where our ratio is above the paper's (or missing)."""
    return [f"{row.levels[0].level.env} ({row.name}) {lr.level.progress_pct}%"
            for row in rows for lr in row.levels if lr.worse_than_paper()]


def table1_layout(rows: list[Table1Row], beyond: bool = False) -> Table:
    """The paper's Table 1 layout; `beyond`: the second table, with the departure named."""
    out = [[f"{row.levels[0].level.env} ({row.name})",
            *[f"{lr.level.ratio:.2f}" for lr in row.levels],
            *[_ours_ratio(lr) for lr in row.levels], "{} of {}".format(*row.success),
            row.pair_seeds, *[_departure(row)] * beyond] for row in rows]
    worse = worse_levels(rows)
    worse_note = ([f"Levels where our ratio is above the paper's or not reached: "
                   f"{', '.join(worse)}."] if worse else [])
    return Table(f"{BEYOND_TITLE if beyond else 'Table 1'}: ratio of ES timesteps to TRPO "
                 "timesteps", T1_LAYOUT + [BEYOND_COLUMN] * beyond, out,
                 [BEYOND_NOTE] * beyond
                 + [paper.PAPER_TIMESTEPS_NOTE, SPREAD_NOTE, PAIR_SEEDS_NOTE, *worse_note])


def runs_table(title: str, runs: list[Run], note: str) -> Table:
    """One row per run: what it cost and what it reached."""
    out = []
    for r in runs:
        final = r.evaluation["return_mean"] if r.evaluation else None
        episodes = r.evaluation["episodes"] if r.evaluation else None
        best = float(r.eval_k.max()) if r.eval_k.size else None
        seed = str(r.seed) + (" (changed at resume: " + ", ".join(
            f"{key} at iteration {i}" for i, key in r.changed) + ")" if r.changed else "")
        cores = machine_cores(r.run_dir)
        out.append([r.name, r.env_id, seed, steps(r.timesteps),
                    steps(r.budget) if r.budget else "—", f"{r.time_s / 60:,.1f}",
                    "—" if final is None else f"{final:.1f} ({plural(int(episodes or 0), 'episode')})",
                    "—" if best is None else f"{best:.1f}",
                    "—" if cores is None else plural(cores, "core"), r.made_on, r.retrain])
    return Table(title, RUN_COLUMNS, out, [note])


def _paper_cell(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f}"


def _normalised(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def table2_scores(rows: list[Table2Row], cores: Sequence[int] = ()) -> Table:
    out = []
    for row in rows:
        s, ref = row.scores, row.ref
        cell = f"{s.mean():.1f}" + (f" ± {s.std():.1f}" if len(s) > 1 else "")
        out.append([ref.game, row.name, str(len(s)), cell, _paper_cell(row.theta0),
                    "/".join(map(str, row.episodes)), steps(row.frames),
                    f"{row.frames / paper.PAPER_ATARI_FRAMES:.1%}",
                    "/".join(map(str, row.episodes_per_update)) or "—",
                    _normalised(row.human_normalised), _normalised(row.paper_human_normalised),
                    *[_paper_cell(v) for v in (ref.dqn, ref.a3c_ff_1day, ref.hyperneat,
                                               ref.es_ff_1hour, ref.a2c_ff)]])
    notes = [ATARI_NOTE, HUMAN_NOTE]
    median = median_human_normalised(rows)
    if median is not None:
        n, ours, theirs = median
        notes.append(f"Median human-normalised score over the {plural(n, 'game')} above: "
                     f"ours {ours:.2f}, the paper's ES {theirs:.2f} on the same games"
                     + (" (one row per game: of a game's several rows, the one trained on the "
                        "fewest frames)." if len({r.ref.ale_id for r in rows}) < len(rows)
                        else "."))
    if rows:
        frames = [r.frames / paper.PAPER_ATARI_FRAMES for r in rows]
        per_update = sorted({e for r in rows for e in r.episodes_per_update})
        share = (f"{min(frames):.0%}" if round(min(frames), 2) == round(max(frames), 2)
                 else f"{min(frames):.0%}–{max(frames):.0%}")
        notes.append(
            f"What separates ours from the paper's: {share} of its "
            f"{paper.PAPER_ATARI_FRAMES:,} frames per game, "
            f"{'/'.join(map(str, per_update))} episodes per update against its "
            f"{paper.PAPER_ATARI_EPISODES:,}, and "
            + (_cores(cores) if cores else "this machine's cores")
            + f" against its {paper.PAPER_ATARI_CPUS}.")
    return Table("Table 2: Atari final scores", T2_COLUMNS, out, notes)


def _cores(cores: Sequence[int]) -> str:
    """'2 cores', or '2/4 cores' for runs made on machines of several sizes."""
    distinct = sorted(set(cores))
    return (plural(distinct[0], "core") if len(distinct) == 1
            else f"{'/'.join(map(str, distinct))} cores")


HUMANOID_TITLE = "Humanoid: time to a score"
HUMANOID_COLUMNS = ["job", "seed", "cores", "timesteps", "wall-clock (h)",
                    *[f"{level:,.0f}: {what}" for level in tables.HUMANOID_LEVELS
                      for what in ("timesteps", "hours", "core-hours")],
                    "best training evaluation", "final evaluation (es evaluate)"]
HUMANOID_NOTE = ("Each level's cells: the run's first training evaluation at or above it "
                 "(progress.csv eval_return_mean, as Table 1 reads it; every eval.every updates, "
                 "so a level shows at the evaluation that first finds it): its timesteps, the "
                 "run's wall-clock hours at that row (time_s, summed across resumes) and its "
                 "core-hours (hours × the cores of the machine the run was made on, from its "
                 "newest checkpoint). 'not reached': no evaluation at or above it. 'median over "
                 "seeds': the median of each over the job's seeds, where every seed reached the "
                 "level; else how many did, k of n.")
HUMANOID_PAPER_NOTE = ("The paper's rows, from its section 4.3 (whose Figure 1 plots the 'Time "
                       "to reach a score of 6000 on 3D Humanoid', the median of 7 repeats, "
                       "against the number of cores): 'Solving 3D Humanoid "
                       "with ES on one 18-core machine takes about 11 hours' (about 198 "
                       "core-hours) and 'when distributed across 80 machines and 1,440 CPU "
                       "cores, ES can solve 3D Humanoid in just 10 minutes' (240 core-hours). "
                       "It gives no timesteps for them.")


def _hours(h: float) -> str:
    return f"{h:,.2f}"


def _reached_cells(hit: tables.Reached | None) -> list[str]:
    if hit is None:
        return ["not reached", "—", "—"]
    return [steps(hit.timesteps), _hours(hit.hours),
            "—" if hit.core_hours is None else _hours(hit.core_hours)]


def _humanoid_rows(job: tables.HumanoidJob) -> list[list[str]]:
    """The job's seeds, then its row of medians over seeds."""
    out = []
    for hr in job.runs:
        r = hr.run
        final = r.evaluation["return_mean"] if r.evaluation else None
        episodes = int(r.evaluation["episodes"]) if r.evaluation else 0
        best = r.evaluations.values_k
        out.append([job.name, str(r.seed), "—" if hr.cores is None else str(hr.cores),
                    steps(r.timesteps), _hours(r.time_s / 3600),
                    *[c for hit in hr.reached for c in _reached_cells(hit)],
                    f"{best.max():.1f}" if best.size else "—",
                    "—" if final is None else f"{final:.1f} ({plural(episodes, 'episode')})"])
    medians = []
    for i in range(len(tables.HUMANOID_LEVELS)):
        m = job.median(i)
        medians += ([f"{job.reached(i)} of {seeds(len(job.runs))}", "—", "—"] if m is None else
                    [steps(m.timesteps), _hours(m.hours),
                     "—" if m.core_hours is None else _hours(m.core_hours)])
    cores = sorted({hr.cores for hr in job.runs if hr.cores is not None})
    out.append([job.name, "median over seeds", "/".join(map(str, cores)) or "—", "—", "—",
                *medians, "—", "—"])
    return out


def _paper_humanoid_rows() -> list[list[str]]:
    before = ["—", "—", "—"] * (len(tables.HUMANOID_LEVELS) - 1)  # the paper gives only 6,000's
    return [["the paper (section 4.3)", "—",
             f"{t.cores:,} ({plural(t.machines, 'machine')})", "—", "—", *before, "—",
             f"{_hours(t.hours)} ({t.quoted})", f"{t.core_hours:,.0f}", "—", "—"]
            for t in paper.PAPER_HUMANOID]


def humanoid_summary(job: tables.HumanoidJob) -> str:
    """One sentence: how many seeds reached 6,000 and the median's cost against the paper's."""
    n, k, m = len(job.runs), job.reached(-1), job.median(-1)
    fast, one = paper.PAPER_HUMANOID
    theirs = (f"the paper's {one.core_hours:,.0f} on {plural(one.cores, 'core')} ({one.quoted}) "
              f"and {fast.core_hours:,.0f} on {fast.cores:,} ({fast.quoted})")
    head = f"Humanoid ({job.name}): {k} of {seeds(n)} reached {paper.HUMANOID_SOLVED:,.0f}"
    if m is not None:
        cores = _cores([hr.cores for hr in job.runs if hr.cores is not None])
        if m.core_hours is None:
            return (f"{head}; the median took {_hours(m.hours)} hours (on cores not recorded), "
                    f"against the paper's {one.quoted} on {plural(one.cores, 'core')} and "
                    f"{fast.quoted} on {fast.cores:,}.")
        return (f"{head}; the median took {_hours(m.core_hours)} core-hours "
                f"({_hours(m.hours)} hours on {cores}), against {theirs}.")
    best = [float(hr.run.evaluations.values_k.max()) for hr in job.runs
            if hr.run.evaluations.values_k.size]
    return (head + (", so no median yet (it needs every seed)" if k else
                    f"; the best training evaluation is {max(best):,.1f}" if best else "")
            + f"; the paper took {one.core_hours:,.0f} core-hours on "
            f"{plural(one.cores, 'core')} ({one.quoted}) and {fast.core_hours:,.0f} on "
            f"{fast.cores:,} ({fast.quoted}).")


def humanoid_table(jobs: list[tables.HumanoidJob]) -> Table:
    """Humanoid's time to each level per run, the median over seeds per job, and the paper's
    times to 6,000 (no rows without a Humanoid run)."""
    rows = [row for job in jobs for row in _humanoid_rows(job)]
    if rows:
        rows += _paper_humanoid_rows()
    return Table(HUMANOID_TITLE, HUMANOID_COLUMNS, rows,
                 [HUMANOID_NOTE, HUMANOID_PAPER_NOTE, paper.PAPER_TIMESTEPS_NOTE,
                  *[humanoid_summary(job) for job in jobs]])


def markdown(table: Table) -> str:
    lines = [f"## {table.title}", "", "| " + " | ".join(table.columns) + " |",
             "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(row) + " |" for row in table.rows]
    return "\n".join(lines + [""] + [f"{n}" for n in table.notes] + [""])


def csv_text(table: Table) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(table.columns)
    writer.writerows(table.rows)
    return out.getvalue()
