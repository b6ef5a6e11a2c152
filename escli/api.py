"""The Python API: the CLI's commands as functions (the CLI calls these), and `ES`, the strategy
on its own for objectives that are not environments. Exported from `escli` (docs/api.md).

    import escli
    run = escli.train("jobs/hopper.toml", seed=3, timesteps=1_000_000)    # a RunResult
    escli.evaluate(run.run_dir, episodes=10).return_mean
    escli.report("runs")

Errors are the `escli.EsError` family, as the CLI's one red line.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from escli import es as _es
from escli.errors import SpecError, UsageError
from escli.runlog import Reporter, SilentReporter, Summary
from escli.spec import ESSpec, JobSpec


@dataclass(frozen=True)
class RunResult:
    """What one `train` or `resume` gave: where the run is and how it ended."""

    run_dir: Path
    iterations: int
    timesteps: int
    best_eval: float | None  # the best evaluation's mean return, if any
    last_eval: float | None
    stopped_by: str  # the budget that ended it

    @classmethod
    def of(cls, s: Summary) -> RunResult:
        c = s.counters
        return cls(Path(s.run_dir), s.iterations, c.timesteps, c.best_eval, c.last_eval,
                   s.stopped_by)


def _reporters(reporter: Reporter | Callable[[], AbstractContextManager[Reporter]] | None):
    if reporter is None:
        return lambda: nullcontext(SilentReporter())
    if callable(reporter) and not hasattr(reporter, "iteration"):
        return reporter
    return lambda: nullcontext(reporter)


def train(job: Path | str | JobSpec, *, seed: int | None = None, seeds: Sequence[int] | None = None,
          out: Path | str = "runs", workers: int | None = None, timesteps: int | None = None,
          backend: str | None = None, address: str | None = None, overrides: Sequence[str] = (),
          tensorboard: bool = False, reporter: Any = None) -> RunResult | list[RunResult]:
    """`es train`: a job file (or a loaded `JobSpec`) into `out/<name>/seed-<seed>/`. `seeds`
    gives a list of results, one run per seed; otherwise one. `overrides` are `--set` items;
    `reporter` a `runlog.Reporter` (or a factory of context managers giving one)."""
    from escli.envs import resolve_module
    from escli.jobs import resolve
    from escli.spec import load_spec, override
    from escli.training import start_runs

    if seed is not None and seeds is not None:
        raise UsageError("--seed and --seeds: give one or the other")
    extra = [*backend_overrides(backend, address),
             *([f"budget.timesteps={timesteps}"] if timesteps is not None else []),
             *(["log.tensorboard=true"] if tensorboard else [])]
    if isinstance(job, JobSpec):
        spec = override(job, [*overrides, *extra]) if overrides or extra else job
    else:
        path = resolve(job)  # a file, or a packaged job's name
        spec = resolve_module(load_spec(path, [*overrides, *extra]), path)
    run_seeds = list(seeds) if seeds is not None else [spec.seed if seed is None else seed]
    results = [RunResult.of(s) for s in start_runs(spec, run_seeds, Path(out),
                                                     _reporters(reporter), workers=workers)]
    return results if seeds is not None else results[0]


def resume(run_dir: Path | str, *, timesteps: int | None = None, iterations: int | None = None,
           workers: int | None = None, backend: str | None = None, address: str | None = None,
           overrides: Sequence[str] = (), accept_changes: bool = False, tensorboard: bool = False,
           reporter: Any = None) -> RunResult:
    """`es resume`: continue a run from its newest valid checkpoint (exact)."""
    from escli.training import resume_run

    with _reporters(reporter)() as rep:
        return RunResult.of(resume_run(
            Path(run_dir), rep, timesteps=timesteps, iterations=iterations, workers=workers,
            overrides=[*overrides, *backend_overrides(backend, address),
                       *(["log.tensorboard=true"] if tensorboard else [])],
            accept_changes=accept_changes))


def evaluate(checkpoint: Path | str, *, episodes: int = 10, seed: int = 0, save: bool = False,
             video: Path | str | None = None, video_size: str | None = None,
             fps: float | None = None, max_steps: int | None = None,
             said: Callable[[str], None] = lambda line: None):
    """`es evaluate`: full episodes of a checkpoint's θ (a file, or a run directory's newest).
    Returns an `Evaluation` (`.as_dict()` is `--json`'s object). The run's `evaluation.json` is
    written as the CLI writes it; `said` gets the line that says what was done."""
    from escli import evaluation as ev
    from escli.video import recorder_for

    if episodes < 1:
        raise UsageError(f"--episodes {episodes}: expected >= 1")
    recorder = recorder_for(Path(video) if video is not None else None, video_size, fps,
                            max_steps)
    path = Path(checkpoint)
    result = ev.evaluate(path, episodes, seed, recorder=recorder,
                         warn=lambda m: said(f"warning: {m}"))
    if recorder is not None:
        said(f"wrote {recorder.summary()}")
    line = ev.record(result, path, save=save, candidate=path.is_dir() and video is None)
    if line:
        said(line)
    return result


def report(results_dir: Path | str = "runs", *, out: Path | str | None = None,
           videos: bool = False, complete: bool = False, exclude: Sequence[str] = (),
           command: str = "escli.report()"):
    """`es report`: Tables 1 and 2 and the curves; returns a `report.Report`. `exclude`:
    globs of folders below `results_dir` whose runs are left out."""
    from escli.reporting import build

    return build(Path(results_dir), Path(out) if out is not None else None, command=command,
                 videos=videos, complete=complete, exclude=exclude)


def jobs():
    """`es jobs`: every packaged job as a `jobs.JobEntry` (name, env, policy, population,
    budget, what it is for)."""
    from escli import jobs as _jobs

    return _jobs.catalogue()


def job_text(name: str) -> str:
    """`es jobs show NAME`: a packaged job's TOML, header included."""
    from escli import jobs as _jobs

    return _jobs.resolve(name).read_text(encoding="utf-8")


def backend_overrides(backend: str | None, address: str | None) -> list[str]:
    """--backend/--address as `--set` items, validated like the spec."""
    out = [f'workers.backend="{backend}"'] if backend is not None else []
    return out + ([f'workers.address="{address}"'] if address is not None else [])


class ES:
    """The strategy on its own: ask for perturbations of a flat θ, tell their returns (higher is
    better), with the noise table, ranks and optimisers `es train` uses, and the same
    determinism: the same θ₀, keys and seed give the same θ, bit for bit.

        opt = escli.ES(np.zeros(100), population=50, sigma=0.02, learning_rate=0.01, seed=0)
        for _ in range(1000):
            x_n2d = opt.ask()                    # (n, 2, d): θ + σεᵢ and θ − σεᵢ
            opt.tell(-f(x_n2d))                  # (n, 2) returns
        opt.theta

    `es_keys` are `[es]` keys (docs/spec.md): population, sigma, learning_rate, optimizer,
    momentum, l2_coeff (0 here by default: weight decay is a policy's regulariser, not an
    objective's), fitness_shaping, noise_table_size, noise_seed. The observation and episode
    keys have no meaning here. The table is built in memory (`noise_table_size` floats,
    2²⁵ by default: pass a smaller one, e.g. 10⁶, for small problems).
    """

    def __init__(self, theta0: Sequence[float] | np.ndarray, *, seed: int = 0, **es_keys: Any):
        from pydantic import ValidationError

        from escli.noise import NoiseTable

        theta_d = np.asarray(theta0, np.float32).ravel()
        try:
            self.spec = ESSpec(**{"l2_coeff": 0.0, **es_keys})
        except ValidationError as e:
            raise SpecError(f"ES: {e.errors()[0]['loc']}: {e.errors()[0]['msg']}") from None
        if self.spec.noise_table_size < theta_d.size:
            raise SpecError(f"ES: noise_table_size {self.spec.noise_table_size} is smaller than "
                            f"θ's {theta_d.size} entries")
        self.noise = NoiseTable.local(seed=self.spec.noise_seed, size=self.spec.noise_table_size)
        self.strategy = _es.Strategy.of(self.spec, seed, self.noise)
        self.state = _es.ESState.initial(theta_d, 0)
        self._asked: _es.Ask | None = None

    @property
    def theta(self) -> np.ndarray:
        """θ now (a copy, float32)."""
        return self.state.theta_d.copy()

    @property
    def iteration(self) -> int:
        return self.state.iteration

    def ask(self) -> np.ndarray:
        """This iteration's (n, 2, d) candidates: [:, 0] is θ + σε, [:, 1] is θ − σε."""
        self._asked = self.strategy.ask(self.state)
        d, scaled = self.state.theta_d.size, np.empty(self.state.theta_d.size, np.float32)
        out = np.empty((len(self._asked.noise_idx_n), 2, d), np.float32)
        for i, idx in enumerate(self._asked.noise_idx_n):
            _es.scale_noise(self.noise.get(int(idx), d), self.spec.sigma, scaled)
            for k, op in enumerate(_es.ANTITHETIC):
                op(self.state.theta_d, scaled, out=out[i, k])
        return out

    def tell(self, returns_n2: Sequence[Sequence[float]] | np.ndarray) -> _es.UpdateInfo:
        """The returns of the last `ask`'s candidates, (n, 2); a non-finite pair is dropped."""
        if self._asked is None:
            raise UsageError("ES.tell: call ask() first")
        r = np.asarray(returns_n2, np.float64)
        n = len(self._asked.noise_idx_n)
        if r.shape != (n, 2):
            raise UsageError(f"ES.tell: expected returns of shape ({n}, 2), got {r.shape}")
        told = _es.Tell(r, np.ones((n, 2), np.int64), np.zeros(0), np.zeros(0), 0.0)
        self.state, info = self.strategy.tell(self.state, self._asked, told)
        self._asked = None
        return info
