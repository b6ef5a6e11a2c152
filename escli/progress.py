"""What a user sees while training: a live rich display, or one plain line per iteration."""

from __future__ import annotations

from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.progress import (
    BarColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from escli.runlog import Counters, RunInfo, Summary
from escli.words import plural


def _fmt(value: Any, spec: str = ".1f") -> str:
    return "—" if value is None or value == "" else format(value, spec)


def _budget(info: RunInfo) -> tuple[str, float]:
    b = info.spec.budget
    if b.timesteps:
        return "timesteps", float(b.timesteps)
    if b.iterations:
        return "iteration", float(b.iterations)
    return "time_s", float(b.wall_seconds)


class _Base:
    def __init__(self, console: Console | None = None, err: Console | None = None):
        self.console = console or Console()
        self.err = err or Console(stderr=True)
        self.info: RunInfo | None = None

    def start(self, info: RunInfo) -> None:
        self.info = info
        what = f"resuming at iteration {info.resumed_at}" if info.resumed_at is not None else "new run"
        self.console.print(f"[bold]es train[/] {info.spec.name} · {info.spec.env.id} · "
                           f"{info.num_params} parameters · "
                           f"{plural(info.workers, 'worker')} · "
                           f"{info.stepping} · {info.numerics} numerics · {what}\n"
                           f"run directory: {info.run_dir}", highlight=False, soft_wrap=True)

    def warn(self, message: str) -> None:
        self.err.print(f"[yellow]warning:[/] {message}", highlight=False, soft_wrap=True)

    def finish(self, summary: Summary) -> None:
        c = summary.counters
        best = (f"{c.best_eval:.1f} (iteration {c.best_iteration})"
                if c.best_eval is not None else "none")
        last = (f"{c.last_eval:.1f} (iteration {c.last_eval_iteration})"
                if c.last_eval is not None else "none")
        d = summary.run_dir
        self.console.print(
            f"\n[bold green]done[/]: stopped by {summary.stopped_by} after {summary.iterations} "
            f"iterations, {c.timesteps:,} timesteps, {c.time_s:.0f} s\n"
            f"best evaluation {best}; last evaluation {last}\n"
            f"run directory: {d}\n"
            f"next: es evaluate --checkpoint {d}   ·   es resume {d} --timesteps N"
            f"   ·   es report", highlight=False, soft_wrap=True)  # commands stay whole

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None


class PlainReporter(_Base):
    """`--quiet`: one line per iteration, suitable for log files."""

    def iteration(self, row: dict[str, Any], counters: Counters) -> None:
        ev = row.get("eval_return_mean")
        self.console.print(
            f"iter {row['iteration']} steps {row['timesteps']} "
            f"return mean {_fmt(row['return_mean'])} max {_fmt(row['return_max'])} "
            f"eval {_fmt(ev)} len {_fmt(row['episode_len_mean'])} "
            f"steps/s {_fmt(row['steps_per_s'], '.0f')}", highlight=False, soft_wrap=True)


class LiveReporter(_Base):
    """A live panel: budget bar with ETA, population and evaluation returns, speed."""

    def __init__(self, console: Console | None = None, err: Console | None = None):
        super().__init__(console, err)
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(),
                            TextColumn("{task.percentage:>5.1f}%"), TimeElapsedColumn(),
                            TextColumn("ETA"), TimeRemainingColumn(), console=self.console)
        self.table = Table.grid(padding=(0, 2))
        self.live = Live(Group(self.bar, self.table), console=self.console,
                         refresh_per_second=4, transient=False)
        self.task: TaskID | None = None

    def start(self, info: RunInfo) -> None:
        super().start(info)
        key, total = _budget(info)
        self.key = key
        self.task = self.bar.add_task(key, total=total)
        self.live.start()

    def iteration(self, row: dict[str, Any], counters: Counters) -> None:
        c = counters
        assert self.task is not None  # start() came first
        total = self.bar.tasks[0].total
        assert total is not None  # _budget always gives one
        self.bar.update(self.task, completed=min(float(row[self.key]), total))
        t = Table.grid(padding=(0, 2))
        for _ in range(4):
            t.add_column()
        best = f"{c.best_eval:.1f} @ {c.best_iteration}" if c.best_eval is not None else "—"
        last = f"{c.last_eval:.1f} @ {c.last_eval_iteration}" if c.last_eval is not None else "—"
        t.add_row("iteration", str(row["iteration"]), "timesteps", f"{row['timesteps']:,}")
        t.add_row("return mean", _fmt(row["return_mean"]), "return max", _fmt(row["return_max"]))
        t.add_row("last eval", last, "best eval", best)
        t.add_row("episode len", _fmt(row["episode_len_mean"]), "steps/s",
                  _fmt(row["steps_per_s"], ",.0f"))
        self.live.update(Group(self.bar, t))

    def finish(self, summary: Summary) -> None:
        self.live.stop()
        super().finish(summary)

    def __exit__(self, *exc) -> None:
        self.live.stop()
