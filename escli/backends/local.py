"""Multiprocessing backend: one process per core, each with its own environment.

The noise table and the parameter block (θ, obs mean, obs std) live in shared memory, created by
the master; workers map them. Per task only a tuple of indices and seeds goes out and a few
scalars come back, over one pipe per worker. Each worker holds at most `PIPELINE` tasks
(`pipeline_depth`), so it never waits for the master between episodes. Because the master knows
which tasks each worker holds, a worker that dies is replaced and its tasks are run again; their
results are the same, since a task is a pure function of its seeds.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import time
import traceback
from collections import deque
from multiprocessing.connection import wait

from escli.backends.base import (
    ONE_BLAS_THREAD,
    Backend,
    ParamBlock,
    RolloutConfig,
    RolloutWorker,
    pipeline_depth,
    requeue_lost,
)
from escli.errors import WorkerError
from escli.noise import NoiseTable


def _worker_main(cfg: RolloutConfig, noise_handle, params_name: str, dims, conn) -> None:
    """Entry point of a worker process: build, then answer tasks until told to stop."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the master's to handle
    try:
        noise = NoiseTable.attach(noise_handle, cfg.noise_size)
        params = ParamBlock.attach(params_name, *dims)
        worker = RolloutWorker(cfg, noise, params)
    except Exception as e:  # reported once by the master, which then stops
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", os.getpid()))
    try:
        while (task := conn.recv()) is not None:
            try:
                t0 = time.perf_counter()
                result = ("ok", worker.run(task), time.perf_counter() - t0)
            except Exception:
                result = ("error", traceback.format_exc(limit=3), 0.0)
            conn.send(result)
            if result[0] == "error":
                return
    except (EOFError, BrokenPipeError, ConnectionResetError):
        pass  # the master is gone: nothing left to do
    finally:
        worker.close()


@contextlib.contextmanager
def _one_blas_thread():
    """Spawned children inherit the environment: make their BLAS single-threaded."""
    saved = {k: os.environ.get(k) for k in ONE_BLAS_THREAD}
    os.environ.update(ONE_BLAS_THREAD)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Proc:
    """A worker process, its pipe, the (task index, task) pairs it holds, and since when it
    has been working on the first of them."""

    def __init__(self, ctx, args: tuple):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(*args, child), daemon=True)
        with _one_blas_thread():
            self.process.start()
        child.close()
        self.held: deque[tuple[int, tuple]] = deque()
        self.since = time.monotonic()


class LocalBackend(Backend):
    """`task_timeout` (s, 0 = none): a task running longer means its worker hangs, and it is
    killed. `task_retries`: how many times one task may lose its worker before the run stops
    (a task that kills every worker it meets is a deterministic crash, not bad luck)."""

    def __init__(self, cfg: RolloutConfig, workers: int, dim: int, obs_dim: int,
                 task_timeout: float = 0.0, task_retries: int = 2):
        self.workers, self.task_timeout, self.task_retries = workers, task_timeout, task_retries
        self.noise = cfg.noise_table(shared=True)
        self.params = ParamBlock.create_shared(dim, obs_dim)
        self._ctx = mp.get_context("spawn")
        self._args = (cfg, self.noise.handle, self.params.shm.name, (dim, obs_dim))
        self.restarts = 0
        self.busy_s = 0.0
        self.notices: list[str] = []
        self._procs: list[_Proc] = []
        try:
            self._procs = [_Proc(self._ctx, self._args) for _ in range(workers)]
            for p in self._procs:
                self._await_ready(p)
        except BaseException:
            self.close()
            raise

    def _await_ready(self, proc: _Proc) -> None:
        try:
            kind, payload = proc.conn.recv()
        except EOFError:
            raise WorkerError(f"a rollout worker exited while starting (exit code "
                              f"{proc.process.exitcode})") from None
        if kind != "ready":
            raise WorkerError(f"a rollout worker failed to start: {payload}")

    def _execute(self, tasks: list[tuple]) -> list[tuple]:
        results: list[tuple | None] = [None] * len(tasks)
        todo, failures = deque(enumerate(tasks)), [0] * len(tasks)
        remaining = len(tasks)
        while remaining:
            self._hand_out(todo)
            by_handle = {p.conn: p for p in self._procs}
            by_handle.update({p.process.sentinel: p for p in self._procs})
            for handle in wait(list(by_handle), timeout=self._wait_timeout()):
                proc = by_handle[handle]
                if proc not in self._procs:
                    continue  # replaced a moment ago
                if handle is proc.conn and proc.conn.poll():
                    remaining -= self._receive(proc, results)
                elif not proc.process.is_alive():
                    self._replace(proc, todo, failures, f"exit code {proc.process.exitcode}")
            for proc in self._hung():
                proc.process.kill()
                proc.process.join()
                self._replace(proc, todo, failures, f"no answer for {self.task_timeout:g} s")
        return results

    def _wait_timeout(self) -> float | None:
        if not self.task_timeout:
            return None
        busy = [p.since for p in self._procs if p.held]
        return max(0.0, min(busy) + self.task_timeout - time.monotonic()) if busy else None

    def _hung(self) -> list[_Proc]:
        if not self.task_timeout:
            return []
        now = time.monotonic()
        return [p for p in self._procs if p.held and now - p.since > self.task_timeout]

    def _hand_out(self, todo: deque) -> None:
        depth = pipeline_depth(len(todo), len(self._procs))
        for proc in self._procs:
            while todo and len(proc.held) < depth:
                if not proc.held:
                    proc.since = time.monotonic()
                item = todo.popleft()
                proc.held.append(item)  # before sending: if the worker is dead, it is re-queued
                try:
                    proc.conn.send(item[1])
                except OSError:  # broken pipe: the worker died; its sentinel reports it
                    break

    def _receive(self, proc: _Proc, results: list) -> int:
        try:
            kind, payload, busy = proc.conn.recv()
        except (EOFError, ConnectionResetError):
            return 0  # died mid-message: the sentinel reports it
        if kind == "error":
            raise WorkerError(f"a rollout failed in a worker: {payload.strip().splitlines()[-1]}")
        index, _ = proc.held.popleft()
        results[index] = payload
        self.busy_s += busy
        proc.since = time.monotonic()
        return 1

    def _replace(self, dead: _Proc, todo: deque, failures: list[int], why: str) -> None:
        """Start a new worker in place of a dead one and queue its tasks again, first."""
        self.restarts += 1
        requeue_lost(list(dead.held), todo, failures, self.task_retries, "a rollout worker", why)
        self.notices.append(f"rollout worker {dead.process.pid} lost ({why}); restarted it and "
                            f"re-ran its {len(dead.held)} tasks")
        dead.conn.close()
        fresh = _Proc(self._ctx, self._args)
        self._procs[self._procs.index(dead)] = fresh
        self._await_ready(fresh)

    def close(self) -> None:
        for p in self._procs:
            with contextlib.suppress(OSError, ValueError):
                p.conn.send(None)
        for p in self._procs:
            p.process.join(timeout=5)
            if p.process.is_alive():
                p.process.kill()
                p.process.join()
        self._procs = []
        self.params.release(unlink=True)
        self.noise.close()
