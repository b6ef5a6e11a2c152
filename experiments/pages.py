"""What the page generators experiments/ablations.py, humanoid.py, hopper.py (with
walker2d.py, its second queue), figure1.py and pong_tuning.py share: training and evaluating
their runs (a queue's variant and its -long continuation included), reading their progress and
figures, the lines and cells their sections have in common, writing a generated page, and
their `run|write` command line (`python -m experiments.NAME run|write`)."""

from __future__ import annotations

import json
import os
import shlex
import shutil
import sys
from contextlib import nullcontext
from pathlib import Path

import escli
from escli import rundir
from escli.numerics import cpu_model
from escli.runlog import ProgressLog, SilentReporter
from experiments.paths import DOCS, JOBS, ROOT

KEEP = {"checkpoint.keep": "1"}  # on every measured run: the final checkpoint is all `es evaluate` needs


def rows(run: Path) -> list[dict[str, str]]:
    """The run's progress.csv, one dict per iteration ([] before its first, or without one)."""
    path = rundir.progress_file(run)
    return ProgressLog(path).rows() if path.is_file() else []


def finished(run: Path, budget: int) -> bool:
    """Whether the run is done: trained for `budget` timesteps, or stopped short of them by
    its job's `budget.eval_return` (an evaluation at or above it), as `BudgetSpec.spent`, the
    loop's own test, decides."""
    from escli.spec import load_spec

    progress = rows(run)
    if not progress:
        return False
    evals = [float(r["eval_return_mean"]) for r in progress if r["eval_return_mean"]]
    limits = load_spec(rundir.job_file(run)).budget.model_copy(
        update={"timesteps": budget, "iterations": 0, "wall_seconds": 0.0})
    return limits.spent(int(progress[-1]["timesteps"]), 0, 0.0, limits.held(evals)) is not None


def advance(job: str, seed: int, out: Path, sets: dict[str, str], timesteps: int,
            workers: int | None = None) -> Path:
    """Train, resume or leave the run of `jobs/<job>.toml` with `seed` and the `--set` items
    `sets` below `out`, to `timesteps`: `es sweep`'s own run loop (escli.sweep.advance), so a
    page's runs are started, continued and skipped exactly as a sweep's."""
    from escli.spec import load_spec, override
    from escli.sweep import advance as sweep_advance
    from escli.sweep import spent

    items = [f"{k}={v}" for k, v in sets.items()] + [f"budget.timesteps={timesteps}"]
    spec = override(load_spec(JOBS / f"{job}.toml", items), {"seed": seed})
    run = rundir.run_dir_for(spec.name, seed, out)
    if not (rundir.is_run(run) and spent(run, spec)):  # what sweep_advance will do
        print(f"{shown(run)}: {'resume' if started(run) else 'train'}", flush=True)
    return sweep_advance(spec, out, lambda: nullcontext(SilentReporter(warnings=True)), workers)


def fork(run: Path, copy: Path) -> None:
    """Start `copy` as `run` so far (job.toml, progress, history, checkpoints; not its
    evaluation.json), unless `copy` is already a run: `es resume` then continues it exactly."""
    if started(copy):
        return
    tmp = copy.with_name(copy.name + ".forking")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(run, tmp, ignore=shutil.ignore_patterns(rundir.EVALUATION_FILE,
                                                            rundir.LOCK_FILE))
    tmp.rename(copy)


def run_variant(job: str, seed: int, out: Path, variant: str, sets: dict[str, str], budget: int,
                workers: int, longer: int | None = None) -> Path:
    """One variant of a tuning queue (experiments/humanoid.py's, hopper.py's): its run below
    `out`/<variant>, brought to `budget` and its final θ scored (`es evaluate --episodes 10`);
    with a `longer` budget, once that run has finished, a copy of it below `out`/<variant>-long
    (`fork`), continued to `longer` and scored in turn. Returns the variant's run."""
    run = advance(job, seed, out / variant, sets, budget, workers)
    evaluate_final(run, budget)
    if longer is not None and finished(run, budget):
        long_out = out / f"{variant}-long"
        fork(run, long_out / run.relative_to(out / variant))
        evaluate_final(advance(job, seed, long_out, sets, longer, workers), longer)
    return run


def long_commands(run: Path, long_run: Path, budget: int) -> list[str]:
    """The shell lines of a -long run: `run` copied to `long_run` (as `fork` does) and resumed
    to `budget`."""
    return [f"cp -r {shown(run)} {shown(long_run)}  # without evaluation.json",
            f"es resume {shown(long_run)} --timesteps {budget}"]


def evaluate_final(run: Path, budget: int, episodes: int = 10) -> None:
    """Score a finished run's final θ with `es evaluate --episodes N` (its evaluation.json),
    unless its evaluation.json already scores that θ (not one from before a resume)."""
    if finished(run, budget) and final_evaluation(run) is None:
        print(f"{shown(run)}: es evaluate --episodes {episodes}", flush=True)
        escli.evaluate(run, episodes=episodes)


def final_evaluation(run: Path) -> dict | None:
    """The run's evaluation.json if it scores the run's newest θ (not one from before a
    resume), else None."""
    path, progress = rundir.evaluation_file(run), rows(run)
    if not (path.is_file() and progress):
        return None
    record = json.loads(path.read_text(encoding="utf-8"))
    return record if record["iteration"] == int(progress[-1]["iteration"]) else None


def figures(run: Path, budget: int, levels) -> dict:
    """One run's figures so far, from its progress.csv and evaluation.json (if it scores the
    newest θ); None where there is nothing yet. Each of `levels` (evaluation returns) maps to
    the first evaluation at or above it: (timesteps, minutes of training), or None."""
    progress = rows(run)
    if not progress:
        return {"status": "started, no iteration yet" if started(run) else "not started"}
    last = progress[-1]
    timesteps, time_s = int(last["timesteps"]), float(last["time_s"])
    ev = [r for r in progress if r["eval_return_mean"]]
    returns = [float(r["eval_return_mean"]) for r in ev]
    lengths = [float(r["episode_len_mean"]) for r in progress[-5:] if r["episode_len_mean"]]
    evaluation = final_evaluation(run)
    out = {
        "status": "finished" if finished(run, budget) else f"at {timesteps:,} timesteps",
        "last": returns[-1] if ev else None, "best": max(returns, default=None),
        "evaluate": evaluation and evaluation["return_mean"],
        "train_len": sum(lengths) / len(lengths) if lengths else None,
        "eval_len": float(ev[-1]["eval_len_mean"]) if ev else None,
        "steps_per_s": timesteps / time_s if time_s else None, "wall_min": time_s / 60,
    }
    for level in levels:
        first = next((r for r, ret in zip(ev, returns, strict=True) if ret >= level), None)
        out[level] = first and (int(first["timesteps"]), float(first["time_s"]) / 60)
    return out


def marked(label: str, figures: dict) -> str:
    """A run's label in a table: `*` when it is unfinished (figures so far)."""
    return label if figures["status"] in ("finished", "not started") else f"{label}*"


def cell(value: float | None) -> str:
    return "—" if value is None else f"{value:,.0f}"


def reached(first: tuple[int, float] | None) -> str:
    """A `figures` level's cell: the first evaluation at or above it, or — (never, so far)."""
    return "—" if not first else f"{first[0] / 1e6:.2f} M, {first[1]:.0f} min"


def machine(workers: int) -> str:
    """The machine a queue runs on, as its section's header names it."""
    return f"{os.cpu_count()} cores ({cpu_model()}), {workers} rollout workers, one run at a time"


def job_summary(spec) -> str:
    """A job's settings in a line: environment, policy, strategy and evaluation."""
    p, es = spec.policy, spec.es
    head = f"{p.bins}-bin" if p.action == "bins" else p.action
    shift = f", reward shift {es.reward_shift:g}" if es.reward_shift else ""
    return (f"{spec.env.id}, MLP {'-'.join(map(str, p.hidden)) or 'linear'} {p.activation}, "
            f"{head} actions, {es.population} pairs, σ {es.sigma:g}, {es.optimizer} "
            f"{es.learning_rate:g}, L2 {es.l2_coeff:g}{shift}, episode cap {es.episode_cap}, "
            f"evaluation every {spec.eval.every} iterations, {spec.eval.episodes} episodes, no "
            "noise")


def train_command(job: str, seed: int, timesteps: int, out: Path, sets: dict[str, str],
                  workers: int = 2) -> str:
    """The `es train` command line of the run that `advance` trains with these arguments."""
    args = ["es", "train", f"jobs/{job}.toml", "--seed", str(seed), "--timesteps",
            str(timesteps), "--out", shown(out), "--workers", str(workers), "--quiet"]
    for key, value in sets.items():
        args += ["--set", f"{key}={value}"]
    return shlex.join(args)


def shown(path: Path) -> str:
    """`path` as a page shows it: relative to the repository when it is inside it."""
    path = Path(path).resolve()
    return str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)


def started(run: Path) -> bool:
    """Whether a run was started there (`es resume` continues it)."""
    return rundir.job_file(run).is_file()


def write_page(name: str, lines: list[str], tail: list[str] = ()) -> Path:
    """docs/<name>.md from `lines`, then `tail` (a later experiment's part, with its own
    reading)."""
    lines = [*lines, *tail]
    path = DOCS / f"{name}.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main(module: str, run_all, write) -> None:
    """`python -m <module> run|write`: `run_all()` (an `EsError` is one line and its exit
    status), or print what `write()` returns."""
    if sys.argv[1:] == ["run"]:
        try:
            run_all()
        except escli.EsError as e:  # SIGTERM or SIGINT included: the checkpoint is written
            print(f"error: {e}", file=sys.stderr)
            sys.exit(e.exit_code)
    elif sys.argv[1:] == ["write"]:
        print(write())
    else:
        sys.exit(f"usage: python -m {module} run|write")
