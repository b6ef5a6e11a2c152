"""In-process backend: the same tasks, run one after another (tests, debugging)."""

from __future__ import annotations

import time

from escli.backends.base import Backend, ParamBlock, RolloutConfig, RolloutWorker


class _InOrder:
    """The scheduler of one in-process worker: no pipelining, nothing to lose."""

    def __init__(self, worker: RolloutWorker):
        self.worker, self.busy_s = worker, 0.0
        self.notices: list[str] = []

    def execute(self, tasks: list) -> list:
        t0 = time.perf_counter()
        out = [self.worker.run(t) for t in tasks]
        self.busy_s += time.perf_counter() - t0
        return out


class SerialBackend(Backend):
    def __init__(self, cfg: RolloutConfig, dim: int, obs_dim: int):
        self.noise = cfg.noise_table(shared=False)
        self.params = ParamBlock(dim, obs_dim)
        self.worker = RolloutWorker(cfg, self.noise, self.params)
        self.scheduler = _InOrder(self.worker)
        self.workers = 1

    def close(self) -> None:
        self.worker.close()
        self.noise.close()
