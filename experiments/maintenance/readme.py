"""Write the README's results block and docs/results.md's generated blocks.

    es report results --out results/report --complete --videos \
        --exclude ablations --exclude figure1 --exclude pong-tuning
    python -m experiments.maintenance.readme
    python -m experiments.maintenance.readme --check    # exit 1 if a block is not what this writes now

README.md, between `<!-- results:start -->` and `<!-- results:end -->`: Table 1 (the paper's
ratios beside ours), how many seeds each row has and the time per seed, the grid figure, the
second Table 1 (es beyond the paper) where the report has one, Humanoid's time to 6,000 against
the paper's section 4.3 where the report has a Humanoid run, Table 2's rows with their median
human-normalised score, a few GIFs, and one generated sentence per table on where we stand
against the paper. All of it is read from the report's CSVs and notes (`results/report/`).

docs/results.md, between `<!-- results:NAME:start -->` and `<!-- results:NAME:end -->`: the
detail of every run the report holds (the runs its `*_runs.csv` list, so the page moves with
the report, never ahead of it), read from the run directories themselves: each seed's final
evaluation and first crossing of every TRPO level, each Atari run's cost and curve in tenths,
Figure 2's runs, and the figures. Nothing in a block is typed by hand.

docs/cluster.md, between `<!-- results:cluster-humanoid:start -->` and its end: the worked
example, the measured Humanoid job in the cost model at the paper's scale and Figure 1's measured
speed-up (experiments/figure1.py).
"""

from __future__ import annotations

import csv
import re
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from escli.reporting import curve_stem, frame_skip_sets, load_run, paper, videos
from escli.reporting.figures import HUMANOID_FIGURE
from escli.reporting.runs import Run, find_runs
from escli.reporting.tables import first_crossing
from escli.runlog import made_on
from escli.status import statuses
from escli.words import listing, plural
from experiments import figure1
from experiments import humanoid as mh  # the tuning queue (this module has a `humanoid()`)
from experiments.paths import DOCS, REPORT, RESULTS, ROOT

README = ROOT / "README.md"
RESULTS_MD = DOCS / "results.md"
CLUSTER_MD = DOCS / "cluster.md"
HUMANOID_TUNING = mh.OUT  # experiments/humanoid.py's runs
HUMANOID_SEEDS = RESULTS / "humanoid-beyond"  # `python -m experiments.table1 run --table humanoid`'s runs
REACHING = "seeds reaching TRPO's final score"  # a table1_layout.csv column
ORDER = ["HalfCheetah", "Hopper", "InvertedDoublePendulum", "InvertedPendulum", "Swimmer",
         "Walker2d"]  # the paper's Table 1 rows
SEEDS = 6  # seeds 0-5 per Table 1 environment, fixed before any run
PCTS = (25, 50, 75, 100)


def _rows(name: str) -> list[dict[str, str]]:
    path = REPORT / name
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _env(cell: str) -> str:
    """'Hopper (hopper-beyond)' → 'Hopper'."""
    return cell.split(" (")[0]


def _count(text: str) -> int:
    return int(text.replace(",", ""))


# ---- README.md ------------------------------------------------------------------------------

T1_HEAD = ["| environment | paper 25 % | 50 % | 75 % | 100 % | ours 25 % | 50 % | 75 % | 100 % | "
           "seeds reaching TRPO's final score | seeds done | minutes per seed |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]


MADE_ON = "made on (numerics · CPU)"  # a *_runs.csv column: runlog.MadeOn's words
CROSSED = "†"  # beside a Table 1 row with a seed trained in more than one mode or on more CPUs


def crossed(made: str) -> bool:
    """Whether a run's 'made on' ('native+portable on Intel Xeon, AMD EPYC') names more than one
    numerics mode or more than one recorded CPU ('unrecorded' is no CPU of its own)."""
    modes, _, cpus = made.partition(" on ")
    return "+" in modes or len([c for c in cpus.split(", ") if c != "unrecorded"]) > 1


def _crossed_runs(stem: str, envs: list[str]) -> list[dict[str, str]]:
    return [r for r in _rows(f"{stem}_runs.csv")
            if r["env"].removesuffix("-v5") in envs and crossed(r[MADE_ON])]


def made_on_sentence(stem: str, envs: list[str]) -> str:
    """Which seeds of a Table 1's rows crossed CPUs or numerics modes (each run's
    history.jsonl, through the report's runs CSV), marked † beside their rows."""
    runs = _crossed_runs(stem, envs)
    if not runs:
        return ("Every seed was trained start to end in one numerics mode, on one CPU where "
                "its history records the CPU.")
    seeds = listing(f"{r['env'].removesuffix('-v5')} seed {r['seed']} ({r[MADE_ON]})"
                    for r in runs)
    return (f"{CROSSED} A seed trained in more than one numerics mode or on more than one CPU: "
            f"{seeds}; retraining it from its job.toml gives its θ on no single CPU. Every "
            "other seed was trained in one mode, on one CPU where its history records the CPU.")


def _table1_rows(stem: str, envs: list[str]) -> list[str]:
    """The README's rows of one Table 1 (`stem`: table1 or table1_beyond), one per env, a row
    with a seed that crossed CPUs or modes marked †."""
    layout = {_env(r["environment (job)"]): r for r in _rows(f"{stem}_layout.csv")}
    runs = defaultdict(list)
    for r in _rows(f"{stem}_runs.csv"):
        runs[r["env"].removesuffix("-v5")].append(r)
    marked = {r["env"].removesuffix("-v5") for r in _crossed_runs(stem, envs)}
    lines = list(T1_HEAD)
    for env in envs:
        row, done = layout.get(env), runs.get(env, [])
        finished = [r for r in done if _count(r["timesteps"]) >= _count(r["budget"])]
        minutes = (f"{sum(float(r['wall-clock (min)']) for r in finished) / len(finished):.1f}"
                   if finished else "—")
        if row is None:
            lines.append(f"| {env} | | | | | not finished yet | | | | | 0 of {SEEDS} | — |")
            continue
        cells = [row[f"paper {p}%"] for p in PCTS]
        ours = [row[f"ours {p}%"] for p in PCTS]
        mark = f" {CROSSED}" if env in marked else ""
        lines.append(f"| {env}{mark} | " + " | ".join(cells) + " | " + " | ".join(ours)
                     + f" | {row[REACHING]} | {len(finished)} of {SEEDS} | {minutes} |")
    return lines


def _ratio(cell: str) -> float:
    """A Table 1 'ours' cell's mean ratio ('0.58 (0.19–1.31)' → 0.58; '—' → +∞)."""
    head = cell.split(" ")[0]
    return float("inf") if head == "—" else float(head)


def _standing(rows: list[dict[str, str]]) -> tuple[int, int, list[str]]:
    """(levels where our mean ratio is at most the paper's, levels, 'Env at 25 and 75 %' for
    each environment with a level where it is above the paper's or not reached)."""
    better, worse = 0, []
    for row in rows:
        pcts = [str(p) for p in PCTS if _ratio(row[f"ours {p}%"]) > float(row[f"paper {p}%"])]
        better += len(PCTS) - len(pcts)
        if pcts:
            worse.append(f"{_env(row['environment (job)'])} at {listing(pcts)} %")
    return better, len(rows) * len(PCTS), worse


def _standing_sentence(rows: list[dict[str, str]], who: str) -> str:
    better, levels, worse = _standing(rows)
    text = (f"Where we stand: {who} needs at most the paper's ratio at {better} of "
            f"{plural(levels, 'level')}")
    if worse:
        text += (f"; it needs more, or does not reach the level within the budget, for "
                 f"{listing(worse)}")
    return text + "."


def _goal_sentence(rows: list[dict[str, str]]) -> str:
    """Whether the departed rows meet the goal set for them: every seed at TRPO's final score
    and the mean there no later than TRPO."""
    met = []
    for row in rows:
        reached, seeds = (int(x) for x in row[REACHING].split(" of "))
        if reached == seeds and _ratio(row["ours 100%"]) <= 1.0:
            met.append(_env(row["environment (job)"]))
    return ("The goal set for these jobs, every seed at TRPO's final score and the mean there "
            "no later than TRPO (a 100 % ratio of at most 1.00), is met by "
            + (listing(met) if met else "no row yet") + ".")


def block() -> str:
    """The README's results block."""
    faithful = _rows("table1_layout.csv")
    lines = [
        "**Table 1.** Ratio of ES timesteps to TRPO timesteps at 25/50/75/100 % of TRPO's final "
        "score (lower is better; `—`: not reached within the budget, 1.25 × the paper's ES "
        "timesteps), ours beside the paper's. In brackets, the range of the seeds' own ratios "
        "(`n.r.`: a seed that never reached the level). A row with fewer seeds done is the mean "
        "of those finished so far. From [results/report/table1.md](results/report/table1.md).",
        "",
        *_table1_rows("table1", ORDER),
        "",
    ]
    if faithful:
        lines += [_standing_sentence(faithful, "our mean curve") + " "
                  + made_on_sentence("table1", ORDER), ""]
    lines.append("![Table 1 learning curves](results/report/figures/table1-grid.png)")
    return "\n".join([*lines, *beyond(), *humanoid(), *atari()])


def _departed() -> list[dict[str, str]]:
    return [r for r in _rows("table1_beyond_layout.csv")
            if r["differs from the paper"] != "nothing (Table 1's row)"]


def beyond() -> list[str]:
    """The second Table 1 (es beyond the paper): its departed rows, where the report has any."""
    departed = _departed()
    if not departed:
        return []
    envs = [env for env in ORDER if env in {_env(r["environment (job)"]) for r in departed}]
    how = listing(f"`{d}`" for d in dict.fromkeys(r["differs from the paper"] for r in departed))
    return [
        "", f"**Table 1, es beyond the paper.** The rows trained with a departure from the "
        f"paper's method that [docs/ablations.md](docs/ablations.md) measured ({how}; the jobs: "
        "[jobs/beyond/](jobs/beyond/)). Scores are the environment's own reward. The other rows "
        "are Table 1's. From [results/report/table1_beyond.md](results/report/table1_beyond.md).",
        "",
        *_table1_rows("table1_beyond", envs), "",
        _standing_sentence(departed, "the shifted mean curve") + " " + _goal_sentence(departed)
        + " " + made_on_sentence("table1_beyond", envs),
    ]


HUMANOID_SUMMARY = "Humanoid ("  # humanoid.md's note lines, one sentence per Humanoid job
HUMANOID_LEAD = "**Humanoid-v5, the paper's headline (section 4.3).**"  # the paragraph's bold start


FIGURE1 = figure1.PAGE  # experiments/figure1.py's page, once written


def humanoid() -> list[str]:
    """Humanoid's time to 6,000 against the paper's: humanoid.md's generated sentence of each
    Humanoid job (seeds that reached it, the median's core-hours), where the report has one,
    with its time-to-score figure; whether the goal is met, where each shipped seed stands
    with its projection, and the learning curve; then the link to the measured Figure 1
    (docs/figure1.md) and each Humanoid job's GIF (`es report --videos`), where they exist.
    One paragraph, one line."""
    path = REPORT / "humanoid.md"
    sentences = [line for line in path.read_text(encoding="utf-8").splitlines()
                 if line.startswith(HUMANOID_SUMMARY)] if path.is_file() else []
    figure1 = (" The paper's Figure 1 at this machine's scale, 1 worker against 2: "
               "[docs/figure1.md](docs/figure1.md).") if FIGURE1.is_file() else ""
    if not sentences:
        tuning = humanoid_tuning(HUMANOID_TUNING)
        return [*tuning[:-1], tuning[-1] + figure1] if tuning else []
    line = (f"{HUMANOID_LEAD} " + " ".join(sentences)
            + " From [results/report/humanoid.md](results/report/humanoid.md).")
    if (REPORT / "figures" / f"{HUMANOID_FIGURE}.png").is_file():
        line += f" ![Humanoid time to a score](results/report/figures/{HUMANOID_FIGURE}.png)"
    stems = list(dict.fromkeys(curve_stem(r["job"], paper.HUMANOID_ID) for r in _rows("humanoid.csv")
                               if r["job"] and not r["job"].startswith("the paper")))
    if standing := humanoid_seeds(HUMANOID_SEEDS):  # each seed's progress and projection
        line += humanoid_goal_sentence(_rows("humanoid.csv")) + standing + "".join(
            f" ![{s} learning curve](results/report/figures/{s}.png)" for s in stems
            if (REPORT / "figures" / f"{s}.png").is_file())
    line += figure1
    gifs = [s for s in stems if (REPORT / "figures" / f"{s}.gif").is_file()]
    return ["", line + "".join(_gif_said(s) + f" ![{s}](results/report/figures/{s}.gif)"
                               for s in gifs)]


def _gif_said(stem: str) -> str:
    """What the group's GIF shows, from the report's caption of it (index.md), so a reader
    knows which θ and episode it is and how long the episode lasted; "" where none."""
    index = REPORT / "index.md"
    found = re.search(rf"!\[video: ([^\]]*)\]\(figures/{re.escape(stem)}\.gif",
                      index.read_text(encoding="utf-8")) if index.is_file() else None
    return (" The GIF (`es report --videos`' fixed choice: the lowest seed's best θ, episode "
            f"seed {videos.EPISODE_SEED}) shows {found.group(1)}.") if found else ""


GOAL_SEEDS, GOAL_HOURS, MOONSHOT_HOURS = 3, 8, 4  # issue 40: seeds 0-2 at 6,000, each within 8 hours


def _goal_hours(rows: list[dict[str, str]]) -> list[float | None]:
    """The training hours to 6,000 of humanoid.csv's first GOAL_SEEDS seeds (0-2, fixed before
    any run; later seeds add to the report, not to the goal), None where one did not reach it;
    [] while fewer than GOAL_SEEDS seeds are in the report."""
    seeds = sorted((r for r in rows if r["seed"].isdigit()), key=lambda r: int(r["seed"]))
    if len(seeds) < GOAL_SEEDS:
        return []
    hours = f"{paper.HUMANOID_SOLVED:,.0f}: hours"  # the report's column (text.HUMANOID_COLUMNS)
    return [None if r[hours] in ("", "—") else float(r[hours]) for r in seeds[:GOAL_SEEDS]]


def humanoid_goal_met(rows: list[dict[str, str]]) -> bool:
    """Whether humanoid.csv's `rows` meet the goal: seeds 0-2 each first evaluated at or above
    6,000 within GOAL_HOURS hours of training."""
    hours = _goal_hours(rows)
    return bool(hours) and all(h is not None and h <= GOAL_HOURS for h in hours)


def humanoid_goal_sentence(rows: list[dict[str, str]]) -> str:
    """The README's sentence on the goal: met, with the slowest of seeds 0-2 and how many made
    the 4-hour moonshot, or not met yet."""
    goal = (f" The goal, {GOAL_SEEDS} seeds at {paper.HUMANOID_SOLVED:,.0f} within {GOAL_HOURS} "
            "hours on 2 cores each,")
    if not humanoid_goal_met(rows):
        return goal + " is not met yet."
    hours = _goal_hours(rows)
    moon = sum(h <= MOONSHOT_HOURS for h in hours)
    return (goal + f" is met: seeds 0-{GOAL_SEEDS - 1} took {max(hours):.2f} hours at most, and "
            f"{moon} of {GOAL_SEEDS} were within the {MOONSHOT_HOURS}-hour moonshot.")


def cluster_block() -> str:
    """docs/cluster.md's worked example: the measured Humanoid job at the paper's scale in the
    cost model, and Figure 1's measured speed-up (experiments/figure1.py's runs)."""
    return "\n".join(figure1.cluster_example(figure1.measured()))


def humanoid_tuning(out: Path) -> list[str]:
    """Before any Humanoid seed is in the report: one line from experiments/humanoid.py's tuning
    runs below `out`, the finished run whose final θ scores highest over 10 episodes, with its
    timesteps, training hours, CPU and projection; none if no run has finished."""
    scored = [(m["evaluate"], label, variant, budget, m) for label, variant, budget in mh.runs()
              if (m := mh.measures(mh.run_dir(label, out), budget))["status"] == "finished"
              and m["evaluate"] is not None]
    if not scored:
        return []
    score, label, variant, budget, m = max(scored, key=lambda x: x[0])
    job = " (`jobs/beyond/humanoid.toml`'s settings)" if variant == mh.CHOSEN else ""
    return ["", f"{HUMANOID_LEAD} No seed has finished yet. The best tuning run "
            f"so far (seed {mh.SEED}), {label}{job}, scores {score:,.0f} over 10 episodes after "
            f"{budget / 1e6:g} M timesteps, {m['wall_min'] / 60:.1f} hours on 2 cores "
            f"({made_on(mh.run_dir(label, out))}), against the paper's 6,000"
            f"{mh.projected(m['curve'])}: "
            "[docs/ablations.md](docs/ablations.md#humanoid-v5-choosing-the-job), "
            "![Humanoid tuning curves](docs/humanoid-tuning.png)" + humanoid_seeds(HUMANOID_SEEDS)]


def humanoid_seeds(root: Path) -> str:
    """Where the shipped seeds below `root` stand (`es status`'s timesteps, the numerics mode
    and CPU they were trained on, the last evaluation, and each one's projection), as
    sentences that follow the tuning run's or the report's; "" where none has started."""
    out = []
    for i, s in enumerate(statuses(root) if root.is_dir() else []):
        who = (f"Shipped seed {s.seed} (`python -m experiments.table1 run --table humanoid`)"
               if i == 0 else f"Seed {s.seed}")
        last = f"{s.last_eval:,.0f}" if s.last_eval is not None else "still to come"
        reached = s.best_eval is not None and s.best_eval >= paper.HUMANOID_SOLVED  # no projection
        where = (f"finished at {s.timesteps / 1e6:.1f} M timesteps"
                 if s.state == "finished" else
                 f"is at {s.timesteps / 1e6:.1f} M of {s.budget_timesteps / 1e6:g} M timesteps")
        out.append(f" {who} {where} ({made_on(Path(s.run_dir))}), its last evaluation {last}"
                   f"{'' if reached else mh.projected(mh.evaluations(Path(s.run_dir)))}.")
    return "".join(out)


T2 = ["game", "job", "seeds", "our score", "θ₀'s score", "eval episodes", "our training frames",
      "of the paper's frames", "ours, human-normalised", "ES (paper), human-normalised",
      "ES FF 1 hour (paper)", "A3C FF 1 day", "DQN"]


def _above_paper(rows: list[dict[str, str]]) -> str:
    """The generated sentence naming the games where our score is above the paper's ES."""
    games = list(dict.fromkeys(r["game"] for r in rows
                               if r["ES FF 1 hour (paper)"] not in ("", "—")
                               and float(r["our score"].split(" ")[0])
                               > float(r["ES FF 1 hour (paper)"])))
    return ("Our score is above the paper's ES on " + listing(games) if games
            else "Our score is below the paper's ES on every game") + "."


def _gifs() -> dict[str, str]:
    """A few GIFs, job → its stem: the best θ of each es-beyond group and of Table 2's longest
    run, where `es report --videos` made one."""
    runs = _rows("table1_beyond_runs.csv")
    runs += sorted(_rows("table2_runs.csv"), key=lambda r: -_count(r["timesteps"]))[:1]
    stems = {r["job"]: curve_stem(r["job"], r["env"]) for r in runs}
    return {job: s for job, s in stems.items() if (REPORT / "figures" / f"{s}.gif").is_file()}


def atari() -> list[str]:
    """Table 2's rows (a selection of its columns), its notes, and the GIFs."""
    lines = []
    rows = _rows("table2.csv")
    if rows:
        lines += ["", "**Table 2, Atari.** Our score (`es evaluate`, 10 episodes, up to 30 no-ops) "
                  "beside the paper's. From [results/report/table2.md](results/report/table2.md).",
                  "", "| " + " | ".join(T2) + " |", "|" + "---|" * len(T2),
                  *["| " + " | ".join(r[c] for c in T2) + " |" for r in rows]]
        lines += ["", *_table2_notes(), _above_paper(rows)]  # one paragraph
    gifs = _gifs()
    if gifs:
        lines += ["", f"The best θ of {listing(f'`{job}`' for job in gifs)} "
                  "(`es report --videos`):",
                  " ".join(f"![{s}](results/report/figures/{s}.gif)" for s in gifs.values())]
    return lines


T2_NOTES = ("Median human-normalised score", "What separates ours")  # table2.md's notes


def _table2_notes() -> list[str]:
    """table2.md's notes on the median and on what separates ours from the paper's."""
    path = REPORT / "table2.md"
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    return [line for line in text.splitlines() if line.startswith(T2_NOTES)]


# ---- docs/results.md: every run of the report, read from its run directory ------------------

def _report_runs(stem: str) -> list[Run]:
    """The runs a report table was made of (its runs CSV), loaded from their directories."""
    runs = []
    for r in _rows(f"{stem}_runs.csv"):
        run_dir = RESULTS / r["job"] / f"seed-{r['seed']}"
        if (run_dir / "progress.csv").is_file():
            runs.append(load_run(run_dir))
    return runs


def _costs() -> dict[tuple[str, int], dict[str, str]]:
    """(job, seed) → its row of the report's runs CSVs (minutes, machine)."""
    return {(r["job"], int(r["seed"])): r for stem in ("table1", "table1_beyond", "table2")
            for r in _rows(f"{stem}_runs.csv")}


def _final(run: Run) -> str:
    """evaluation.json as 'mean ± std (min–max; n episodes)'."""
    e = run.evaluation
    if not e:
        return "—"
    return (f"{e['return_mean']:.1f} ± {e['return_std']:.1f} ({e['return_min']:.1f} to "
            f"{e['return_max']:.1f}; {plural(e['episodes'], 'episode')})")


def _final_length(run: Run) -> str:
    lengths = (run.evaluation or {}).get("lengths") or []
    return f"{np.mean(lengths):,.0f}" if lengths else "—"


def _best(run: Run) -> str:
    """The best training evaluation and the update that gave it."""
    ev = run.evaluations
    if not ev.values_k.size:
        return "—"
    k = int(np.argmax(ev.values_k))
    return f"{ev.values_k[k]:.1f} (update {ev.iterations_k[k]})"


def _minutes(run: Run) -> str:
    return f"{run.time_s / 60:,.1f}"


def _cores(run: Run, costs: dict[tuple[str, int], dict[str, str]]) -> str:
    return costs.get((run.name, run.seed), {}).get("machine", "—")


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head),
            *["| " + " | ".join(row) + " |" for row in rows]]


def _sorted_t1(runs: list[Run]) -> list[Run]:
    order = {env: i for i, env in enumerate(ORDER)}
    return sorted(runs, key=lambda r: (order.get(r.env_id.removesuffix("-v5"), len(order)),
                                       r.name, r.seed))


def levels_block() -> str:
    """TRPO's score at each level of every Table 1 environment (the paper's Table 3)."""
    rows = []
    for env in ORDER:
        levels = paper.levels_for(f"{env}-v5")
        rows.append([env, *[f"{lv.trpo_score:,.2f} at {lv.trpo_timesteps:,}" for lv in levels]])
    return "\n".join(["The paper's Table 3: TRPO's score at 25/50/75/100 % of its progress, and "
                      "the TRPO timesteps it took (from `escli/reporting/data/table3.csv`).", "",
                      *_table(["environment", *[f"{p} %" for p in PCTS]], rows)])


def seeds_block(stem: str) -> str:
    """One row per run of a Table 1: its final evaluation, its best training evaluation, the
    timesteps at which its own curve first reaches each TRPO level, and what it cost."""
    runs, costs = _sorted_t1(_report_runs(stem)), _costs()
    if not runs:
        return "No finished runs in the report yet."
    rows = []
    for r in runs:
        hits = [first_crossing(r.timesteps_k, r.eval_k, lv.trpo_score)
                for lv in paper.levels_for(r.env_id)]
        rows.append([r.env_id.removesuffix("-v5"), r.name, str(r.seed), _final(r),
                     _final_length(r), _best(r),
                     *["—" if h is None else f"{h:,.0f}" for h in hits],
                     f"{r.timesteps_k[-1]:,.0f}", _minutes(r), _cores(r, costs)])
    total = sum(r.time_s for r in runs) / 60
    head = ["environment", "job", "seed", "final evaluation (`es evaluate`)",
            "its mean episode length", "best training evaluation",
            *[f"first at TRPO's {p} % score" for p in PCTS], "curve ends at", "minutes",
            "machine"]
    return "\n".join([
        f"{plural(len(runs), 'run')}, {plural(round(total), 'minute')} of training in all. 'first at': the "
        "timesteps at which the seed's own evaluation curve first reaches the level (`—`: "
        "never, within its budget), the crossings behind the brackets of the table in the "
        "README. 'curve ends at': its last evaluation's timesteps.", "", *_table(head, rows)])


def _tenths(run: Run) -> list[str]:
    """The population's mean return over each tenth of the run's updates."""
    values = run.population.values_k
    if values.size < 10:
        return ["—"] * 10
    return [f"{np.mean(part):,.1f}" for part in np.array_split(values, 10)]


def _progress_rows(run: Run) -> list[dict[str, str]]:
    with open(run.run_dir / "progress.csv", newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _column(rows: list[dict[str, str]], name: str) -> np.ndarray:
    return np.array([float(r[name]) for r in rows if r.get(name) and r["iteration"] != "0"])


def table2_block() -> str:
    """One row per Table 2 run: its cost, its training, its final score, the paper's."""
    runs, costs = _report_runs("table2"), _costs()
    if not runs:
        return "No finished Atari runs in the report yet."
    rows = []
    for r in runs:
        progress = _progress_rows(r)
        lengths, speed = _column(progress, "episode_len_mean"), _column(progress, "steps_per_s")
        ref = paper.atari_for(r.env_id)
        random, human = paper.random_human().get(paper.atari_slug(r.env_id), (None, None))
        ev = r.evaluations.values_k
        rows.append([
            ref.game if ref else r.env_id, r.name, str(r.seed), _minutes(r),
            f"{r.population.values_k.size:,}",
            f"{r.timesteps:,}", f"{np.median(speed):,.0f}" if speed.size else "—",
            f"{np.mean(lengths):,.0f}" if lengths.size else "—",
            "—" if r.theta0_eval is None else f"{r.theta0_eval:.1f}",
            f"{ev.min():.1f} to {ev.max():.1f}" if ev.size else "—", _best(r), _final(r),
            _final_length(r), "—" if random is None else f"{random:,.1f}",
            "—" if human is None else f"{human:,.1f}",
            "—" if ref is None or ref.es_ff_1hour is None else f"{ref.es_ff_1hour:,.1f}",
            _cores(r, costs)])
    total = sum(r.time_s for r in runs) / 60
    head = ["game", "job", "seed", "minutes", "updates", "agent steps",
            "agent steps/s (median over updates)", "training episode length (mean over updates)",
            "θ₀'s evaluation", "training evaluations (lowest to highest)",
            "best training evaluation", "final evaluation (`es evaluate`)",
            "its mean episode length", "random play", "human play", "paper's ES", "machine"]
    return "\n".join([
        f"{plural(len(runs), 'run')}, {plural(round(total), 'minute')} of training in all. Lengths and "
        "speeds are in agent steps (4 frames each). Random and human play: DeepMind's dqn_zoo "
        "table (`escli/reporting/data/atari_random_human.csv`).", "", *_table(head, rows)])


def population_block() -> str:
    """Each Table 2 run's population mean return, averaged over each tenth of its updates."""
    runs = _report_runs("table2")
    if not runs:
        return "No finished Atari runs in the report yet."
    rows = [[r.name, str(r.seed), f"{r.population.values_k.size:,}", *_tenths(r)]
            for r in runs]
    return "\n".join(["The population's mean training return (progress.csv's `return_mean`), "
                      "averaged over each tenth of the run's updates: how each run climbed.", "",
                      *_table(["job", "seed", "updates", *[f"tenth {i}" for i in range(1, 11)]],
                              rows)])


def _figure2_runs() -> list[Run]:
    warnings: list[str] = []
    root = RESULTS / "figure2"
    runs = find_runs(root, warnings) if root.is_dir() else []
    return [r for group in frame_skip_sets(runs).values() for r in group]


def figure2_block() -> str:
    """The paper's Figure 2: each frame skip's run, its cost and how far it climbed."""
    runs = _figure2_runs()
    lines = []
    if runs:
        rows = []
        for r in runs:
            pop = r.population.values_k
            first = f"{np.mean(pop[:10]):.1f}" if pop.size else "—"
            last = f"{np.mean(pop[-10:]):.1f}" if pop.size else "—"
            rows.append([str(r.frame_skip), r.name, str(r.seed), f"{pop.size:,}", _minutes(r),
                         first, last, _best(r)])
        total = sum(r.time_s for r in runs) / 60
        lines += [f"{plural(len(runs), 'run')}, {plural(round(total), 'minute')} of training in all.", ""]
        lines += _table(["frame skip", "job", "seed", "updates", "minutes",
                         "population mean, first 10 updates", "population mean, last 10 updates",
                         "best training evaluation"], rows)
    figures = sorted((REPORT / "figures").glob("figure2-*.png"))
    if figures:
        lines += ["", *[f"![{f.stem}](../results/report/figures/{f.name})" for f in figures]]
    return "\n".join(lines) if lines else "No Figure 2 runs yet."


def _gif(stem: str) -> str:
    """The group's GIF beside its curve (same line), if the report has one."""
    gif = REPORT / "figures" / f"{stem}.gif"
    return f" ![{stem} video](../results/report/figures/{gif.name})" if gif.is_file() else ""


def curves_block() -> str:
    """Every group's curve, with its GIF where `es report --videos` made one."""
    lines = []
    if (REPORT / "figures" / "table1-beyond-grid.png").is_file():
        lines += ["![Table 1, es beyond the paper: learning curves]"
                  "(../results/report/figures/table1-beyond-grid.png)", ""]
    stems = dict.fromkeys(curve_stem(r["job"], r["env"]) for stem in
                          ("table1", "table1_beyond", "table2") for r in _rows(f"{stem}_runs.csv"))
    lines += [f"![{s}](../results/report/figures/{s}.png)" + _gif(s) for s in stems
              if (REPORT / "figures" / f"{s}.png").is_file()]
    return "\n".join(lines) if lines else "No curves yet."


RESULTS_BLOCKS: dict[str, Callable[[], str]] = {
    "levels": levels_block,
    "table1-seeds": lambda: seeds_block("table1"),
    "beyond-seeds": lambda: seeds_block("table1_beyond"),
    "table2-runs": table2_block,
    "table2-population": population_block,
    "figure2": figure2_block,
    "curves": curves_block,
}


# ---- writing ----------------------------------------------------------------------------------

def _replace(text: str, start: str, end: str, content: str, where: Path) -> str:
    pattern = re.compile(re.escape(start) + r"\n.*?" + re.escape(end), re.S)
    new, n = pattern.subn(lambda _: f"{start}\n{content}\n{end}", text)
    if n != 1:
        raise SystemExit(f"{where.name} has {n} {start} … {end} blocks, expected 1")
    return new


def render_readme(text: str) -> str:
    """README.md's text with its results block as this script writes it now."""
    return _replace(text, "<!-- results:start -->", "<!-- results:end -->", block(), README)


def render_results(text: str) -> str:
    """docs/results.md's text with every generated block as this script writes it now."""
    for name, make in RESULTS_BLOCKS.items():
        text = _replace(text, f"<!-- results:{name}:start -->", f"<!-- results:{name}:end -->",
                        make(), RESULTS_MD)
    return text


def render_cluster(text: str) -> str:
    """docs/cluster.md's text with its worked example as this script writes it now."""
    return _replace(text, "<!-- results:cluster-humanoid:start -->",
                    "<!-- results:cluster-humanoid:end -->", cluster_block(), CLUSTER_MD)


def main(argv: list[str] | None = None) -> int:
    check = "--check" in (sys.argv[1:] if argv is None else argv)
    stale = []
    for path, render in ((README, render_readme), (RESULTS_MD, render_results),
                         (CLUSTER_MD, render_cluster)):
        text = path.read_text(encoding="utf-8")
        new = render(text)
        if new == text:
            continue
        stale.append(path)
        if not check:
            path.write_text(new, encoding="utf-8")
            print(f"updated {path.relative_to(ROOT)}")
    if check and stale:
        print("out of date: " + listing(str(p.relative_to(ROOT)) for p in stale)
              + " (run `python -m experiments.maintenance.readme`)")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
