"""The `es` command: options declared here, work delegated to one library call each.

`EsError` is caught here and nowhere else: one red line on stderr and its exit status
(2 for spec and usage errors). Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.text import Text

from escli import numerics
from escli._version import __version__
from escli.errors import EsError, NumericsMismatch, UsageError
from escli.words import plural

app = typer.Typer(
    name="es",
    help="Evolution Strategies (Salimans et al. 2017): train, evaluate and resume policies "
    "from TOML job specs.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
_err = Console(stderr=True)


def _print_whole(table) -> None:
    """Print a rich table at its natural width where the terminal (or a pipe's 80 columns) is
    narrower, so no cell is cut to "…" in a log or a file."""
    console = Console()
    wide = console.options.update_width(100_000)  # measured without the console's own limit
    console.width = max(console.width, console.measure(table, options=wide).maximum)
    console.print(table)


def _handled(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            if (problem := numerics.check_requested()) is not None:
                raise UsageError(problem)
            return fn(*args, **kwargs)
        except NumericsMismatch:  # a native job: the same command again, in a native interpreter
            sys.stdout.flush()
            sys.stderr.flush()
            os.execve(sys.executable, [sys.executable, "-m", "escli", *sys.argv[1:]],
                      numerics.native_environ())
        except EsError as e:
            _err.print(Text(f"error: {e}", style="red"), soft_wrap=True)
            raise typer.Exit(e.exit_code) from None

    return wrapper


def _reporter(quiet: bool):
    from escli.progress import LiveReporter, PlainReporter

    return PlainReporter() if quiet else LiveReporter()


def parse_seeds(text: str) -> list[int]:
    """`0-5` → [0, …, 5]; `0,2,7` → [0, 2, 7]; both may be mixed: `0-2,9`."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, sep, hi = part.strip().partition("-")
            if sep and int(lo) > int(hi):
                raise ValueError(part)
            seeds += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    except ValueError:
        raise UsageError(f"--seeds {text!r}: expected e.g. 0-5 or 0,2,7") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds {text!r}: expected distinct seeds >= 0, e.g. 0-5 or 0,2,7")
    return seeds


@app.command()
@_handled
def train(
    job: Annotated[Path, typer.Argument(
        help="A job file, or a packaged job's name (`es jobs` lists them): hopper, "
        "beyond/humanoid, atari/pong.")],
    seed: Annotated[int | None, typer.Option(help="Run seed (overrides the spec's `seed`).")] = None,
    seeds: Annotated[str | None, typer.Option(
        help="Several seeds, run one after another, each into its own seed-<N> directory: "
        "0-5 or 0,2,7.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Rollout worker processes (overrides `workers.count`; default: all cores).")] = None,
    timesteps: Annotated[int | None, typer.Option(
        help="Timestep budget (overrides `budget.timesteps`).")] = None,
    out: Annotated[Path, typer.Option(
        help="Runs root; the run goes to OUT/<name>/seed-<seed>/.")] = Path("runs"),
    backend: Annotated[str | None, typer.Option(
        help="Rollout backend: local, serial or ray (overrides `workers.backend`).")] = None,
    address: Annotated[str | None, typer.Option(
        help="Ray only: cluster to join (auto, ray://host:port, host:port); default: start "
        "a local instance.")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override any spec key, e.g. --set es.sigma=0.05 (repeatable).")] = None,
    tensorboard: Annotated[bool, typer.Option(
        "--tensorboard", help="Also write TensorBoard event files into RUN_DIR/tensorboard/ "
        "(sets `log.tensorboard`; needs the tensorboard extra).")] = False,
    quiet: Annotated[bool, typer.Option(
        "--quiet", help="One plain line per iteration instead of the live display.")] = False,
) -> None:
    """Train a policy from a job spec into a new run directory."""
    from escli import api

    api.train(job, seed=seed, seeds=parse_seeds(seeds) if seeds is not None else None, out=out,
              workers=workers, timesteps=timesteps, backend=backend, address=address,
              overrides=set_ or [], tensorboard=tensorboard, reporter=lambda: _reporter(quiet))


@app.command()
@_handled
def resume(
    run_dir: Annotated[Path, typer.Argument(help="A run directory written by `es train`.")],
    timesteps: Annotated[int | None, typer.Option(
        help="New total timestep budget (overrides the run's `budget.timesteps`).")] = None,
    iterations: Annotated[int | None, typer.Option(
        help="New total iteration budget (overrides the run's `budget.iterations`).")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Rollout worker processes (default: the run's `workers.count`).")] = None,
    backend: Annotated[str | None, typer.Option(
        help="Continue on another backend: local, serial or ray (θ is the same on each).")] = None,
    address: Annotated[str | None, typer.Option(
        help="Ray only: cluster to join; default: start a local instance.")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a spec key, e.g. --set workers.task_timeout=60 (repeatable). "
        "Keys that shape θ need --accept-changes.")] = None,
    accept_changes: Annotated[bool, typer.Option(
        "--accept-changes", help="Continue although job.toml or --set changes keys that shape θ "
        "(the change is recorded in history.jsonl and the report marks the run).")] = False,
    tensorboard: Annotated[bool, typer.Option(
        "--tensorboard", help="Write TensorBoard event files from now on (sets "
        "`log.tensorboard`; the events are rebuilt from progress.csv).")] = False,
    quiet: Annotated[bool, typer.Option(
        "--quiet", help="One plain line per iteration instead of the live display.")] = False,
) -> None:
    """Continue a run from its newest valid checkpoint, appending to its progress.csv."""
    from escli import api

    api.resume(run_dir, timesteps=timesteps, iterations=iterations, workers=workers,
               backend=backend, address=address, overrides=set_ or [],
               accept_changes=accept_changes, tensorboard=tensorboard,
               reporter=lambda: _reporter(quiet))


@app.command()
@_handled
def evaluate(
    checkpoint: Annotated[Path, typer.Option(
        help="A checkpoint file, or a run directory (its newest checkpoint).")],
    episodes: Annotated[int, typer.Option(min=1, help="Episodes to run.")] = 10,
    seed: Annotated[int, typer.Option(help="Seed for the episodes' resets.")] = 0,
    json_: Annotated[bool, typer.Option(
        "--json", help="Print one JSON object instead of a summary line.")] = False,
    save: Annotated[bool, typer.Option(
        "--save", help="Write (or replace) evaluation.json, the run's record that `es report` "
        "reads, in the checkpoint's run directory. Without it the record is written only when "
        "the run has none, or replaced by an evaluation of the record's own protocol (the same "
        "--episodes and --seed).")] = False,
    video: Annotated[Path | None, typer.Option(
        help="Also render the episodes into this .mp4 or .gif file (same episodes, same "
        "returns).")] = None,
    video_size: Annotated[str | None, typer.Option(
        metavar="WxH", help="Video frame size (default: 480x360 for MuJoCo, the native "
        "160x210 for Atari).")] = None,
    fps: Annotated[float | None, typer.Option(
        help="Video frame rate (default: the env's render_fps for MuJoCo, 60/frame_skip for "
        "Atari).")] = None,
    max_steps: Annotated[int | None, typer.Option(
        min=1, help="Record at most N steps of each episode (default: all; 500 for a .gif); "
        "the episodes still run to their end.")] = None,
) -> None:
    """Evaluate a checkpoint's θ: full episodes, no noise, the same rollout code as training."""
    from escli import api

    def said(line: str) -> None:
        _err.print(Text(line, style="yellow" if line.startswith("warning") else ""),
                   soft_wrap=True)

    result = api.evaluate(checkpoint, episodes=episodes, seed=seed, save=save, video=video,
                          video_size=video_size, fps=fps, max_steps=max_steps, said=said)
    d = result.as_dict()
    if json_:
        typer.echo(json.dumps(d))
    else:
        typer.echo(f"{d['checkpoint']} (iteration {d['iteration']}): {d['episodes']} episode"
                   f"{'s' * (d['episodes'] != 1)}, "
                   f"return {d['return_mean']:.2f} ± {d['return_std']:.2f} "
                   f"(min {d['return_min']:.2f}, max {d['return_max']:.2f}), "
                   f"mean length {sum(d['lengths']) / len(d['lengths']):.1f} steps")


@app.command()
@_handled
def report(
    results_dir: Annotated[Path, typer.Argument(
        help="Directory searched for runs (job.toml + progress.csv).")] = Path("runs"),
    out: Annotated[Path | None, typer.Option(
        help="Where to write the report (default: RESULTS_DIR/report).")] = None,
    videos: Annotated[bool, typer.Option(
        "--videos", help="Also render a short GIF (300 steps of one episode) of each "
        "Table 1 / Table 2 group's checkpoints/best.npz (seed 0, else the lowest seed) into "
        "figures/, shown beside its curve in index.md.")] = False,
    complete: Annotated[bool, typer.Option(
        "--complete", help="Only the runs that have used their whole timestep budget (runs "
        "still going would cut the seeds' mean curve short).")] = False,
    exclude: Annotated[list[str] | None, typer.Option(
        help="Leave out the runs below folders matching this glob, relative to RESULTS_DIR "
        "(repeatable), e.g. --exclude ablations.")] = None,
) -> None:
    """Tables 1 and 2 of the paper from your runs, with learning curves (markdown, CSV, PNG, SVG)."""
    import sys

    from rich.table import Table as RichTable

    from escli import api

    result = api.report(results_dir, out=out, command="es " + " ".join(sys.argv[1:]),
                        videos=videos, complete=complete, exclude=exclude or [])
    for table in result.tables:
        if not table.rows:
            continue
        rich_table = RichTable(*table.columns, title=table.title, caption=" ".join(table.notes))
        for row in table.rows:
            rich_table.add_row(*row)
        _print_whole(rich_table)
    for w in result.warnings:
        _err.print(Text(f"warning: {w}", style="yellow"), soft_wrap=True)
    typer.echo(f"wrote {plural(len(result.files), 'file')}; start at {result.files[-1]}")


@app.command()
@_handled
def sweep(
    job: Annotated[Path, typer.Argument(
        help="A job file, or a packaged job's name, e.g. pong.")],
    grid: Annotated[list[str], typer.Option(
        help="A spec key and its values, e.g. --grid es.learning_rate=0.003,0.01 (repeatable; "
        "every combination is trained).")],
    seeds: Annotated[str, typer.Option(
        help="Seeds of every setting: 100-102 or 100,105 (tuning seeds: 100 and up).")] = "100",
    timesteps: Annotated[int | None, typer.Option(
        help="Timestep budget of every run (overrides `budget.timesteps`).")] = None,
    out: Annotated[Path, typer.Option(
        help="Where the runs and the table (sweep.md, sweep.csv) go.")] = Path("sweeps"),
    target: Annotated[float | None, typer.Option(
        help="Also report the timesteps to this evaluation return.")] = None,
    workers: Annotated[int | None, typer.Option(
        help="Rollout worker processes (overrides `workers.count`).")] = None,
    set_: Annotated[list[str] | None, typer.Option(
        "--set", help="Override a spec key in every run, e.g. --set eval.every=5.")] = None,
    quiet: Annotated[bool, typer.Option(
        "--quiet", help="One plain line per iteration instead of the live display.")] = False,
) -> None:
    """Train every combination of a grid × seeds (again: continues what is unfinished), then a
    table of each setting's final evaluation over seeds."""
    from escli.envs import resolve_module
    from escli.jobs import resolve
    from escli.spec import load_spec
    from escli.sweep import run_sweep

    budget = [f"budget.timesteps={timesteps}"] if timesteps is not None else []
    job = resolve(job)
    spec = resolve_module(load_spec(job, [*(set_ or []), *budget]), job)
    run_sweep(spec, grid, parse_seeds(seeds), out, lambda: _reporter(quiet), target=target,
              workers=workers, warn=lambda m: _err.print(Text(f"warning: {m}", style="yellow")))
    typer.echo((out / "sweep.md").read_text(encoding="utf-8"))


@app.command()
@_handled
def status(
    results_dir: Annotated[Path, typer.Argument(
        help="Directory searched for runs (job.toml + progress.csv).")] = Path("runs"),
    json_: Annotated[bool, typer.Option(
        "--json", help="Print one JSON list (one object per run) instead of the table.")] = False,
    exclude: Annotated[list[str] | None, typer.Option(
        help="Leave out the runs below folders matching this glob (repeatable).")] = None,
) -> None:
    """Every run below a directory: running (its writer is alive), stopped or finished, how far."""
    from rich.table import Table as RichTable

    from escli.status import bar, count, duration, statuses

    runs = statuses(results_dir, warn=lambda m: _err.print(Text(f"warning: {m}", style="yellow")),
                    exclude=exclude or [])
    if json_:
        typer.echo(json.dumps([r.as_dict() for r in runs]))
        return
    table = RichTable(title=f"{plural(len(runs), 'run')} below {results_dir}")
    for column in ("run", "job", "env", "seed", "state", "progress", "timesteps", "last eval",
                   "best eval", "steps/s", "last write", "ETA", "made on", "a retrain here"):
        table.add_column(column, no_wrap=True)
    colour = {"running": "green", "stopped": "yellow", "finished": "blue"}
    for r in runs:
        done = f"{count(r.timesteps)} / {count(r.budget_timesteps)}" if r.budget_timesteps else (
            f"{count(r.timesteps)} (it. {r.iteration} / {r.budget_iterations})"
            if r.budget_iterations else count(r.timesteps))
        table.add_row(str(Path(r.run_dir).relative_to(results_dir)), r.job, r.env_id,
                      str(r.seed), Text(r.state, style=colour[r.state]), bar(r.fraction), done,
                      "—" if r.last_eval is None else f"{r.last_eval:.1f}",
                      "—" if r.best_eval is None else f"{r.best_eval:.1f}",
                      "—" if r.steps_per_s is None else f"{r.steps_per_s:,.0f}",
                      f"{duration(r.seconds_since_write)} ago", duration(r.eta_seconds),
                      r.made_on, r.retrain_here)
    _print_whole(table)


jobs_app = typer.Typer(help="The job files that ship with es: list them, or print one to copy "
                       "and edit.", invoke_without_command=True, no_args_is_help=False)
app.add_typer(jobs_app, name="jobs")


@jobs_app.callback()
@_handled
def jobs(ctx: typer.Context) -> None:
    """List the packaged jobs: name, environment, policy, population, budget and what each is
    for. `es train NAME` trains one; `es jobs show NAME` prints its TOML."""
    if ctx.invoked_subcommand is not None:
        return
    from rich.table import Table as RichTable

    from escli import api

    entries = api.jobs()
    table = RichTable(title=f"{plural(len(entries), 'packaged job')} (es train NAME)")
    for column in ("name", "env", "policy", "pairs", "budget", "what it is for"):
        table.add_column(column, no_wrap=column != "what it is for")
    for e in entries:
        table.add_row(e.name, e.env, e.policy, str(e.population), e.budget, e.about)
    _print_whole(table)


@jobs_app.command("show")
@_handled
def jobs_show(
    name: Annotated[str, typer.Argument(help="A packaged job's name, e.g. hopper or "
                                        "beyond/humanoid.")],
) -> None:
    """Print a packaged job's TOML, header included: `es jobs show hopper > my.toml`, edit,
    then `es train my.toml`."""
    from escli import api

    typer.echo(api.job_text(name), nl=False)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"es {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Show the version and exit.")] = False,
) -> None:
    """Evolution Strategies as a scalable alternative to reinforcement learning."""


def main() -> None:
    app()


if __name__ == "__main__":
    main()
