"""Ray backend: the same tasks on rollout actors spread over a cluster.

The paper's communication pattern: θ and the observation statistics go out once per call as
one `ray.put` (each node fetches the object once; actors on it read it zero-copy), a task is a
tuple of indices and seeds, a result is a few scalars. The noise table is built once per node:
every actor maps the node's cache file (`NoiseTable.cached`, created under a file lock by the
first actor there), so a 100-node cluster never ships the table.

The pipelining, timeouts and requeueing are the shared `Scheduler`'s; this module is its
transport: a task is an actor method call, its answer the call's object ref. An actor that dies
(its process killed, its node gone) is replaced, on whatever node has room, and its tasks run
again; a task is a pure function of its seeds, so θ does not change.
"""

from __future__ import annotations

import os
import time

from escli.backends.base import ONE_BLAS_THREAD, Backend, ParamBlock, RolloutConfig, RolloutWorker
from escli.backends.scheduler import Answer, Loss, Scheduler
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


class _Actors:
    """The scheduler's transport over Ray actors: method calls out, object refs back."""

    def __init__(self, ray, cfg: RolloutConfig, dims: tuple[int, int], workers: int):
        self.ray, self.cfg, self.dims = ray, cfg, dims
        self._remote = ray.remote(num_cpus=1, max_restarts=0)(_Actor)
        self.actors = [self._remote.remote(cfg, dims) for _ in range(workers)]
        self.version, self.params_ref = 0, None
        self._pending: dict = {}  # ref -> slot

    def start(self) -> None:
        try:
            self.ray.get([a.pid.remote() for a in self.actors])
        except self.ray.exceptions.RayError as e:
            raise WorkerError(f"a Ray rollout actor failed to start: {e}") from None

    def publish(self, params: tuple) -> None:
        """θ and the statistics as one object, fetched once per node."""
        self.version += 1
        self.params_ref = self.ray.put(params)
        self._pending = {}  # a call abandoned by an interrupt leaves nothing behind

    def submit(self, slot: int, task):
        ref = self.actors[slot].run.remote(self.version, self.params_ref, task)
        self._pending[ref] = slot
        return ref

    def wait(self, timeout: float | None) -> list[Answer | Loss]:
        done, _ = self.ray.wait(list(self._pending), num_returns=1, timeout=timeout)
        events: list[Answer | Loss] = []
        for ref in done:
            slot = self._pending.pop(ref)
            try:
                result, busy = self.ray.get(ref)
            except self.ray.exceptions.RayActorError as e:
                events.append(Loss(slot, type(e).__name__))
                continue
            except self.ray.exceptions.RayTaskError as e:
                raise WorkerError(f"a rollout failed in a Ray actor: "
                                  f"{str(e).strip().splitlines()[-1]}") from None
            events.append(Answer(slot, ref, result, busy))
        return events

    def replace(self, slot: int, kill: bool) -> None:
        """A new actor for `slot`, anywhere in the cluster; the old one's calls are dropped."""
        self.ray.kill(self.actors[slot])  # also when it died by itself: a no-op then
        self._pending = {r: s for r, s in self._pending.items() if s != slot}
        self.actors[slot] = self._remote.remote(self.cfg, self.dims)

    def name(self, slot: int) -> str:
        return f"Ray rollout actor {slot}"

    def close(self) -> None:
        for actor in self.actors:
            self.ray.kill(actor)
        self.actors, self._pending = [], {}


class RayBackend(Backend):
    def __init__(self, cfg: RolloutConfig, workers: int | None, dim: int, obs_dim: int,
                 address: str | None = None, dashboard: bool = False, task_timeout: float = 0.0,
                 task_retries: int = 2, batch: int = 0):
        self.ray = _import_ray()
        self._started = connect(address, dashboard, workers)
        self.workers = workers or int(self.ray.cluster_resources().get("CPU", 1))
        self.noise = cfg.noise_table(shared=False)  # the master's own copy, for the gradient
        self.params = ParamBlock(dim, obs_dim)
        self._actors = _Actors(self.ray, cfg, (dim, obs_dim), self.workers)
        try:
            self._actors.start()
        except WorkerError:
            self.close()
            raise
        self.scheduler = Scheduler(self._actors, self.workers, task_timeout, task_retries, batch,
                                   auto_batches=True)

    @property
    def actors(self) -> list:
        return self._actors.actors

    def _publish(self, theta_d, mean_o, std_o) -> None:
        self.params.write(theta_d, mean_o, std_o)
        self._actors.publish((self.params.theta_d.copy(), self.params.mean_o.copy(),
                              self.params.std_o.copy()))

    def close(self) -> None:
        if getattr(self, "_actors", None) is not None:
            self._actors.close()
        self.noise.close()
        if self._started:
            self.ray.shutdown()
