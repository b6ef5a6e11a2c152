"""The report's figures: a curve per group, Table 1's grid, the paper's Figure 2, Humanoid's
time to a score. Each is written as PNG and SVG, the same bytes for the same runs."""

from __future__ import annotations

import io
import re
from functools import cache
from pathlib import Path

from escli.reporting import paper, text
from escli.reporting.tables import HUMANOID_LEVELS, Curve, HumanoidJob
from escli.rundir import atomic_write


@cache
def _pyplot():
    """matplotlib.pyplot on the file-only Agg backend, chosen once, before pyplot is loaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def curve_stem(name: str, env_id: str) -> str:
    """The file stem of a group's curve and GIF: `<job>-<env id>`, every character but letters,
    digits, `_`, `.` and `-` made `_` ('ALE/Pong-v5' → 'ALE_Pong-v5', 'my_envs:Reach-v0' →
    'my_envs_Reach-v0')."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", f"{name}-{env_id}")


def plot_curves(curves, out_dir: Path) -> list[Path]:
    """One figure per environment: seeds thin, mean bold, TRPO levels marked. An Atari
    figure also shows each seed's population mean return per update (dotted): its
    evaluations are few episodes each and noisy, the population's mean is over every
    training episode of the update."""
    plt = _pyplot()
    files = []
    for (name, env_id), curve in curves.items():
        fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
        _draw_group(ax, curve, env_id, seeds=True)  # the seeds drawn once, there
        if paper.atari_for(env_id) is not None:
            for r in curve.runs:
                ax.plot(r.population.timesteps_k, r.population.values_k, ls=":", lw=1.0,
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

    plt = _pyplot()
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


def _draw_group(ax, curve: Curve, env_id: str, seeds: bool) -> None:
    """Seeds thin, their mean bold; each TRPO level as a dashed line with TRPO's timesteps
    (red ▼) and the paper's ES timesteps (blue ●) marked on it."""
    for r in curve.runs if seeds else []:
        ax.plot(r.timesteps_k, r.eval_k, lw=0.8, alpha=0.5, label=f"seed {r.seed}")
    ax.plot(curve.t_g, curve.mean_g, lw=2.5 if seeds else 1.8, color="black",
            label=f"mean of {text.seeds(len(curve.runs))}")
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


def plot_grid(curves, out_dir: Path, stem: str = "table1-grid",
              title: str = "es on this machine", baseline=None) -> list[Path]:
    """All Table 1 environments in one 2 × 3 figure (for the README), one group each.
    `baseline`: other curves by env id, drawn as a grey dashed mean where their group differs
    (the second Table 1 shows the faithful mean beside its own)."""
    plt = _pyplot()
    by_env = {key[1]: (key[0], c) for key, c in curves.items() if paper.levels_for(key[1])}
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
        name, curve = by_env[env_id]
        _draw_group(ax, curve, env_id, seeds=True)
        other = (baseline or {}).get(env_id)
        if other is not None and other[0] != name:
            ax.plot(other[1].t_g, other[1].mean_g, lw=1.5, ls="--", color="tab:gray",
                    label=f"'{other[0]}' mean ({text.seeds(len(other[1].runs))})")
        ax.set_title(f"{env_id}: '{name}' ({text.seeds(len(curve.runs))})", fontsize=10)
        ax.legend(fontsize=6, loc="lower right")
    fig.suptitle(f"{title}: evaluation return against timesteps, with the levels of the "
                 "paper's Table 1")
    return _save_figure(fig, out_dir, stem)


def plot_frame_skip(sets, out_dir: Path) -> list[Path]:
    """The paper's Figure 2 per set: evaluation and population mean return against weight
    updates, one line per frame skip."""
    plt = _pyplot()
    files = []
    for (env_id, seed), runs in sets.items():
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
        for run in runs:
            for ax, column in zip(axes, ("eval_return_mean", "return_mean"), strict=True):
                series = run.evaluations if column == "eval_return_mean" else run.population
                ax.plot(series.iterations_k, series.values_k, label=f"frame skip {run.frame_skip}")
        for ax, what in zip(axes, ("evaluation return", "population mean return"), strict=True):
            ax.set(xlabel="weight updates", ylabel="return", title=f"{env_id}: {what}")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"The paper's Figure 2 on this machine: frame skip at equal weight updates "
                     f"(seed {seed})")
        ref = paper.atari_for(env_id)
        assert ref is not None  # frame_skip_sets holds Atari runs only
        game = ref.game.lower().replace(" ", "-")
        files += _save_figure(fig, out_dir, f"figure2-{game}-seed-{seed}")
    return files


HUMANOID_FIGURE = "humanoid-time-to-score"  # the stem of `plot_humanoid`'s figure


def humanoid_points(job: HumanoidJob, what: str) -> tuple[list[list[tuple[float, float]]],
                                                             list[tuple[float, float]]]:
    """`plot_humanoid`'s data for one job: each seed's (level, `what`) points, `what` being
    "hours" or "core_hours", at the levels it reached; then the median over seeds' points, at
    the levels every seed reached."""
    seeds = [[(lv, getattr(h, what)) for lv, h in zip(HUMANOID_LEVELS, hr.reached, strict=True)
              if h is not None and getattr(h, what) is not None] for hr in job.runs]
    median = [(lv, getattr(m, what)) for i, lv in enumerate(HUMANOID_LEVELS)
              if (m := job.median(i)) is not None and getattr(m, what) is not None]
    return seeds, median


def plot_humanoid(jobs: list[HumanoidJob], out_dir: Path) -> list[Path]:
    """Humanoid's time to a score as a figure of its own: the wall-clock hours (left) and
    core-hours (right) to each run's first training evaluation at or above each of
    HUMANOID_LEVELS, one thin line per seed and a bold one for the median over a job's seeds,
    beside the paper's two times to 6,000. None without a Humanoid job."""
    if not jobs:
        return []
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), dpi=110)
    for ax, what in zip(axes, ("hours", "core_hours"), strict=True):
        for j, job in enumerate(jobs):
            seeds, median = humanoid_points(job, what)
            for pts in seeds:
                if pts:
                    ax.plot(*zip(*pts, strict=True), color=f"C{j}", alpha=0.35, lw=1,
                            marker="o", ms=3)
            ax.plot([], [], color=f"C{j}", alpha=0.35, lw=1, marker="o", ms=3,
                    label=f"'{job.name}': {text.seeds(len(job.runs))}"
                          + (", median bold" if median else ""))
            if median:
                ax.plot(*zip(*median, strict=True), color=f"C{j}", lw=2.5, marker="o")
        for t, marker in zip(paper.PAPER_HUMANOID, ("s", "D"), strict=True):
            ax.plot([paper.HUMANOID_SOLVED], [getattr(t, what)], ls="none", marker=marker,
                    color="tab:red", ms=7, label=f"paper: {t.quoted} on {t.cores:,} cores")
        ax.set(yscale="log", xlabel="score (first training evaluation at or above it)",
               ylabel="wall-clock hours" if what == "hours" else "core-hours",
               xticks=list(HUMANOID_LEVELS))
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{paper.HUMANOID_ID}: time to a score on this machine, against the paper's "
                 "section 4.3")
    return _save_figure(fig, out_dir, HUMANOID_FIGURE)
