"""`es report`: find and group the runs, compute the tables, write markdown, CSV, figures,
videos and index.md. Numbers come from `report.tables`, text from `report.text`, both named."""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from escli.errors import UsageError
from escli.interrupts import write_errors
from escli.reporting import paper, tables, text
from escli.reporting.figures import HUMANOID_FIGURE, plot_curves, plot_frame_skip, plot_grid, plot_humanoid
from escli.reporting.runs import find_runs, frame_skip_sets, group_runs
from escli.reporting.text import Table
from escli.reporting.videos import render_videos, video_runs
from escli.rundir import atomic_write
from escli.words import plural


@dataclass(frozen=True)
class Tables:
    """The report's tables by name, in the order they are printed."""

    table1_detail: Table
    table1: Table
    table1_runs: Table
    table2: Table
    table2_runs: Table
    beyond_detail: Table  # the second Table 1, es beyond the paper (no rows: none trained)
    beyond: Table
    beyond_runs: Table
    humanoid: Table  # time to a score on Humanoid-v5, against the paper's (no rows: none run)

    def __iter__(self):
        return iter((self.table1_detail, self.table1, self.table1_runs, self.beyond_detail,
                     self.beyond, self.beyond_runs, self.table2, self.table2_runs,
                     self.humanoid))


@dataclass
class Report:
    tables: Tables
    files: list[Path]
    warnings: list[str]


def build(results_dir: Path, out_dir: Path | None = None, command: str = "es report",
          videos: bool = False, complete: bool = False, exclude: Sequence[str] = ()) -> Report:
    """Find runs, compute the tables (Humanoid's time to a score only where a run is on
    Humanoid-v5), write markdown, CSV, figures and index.md; with
    `videos`, also a GIF of each Table 1 / Table 2 group's best checkpoint (render_videos);
    with `complete`, only the runs that have used their whole timestep budget. An `OSError`
    while writing is one line (`DiskError`); every file is replaced atomically, so each one is
    the old or the new version, never half of one."""
    where = Path(out_dir) if out_dir is not None else Path(results_dir) / "report"
    with write_errors(where, "the report", "every report file is its old or its new version, "
                      "none half-written"):
        return _build(Path(results_dir), where, command, videos, complete, exclude)


def _build(results_dir: Path, out_dir: Path, command: str, videos: bool,
           complete: bool, exclude: Sequence[str]) -> Report:
    if not results_dir.is_dir():
        raise UsageError(f"{results_dir}: no such results directory")
    warnings: list[str] = []
    runs = find_runs(results_dir, warnings, exclude)
    if complete:
        # a run stopped by another limit (budget.eval_return, ...) has finished too
        unfinished = [r for r in runs if r.budget and r.timesteps < r.budget and r.spent is None]
        warnings += [f"{r.run_dir}: left out, {r.timesteps:,} of {r.budget:,} timesteps so far"
                     for r in unfinished]
        runs = [r for r in runs if r not in unfinished]
    skip_sets = frame_skip_sets(runs)
    in_sets = {r.run_dir for group in skip_sets.values() for r in group}  # Figure 2's only
    groups = group_runs([r for r in runs if r.run_dir not in in_sets])
    if not groups and not skip_sets:
        raise UsageError(f"{results_dir}: no runs found (a run is a directory with job.toml and "
                         "progress.csv)")
    curves = tables.curves_of(groups, warnings)
    all_t1 = tables.table1(curves)
    t1, beyond = tables.faithful_table1(all_t1), tables.beyond_table1(all_t1)
    t1_runs = tables.runs_of(groups, paper.levels_for)
    humanoid = tables.humanoid(groups)
    named = Tables(
        table1_detail=text.table1_detail(t1),
        table1=text.table1_layout(t1),
        table1_runs=text.runs_table("Table 1 runs: cost and results of each run",
                                    [r for r in t1_runs if not r.beyond], text.RUNS_NOTE),
        beyond_detail=text.table1_detail(beyond, beyond=True),
        beyond=text.table1_layout(beyond, beyond=True),
        beyond_runs=text.runs_table(f"{text.BEYOND_TITLE}, runs: cost and results of each run",
                                    [r for r in t1_runs if r.beyond], text.RUNS_NOTE),
        table2=text.table2_scores(tables.table2(groups, warnings), _atari_cores(groups)),
        table2_runs=text.runs_table("Table 2 runs: cost and results of each run",
                                    tables.runs_of(groups, paper.atari_for),
                                    text.RUNS_NOTE + " Atari timesteps are agent steps."),
        humanoid=text.humanoid_table(humanoid),
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for stem, parts in (("table1", (named.table1_detail, named.table1, named.table1_runs)),
                        ("table2", (named.table2, named.table2_runs))):
        files += [_write(out_dir / f"{stem}.md", "\n".join(text.markdown(t) for t in parts)),
                  _write(out_dir / f"{stem}.csv", text.csv_text(parts[0]))]
    if t1:
        files += [_write(out_dir / "table1_layout.csv", text.csv_text(named.table1)),
                  _write(out_dir / "table1_runs.csv", text.csv_text(named.table1_runs))]
    if beyond:
        files += [_write(out_dir / "table1_beyond.md", "\n".join(
            text.markdown(t) for t in (named.beyond_detail, named.beyond, named.beyond_runs))),
                  _write(out_dir / "table1_beyond.csv", text.csv_text(named.beyond_detail)),
                  _write(out_dir / "table1_beyond_layout.csv", text.csv_text(named.beyond)),
                  _write(out_dir / "table1_beyond_runs.csv", text.csv_text(named.beyond_runs))]
    files.append(_write(out_dir / "table2_runs.csv", text.csv_text(named.table2_runs)))
    if humanoid:
        files += [_write(out_dir / "humanoid.md", text.markdown(named.humanoid)
                         + f"\n![time to a score](figures/{HUMANOID_FIGURE}.png)\n"),
                  _write(out_dir / "humanoid.csv", text.csv_text(named.humanoid))]
    figures = plot_grid(tables.curves_of_rows(t1), out_dir)
    if beyond:
        figures += plot_grid(tables.curves_of_rows(beyond), out_dir, "table1-beyond-grid",
                             "es beyond the paper", {r.env_id: (r.name, r.curve) for r in t1})
    figures += plot_curves(curves, out_dir)
    humanoid_figures = plot_humanoid(humanoid, out_dir)  # linked from humanoid.md
    skip_figures = plot_frame_skip(skip_sets, out_dir)
    clips = render_videos(video_runs(groups, warnings), out_dir, warnings) if videos else {}
    files += figures + skip_figures + humanoid_figures + [gif for gif, _ in clips.values()]
    files.append(_index(out_dir, results_dir, figures, command, len(runs),
                        clips, skip_figures, bool(beyond), bool(humanoid)))
    return Report(named, files, warnings)


def _atari_cores(groups) -> list[int]:
    """The cores of the machines the Table 2 runs were made on (their newest checkpoints)."""
    from escli.reporting.runs import machine_cores

    runs = tables.runs_of(groups, paper.atari_for)
    return [c for c in (machine_cores(r.run_dir) for r in runs) if c is not None]


def _write(path: Path, content: str) -> Path:
    atomic_write(path, content.encode())
    return path


def _portable(text: str) -> str:
    """`text` with absolute paths made relative to the working directory, so shipped report
    files hold no path of the machine they were made on."""
    words = [os.path.relpath(w) if os.path.isabs(w) else w for w in text.split(" ")]
    return " ".join(words)


def _video_cell(video: tuple[Path, str] | None) -> str:
    """The GIF beside a curve (same line: side by side where the page is wide enough)."""
    if video is None:
        return ""
    gif, caption = video
    return f' ![video: {caption}](figures/{gif.name} "{caption}")'


def _index(out_dir: Path, results_dir: Path, figures: list[Path], command: str, n_runs: int,
           videos: dict[str, tuple[Path, str]] | None = None,
           skip_figures: list[Path] | None = None, beyond: bool = False,
           humanoid: bool = False) -> Path:
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# es report", "",
        f"Made by `{_portable(command)}` on {now} from {plural(n_runs, 'run')} below "
        f"`{_portable(results_dir.as_posix())}`.", "",
        "- [Table 1](table1.md) ([CSV](table1.csv)): MuJoCo, ES timesteps to reach TRPO's score "
        "at 25/50/75/100 % of its progress, against the paper's Table 3, and what each run "
        "cost ([runs CSV](table1_runs.csv)).",
        *(["- [Table 1, es beyond the paper](table1_beyond.md) ([CSV](table1_beyond.csv)): the "
           "same, for the runs trained with a measured departure from the paper's method, each "
           "other environment repeating Table 1's row."] if beyond else []),
        "- [Table 2](table2.md) ([CSV](table2.csv)): Atari final scores against the paper's "
        "Table 2 (from each run's `evaluation.json`, written by `es evaluate`), and what each "
        "run cost ([runs CSV](table2_runs.csv)).",
        *(["- [Humanoid](humanoid.md) ([CSV](humanoid.csv)): the wall-clock hours, core-hours "
           "and timesteps of each run to its first evaluation at 1,000, 3,000, 5,000 and 6,000 "
           "(the paper's 'solved'), the median over seeds, and the paper's 10 minutes on 1,440 "
           "cores and about 11 hours on 18."] if humanoid else []), "",
        "## Learning curves", "",
    ]
    videos = videos or {}
    for p in figures:
        if p.suffix == ".png":
            lines.append(f"![{p.stem}](figures/{p.name})" + _video_cell(videos.get(p.stem)))
    lines += [_video_cell(v).lstrip() for stem, v in videos.items()  # groups without a curve
              if stem not in {p.stem for p in figures}]
    pngs = [p for p in skip_figures or [] if p.suffix == ".png"]
    if pngs:
        lines += ["", "## Figure 2: frame skip", "",
                  "The paper's Figure 2: one game at frame skips 1-4, the same number of weight "
                  "updates each (`python -m experiments.figure2 run`).", "",
                  *[f"![{p.stem}](figures/{p.name})" for p in pngs]]
    path = out_dir / "index.md"
    atomic_write(path, ("\n".join(lines) + "\n").encode())
    return path
