"""Write the README's results block and docs/results.md's generated blocks.

    es report results --out results/report --complete --videos \
        --exclude ablations --exclude figure1 --exclude pong-tuning
    python -m experiments.maintenance.readme
    python -m experiments.maintenance.readme --check    # exit 1 if a block is not what this writes now

README.md, between `<!-- results:start -->` and `<!-- results:end -->`: tables and figures
only, read from the report's CSVs (`results/report/`): Table 1 (the paper's ratios beside
ours, each 'mean curve · median seed'), the grid figure, the second Table 1 (es beyond the
paper) where the report has one, Humanoid's time to 6,000 with its figures, Table 2 and a few
GIFs. The README's sentences are written by hand, outside the block.

docs/results.md, between `<!-- results:NAME:start -->` and `<!-- results:NAME:end -->`: the
detail of every run the report holds (the runs its `*_runs.csv` list, so the page moves with
the report, never ahead of it), read from the run directories themselves: each seed's final
evaluation and first crossing of every TRPO level, each Atari run's cost and curve in tenths,
Figure 2's runs, the Humanoid seeds' standing, the runs made on more than one CPU or in more
than one numerics mode, and the figures. Nothing in a block is typed by hand.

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

from escli.reporting import curve_stem, frame_skip_sets, load_run, paper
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


# ---- README.md: the report's tables and figures, no sentences ------------------------------

T1_HEAD = ["| environment | paper 25 % | 50 % | 75 % | 100 % | ours 25 % (mean · median) | 50 % | "
           "75 % | 100 % | seeds reaching TRPO's final score | seeds done | minutes per seed |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
MEDIAN = "seeds' ratios: median (min–max)"  # a table1.csv column


def _cells(stem: str) -> dict[str, list[str]]:
    """env → its four 'ours' cells, each 'mean curve · median seed' (`—`, `n.r.`: not
    reached), from the report's per-level CSV."""
    cells: dict[str, list[str]] = defaultdict(list)
    for r in _rows(f"{stem}.csv"):
        cells[_env(r["environment (job)"])].append(f"{r['our ratio']} · {r[MEDIAN].split(' ')[0]}")
    return cells


def _table1_rows(stem: str, envs: list[str]) -> list[str]:
    """The README's rows of one Table 1 (`stem`: table1 or table1_beyond), one per env."""
    layout = {_env(r["environment (job)"]): r for r in _rows(f"{stem}_layout.csv")}
    cells = _cells(stem)
    runs = defaultdict(list)
    for r in _rows(f"{stem}_runs.csv"):
        runs[r["env"].removesuffix("-v5")].append(r)
    lines = list(T1_HEAD)
    for env in envs:
        row, done = layout.get(env), runs.get(env, [])
        finished = [r for r in done if _count(r["timesteps"]) >= _count(r["budget"])]
        minutes = (f"{sum(float(r['wall-clock (min)']) for r in finished) / len(finished):.1f}"
                   if finished else "—")
        if row is None:
            lines.append(f"| {env} | | | | | not finished yet | | | | | 0 of {SEEDS} | — |")
            continue
        paper_cells = [row[f"paper {p}%"] for p in PCTS]
        lines.append(f"| {env} | " + " | ".join(paper_cells) + " | " + " | ".join(cells[env])
                     + f" | {row[REACHING]} | {len(finished)} of {SEEDS} | {minutes} |")
    return lines


def _departed() -> list[dict[str, str]]:
    return [r for r in _rows("table1_beyond_layout.csv")
            if r["differs from the paper"] != "nothing (Table 1's row)"]


def _figure(stem: str, alt: str) -> list[str]:
    return ([f"![{alt}](results/report/figures/{stem})"]
            if (REPORT / "figures" / stem).is_file() else [])


HUMANOID = ["seed", "timesteps", "6,000: hours", "6,000: core-hours", "best training evaluation",
            "final evaluation (es evaluate)"]  # humanoid.csv columns shown


def _humanoid() -> list[str]:
    """Humanoid's time to 6,000 (the report's humanoid.csv, a selection of its columns), with
    the time-to-score figure and the learning curves."""
    rows = [r for r in _rows("humanoid.csv") if r["job"]]
    if not rows:
        return []
    head = ["job", HUMANOID[0], "cores", *HUMANOID[1:]]
    stems = dict.fromkeys(curve_stem(r["job"], paper.HUMANOID_ID) for r in rows
                          if not r["job"].startswith("the paper"))
    return ["", "**Humanoid-v5** ([results/report/humanoid.md](results/report/humanoid.md))", "",
            *_table(head, [[r[c] for c in head] for r in rows]), "",
            *_figure(f"{HUMANOID_FIGURE}.png", "Humanoid time to a score"),
            *[line for s in stems for line in _figure(f"{s}.png", f"{s} learning curve")]]


T2 = ["game", "job", "seeds", "our score", "θ₀'s score", "eval episodes", "our training frames",
      "of the paper's frames", "ours, human-normalised", "ES (paper), human-normalised",
      "ES FF 1 hour (paper)", "A3C FF 1 day", "DQN"]


def _gifs() -> dict[str, str]:
    """A few GIFs, job → its stem: the best θ of each es-beyond group, of Humanoid and of
    Table 2's longest run, where `es report --videos` made one."""
    runs = _rows("table1_beyond_runs.csv")
    runs += sorted(_rows("table2_runs.csv"), key=lambda r: -_count(r["timesteps"]))[:1]
    stems = {r["job"]: curve_stem(r["job"], r["env"]) for r in runs}
    stems |= {r["job"]: curve_stem(r["job"], paper.HUMANOID_ID) for r in _rows("humanoid.csv")
              if r["job"] and not r["job"].startswith("the paper")}
    return {job: s for job, s in stems.items() if (REPORT / "figures" / f"{s}.gif").is_file()}


def block() -> str:
    """The README's results block: Table 1 and its grid, the second Table 1 where the report
    has one, Humanoid's time to a score, Table 2 and a few GIFs. Tables and figures only: the
    README's sentences are written by hand, outside the block."""
    lines = ["**Table 1** ([results/report/table1.md](results/report/table1.md))", "",
             *_table1_rows("table1", ORDER), "",
             *_figure("table1-grid.png", "Table 1 learning curves")]
    if departed := _departed():
        envs = [env for env in ORDER if env in {_env(r["environment (job)"]) for r in departed}]
        lines += ["", "**Table 1, es beyond the paper** "
                  "([results/report/table1_beyond.md](results/report/table1_beyond.md))", "",
                  *_table1_rows("table1_beyond", envs)]
    lines += _humanoid()
    if rows := _rows("table2.csv"):
        lines += ["", "**Table 2, Atari** ([results/report/table2.md](results/report/table2.md))",
                  "", *_table(T2, [[r[c] for c in T2] for r in rows])]
    if gifs := _gifs():
        lines += ["", " ".join(f"![{s}](results/report/figures/{s}.gif)" for s in gifs.values())]
    return "\n".join(lines)


def cluster_block() -> str:
    """docs/cluster.md's worked example: the measured Humanoid job at the paper's scale in the
    cost model, and Figure 1's measured speed-up (experiments/figure1.py's runs)."""
    return "\n".join(figure1.cluster_example(figure1.measured()))


# ---- docs/results.md: provenance and Humanoid's standing, as tables -----------------------

MADE_ON = "made on (numerics · CPU)"  # a *_runs.csv column: runlog.MadeOn's words


def crossed(made: str) -> bool:
    """Whether a run's 'made on' ('native+portable on Intel Xeon, AMD EPYC') names more than one
    numerics mode or more than one recorded CPU ('unrecorded' is no CPU of its own)."""
    modes, _, cpus = made.partition(" on ")
    return "+" in modes or len([c for c in cpus.split(", ") if c != "unrecorded"]) > 1


def provenance_block() -> str:
    """Every run of the report's tables that was trained in more than one numerics mode or on
    more than one CPU (so no single CPU retrains its θ from its job.toml), as a table."""
    runs = [r for stem in ("table1", "table1_beyond", "table2") for r in _rows(f"{stem}_runs.csv")
            if crossed(r[MADE_ON])]
    if not runs:
        return "Every run of the tables was trained in one numerics mode, on one CPU."
    return "\n".join(_table(["job", "seed", MADE_ON], [[r["job"], r["seed"], r[MADE_ON]]
                                                      for r in runs]))


def humanoid_seeds_block(root: Path = HUMANOID_SEEDS) -> str:
    """Each Humanoid seed below `root`: its state, timesteps, where it was made, its last and
    best training evaluation, and for a seed short of 6,000 a straight line through the second
    half of its evaluations (its climb per million timesteps and where it would reach 6,000)."""
    rows = []
    for s in statuses(root) if root.is_dir() else []:
        proj = (None if s.best_eval is not None and s.best_eval >= paper.HUMANOID_SOLVED
                else mh.projection(mh.evaluations(Path(s.run_dir))))
        rows.append([str(s.seed), s.state, f"{s.timesteps / 1e6:.1f} M",
                     str(made_on(Path(s.run_dir))),
                     "—" if s.last_eval is None else f"{s.last_eval:,.0f}",
                     "—" if s.best_eval is None else f"{s.best_eval:,.0f}",
                     "—" if proj is None else f"{proj[0]:,.0f} per M, 6,000 at {proj[1] / 1e6:,.0f} M"])
    if not rows:
        return "No Humanoid seed has started."
    return "\n".join(_table(["seed", "state", "timesteps", "made on", "last evaluation",
                             "best evaluation", "a line through the second half"], rows))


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
    "provenance": provenance_block,
    "humanoid-seeds": humanoid_seeds_block,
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
