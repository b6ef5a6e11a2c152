"""Multiprocessing backend: one process per core, each with its own environment.

The noise table and the parameter block (θ, obs mean, obs std) live in shared memory, created by
the master; workers map them. Per task only a tuple of indices and seeds goes out and a few
scalars come back, over one pipe per worker. The pipelining, timeouts and requeueing are the
shared `Scheduler`'s; this module is its transport: a task goes down a worker's pipe, answers
come back in order on it, and a death shows on the process sentinel. A worker that dies is
replaced and its tasks are run again; their results are the same, since a task is a pure
function of its seeds.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import signal
import sys
import time
import traceback
from multiprocessing.connection import Connection, wait
from typing import Any

from escli import numerics
from escli.backends.base import ONE_THREAD, Backend, ParamBlock, RolloutConfig, RolloutWorker
from escli.backends.scheduler import Answer, Loss, Scheduler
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
    conn.send(("ready", numerics.host()))  # the kernels this worker computes with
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
    saved = {k: os.environ.get(k) for k in ONE_THREAD}
    os.environ.update(ONE_THREAD)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _main_left_out():
    """Spawn's preparation is not told where the user's `__main__` is while a worker starts.

    A worker needs nothing of it (its entry point and config are `escli`'s), but spawn would
    run the main script again in every worker, so a script that trains without an
    `if __name__ == "__main__":` guard would start training in each of them. With its path and
    spec hidden, the script runs once, like a Ray worker, which never imports it either."""
    main = sys.modules.get("__main__")
    saved = {k: getattr(main, k) for k in ("__file__", "__spec__") if hasattr(main, k)}
    try:
        if "__file__" in saved:
            delattr(main, "__file__")
        if "__spec__" in saved:
            main.__spec__ = None
        yield
    finally:
        for key, value in saved.items():
            setattr(main, key, value)


class _Proc:
    """A worker process and its pipe."""

    def __init__(self, ctx, args: tuple):
        self.conn: Connection
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(*args, child), daemon=True)
        with _one_blas_thread(), _main_left_out():
            self.process.start()
        child.close()

    def await_ready(self) -> None:
        try:
            kind, payload = self.conn.recv()
        except EOFError:
            raise WorkerError(f"a rollout worker exited while starting (exit code "
                              f"{self.process.exitcode})") from None
        if kind != "ready":
            raise WorkerError(f"a rollout worker failed to start: {payload}")
        self.host = payload


class _Pipes:
    """The scheduler's transport over worker processes: pipes out and back, sentinels."""

    def __init__(self, ctx, args: tuple, workers: int):
        self._ctx, self._args = ctx, args
        self.procs: list[_Proc] = []
        try:
            for _ in range(workers):
                self.procs.append(_Proc(ctx, args))
            for p in self.procs:
                p.await_ready()
        except BaseException:
            self.close()
            raise

    def submit(self, slot: int, task) -> None:
        with contextlib.suppress(OSError):  # broken pipe: the worker died; its sentinel says so
            self.procs[slot].conn.send(task)
        return None  # answers come back in order on the pipe

    def wait(self, timeout: float | None) -> list[Answer | Loss]:
        by_handle: dict[Any, int] = {p.conn: s for s, p in enumerate(self.procs)}  # conn, sentinel
        by_handle.update({p.process.sentinel: s for s, p in enumerate(self.procs)})
        events: list[Answer | Loss] = []
        for handle in wait(list(by_handle), timeout=timeout):
            slot = by_handle[handle]
            proc = self.procs[slot]
            if handle is proc.conn and proc.conn.poll():
                try:
                    kind, payload, busy = proc.conn.recv()
                except (EOFError, ConnectionResetError):
                    continue  # died mid-message: the sentinel reports it
                if kind == "error":
                    raise WorkerError(f"a rollout failed in a worker: "
                                      f"{payload.strip().splitlines()[-1]}")
                events.append(Answer(slot, None, payload, busy))
            elif handle is proc.process.sentinel and not proc.process.is_alive():
                events.append(Loss(slot, f"exit code {proc.process.exitcode}"))
        return events

    def replace(self, slot: int, kill: bool) -> None:
        dead = self.procs[slot]
        if kill:
            dead.process.kill()
            dead.process.join()
        dead.conn.close()
        fresh = _Proc(self._ctx, self._args)
        self.procs[slot] = fresh
        fresh.await_ready()

    def name(self, slot: int) -> str:
        return f"rollout worker {self.procs[slot].process.pid}"

    def close(self) -> None:
        for p in self.procs:
            with contextlib.suppress(OSError, ValueError):
                p.conn.send(None)
        for p in self.procs:
            p.process.join(timeout=5)
            if p.process.is_alive():
                p.process.kill()
                p.process.join()
        self.procs = []


class LocalBackend(Backend):
    """`task_timeout` (s, 0 = none): a task running longer means its worker hangs, and it is
    killed. `task_retries`: how many times one task may lose its worker before the run stops."""

    def __init__(self, cfg: RolloutConfig, workers: int, dim: int, obs_dim: int,
                 task_timeout: float = 0.0, task_retries: int = 2, batch: int = 0):
        self.workers = workers
        self.noise = cfg.noise_table(shared=True)
        self.params = ParamBlock.create_shared(dim, obs_dim)
        assert self.params.shm is not None  # create_shared made one
        self._pipes = None
        try:
            self._pipes = _Pipes(mp.get_context("spawn"),
                                 (cfg, self.noise.handle, self.params.shm.name, (dim, obs_dim)),
                                 workers)
        except BaseException:
            self.close()
            raise
        self.scheduler = Scheduler(self._pipes, workers, task_timeout, task_retries, batch)

    def hosts(self) -> list[dict]:
        assert self._pipes is not None
        return numerics.distinct(getattr(p, "host", None) for p in self._pipes.procs)

    def close(self) -> None:
        if self._pipes is not None:
            self._pipes.close()
        self.params.release(unlink=True)
        self.noise.close()
