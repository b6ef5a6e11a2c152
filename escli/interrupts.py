"""What keeps a run's files whole when it is stopped: SIGINT/SIGTERM turned into an exception
that waits for critical sections, and disk errors turned into one line (`CheckpointError` for a
checkpoint, `DiskError` for any other file of a run or a report)."""

from __future__ import annotations

import contextlib
import os
import signal
from pathlib import Path

from escli.errors import CheckpointError, DiskError


@contextlib.contextmanager
def disk_errors(directory: Path):
    """An `OSError` while a checkpoint is written as one line (`CheckpointError`, exit 1)."""
    try:
        yield
    except OSError as e:
        raise CheckpointError(f"{directory}: cannot write a checkpoint ({e.strerror or e}); the "
                              "previous checkpoints are intact and `es resume` uses them") from None


@contextlib.contextmanager
def write_errors(path: Path, what: str, then: str):
    """An `OSError` while `what` is written under `path` as one line (`DiskError`, exit 1)
    saying `then`: what was kept. The writers (`rundir.atomic_write`, `ProgressLog.append`)
    leave the old file whole, so nothing is half-written."""
    try:
        yield
    except OSError as e:
        raise DiskError(f"{path}: cannot write {what} ({e.strerror or e}); {then}") from None


class Signalled(BaseException):
    def __init__(self, signum: int):
        self.signum = signum


class StopSignals:
    """SIGINT and SIGTERM raise `Signalled` in the loop, except inside `critical()`, where they
    wait until the section ends. A second signal (SIGINT or SIGTERM) exits at once: every file
    is written atomically, so nothing already on disk is damaged."""

    def __init__(self):
        self.depth, self.pending, self.seen = 0, None, False
        self.previous = {}

    def __enter__(self) -> StopSignals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self.previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        if self.seen:
            os._exit(128 + signum)
        self.seen = True
        if self.depth:
            self.pending = signum
            return
        raise Signalled(signum)

    @contextlib.contextmanager
    def critical(self):
        self.depth += 1
        try:
            yield
        finally:
            self.depth -= 1
        if not self.depth and self.pending is not None:
            signum, self.pending = self.pending, None
            raise Signalled(signum)
