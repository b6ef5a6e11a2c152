"""The report's figures: a curve per group, Table 1's grid, the paper's Figure 2. Each is
written as PNG and SVG, the same bytes for the same runs."""

from __future__ import annotations

import io
import re
from functools import cache
from pathlib import Path

from escli.reporting import paper, text
from escli.reporting.tables import Curve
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
