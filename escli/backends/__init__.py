"""Rollout backends: where episodes run. The train loop sees only `Backend`."""

from __future__ import annotations

import os

from escli.backends.base import Backend, RolloutConfig
from escli.errors import UsageError


def default_workers() -> int:
    """All cores this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def make_backend(name: str, cfg: RolloutConfig, workers: int, dim: int, obs_dim: int,
                 task_timeout: float = 0.0, task_retries: int = 2, address: str = "",
                 dashboard: bool = False, batch: int = 0, aggregate: bool = False) -> Backend:
    """Start the named backend with `workers` processes (0 = all cores) for a policy with
    `dim` parameters and `obs_dim` observations. The backend owns the noise table (`.noise`)."""
    if workers < 0:
        raise UsageError(f"workers: expected a count >= 1 (or 0 for all cores), got {workers}")
    if name == "serial":
        from escli.backends.serial import SerialBackend

        return SerialBackend(cfg, dim, obs_dim)
    if name == "local":
        from escli.backends.local import LocalBackend

        return LocalBackend(cfg, workers or default_workers(), dim, obs_dim, task_timeout,
                            task_retries, batch)
    if name == "ray":
        from escli.backends.ray_backend import RayBackend

        return RayBackend(cfg, workers or None, dim, obs_dim, address or None, dashboard,
                          task_timeout, task_retries, batch, aggregate)
    raise UsageError(f"workers.backend: unknown backend '{name}' (expected local, serial or ray)")


__all__ = ["Backend", "RolloutConfig", "make_backend", "default_workers"]
