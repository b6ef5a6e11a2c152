"""Ray backend: the same tasks on rollout actors spread over a cluster.

The paper's communication pattern: θ and the observation statistics go out once per call as
one `ray.put` (each node fetches the object once; actors on it read it zero-copy), a task is a
tuple of indices and seeds, a result is a few scalars. The noise table is built once per node:
every actor maps the node's cache file (`NoiseTable.cached`, created under a file lock by the
first actor there), so a 100-node cluster never ships the table.

Each actor holds at most `PIPELINE` tasks (`pipeline_depth`), so a slow episode never holds back
others. An actor that dies (its process killed, its node gone) is replaced, on whatever node has
room, and its tasks run again; a task is a pure function of its seeds, so θ does not change.
"""

from __future__ import annotations

import os
import time
from collections import deque

from escli.backends.base import (
    ONE_BLAS_THREAD,
    Backend,
    ParamBlock,
    RolloutConfig,
    RolloutWorker,
    pipeline_depth,
    requeue_lost,
)
from escli.errors import UsageError, WorkerError


def _import_ray():
    try:
        import ray
    except ImportError:
        raise UsageError("workers.backend: 'ray' needs the ray extra: pip install 'escli[ray]'") from None
    return ray


def connect(address: str | None, dashboard: bool, cpus: int | None):
    """Join `address` ("auto", "ray://…", "host:port") or start a local instance on loopback.

    Returns whether this call started Ray (and so should shut it down)."""
    ray = _import_ray()
    if ray.is_initialized():
        return False
    env = {"env_vars": ONE_BLAS_THREAD}
    if address:
        ray.init(address=address, runtime_env=env, include_dashboard=dashboard,
                 log_to_driver=False)
    else:
        ray.init(num_cpus=cpus, include_dashboard=dashboard, runtime_env=env,
                 _node_ip_address="127.0.0.1", log_to_driver=False)
    return True


class _Actor:
    """One rollout worker: its own environment, the node's noise table, a local θ copy."""

    def __init__(self, cfg: RolloutConfig, dims: tuple[int, int]):
        from escli.noise import NoiseTable

        noise = NoiseTable.cached(cfg.noise_seed, cfg.noise_size)
        self.params = ParamBlock(*dims)
        self.worker = RolloutWorker(cfg, noise, self.params)
        self.version = -1

    def pid(self) -> int:
        return os.getpid()

    def run(self, version: int, params, task: tuple):
        if version != self.version:  # first task of a call: copy θ from the shared object
            self.params.write(*params)
            self.version = version
        t0 = time.perf_counter()
        return self.worker.run(task), time.perf_counter() - t0


class RayBackend(Backend):
    def __init__(self, cfg: RolloutConfig, workers: int | None, dim: int, obs_dim: int,
                 address: str | None = None, dashboard: bool = False, task_timeout: float = 0.0,
                 task_retries: int = 2):
        self.ray = _import_ray()
        self._started = connect(address, dashboard, workers)
        self.cfg, self.dims = cfg, (dim, obs_dim)
        self.task_timeout, self.task_retries = task_timeout, task_retries
        self.workers = workers or int(self.ray.cluster_resources().get("CPU", 1))
        self.noise = cfg.noise_table(shared=False)  # the master's own copy, for the gradient
        self.params = ParamBlock(dim, obs_dim)
        self.notices: list[str] = []
        self.busy_s, self.restarts, self._version = 0.0, 0, 0
        self._remote = self.ray.remote(num_cpus=1, max_restarts=0)(_Actor)
        self.actors = [self._spawn() for _ in range(self.workers)]
        try:
            self.ray.get([a.pid.remote() for a in self.actors])
        except self.ray.exceptions.RayError as e:
            self.close()
            raise WorkerError(f"a Ray rollout actor failed to start: {e}") from None

    def _spawn(self):
        return self._remote.remote(self.cfg, self.dims)

    def _publish(self, theta_d, mean_o, std_o) -> None:
        self.params.write(theta_d, mean_o, std_o)
        self._version += 1
        self._params_ref = self.ray.put((self.params.theta_d.copy(), self.params.mean_o.copy(),
                                         self.params.std_o.copy()))

    def _execute(self, tasks: list[tuple]) -> list[tuple]:
        results: list[tuple | None] = [None] * len(tasks)
        todo, failures = deque(enumerate(tasks)), [0] * len(tasks)
        held = {i: deque() for i in range(len(self.actors))}  # actor slot -> (index, task, ref)
        since = dict.fromkeys(held, time.monotonic())
        remaining = len(tasks)
        while remaining:
            self._hand_out(todo, held, since)
            owner = {ref: slot for slot, q in held.items() for _, _, ref in q}
            timeout = self._wait_timeout(held, since)
            done, _ = self.ray.wait(list(owner), num_returns=1, timeout=timeout)
            for ref in done:
                slot = owner[ref]
                remaining -= self._collect(slot, ref, held, since, results, todo, failures)
            for slot in self._hung(held, since):
                self.ray.kill(self.actors[slot])
                self._replace(slot, held, since, todo, failures, f"no answer for "
                              f"{self.task_timeout:g} s")
        return results

    def _hand_out(self, todo, held, since) -> None:
        depth = pipeline_depth(len(todo), len(held))
        for slot, q in held.items():
            while todo and len(q) < depth:
                if not q:
                    since[slot] = time.monotonic()
                index, task = todo.popleft()
                ref = self.actors[slot].run.remote(self._version, self._params_ref, task)
                q.append((index, task, ref))

    def _collect(self, slot, ref, held, since, results, todo, failures) -> int:
        q = held[slot]
        try:
            result, busy = self.ray.get(ref)
        except self.ray.exceptions.RayActorError as e:
            self._replace(slot, held, since, todo, failures, type(e).__name__)
            return 0
        except self.ray.exceptions.RayTaskError as e:
            raise WorkerError(f"a rollout failed in a Ray actor: {str(e).strip().splitlines()[-1]}") from None
        index = next(k for k, (_, _, r) in enumerate(q) if r == ref)
        results[q[index][0]] = result
        del q[index]
        since[slot] = time.monotonic()
        self.busy_s += busy
        return 1

    def _wait_timeout(self, held, since) -> float | None:
        busy = [since[s] for s, q in held.items() if q]
        if not self.task_timeout or not busy:
            return None
        return max(0.0, min(busy) + self.task_timeout - time.monotonic())

    def _hung(self, held, since) -> list[int]:
        if not self.task_timeout:
            return []
        now = time.monotonic()
        return [s for s, q in held.items() if q and now - since[s] > self.task_timeout]

    def _replace(self, slot, held, since, todo, failures, why: str) -> None:
        """A new actor for `slot` (anywhere in the cluster); its tasks run again, first."""
        self.restarts += 1
        lost = [(index, task) for index, task, _ in held[slot]]
        requeue_lost(lost, todo, failures, self.task_retries, "a Ray rollout actor", why)
        self.notices.append(f"Ray rollout actor {slot} lost ({why}); replaced it and re-ran its "
                            f"{len(lost)} tasks")
        held[slot].clear()
        self.actors[slot] = self._spawn()
        since[slot] = time.monotonic()

    def close(self) -> None:
        for actor in getattr(self, "actors", []):
            self.ray.kill(actor)
        self.actors = []
        self.noise.close()
        if self._started:
            self.ray.shutdown()
