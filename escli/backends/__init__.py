"""Rollout backends: where episodes run. The train loop sees only `Backend`."""

from __future__ import annotations

import os

from escli.backends.base import Backend, RolloutConfig
from escli.errors import UsageError
from escli.spec import WorkersSpec


def default_workers() -> int:
    """All cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def make_backend(workers: WorkersSpec, cfg: RolloutConfig, dim: int, obs_dim: int) -> Backend:
    """Start the backend `workers` (the job's `[workers]` table) names, for a policy with `dim`
    parameters and `obs_dim` observations. `workers.count` 0 means every core here (`local`)
    or one actor per CPU of the cluster (`ray`, which only Ray knows). The backend owns the
    noise table (`.noise`)."""
    w = workers
    if w.count < 0:
        raise UsageError(f"workers: expected a count >= 1 (or 0 for all cores), got {w.count}")
    if w.backend == "serial":
        from escli.backends.serial import SerialBackend

        return SerialBackend(cfg, dim, obs_dim)
    if w.backend == "local":
        from escli.backends.local import LocalBackend

        return LocalBackend(cfg, w.count or default_workers(), dim, obs_dim, w.task_timeout,
                            w.task_retries, w.batch)
    if w.backend == "ray":
        from escli.backends.ray_backend import RayBackend

        return RayBackend(cfg, w.count or None, dim, obs_dim, w.address or None, w.dashboard,
                          w.task_timeout, w.task_retries, w.batch, w.aggregate)
    raise UsageError(f"workers.backend: unknown backend '{w.backend}' (expected local, serial "
                     "or ray)")


__all__ = ["Backend", "RolloutConfig", "make_backend", "default_workers"]
