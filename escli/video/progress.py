"""The rendering progress bar on stderr (rich.progress); silent when stderr is not a terminal."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path


class ProgressBar:
    """Episodes done and frames written, on stderr (rich.progress); silent if disabled."""

    def __init__(self, progress, task) -> None:
        self._progress, self._task = progress, task

    def begin(self, episode: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=episode - 1)

    def advance(self, episodes: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=episodes)

    def frames(self, n: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, frames=n)


@contextlib.contextmanager
def progress_bar(path: Path, episodes: int, enabled: bool) -> Iterator[ProgressBar]:
    from rich.console import Console

    console = Console(stderr=True)
    if not (enabled and console.is_terminal):  # nothing to redraw in a log file
        yield ProgressBar(None, None)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("rendering {task.description}"), BarColumn(),
                        MofNCompleteColumn(), TextColumn("episodes, {task.fields[frames]} frames"),
                        TimeElapsedColumn(), console=console, transient=True)
    with progress:
        yield ProgressBar(progress, progress.add_task(str(path), total=episodes, frames=0))
