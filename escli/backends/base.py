"""The backend interface, the tasks, and the task executor every worker runs.

A backend is given θ and the observation statistics once per call, then a list of small
tasks; each task names a noise index and seeds, never a vector, and comes back as a few
scalars (plus observation sums for the rare flagged rollout). Results are placed by task
index, so the order in which workers finish never changes the outcome. Multi-worker backends
hand their tasks to `scheduler.Scheduler`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import NamedTuple, Protocol

import numpy as np

from escli import numerics
from escli.backends.scheduler import TaskBatch
from escli.envs import make_rollout_env
from escli.es import ANTITHETIC, Ask, Tell, feeds_statistics, scale_noise
from escli.noise import NoiseTable, attach_shm
from escli.policies import make_policy
from escli.rollouts import rollout
from escli.spec import EnvSpec, PolicySpec


class PairTask(NamedTuple):
    """Both members of one antithetic pair: θ + σε and θ − σε, ε = the table at `noise_idx`."""

    noise_idx: int
    seeds: tuple[int, int]  # reset seeds of (+ε, −ε)
    collect: tuple[bool, bool]  # which of them record observation statistics
    max_steps: int | None  # the training cap; None = the environment's own limit


class EvalTask(NamedTuple):
    """One episode of the unperturbed θ, without action noise."""

    seed: int
    max_steps: int | None


class PairResult(NamedTuple):
    ret_pos: float
    ret_neg: float
    len_pos: int
    len_neg: int
    obs_sum_o: np.ndarray | None  # sums over the recorded members with finite returns
    obs_sumsq_o: np.ndarray | None
    obs_count: int


class EvalResult(NamedTuple):
    ret: float
    length: int


@dataclass(frozen=True)
class RolloutConfig:
    """What a worker needs to build its environment and policy (picklable)."""

    env: EnvSpec
    policy: PolicySpec
    sigma: float
    noise_seed: int
    noise_size: int
    reference_batch: np.ndarray | None = None  # VBN's fixed batch, for CNN policies
    noise_cache: bool = True

    def noise_table(self, shared: bool) -> NoiseTable:
        """The master's table: the cached file if enabled, else shared memory or local."""
        if self.noise_cache:
            return NoiseTable.cached(self.noise_seed, self.noise_size)
        if shared:
            return NoiseTable.create_shared(self.noise_seed, self.noise_size)
        return NoiseTable.local(self.noise_seed, self.noise_size)


class ParamBlock:
    """θ (d) and the obs mean/std (o each), float32, in one block (shared memory or local)."""

    def __init__(self, dim: int, obs_dim: int, shm: shared_memory.SharedMemory | None = None,
                 fresh: bool = True):
        size = dim + 2 * obs_dim
        buf = shm.buf if shm is not None else bytearray(size * 4)
        flat = np.ndarray((size,), dtype=np.float32, buffer=buf)
        self.theta_d, self.mean_o, self.std_o = flat[:dim], flat[dim : dim + obs_dim], flat[dim + obs_dim :]
        self.obs_dim, self.shm = obs_dim, shm
        if fresh:  # a new block holds std 1 until the first write, never the 0 that means 1/0
            self.std_o[:] = 1.0

    @classmethod
    def create_shared(cls, dim: int, obs_dim: int) -> ParamBlock:
        shm = shared_memory.SharedMemory(create=True, size=(dim + 2 * obs_dim) * 4)
        return cls(dim, obs_dim, shm)

    @classmethod
    def attach(cls, name: str, dim: int, obs_dim: int) -> ParamBlock:
        return cls(dim, obs_dim, attach_shm(name), fresh=False)

    def write(self, theta_d: np.ndarray, mean_o: np.ndarray, std_o: np.ndarray) -> None:
        self.theta_d[:], self.mean_o[:], self.std_o[:] = theta_d, mean_o, std_o

    def release(self, unlink: bool) -> None:
        if self.shm is not None:
            del self.theta_d, self.mean_o, self.std_o
            self.shm.close()
            if unlink:
                self.shm.unlink()
            self.shm = None


class RolloutWorker:
    """Executes tasks against one environment, reading θ from a `ParamBlock`."""

    def __init__(self, cfg: RolloutConfig, noise: NoiseTable, params: ParamBlock):
        self.env, self.limit = make_rollout_env(cfg.env)
        self.policy = make_policy(cfg.policy, self.env.observation_space, self.env.action_space,
                                  cfg.reference_batch)
        self.noise, self.params, self.sigma = noise, params, cfg.sigma
        self.action_noise_std = cfg.policy.action_noise_std
        self.buf_d = np.zeros(self.policy.num_params, np.float32)
        self.scaled_d = np.empty_like(self.buf_d)
        self.policy.bind(self.buf_d)

    def run(self, task):
        """One task's result, or a `TaskBatch`'s results in order."""
        if isinstance(task, TaskBatch):
            return [self._run(t) for t in task.tasks]
        return self._run(task)

    def _run(self, task: PairTask | EvalTask) -> PairResult | EvalResult:
        self.policy.set_obs_norm(self.params.mean_o, self.params.std_o)
        if isinstance(task, EvalTask):
            self.buf_d[:] = self.params.theta_d
            ep = rollout(self.env, self.policy, seed=task.seed,
                         max_steps=_min(task.max_steps, self.limit))
            return EvalResult(ep.ret, ep.length)
        max_steps = _min(task.max_steps, self.limit)
        uses_obs = self.policy.uses_obs_stats
        scale_noise(self.noise.get(task.noise_idx, self.buf_d.size), self.sigma, self.scaled_d)
        pos, neg = (self._perturbed(perturb, seed, record and uses_obs, max_steps)
                    for perturb, seed, record in zip(ANTITHETIC, task.seeds, task.collect,
                                                     strict=True))
        obs_sum_o = obs_sumsq_o = None
        obs_count = 0
        for ep in (pos, neg):
            if ep.obs_sum_o is not None and feeds_statistics(ep.ret):
                obs_sum_o = ep.obs_sum_o if obs_sum_o is None else obs_sum_o + ep.obs_sum_o
                obs_sumsq_o = ep.obs_sumsq_o if obs_sumsq_o is None else obs_sumsq_o + ep.obs_sumsq_o
                obs_count += ep.length
        return PairResult(pos.ret, neg.ret, pos.length, neg.length, obs_sum_o, obs_sumsq_o, obs_count)

    def _perturbed(self, perturb, seed: int, record: bool, max_steps: int | None):
        perturb(self.params.theta_d, self.scaled_d, out=self.buf_d)
        return rollout(self.env, self.policy, seed=seed, max_steps=max_steps,
                       action_noise_std=self.action_noise_std, collect_obs=record)

    def close(self) -> None:
        self.env.close()


# Worker processes run one episode at a time on one core: BLAS threads, or OpenCV's (Atari's
# resize: 64 µs a frame alone against 88 µs with its default pool, beside another worker; the
# same pixels), would only contend.
ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                               "OPENCV_FOR_THREADS_NUM")}


def _min(a: int | None, b: int | None) -> int | None:
    """The tighter of two optional step limits."""
    return b if a is None else a if b is None else min(a, b)


class TaskRunner(Protocol):
    """What a backend hands its tasks to: `scheduler.Scheduler`, or the serial backend's
    in-order loop. Results come back in task order."""

    busy_s: float  # seconds workers spent on tasks, summed
    notices: list[str]  # warnings for the loop (lost workers), drained by `drain_notices`

    def execute(self, tasks: list) -> list: ...


class Backend(ABC):
    """Runs the episodes of one iteration. Subclasses set `params`, `noise`, `workers` and a
    `scheduler` (anything with `execute(tasks)`, `busy_s` and `notices`), and may override
    `_publish` (how θ reaches the workers)."""

    params: ParamBlock
    noise: NoiseTable
    workers: int
    scheduler: TaskRunner

    @property
    def busy_s(self) -> float:
        """Worker seconds spent inside tasks so far (a diagnostic, never used in math)."""
        return self.scheduler.busy_s

    def run_pairs(self, theta_d, mean_o, std_o, asked: Ask) -> Tell:
        """Both members of every asked pair, with θ ± σε; obs sums from flagged rollouts."""
        self._publish(theta_d, mean_o, std_o)
        tasks = [PairTask(int(i), (int(s[0]), int(s[1])), (bool(f[0]), bool(f[1])), asked.max_steps)
                 for i, s, f in zip(asked.noise_idx_n, asked.env_seed_n2, asked.obs_flag_n2,
                                    strict=True)]
        out: list[PairResult] = self.scheduler.execute(tasks)
        obs_dim = self.params.obs_dim
        obs_sum_o, obs_sumsq_o, count = np.zeros(obs_dim), np.zeros(obs_dim), 0.0
        for r in out:  # in pair order, so the float sums are the same for any worker count
            if r.obs_sum_o is not None and r.obs_sumsq_o is not None:
                obs_sum_o, obs_sumsq_o = obs_sum_o + r.obs_sum_o, obs_sumsq_o + r.obs_sumsq_o
                count += r.obs_count
        return Tell(
            returns_n2=np.array([(r.ret_pos, r.ret_neg) for r in out],
                                dtype=np.float64).reshape(-1, 2),
            lengths_n2=np.array([(r.len_pos, r.len_neg) for r in out],
                                dtype=np.int64).reshape(-1, 2),
            obs_sum_o=obs_sum_o, obs_sumsq_o=obs_sumsq_o, obs_count=count,
        )

    def run_eval(self, theta_d, mean_o, std_o, seeds_m, max_steps=None):
        """Episodes of the unperturbed θ without action noise: (returns_m, lengths_m)."""
        self._publish(theta_d, mean_o, std_o)
        out: list[EvalResult] = self.scheduler.execute([EvalTask(int(s), max_steps) for s in seeds_m])
        return np.array([r.ret for r in out]), np.array([r.length for r in out], dtype=np.int64)

    def hosts(self) -> list[dict]:
        """The distinct `numerics.host()` records of the processes that run rollouts."""
        return [numerics.host()]

    def drain_notices(self) -> list[str]:
        """What the user should hear about (a restarted worker), once."""
        notices = self.scheduler.notices
        out, notices[:] = list(notices), []
        return out

    def _publish(self, theta_d, mean_o, std_o) -> None:
        self.params.write(theta_d, mean_o, std_o)

    @abstractmethod
    def close(self) -> None:
        """Stop workers and free shared memory."""

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
