"""`es report`: the paper's Table 1 (MuJoCo sample complexity vs TRPO) and Table 2 (Atari
scores) from the runs below a results directory, with learning curves.

Table 1 method: each seed's evaluation curve (eval_return_mean against timesteps) is linearly
interpolated onto the union of all seeds' evaluation timesteps, restricted to the range every
seed covers (so the mean ends where the shortest seed ends). The mean curve is then
piecewise linear, and the timesteps at which it first reaches a TRPO score is found exactly by
interpolating inside the segment where it crosses.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from escli import paper, rundir
from escli.errors import SpecError, UsageError
from escli.interrupts import write_errors
from escli.rundir import atomic_write
from escli.runlog import accepted_changes
from escli.spec import from_toml


@dataclass
class Run:
    """One run directory's curve (evaluation rows only) and its final evaluation, if any."""

    run_dir: Path
    name: str
    env_id: str
    seed: int
    timesteps_k: np.ndarray
    eval_k: np.ndarray
    evaluation: dict | None = None
    pair_seeds: str = "independent"  # es.pair_seeds: like-for-like with the paper only if independent
    timesteps: int = 0  # the last row's
    time_s: float = 0.0  # the last row's wall-clock seconds, summed across resumes
    budget: int = 0  # budget.timesteps of the run's job.toml (0 = none)
    frame_skip: int = 1  # emulator frames per agent step (Atari's env.frame_skip; else 1)
    # every update's population mean return (progress.csv return_mean) and its timesteps
    population_t_u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    population_u: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # (iteration, key) of each θ-shaping change a resume accepted (runlog.accepted_changes)
    changed: list[tuple[int, str]] = field(default_factory=list)


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


@dataclass
class Report:
    tables: list[Table]
    files: list[Path]
    warnings: list[str]


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


def load_run(run_dir: Path) -> Run:
    job = rundir.job_file(run_dir)
    spec = from_toml(job.read_text(encoding="utf-8"), job)
    with open(rundir.progress_file(run_dir), newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    evaluation = None
    if rundir.evaluation_file(run_dir).is_file():
        evaluation = json.loads(rundir.evaluation_file(run_dir).read_text(encoding="utf-8"))
    last = rows[-1] if rows else {"timesteps": "0", "time_s": "0"}
    t_k, r_k = _series(rows, "eval_return_mean")
    final_t = float((evaluation or {}).get("training_timesteps", 0))
    if evaluation is not None and (not t_k or final_t > t_k[-1]):
        # `es evaluate` of the final θ closes the curve where training ended (when the last
        # update had no evaluation row of its own)
        t_k.append(final_t)
        r_k.append(float(evaluation["return_mean"]))
    return Run(run_dir, spec.name, spec.env.id, spec.seed, np.array(t_k), np.array(r_k), evaluation,
               spec.es.pair_seeds, int(last["timesteps"] or 0), float(last["time_s"] or 0.0),
               spec.budget.timesteps, spec.env.frames_per_step,
               *map(np.array, _series(rows, "return_mean")), accepted_changes(run_dir))


def _series(rows: list[dict[str, str]], column: str) -> tuple[list[float], list[float]]:
    """(timesteps, value) of every progress.csv row that has `column`."""
    rows = [r for r in rows if r.get(column)]
    return [float(r["timesteps"]) for r in rows], [float(r[column]) for r in rows]


def find_runs(results_dir: Path, warnings: list[str]) -> list[Run]:
    """Every run below `results_dir` (a directory with job.toml and progress.csv)."""
    runs = []
    for run_dir in rundir.find_runs(results_dir):
        try:
            runs.append(load_run(run_dir))
        except (OSError, ValueError, KeyError, SpecError) as e:
            warnings.append(f"{run_dir}: skipped, unreadable run ({e})")
    return runs


def mean_curve(runs: list[Run]) -> tuple[np.ndarray, np.ndarray]:
    """(timesteps_g, mean return_g) over the range every run covers (empty if none is)."""
    start = max(r.timesteps_k[0] for r in runs)
    end = min(r.timesteps_k[-1] for r in runs)
    grid = np.unique(np.concatenate([r.timesteps_k for r in runs]))
    grid = grid[(grid >= start) & (grid <= end)]
    mean = np.mean([np.interp(grid, r.timesteps_k, r.eval_k) for r in runs], axis=0)
    return grid, mean


def first_crossing(t_g: np.ndarray, r_g: np.ndarray, score: float) -> float | None:
    """The first timestep at which the piecewise-linear curve reaches `score`, or None."""
    above = np.nonzero(r_g >= score)[0]
    if above.size == 0:
        return None
    i = int(above[0])
    if i == 0:
        return float(t_g[0])
    t0, t1, r0, r1 = t_g[i - 1], t_g[i], r_g[i - 1], r_g[i]
    return float(t0 + (score - r0) / (r1 - r0) * (t1 - t0))


def _groups(runs: list[Run]) -> dict[tuple[str, str], list[Run]]:
    groups: dict[tuple[str, str], list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.name, run.env_id].append(run)
    return dict(sorted(groups.items()))


def _fmt_steps(x: float) -> str:
    return f"{x:,.0f}"


def curves_of(groups, warnings: list[str]) -> dict:
    """Per group: (runs with evaluations, mean curve t_g, mean_g) where the seeds overlap."""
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
        curves[name, env_id] = (usable, t_g, mean_g)
    return curves


def table1(curves):
    """Table 3 detail rows and the Table 1 ratio layout, for groups the paper has levels for."""
    detail, layout = [], []
    for (name, env_id), (usable, t_g, mean_g) in curves.items():
        levels = paper.levels_for(env_id)
        if not levels:
            continue
        ours_ratios, seeds_kind = [], "/".join(sorted({r.pair_seeds for r in usable}))
        for lv in levels:
            hit = first_crossing(t_g, mean_g, lv.trpo_score)
            if hit is None:
                k = int(np.argmax(mean_g))
                ours, ratio = (f"not reached by {_fmt_steps(t_g[-1])} (max {mean_g[k]:.1f} at "
                               f"{_fmt_steps(t_g[k])} steps)"), "—"
            else:
                ours, ratio = _fmt_steps(hit), f"{hit / lv.trpo_timesteps:.2f}"
            ours_ratios.append(ratio)
            detail.append([f"{lv.env} ({name})", f"{lv.progress_pct}%", f"{lv.trpo_score:.2f}",
                           _fmt_steps(lv.trpo_timesteps), _fmt_steps(lv.es_timesteps),
                           f"{lv.ratio:.2f}", ours, ratio, str(len(usable)), seeds_kind])
        layout.append([f"{levels[0].env} ({name})", *[f"{lv.ratio:.2f}" for lv in levels],
                       *ours_ratios, seeds_kind])
    return detail, layout


def worse_levels(layout: list[list[str]]) -> list[str]:
    """'env level' for every Table 1 cell where our ratio is above the paper's (or missing)."""
    out = []
    for row in layout:
        for k, pct in enumerate(("25%", "50%", "75%", "100%")):
            paper_r, ours = row[1 + k], row[5 + k]
            if ours == "—" or float(ours) > float(paper_r):
                out.append(f"{row[0]} {pct}")
    return out


def runs_table(groups, in_table) -> list[list[str]]:
    """One row per run of the groups whose env id `in_table` accepts (`paper.levels_for`:
    Table 1's, `paper.atari_for`: Table 2's): what it cost and what it reached."""
    rows = []
    for (_, env_id), runs in groups.items():
        if not in_table(env_id):
            continue
        for r in sorted(runs, key=lambda r: r.seed):
            final = r.evaluation["return_mean"] if r.evaluation else None
            episodes = r.evaluation["episodes"] if r.evaluation else None
            best = float(r.eval_k.max()) if r.eval_k.size else None
            seed = str(r.seed) + (" (changed at resume: " + ", ".join(
                f"{key} at iteration {i}" for i, key in r.changed) + ")" if r.changed else "")
            rows.append([r.name, env_id, seed, _fmt_steps(r.timesteps),
                         _fmt_steps(r.budget) if r.budget else "—", f"{r.time_s / 60:,.1f}",
                         "—" if final is None else f"{final:.1f} ({episodes} episodes)",
                         "—" if best is None else f"{best:.1f}", _cores(r.run_dir)])
    return rows


def _cores(run_dir: Path) -> str:
    """The machine a run was made on, from its newest checkpoint's metadata."""
    from escli.checkpoint import CheckpointError, CheckpointStore

    try:
        ckpt = CheckpointStore(rundir.checkpoint_dir(run_dir), keep=1).latest()
    except CheckpointError:
        return "—"
    machine = (ckpt.software or {}).get("machine") or {}
    return f"{machine['cores']} cores" if machine.get("cores") else "—"


def table2(groups, warnings: list[str]) -> list[list[str]]:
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
        scores = np.array([r.evaluation["return_mean"] for r in evaluated])
        frames = [r.evaluation["training_frames"] for r in evaluated]
        episodes = "/".join(sorted({str(r.evaluation["episodes"]) for r in evaluated}))
        cell = f"{scores.mean():.1f}" + (f" ± {scores.std():.1f}" if len(scores) > 1 else "")
        rows.append([ref.game, name, str(len(evaluated)), cell, f"{episodes}",
                     _fmt_steps(float(np.mean(frames))),
                     f"{np.mean(frames) / paper.PAPER_ATARI_FRAMES:.1%}",
                     *[_paper_cell(v) for v in (ref.dqn, ref.a3c_ff_1day, ref.hyperneat,
                                                ref.es_ff_1hour, ref.a2c_ff)]])
    return rows


def _paper_cell(value: float | None) -> str:
    return "—" if value is None else f"{value:.1f}"


T1_COLUMNS = ["environment (job)", "level", "TRPO score", "TRPO timesteps", "paper ES timesteps",
              "paper ratio", "our ES timesteps", "our ratio", "seeds", "pair seeds"]
T1_LAYOUT = ["environment (job)", "paper 25%", "paper 50%", "paper 75%", "paper 100%",
             "ours 25%", "ours 50%", "ours 75%", "ours 100%", "pair seeds"]
RUN_COLUMNS = ["job", "env", "seed", "timesteps", "budget", "wall-clock (min)",
               "final evaluation (es evaluate)", "best training evaluation", "machine"]
RUNS_NOTE = ("'final evaluation': evaluation.json, written by `es evaluate --checkpoint RUN_DIR` "
             "(the newest checkpoint's θ); 'best training evaluation': the highest "
             "eval_return_mean in progress.csv. Wall-clock time is summed across resumes. A seed "
             "marked 'changed at resume' was continued with `es resume --accept-changes` and a "
             "key that shapes θ changed (history.jsonl): its job.toml alone does not retrain it.")
PAIR_SEEDS_NOTE = ("'pair seeds': es.pair_seeds of the row's runs. The paper's code reset the "
                   "two members of a pair independently ('independent'); with 'shared' (common "
                   "random numbers) the ratio is not like-for-like with the paper's.")
T2_COLUMNS = ["game", "job", "seeds", "our score", "eval episodes", "our training frames",
              "of the paper's frames", "DQN", "A3C FF 1 day", "HyperNEAT", "ES FF 1 hour (paper)", "A2C FF"]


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


def curve_stem(name: str, env_id: str) -> str:
    """The file stem of a group's curve and GIF: `<job>-<env id>`, '/' made '_'."""
    return f"{name}-{env_id.replace('/', '_')}"


def plot_curves(curves, out_dir: Path) -> list[Path]:
    """One figure per environment: seeds thin, mean bold, TRPO levels marked. An Atari
    figure also shows each seed's population mean return per update (dotted): its
    evaluations are few episodes each and noisy, the population's mean is over every
    training episode of the update."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for (name, env_id), (runs, t_g, mean_g) in curves.items():
        fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
        _draw_group(ax, runs, t_g, mean_g, env_id, seeds=True)  # the seeds drawn once, there
        if paper.atari_for(env_id) is not None:
            for r in runs:
                ax.plot(r.population_t_u, r.population_u, ls=":", lw=1.0,
                        label=f"seed {r.seed}: population mean return")
            ax.set_ylabel("return")
        ax.set_title(f"{env_id}: job '{name}'")
        ax.legend(fontsize=7, loc="lower right")
        files += _save_figure(fig, out_dir, curve_stem(name, env_id))
    return files


def _save_figure(fig, out_dir: Path, stem: str) -> list[Path]:
    """`figures/<stem>.png` and `.svg`, then close the figure. The same runs give the same
    bytes: the SVG gets no date and ids salted with its name instead of random ones."""
    import matplotlib
    import matplotlib.pyplot as plt

    fig.tight_layout()
    files = []
    for ext in ("png", "svg"):
        path = out_dir / "figures" / f"{stem}.{ext}"
        path.parent.mkdir(parents=True, exist_ok=True)
        data = io.BytesIO()  # rendered whole first, then replaced atomically
        with matplotlib.rc_context({"svg.hashsalt": stem}):
            fig.savefig(data, format=ext, metadata={"Date": None} if ext == "svg" else None)
        atomic_write(path, data.getvalue())
        files.append(path)
    plt.close(fig)
    return files


def _draw_group(ax, runs, t_g, mean_g, env_id: str, seeds: bool) -> None:
    """Seeds thin, their mean bold; each TRPO level as a dashed line with TRPO's timesteps
    (red ▼) and the paper's ES timesteps (blue ●) marked on it."""
    for r in runs if seeds else []:
        ax.plot(r.timesteps_k, r.eval_k, lw=0.8, alpha=0.5, label=f"seed {r.seed}")
    ax.plot(t_g, mean_g, lw=2.5 if seeds else 1.8, color="black",
            label=f"mean of {_seeds(len(runs))}")
    for k, lv in enumerate(paper.levels_for(env_id)):
        ax.axhline(lv.trpo_score, color="tab:red", lw=0.7, ls="--")
        ax.plot([lv.trpo_timesteps], [lv.trpo_score], "v", color="tab:red",
                label="TRPO reaches the level" if k == 0 else None)
        ax.plot([lv.es_timesteps], [lv.trpo_score], "o", color="tab:blue", ms=4,
                label="paper's ES reaches it" if k == 0 else None)
        ax.annotate(f"{lv.progress_pct}%", (lv.trpo_timesteps, lv.trpo_score),
                    textcoords="offset points", xytext=(4, 4), fontsize=7, color="tab:red")
    ax.set_xlabel("timesteps (agent steps, evaluation included)")
    ax.set_ylabel("evaluation return")
    ax.grid(alpha=0.3)


def plot_grid(curves, out_dir: Path) -> list[Path]:
    """All Table 1 environments in one 2 × 3 figure (for the README)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_env = {key[1]: c for key, c in curves.items() if paper.levels_for(key[1])}
    if not by_env:
        return []
    order = list(dict.fromkeys(lv.gym_id for lv in paper.table3()))  # the paper's rows
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), dpi=100)
    for ax, env_id in zip(axes.ravel(), order, strict=False):
        if env_id not in by_env:
            ax.set_title(f"{env_id}: no runs yet", fontsize=10)
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        runs, t_g, mean_g = by_env[env_id]
        _draw_group(ax, runs, t_g, mean_g, env_id, seeds=True)
        ax.set_title(f"{env_id} ({_seeds(len(runs))})", fontsize=10)
        ax.legend(fontsize=6, loc="lower right")
    fig.suptitle("es on this machine: evaluation return against timesteps, with the levels of "
                 "the paper's Table 1")
    return _save_figure(fig, out_dir, "table1-grid")


def frame_skip_sets(runs: list[Run]) -> dict[tuple[str, int], list[Run]]:
    """The paper's Figure 2 sets: Atari runs of one game and seed that lie side by side (in
    the same directory, as results/figure2.py trains them) at two or more frame skips. Keyed
    by (env id, seed), each set sorted by frame skip. Their runs are Figure 2's only: the
    tables and the videos leave them out."""
    sets: dict[tuple[Path, str, int], list[Run]] = defaultdict(list)
    for run in runs:
        if paper.atari_for(run.env_id) is not None:
            sets[run.run_dir.parent.parent, run.env_id, run.seed].append(run)
    return {(env_id, seed): sorted(group, key=lambda r: r.frame_skip)
            for (_, env_id, seed), group in sorted(sets.items())
            if len({r.frame_skip for r in group}) > 1}


def _by_update(run: Run, column: str) -> tuple[list[int], list[float]]:
    """(iteration, value) of every progress.csv row that has `column`."""
    with open(rundir.progress_file(run.run_dir), newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r.get(column)]
    return [int(r["iteration"]) for r in rows], [float(r[column]) for r in rows]


def plot_frame_skip(sets, out_dir: Path) -> list[Path]:
    """The paper's Figure 2 per set: evaluation and population mean return against weight
    updates, one line per frame skip."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    for (env_id, seed), runs in sets.items():
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
        for run in runs:
            for ax, column in zip(axes, ("eval_return_mean", "return_mean"), strict=True):
                ax.plot(*_by_update(run, column), label=f"frame skip {run.frame_skip}")
        for ax, what in zip(axes, ("evaluation return", "population mean return"), strict=True):
            ax.set(xlabel="weight updates", ylabel="return", title=f"{env_id}: {what}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"The paper's Figure 2 on this machine: frame skip at equal weight updates "
                     f"(seed {seed})")
        game = paper.atari_for(env_id).game.lower().replace(" ", "-")
        files += _save_figure(fig, out_dir, f"figure2-{game}-seed-{seed}")
    return files


VIDEO_STEPS = 300  # `es report --videos`: steps recorded of one episode per group


def video_runs(groups, warnings: list[str]) -> dict[tuple[str, str], tuple[Run, Path]]:
    """Per Table 1 / Table 2 group: the run of seed 0 (else the lowest seed) and its best
    checkpoint, the θ `es report --videos` renders."""
    from escli.checkpoint import BEST

    chosen = {}
    for (name, env_id), runs in groups.items():
        if not (paper.levels_for(env_id) or paper.atari_for(env_id)):
            continue
        run = min(runs, key=lambda r: r.seed)
        best = rundir.checkpoint_dir(run.run_dir) / BEST
        if best.is_file():
            chosen[name, env_id] = (run, best)
        else:
            warnings.append(f"{run.run_dir}: no checkpoints/{BEST}, so no video")
    return chosen


def render_videos(chosen, out_dir: Path, warnings: list[str]) -> dict[str, tuple[Path, str]]:
    """A GIF of the first VIDEO_STEPS steps of one episode of each chosen checkpoint, into
    `out_dir/figures/<job>-<env>.gif`; {figure stem: (gif, caption)}. Imports gymnasium (the
    rendering code is loaded only here), and checks every environment can render first."""
    from escli import video
    from escli.errors import CheckpointError
    from escli.evaluate import evaluate

    for run, _ in chosen.values():  # a machine that cannot render: exit 2 before any episode
        job = rundir.job_file(run.run_dir)
        video.check_rendering(from_toml(job.read_text(encoding="utf-8"), job).env)
    videos = {}
    for (name, env_id), (run, best) in chosen.items():
        stem = curve_stem(name, env_id)
        path = out_dir / "figures" / f"{stem}.gif"
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            result = evaluate(best, 1, seed=0, recorder=video.Recorder(
                video.VideoOptions(path, max_steps=VIDEO_STEPS)))
        except CheckpointError as e:
            warnings.append(f"{best}: no video ({e})")
            continue
        length = result.lengths[0]
        videos[stem] = (path, f"seed {run.seed}, checkpoints/{best.name} (iteration "
                              f"{result.iteration}): steps 1-{min(length, VIDEO_STEPS)} of an "
                              f"episode of {length} steps and return {result.returns[0]:.1f}")
    return videos


def build(results_dir: Path, out_dir: Path | None = None, command: str = "es report",
          videos: bool = False, complete: bool = False) -> Report:
    """Find runs, compute both tables, write markdown, CSV, figures and index.md; with
    `videos`, also a GIF of each Table 1 / Table 2 group's best checkpoint (render_videos);
    with `complete`, only the runs that have used their whole timestep budget. An `OSError`
    while writing is one line (`DiskError`); every file is replaced atomically, so each one is
    the old or the new version, never half of one."""
    where = Path(out_dir) if out_dir is not None else Path(results_dir) / "report"
    with write_errors(where, "the report", "every report file is its old or its new version, "
                      "none half-written"):
        return _build(results_dir, out_dir, command, videos, complete)


def _build(results_dir: Path, out_dir: Path | None, command: str, videos: bool,
           complete: bool) -> Report:
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        raise UsageError(f"{results_dir}: no such results directory")
    out_dir = Path(out_dir) if out_dir is not None else results_dir / "report"
    warnings: list[str] = []
    runs = find_runs(results_dir, warnings)
    if complete:
        unfinished = [r for r in runs if r.budget and r.timesteps < r.budget]
        warnings += [f"{r.run_dir}: left out, {r.timesteps:,} of {r.budget:,} timesteps so far"
                     for r in unfinished]
        runs = [r for r in runs if r not in unfinished]
    skip_sets = frame_skip_sets(runs)
    in_sets = {r.run_dir for group in skip_sets.values() for r in group}  # Figure 2's only
    groups = _groups([r for r in runs if r.run_dir not in in_sets])
    if not groups and not skip_sets:
        raise UsageError(f"{results_dir}: no runs found (a run is a directory with job.toml and "
                         "progress.csv)")
    curves = curves_of(groups, warnings)
    detail, layout = table1(curves)
    worse = worse_levels(layout)
    worse_note = ([f"Levels where our ratio is above the paper's or not reached: "
                   f"{', '.join(worse)}."] if worse else [])
    tables = [
        Table("Table 1 (detail, as the paper's Table 3): timesteps to reach TRPO's score",
              T1_COLUMNS, detail, [paper.PAPER_TIMESTEPS_NOTE, PAIR_SEEDS_NOTE]),
        Table("Table 1: ratio of ES timesteps to TRPO timesteps", T1_LAYOUT, layout,
              [paper.PAPER_TIMESTEPS_NOTE, PAIR_SEEDS_NOTE, *worse_note]),
        Table("Table 1 runs: cost and results of each run", RUN_COLUMNS,
              runs_table(groups, paper.levels_for), [RUNS_NOTE]),
        Table("Table 2: Atari final scores", T2_COLUMNS, table2(groups, warnings),
              [f"The paper's ES trained on {paper.PAPER_ATARI_FRAMES:,} frames per game (about "
               "1 hour on 720 CPUs); 'our training frames' is what each run here used. DQN and "
               "A3C were scored from human starts, ES and A2C with up to 30 random no-ops."]),
        Table("Table 2 runs: cost and results of each run", RUN_COLUMNS,
              runs_table(groups, paper.atari_for), [RUNS_NOTE + " Atari timesteps are agent steps."]),
    ]
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for stem, parts in (("table1", tables[:3]), ("table2", tables[3:])):
        atomic_write(out_dir / f"{stem}.md", "\n".join(markdown(t) for t in parts).encode())
        atomic_write(out_dir / f"{stem}.csv", csv_text(parts[0]).encode())
        files += [out_dir / f"{stem}.md", out_dir / f"{stem}.csv"]
    if layout:
        atomic_write(out_dir / "table1_layout.csv", csv_text(tables[1]).encode())
        atomic_write(out_dir / "table1_runs.csv", csv_text(tables[2]).encode())
        files += [out_dir / "table1_layout.csv", out_dir / "table1_runs.csv"]
    atomic_write(out_dir / "table2_runs.csv", csv_text(tables[4]).encode())
    files.append(out_dir / "table2_runs.csv")
    figures = plot_grid(curves, out_dir) + plot_curves(curves, out_dir)
    skip_figures = plot_frame_skip(skip_sets, out_dir)
    clips = render_videos(video_runs(groups, warnings), out_dir, warnings) if videos else {}
    files += figures + skip_figures + [gif for gif, _ in clips.values()]
    files.append(_index(out_dir, results_dir, figures, command, len(runs),
                        clips, skip_figures))
    return Report(tables, files, warnings)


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
           videos: dict[str, tuple[Path, str]] | None = None, skip_figures: list[Path] = ()):
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    lines = [
        "# es report", "",
        f"Made by `{_portable(command)}` on {now} from {n_runs} runs below "
        f"`{_portable(results_dir.as_posix())}`.", "",
        "- [Table 1](table1.md) ([CSV](table1.csv)): MuJoCo, ES timesteps to reach TRPO's score "
        "at 25/50/75/100 % of its progress, against the paper's Table 3, and what each run "
        "cost ([runs CSV](table1_runs.csv)).",
        "- [Table 2](table2.md) ([CSV](table2.csv)): Atari final scores against the paper's "
        "Table 2 (from each run's `evaluation.json`, written by `es evaluate`), and what each "
        "run cost ([runs CSV](table2_runs.csv)).", "",
        "## Learning curves", "",
    ]
    videos = videos or {}
    for p in figures:
        if p.suffix == ".png":
            lines.append(f"![{p.stem}](figures/{p.name})" + _video_cell(videos.get(p.stem)))
    lines += [_video_cell(v).lstrip() for stem, v in videos.items()  # groups without a curve
              if stem not in {p.stem for p in figures}]
    pngs = [p for p in skip_figures if p.suffix == ".png"]
    if pngs:
        lines += ["", "## Figure 2: frame skip", "",
                  "The paper's Figure 2: one game at frame skips 1-4, the same number of weight "
                  "updates each (`python results/figure2.py run`).", "",
                  *[f"![{p.stem}](figures/{p.name})" for p in pngs]]
    path = out_dir / "index.md"
    atomic_write(path, ("\n".join(lines) + "\n").encode())
    return path
