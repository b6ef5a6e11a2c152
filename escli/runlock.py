"""One writer per run directory: `es train` and `es resume` hold `RUN_DIR/.lock` while they run.

The lock is an advisory `flock` on that file, held through one open file descriptor for as long
as the process lives. The kernel drops it when the process ends, however it ends (exit, a
signal, `kill -9`, the OOM killer), so a lock is never left behind by a dead process on the
machine that held it. The file also names its holder (pid, host, start time, command), which
a refused writer prints. A clean release removes the file; a file that is still there with a
free lock was left by a process that died, and is taken over with a warning.

Readers (`es evaluate`, `es report`) never take the lock: every file a writer replaces is
replaced atomically (`rundir.atomic_write`) and `progress.csv` rows are appended whole, so a
reader sees the old file or the new one.

Shared filesystems: on NFS, Linux turns `flock` into NFS byte-range locks, which are enforced
across machines when the server supports locking (NFSv4, or v3 with lockd); a lock held by a
machine that crashed lasts until the server's lease expires (90 s by default on NFSv4). On a
filesystem without locks (some FUSE mounts), taking the lock fails with ENOLCK or EOPNOTSUPP:
`es` warns and continues without one, and nothing stops two machines writing one run there.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from escli import rundir
from escli.errors import UsageError

_UNSUPPORTED = (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL)
_TRIES = 10  # attempts 50 ms apart before a held lock counts as another writer's


def _describe(holder: dict) -> str:
    since = holder.get("since")
    when = time.strftime("%Y-%m-%d %H:%M:%S %Z", time.localtime(since)) if since else "?"
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, since {when}"
            + (f" ({holder['command']})" if holder.get("command") else ""))


def _read_holder(fd: int) -> dict | None:
    """The holder a lock file names, or None for a free (empty or unreadable) one."""
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 4096).decode("utf-8", "replace").strip()
    if not text:
        return None
    try:
        holder = json.loads(text)
    except json.JSONDecodeError:
        return {"pid": "?", "host": "?", "command": "an unreadable lock file"}
    return holder if isinstance(holder, dict) else None


def _refusal(run_dir: Path, holder: dict | None) -> UsageError:
    who = _describe(holder) if holder else "another process"
    return UsageError(f"{run_dir}: another es process is writing this run ({who}); wait for it "
                      "to finish, or stop it first")


def _try_lock(fd: int, run_dir: Path, warn: Callable[[str], None]) -> bool:
    """flock(fd) without waiting: True if held, False if the filesystem has no locks; a
    `UsageError` naming the holder if another process holds it."""
    for _ in range(_TRIES):
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            time.sleep(0.05)  # a reader's probe (`holder`) lasts microseconds; a writer stays
        except OSError as e:
            if e.errno not in _UNSUPPORTED:
                raise
            warn(f"{run_dir}: this filesystem does not support file locks ({e.strerror}); "
                 "continuing without one, so make sure no other es process writes this run")
            return False
    raise _refusal(run_dir, _read_holder(fd))


def holder(run_dir: Path) -> dict | None:
    """The live process writing `run_dir` (pid, host, since, command), or None if none is:
    the lock is tried, never held, so this is how `es status` knows a run is running."""
    try:
        fd = os.open(rundir.lock_file(run_dir), os.O_RDONLY)
    except (FileNotFoundError, NotADirectoryError):
        return None  # no writer, or one that has just finished
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return _read_holder(fd) or {}
    except OSError:
        return None  # no locks on this filesystem: nothing to tell
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def check_unlocked(run_dir: Path) -> None:
    """Refuse (`UsageError`, naming the holder) if a live process holds `run_dir`'s lock."""
    held = holder(run_dir)
    if held is not None:
        raise _refusal(run_dir, held or None)


def _open_locked(run_dir: Path, path: Path, warn: Callable[[str], None]) -> tuple[int, bool]:
    """An fd of `path` whose lock this process holds (or, without locking support, just an
    fd). A releasing writer unlinks the file, so a lock won on a file that is no longer at
    `path` is dropped and taken again on the file that is."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise UsageError(f"{path}: cannot create the run's lock file "
                             f"({e.strerror or e})") from None
        try:
            locked = _try_lock(fd, run_dir, warn)
            if not locked or os.fstat(fd).st_ino == os.stat(path).st_ino:
                return fd, locked
        except FileNotFoundError:
            pass  # unlinked by the writer that just released it: try again
        except BaseException:
            os.close(fd)
            raise
        os.close(fd)


@contextlib.contextmanager
def holding(run_dir: Path, warn: Callable[[str], None]) -> Iterator[None]:
    """Hold `run_dir`'s lock for the block (the directory must exist). A second writer gets a
    `UsageError` (exit 2) before anything is touched; a lock left by a dead process is taken
    over with a warning. On the way out the lock file is removed, then the lock released."""
    run_dir = Path(run_dir)
    path = rundir.lock_file(run_dir)
    fd, locked = _open_locked(run_dir, path, warn)
    try:
        stale = _read_holder(fd)
        if stale is not None:
            warn(f"{run_dir}: took over the lock of a writer that is gone ({_describe(stale)}); "
                 "es resume continues from its newest checkpoint")
        me = {"pid": os.getpid(), "host": socket.gethostname(), "since": round(time.time(), 3),
              "command": " ".join(["es", *sys.argv[1:]])[:500]}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode(), 0)
        os.fsync(fd)
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)  # should the unlink fail, a free lock still names nobody
                path.unlink()  # while still held: the next writer opens a new file
    finally:
        os.close(fd)  # releases the lock
