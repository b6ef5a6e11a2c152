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

from escli import numerics
from escli.backends.base import ONE_THREAD, Backend, ParamBlock, RolloutConfig, RolloutWorker
from escli.backends.scheduler import Answer, Loss, Scheduler, TaskBatch
from escli.errors import UsageError, WorkerError


def _import_ray():
    try:
        import ray
    except ImportError:
        raise UsageError("workers.backend: 'ray' needs the ray extra: pip install 'escli[ray]'") from None
    return ray


# Measured with Ray 2.61 (tests/test_ray.py::test_a_local_ray_instance_listens_beyond_loopback):
# even started with _node_ip_address="127.0.0.1", gcs_server, the raylet, the driver and every
# actor accept connections on all addresses, and the runtime-env agent on the machine's own;
# no Ray setting found binds them to the loopback. Ray has no authentication of its own.
EXPOSED = ("Ray's gcs_server, raylet and actors listen on every address of this machine, even "
           "for a local instance, and Ray has no authentication: anyone who can reach these "
           "ports can run code here. Use --backend ray on a private network only "
           "(docs/cluster.md); the default local backend opens no port")


def connect(address: str | None, dashboard: bool, cpus: int | None):
    """Join `address` ("auto", "ray://…", "host:port") or start a local instance on loopback.

    Returns whether this call started Ray (and so should shut it down)."""
    ray = _import_ray()
    if ray.is_initialized():
        return False
    env = {"env_vars": {**ONE_THREAD, **numerics.worker_env()}}  # set before an actor's Python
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

    def host(self) -> dict:
        from escli import numerics

        return numerics.host()

    def run(self, version: int, params, task: tuple):
        if version != self.version:  # first task of a call: copy θ from the shared object
            self.params.write(*params)
            self.version = version
        t0 = time.perf_counter()
        return self.worker.run(task), time.perf_counter() - t0


class _Actors:
    """The scheduler's transport over Ray actors: method calls out, object refs back.
    `spawn(slot)` starts the actor for a slot (a rollout actor, or a node's aggregator);
    `boxed`: pass θ's object ref inside a list, so the callee gets the ref, not the value
    (an aggregator hands the same object on to its node's actors)."""

    def __init__(self, ray, spawn, workers: int, label: str = "Ray rollout actor",
                 boxed: bool = False):
        self.ray, self._spawn, self.label, self.boxed = ray, spawn, label, boxed
        self.actors = [spawn(slot) for slot in range(workers)]
        self.version, self.params_ref = 0, None
        self._pending: dict = {}  # ref -> slot
        self.hosts: list[dict] = []  # each actor's `numerics.host()`, once started

    def start(self) -> None:
        try:
            self.hosts = self.ray.get([a.host.remote() for a in self.actors])
        except self.ray.exceptions.RayError as e:
            raise WorkerError(f"a {self.label} failed to start: {e}") from None

    def publish(self, params: tuple) -> None:
        """θ and the statistics as one object, fetched once per node."""
        self.adopt(self.version + 1, self.ray.put(params))

    def adopt(self, version: int, params_ref) -> None:
        """Use an object already published (by the master, for an aggregator's actors)."""
        self.version, self.params_ref = version, params_ref
        self._pending = {}  # a call abandoned by an interrupt leaves nothing behind

    def submit(self, slot: int, task):
        params = [self.params_ref] if self.boxed else self.params_ref
        ref = self.actors[slot].run.remote(self.version, params, task)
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
                cause = getattr(e, "cause", None)
                if isinstance(cause, (self.ray.exceptions.RayActorError,
                                      self.ray.exceptions.ActorUnschedulableError)):
                    # an aggregator whose node's actors are gone: its node left, not a bug
                    events.append(Loss(slot, type(cause).__name__))
                    continue
                raise WorkerError(f"a rollout failed in a {self.label}: "
                                  f"{str(e).strip().splitlines()[-1]}") from None
            events.append(Answer(slot, ref, result, busy))
        return events

    def replace(self, slot: int, kill: bool) -> None:
        """A new actor for `slot`, anywhere in the cluster; the old one's calls are dropped."""
        self.ray.kill(self.actors[slot])  # also when it died by itself: a no-op then
        self._pending = {r: s for r, s in self._pending.items() if s != slot}
        self.actors[slot] = self._spawn(slot)

    def name(self, slot: int) -> str:
        return f"{self.label} {slot}"

    def close(self) -> None:
        for actor in self.actors:
            self.ray.kill(actor)
        self.actors, self._pending = [], {}


class _NodeAggregator:
    """One per node (`workers.aggregate`): takes the master's batches for its node and runs
    them on the node's own rollout actors with the shared Scheduler, one level down, so that
    the master's messages and results grow with nodes, not workers."""

    def __init__(self, cfg: RolloutConfig, dims: tuple[int, int], node_id: str, workers: int,
                 task_timeout: float, task_retries: int):
        import ray
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        here = NodeAffinitySchedulingStrategy(node_id, soft=False)
        remote = ray.remote(num_cpus=1, max_restarts=0)(_Actor).options(scheduling_strategy=here)
        self.actors = _Actors(ray, lambda slot: remote.remote(cfg, dims), workers)
        self.actors.start()
        self.scheduler = Scheduler(self.actors, workers, task_timeout, task_retries)
        self.version = -1

    def pid(self) -> int:
        return os.getpid()

    def host(self) -> dict:
        from escli import numerics

        return numerics.host()

    def run(self, version: int, params_box: list, task):
        """A `TaskBatch`'s results in order, or one task's result (as a rollout actor)."""
        if version != self.version:  # the master's object, fetched once by this node
            self.actors.adopt(version, params_box[0])
            self.version = version
        t0 = time.perf_counter()
        if isinstance(task, TaskBatch):
            out = self.scheduler.execute(list(task.tasks))
        else:
            (out,) = self.scheduler.execute([task])
        return out, time.perf_counter() - t0


def _alive_nodes(ray) -> list[tuple[str, int]]:
    """(node id, CPUs) of every live node with CPUs."""
    return [(n["NodeID"], int(n["Resources"].get("CPU", 0))) for n in ray.nodes()
            if n["Alive"] and n["Resources"].get("CPU", 0) >= 1]


class RayBackend(Backend):
    def __init__(self, cfg: RolloutConfig, workers: int | None, dim: int, obs_dim: int,
                 address: str | None = None, dashboard: bool = False, task_timeout: float = 0.0,
                 task_retries: int = 2, batch: int = 0, aggregate: bool = False):
        self.ray = _import_ray()
        self._started = connect(address, dashboard, workers)
        self.workers = workers or int(self.ray.cluster_resources().get("CPU", 1))
        self.noise = cfg.noise_table(shared=False)  # the master's own copy, for the gradient
        self.params = ParamBlock(dim, obs_dim)
        dims = (dim, obs_dim)
        if aggregate:  # one aggregator per node, each with an actor per CPU of its node
            self._nodes = _alive_nodes(self.ray)
            self.workers = sum(cpus for _, cpus in self._nodes)
            agg = self.ray.remote(num_cpus=0, max_restarts=0)(_NodeAggregator)

            hosts: dict[int, str] = {}  # slot -> the node its aggregator runs on

            def spawn(slot: int):
                """On the slot's own node while it lives, else on a live node no aggregator
                holds (a node added to replace a lost one)."""
                live = _alive_nodes(self.ray)
                own = [(n, c) for n, c in live if n == hosts.get(slot, self._nodes[slot][0])]
                free = [(n, c) for n, c in live if n not in hosts.values()]
                node, cpus = (own or free or live)[0]
                hosts[slot] = node
                return agg.remote(cfg, dims, node, cpus, task_timeout, task_retries)

            self._actors = _Actors(self.ray, spawn, len(self._nodes), "Ray node aggregator",
                                   boxed=True)
            slots = len(self._nodes)
        else:
            remote = self.ray.remote(num_cpus=1, max_restarts=0)(_Actor)
            self._actors = _Actors(self.ray, lambda slot: remote.remote(cfg, dims), self.workers)
            slots = self.workers
        try:
            self._actors.start()
        except WorkerError:
            self.close()
            raise
        self.scheduler = Scheduler(self._actors, slots, task_timeout, task_retries, batch,
                                   auto_batches=True)

    def hosts(self) -> list[dict]:
        return numerics.distinct(self._actors.hosts)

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
