"""The training loop: ask → evaluate → tell → (eval) → log → checkpoint, until a budget ends.

`start_run` validates everything before it creates a run directory; `resume_run` continues
from a run's newest valid checkpoint. Both hand the work to `Trainer`, whose `step` is one
iteration and whose state between iterations is exactly what a checkpoint holds, which is why
an interrupted and resumed run ends with the same θ as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from escli import es, numerics, rundir, runlock
from escli.backends import Backend, RolloutConfig, make_backend
from escli.checkpoint import CheckpointStore, software, version_changes
from escli.envs import collect_reference_batch, episode_limit, make_env, stepping
from escli.errors import (
    DiskError,
    EsError,
    Interrupted,
    NumericsMismatch,
    SpecError,
    UsageError,
    WorkerError,
)
from escli.interrupts import Signalled, StopSignals, disk_errors, write_errors
from escli.policies import Policy, make_policy
from escli.runlog import (
    Counters,
    ProgressLog,
    Reporter,
    RunInfo,
    Summary,
    progress_row,
    record_resume,
    record_start,
)
from escli.spec import JobSpec, from_toml, override, spec_changes, to_toml
from escli.tensorboard import TensorBoardLog, check_available

# Between periodic checkpoints the newest state is written too (`Trainer._newest_due`) once the
# time since the last write is this many times that write's cost: at most 2 % of the training
# time, so every iteration for MuJoCo (a 50 kB file in about 5 ms against seconds per
# iteration), about every 25 s for a 6.5 MB Atari checkpoint (0.5 s). A crash (SIGKILL, power)
# then loses the iteration in flight, or those few seconds.
NEWEST_STATE_RATIO = 50


def run_dir_for(spec: JobSpec, out_root: Path) -> Path:
    return rundir.run_dir_for(spec.name, spec.seed, out_root)


def start_run(spec: JobSpec, out_root: Path, reporter: Reporter, workers: int | None = None):
    """Train a new run into `out_root/<name>/seed-<seed>/`; `workers` overrides workers.count."""
    _check_workers(workers)
    if spec.log.tensorboard:
        check_available()
    spec = _new_run_numerics(spec, reporter)
    run_dir = check_new_run(spec, out_root)
    policy, cfg, ref_steps, how, limit = _build(spec)
    state = es.ESState.initial(policy.init_theta(es.init_rng(spec.seed)),
                               policy.obs_dim)
    with _backend(spec, cfg, policy, workers) as backend:
        _warn_if_exposed(spec, reporter)
        run_dir.mkdir(parents=True, exist_ok=True)
        with runlock.holding(run_dir, reporter.warn):
            _refuse_existing(run_dir)  # again, now that no other writer can start it
            job = rundir.job_file(run_dir)
            with write_errors(run_dir, "job.toml or progress.csv",
                              "no run was started; free the space and train again"):
                rundir.atomic_write(job, to_toml(spec).encode())
                ProgressLog(rundir.progress_file(run_dir)).create()
                made = provenance(backend, reporter)
                record_start(run_dir, made, software(), " ".join(["es", *sys.argv[1:]]), how)
            trainer = Trainer(spec, run_dir, backend, state, Counters(timesteps=ref_steps),
                              reporter, _policy_arrays(cfg), made, limit)
            reporter.start(RunInfo(run_dir, spec, policy.num_params, backend.workers, None, how,
                                   made["numerics"]))
            return trainer.run(initial=True)


def start_runs(spec: JobSpec, seeds: list[int], out_root: Path, reporter_for,
               workers: int | None = None) -> list[Summary]:
    """`start_run` for each seed in turn (`es train --seeds`), each into its own seed-<N>/.
    Every seed's run directory is checked before any training starts, so if one of them
    already holds a run nothing is trained. `reporter_for()` gives each run its reporter (a
    context manager)."""
    specs = [override(spec, {"seed": s}) for s in seeds]
    for one in specs:
        check_new_run(one, out_root)
    summaries = []
    for one in specs:
        with reporter_for() as reporter:
            summaries.append(start_run(one, out_root, reporter, workers=workers))
    return summaries


def resume_run(run_dir: Path, reporter: Reporter, timesteps: int | None = None,
               iterations: int | None = None, workers: int | None = None,
               overrides: Sequence[str] = (), accept_changes: bool = False) -> Summary:
    """Continue `run_dir` from its newest valid checkpoint, optionally with a new budget or
    `--set`-style `overrides` (e.g. another backend), which are written to its job.toml.

    The job (job.toml with the overrides) is compared with the spec stored in the checkpoint:
    keys that cannot change θ (`spec.FREE_TABLES`, `spec.FREE_KEYS`) may differ; any other
    difference is a `SpecError` listing each key, unless `accept_changes`. Each resume is a line
    of `history.jsonl`. The run directory is locked (`runlock`) before anything is read."""
    _check_workers(workers)
    run_dir = Path(run_dir)
    job = rundir.job_file(run_dir)
    if not job.is_file():
        raise UsageError(f"{run_dir}: not a run directory (no {job.name}); "
                         "start one with `es train JOB`")
    with runlock.holding(run_dir, reporter.warn):
        return _resume_locked(run_dir, job, reporter, timesteps, iterations, workers, overrides,
                              accept_changes)


def _resume_locked(run_dir, job, reporter, timesteps, iterations, workers, overrides,
                   accept_changes) -> Summary:
    spec = from_toml(job.read_text(encoding="utf-8"), job)
    budget = [f"budget.{k}={v}" for k, v in (("timesteps", timesteps), ("iterations", iterations))
              if v is not None]
    if overrides or budget:
        spec = override(spec, [*overrides, *budget])
    if spec.log.tensorboard:
        check_available()
    store = CheckpointStore(rundir.checkpoint_dir(run_dir), spec.checkpoint.keep)
    ckpt = store.latest(warn=reporter.warn)
    changes = spec_changes(from_toml(ckpt.spec_toml, f"{ckpt.path} (embedded job spec)"), spec)
    shaping = [c for c in changes if c.shapes_theta]
    if shaping and not accept_changes:
        raise SpecError(f"{job}: differs from the spec of {ckpt.path.name} (iteration "
                        f"{ckpt.state.iteration}) in keys that shape θ: "
                        + "; ".join(map(str, shaping))
                        + "; restore them, or continue with them: es resume --accept-changes")
    for c in shaping:
        reporter.warn(f"accepted {c} from iteration {ckpt.state.iteration}; recorded in "
                      f"{rundir.history_file(run_dir)}: this run is no longer reproducible from "
                      "its job.toml alone")
    accepted_numerics = _resume_numerics(spec, ckpt, reporter, accept_changes)
    changed = version_changes(ckpt.software)
    if changed:
        reporter.warn(f"{ckpt.path}: made with other versions ({', '.join(changed)}); the run "
                      "continues, but θ may differ from an uninterrupted run's")
    policy, cfg, _, how, limit = _build(spec, ckpt.reference_batch)
    if ckpt.state.theta_d.shape != (policy.num_params,):
        raise SpecError(f"{ckpt.path}: θ has {ckpt.state.theta_d.size} parameters but "
                        f"{job} describes a policy with {policy.num_params}")
    with _backend(spec, cfg, policy, workers) as backend:
        _warn_if_exposed(spec, reporter)
        with write_errors(run_dir, "job.toml, history.jsonl or progress.csv",
                          "its checkpoints are intact; free the space and resume again"):
            made = provenance(backend, reporter)
            rundir.atomic_write(job, to_toml(spec).encode())
            record_resume(run_dir, ckpt.state.iteration, changes, software(),
                          " ".join(["es", *sys.argv[1:]]), made, accepted_numerics, how)
            log = ProgressLog(rundir.progress_file(run_dir))
            log.truncate_after(ckpt.state.iteration)
        trainer = Trainer(spec, run_dir, backend, ckpt.state, Counters(**ckpt.counters), reporter,
                          _policy_arrays(cfg), made, limit)
        reporter.start(RunInfo(run_dir, spec, policy.num_params, backend.workers,
                               ckpt.state.iteration, how, made["numerics"]))
        # stopped during θ0's evaluation: iteration 0 is checkpointed but row 0 never written
        return trainer.run(initial=ckpt.state.iteration == 0 and not log.rows())


def _new_run_numerics(spec: JobSpec, reporter: Reporter) -> JobSpec:
    """The spec a new run trains with: a portable job where this process cannot give portable
    numerics trains native, said in one line, and its job.toml says native."""
    if spec.numerics == "native":
        _require_native()
        return spec
    problems = numerics.problems()
    if problems:
        reporter.warn(f"numerics = 'portable' cannot be had here ({'; '.join(problems)}): "
                      "training native, and the run's job.toml says so")
        return override(spec, {"numerics": "native"})
    return spec


def _require_native() -> None:
    """A native job needs a process that did not pin the portable kernels at import."""
    if numerics.requested() == "portable":
        raise NumericsMismatch(
            f"numerics = 'native', but this process pinned the portable kernels when escli was "
            f"imported; set {numerics.ENV_VAR}=native before importing escli (the es command "
            "does so itself)")


def _resume_numerics(spec: JobSpec, ckpt, reporter: Reporter, accept: bool) -> str | None:
    """Whether this process computes as the run did; the difference, if --accept-changes let
    it through (None when there is none). A portable run needs portable numerics here; a
    native run the kernels its checkpoint records (a checkpoint from before these records has
    none to compare)."""
    here = numerics.host()
    if spec.numerics == "native":
        _require_native()
        made = (ckpt.provenance or {}).get("master")
        if made is None or numerics.same_kernels(made, here):
            return None
        what = (f"a native run made on {numerics.kernels(made)}, resumed on "
                f"{numerics.kernels(here)}")
    else:
        problems = numerics.problems()
        if not problems:
            return None
        what = f"a portable run, but here {'; '.join(problems)}"
    if not accept:
        raise UsageError(f"{ckpt.path}: {what}: θ would differ from an uninterrupted run's; "
                         "resume it where its numerics can be had, or continue anyway: "
                         "es resume --accept-changes")
    reporter.warn(f"accepted: {what}; recorded in history.jsonl")
    return what


def provenance(backend: Backend, reporter: Reporter) -> dict[str, Any]:
    """Where and how this session computes θ: the mode (portable only if the master and every
    worker host give it), the master's and each distinct worker host's `numerics.host()`."""
    master, workers = numerics.host(), backend.hosts()
    native = [h for h in [master, *workers] if h["numerics"] != "portable"]
    if master["numerics"] == "portable" and native:
        reporter.warn("numerics: some workers cannot give portable numerics ("
                      + "; ".join(numerics.kernels(h) for h in native) + "); this session "
                      "computes natively")
    return {"numerics": "native" if native else "portable", "master": master,
            "workers": workers}


def check_new_run(spec: JobSpec, out_root: Path) -> Path:
    """The run directory for a new run; an error if a run is there or it cannot be made."""
    run_dir = run_dir_for(spec, out_root)
    runlock.check_unlocked(run_dir)
    _refuse_existing(run_dir)
    _check_writable(run_dir)
    return run_dir


def _refuse_existing(run_dir: Path) -> None:
    if rundir.holds_a_run(run_dir):
        raise UsageError(f"{run_dir}: a run already exists here; continue it with "
                         f"`es resume {run_dir}` or choose another --out/--seed")


def _build(spec: JobSpec, reference_batch: np.ndarray | None = None):
    """The policy (for sizes and θ₀), the workers' config, the environment steps spent
    collecting a VBN reference batch (0 if none was needed or it was given), how rollouts
    will step the environment (`envs.stepping`) and the environment's own episode limit
    (steps; None if it has none), which an evaluation episode that stays up reaches."""
    env = make_env(spec.env)
    steps = 0
    try:
        how, limit = stepping(env, spec.env), episode_limit(env)
        if spec.policy.needs_reference_batch and reference_batch is None:
            rng = es.reference_batch_rng(spec.seed)
            reference_batch, steps = collect_reference_batch(
                env, spec.policy.vbn_batch, spec.policy.vbn_ref_prob, rng)
        policy = make_policy(spec.policy, env.observation_space, env.action_space,
                             reference_batch)
    finally:
        env.close()
    if spec.es.noise_table_size < policy.num_params:
        raise SpecError(f"es.noise_table_size: {spec.es.noise_table_size} is smaller than the "
                        f"policy's {policy.num_params} parameters")
    cfg = RolloutConfig(spec.env, spec.policy, spec.es.sigma, spec.es.noise_seed,
                        spec.es.noise_table_size, reference_batch, spec.es.noise_cache)
    return policy, cfg, steps, how, limit


def _policy_arrays(cfg: RolloutConfig) -> dict[str, np.ndarray]:
    """What a checkpoint must carry besides θ for the policy to act the same."""
    return {} if cfg.reference_batch is None else {"reference_batch": cfg.reference_batch}


def _check_workers(workers: int | None) -> None:
    if workers is not None and workers < 1:
        raise UsageError(f"--workers: expected a count >= 1, got {workers}")


def _backend(spec: JobSpec, cfg: RolloutConfig, policy: Policy, workers: int | None) -> Backend:
    """The job's backend; `workers` (`--workers`) overrides `workers.count` for this session."""
    w = spec.workers if workers is None else spec.workers.model_copy(update={"count": workers})
    return make_backend(w, cfg, policy.num_params, policy.obs_dim)


def _warn_if_exposed(spec: JobSpec, reporter: Reporter) -> None:
    """The start-up line of a Ray run: what its ports expose (docs/cluster.md)."""
    if spec.workers.backend == "ray":
        from escli.backends.ray_backend import EXPOSED

        reporter.warn(EXPOSED)


def _check_writable(run_dir: Path) -> None:
    probe = run_dir
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise UsageError(f"{run_dir}: cannot create the run directory ({probe} is not writable)")


def _count(c: Counters, lengths) -> None:
    c.timesteps += int(np.sum(lengths))
    c.episodes += int(np.size(lengths))


@dataclass(frozen=True)
class Evaluated:
    """One evaluation during training: its episodes' returns and lengths (m episodes)."""

    returns_m: np.ndarray
    lengths_m: np.ndarray
    finite_m: np.ndarray  # the finite returns, which the mean is taken over
    improved: bool  # a new best evaluation (best.npz is rewritten)
    limit: int | None = None  # the environment's own episode limit, in steps

    @property
    def non_finite(self) -> int:
        return self.returns_m.size - self.finite_m.size

    def columns(self) -> dict[str, float | None]:
        nan = math.nan
        return {"eval_return_mean": float(self.finite_m.mean()) if self.finite_m.size else nan,
                "eval_return_std": float(self.finite_m.std()) if self.finite_m.size else nan,
                "eval_len_mean": float(self.lengths_m.mean()),
                "eval_full_share": (None if self.limit is None
                                    else float(np.mean(self.lengths_m >= self.limit)))}


class Trainer:
    """Owns the loop of one session over one run directory."""

    def __init__(self, spec: JobSpec, run_dir: Path, backend: Backend, state: es.ESState,
                 counters: Counters, reporter: Reporter, policy_arrays: dict[str, np.ndarray],
                 provenance: dict[str, Any] | None = None, episode_limit: int | None = None):
        self.spec, self.run_dir, self.backend, self.reporter = spec, run_dir, backend, reporter
        self.episode_limit = episode_limit  # evaluations report the share that reach it
        self.policy_arrays, self.provenance = policy_arrays, provenance
        self.state, self.counters = state, counters
        self.strategy = es.Strategy.of(spec.es, spec.seed, backend.noise)
        self.log = ProgressLog(rundir.progress_file(run_dir))
        self.store = CheckpointStore(rundir.checkpoint_dir(run_dir), spec.checkpoint.keep,
                                     spec.checkpoint.every)
        self.spec_toml = to_toml(spec)
        self._saved_at = state.iteration
        self._written_at, self._write_s = time.monotonic(), 0.0  # the last write: when, its cost
        self._clock = time.monotonic() - counters.time_s
        self.signals = StopSignals()
        # a view of progress.csv, rebuilt from its rows so far (a resume has just cut them back)
        rows = self.log.rows()
        self.tensorboard = TensorBoardLog(run_dir, rows) if spec.log.tensorboard else None
        # the evaluation means so far, in order: what `budget.eval_streak` is judged on
        self.evals = [float(r["eval_return_mean"]) for r in rows
                      if r["eval_return_mean"] and math.isfinite(float(r["eval_return_mean"]))]

    def run(self, initial: bool = False) -> Summary:
        """Iterate until a budget ends; `initial`: first evaluate θ0 (if the spec asks) and
        write the iteration-0 checkpoint."""
        with self.signals, self._tensorboard_closed():
            try:
                if initial:
                    self.begin()
                while not (reason := self.stop_reason()):
                    self.step()
            except Signalled as e:
                name = signal.Signals(e.signum).name
                self._stop(Interrupted(f"{name}: stopped after iteration {self.state.iteration}, "
                                       f"checkpoint written; continue with `es resume {self.run_dir}`",
                                       128 + e.signum))
            except (WorkerError, DiskError) as e:
                self._stop(type(e)(f"{e}; stopped after iteration {self.state.iteration}, "
                                   f"checkpoint written; `es resume {self.run_dir}` continues"))
            self.checkpoint()
        summary = Summary(self.run_dir, self.state.iteration, self.counters, reason or "")
        self.reporter.finish(summary)
        return summary

    @contextlib.contextmanager
    def _tensorboard_closed(self):
        try:
            yield
        finally:
            if self.tensorboard is not None:
                self.tensorboard.close()

    def begin(self) -> None:
        """Iteration 0: θ0's evaluation as progress.csv row 0 (if `eval.initial`), then the
        first checkpoint."""
        c = replace(self.counters)
        t0 = time.monotonic()
        evaluated = self._evaluate_if_due(self.state, c)
        if evaluated is not None:
            row = self._row(self.state, c, evaluated, c.timesteps - self.counters.timesteps,
                            time.monotonic() - t0)
            self._commit(row, self.state, c, evaluated)
        self._checkpoint_if_due()
        self.checkpoint()

    def _stop(self, error: EsError) -> None:
        """Save the last completed iteration, then stop with `error`."""
        self.checkpoint()
        raise error from None

    def stop_reason(self) -> str | None:
        c = self.counters
        return self.spec.budget.spent(c.timesteps, self.state.iteration, self._elapsed(),
                                      self.spec.budget.held(self.evals))

    def step(self) -> None:
        """One iteration: ask, run the pairs, tell, maybe evaluate θ, log, checkpoint.

        Works on copies and commits at the end, so an interrupt mid-iteration leaves the
        last completed iteration as the state to checkpoint.
        """
        t0, c, busy0 = time.monotonic(), replace(self.counters), self.backend.busy_s
        asked = self.strategy.ask(self.state)
        told = self.backend.run_pairs(self.state.theta_d, self.state.obstat.mean_o,
                                      self.state.obstat.std(self.spec.policy.obs_std_floor),
                                      asked)
        state, info = self.strategy.tell(self.state, asked, told)
        _count(c, told.lengths_n2)
        evaluated = self._evaluate_if_due(state, c)
        seconds = time.monotonic() - t0
        row = self._row(state, c, evaluated, c.timesteps - self.counters.timesteps, seconds,
                        told, info, asked.max_steps)
        row["worker_busy"] = round((self.backend.busy_s - busy0)
                                   / max(seconds * self.backend.workers, 1e-9), 4)
        self._commit(row, state, c, evaluated)
        for notice in self.backend.drain_notices():
            self.reporter.warn(notice)
        if info.dropped_pairs:
            self.reporter.warn(f"iteration {row['iteration']}: dropped {info.dropped_pairs} "
                               "pairs with non-finite returns")
        self._checkpoint_if_due()

    def _commit(self, row: dict[str, Any], state: es.ESState, c: Counters,
                evaluated: Evaluated | None) -> None:
        """The row, the state it describes and (on a new best evaluation) best.npz, together:
        a signal waits until all three are written, so best.npz always holds the checkpoint's
        `best_eval`."""
        with self.signals.critical():
            path = rundir.progress_file(self.run_dir)
            with write_errors(path, f"iteration {row['iteration']}'s row", "no half row is left"):
                self.log.append(row)
            self.state, self.counters = state, c
            if self.tensorboard is not None:
                self.tensorboard.add(row)
            if evaluated is not None and evaluated.improved:
                with disk_errors(self.store.directory):
                    self.store.save_best(self.state, self._counters(), self.spec_toml,
                                         self.policy_arrays, self.provenance)
        self.reporter.iteration(row, self.counters)
        if evaluated is not None and evaluated.non_finite:
            self.reporter.warn(f"iteration {row['iteration']}: {evaluated.non_finite} of "
                               f"{evaluated.returns_m.size} evaluation episodes had a non-finite "
                               "return; the evaluation is the mean of the others")

    def _evaluate_if_due(self, st: es.ESState, c: Counters) -> Evaluated | None:
        i = st.iteration
        if not self.spec.eval.due(i):
            return None
        seeds = self.strategy.eval_seeds(i, self.spec.eval.episodes)
        returns_m, lengths_m = self.backend.run_eval(
            st.theta_d, st.obstat.mean_o, st.obstat.std(self.spec.policy.obs_std_floor), seeds)
        _count(c, lengths_m)
        finite_m = returns_m[np.isfinite(returns_m)]
        c.last_eval = float(finite_m.mean()) if finite_m.size else math.nan
        c.last_eval_iteration = i
        if math.isfinite(c.last_eval):
            self.evals.append(c.last_eval)
        improved = math.isfinite(c.last_eval) and (
            c.best_eval is None or not math.isfinite(c.best_eval) or c.last_eval > c.best_eval)
        if improved:  # the one place the best evaluation is tracked
            c.best_eval, c.best_iteration = c.last_eval, i
        return Evaluated(returns_m, lengths_m, finite_m, improved, self.episode_limit)

    def _row(self, st: es.ESState, c: Counters, evaluated: Evaluated | None, steps: int,
             seconds: float, told: es.Tell | None = None, info: es.UpdateInfo | None = None,
             cap: int | None = None) -> dict[str, Any]:
        return progress_row(st, c, self.spec.env.frames_per_step, round(self._elapsed(), 3),
                            round(steps / max(seconds, 1e-9), 1), told, info, cap,
                            None if evaluated is None else evaluated.columns())

    def _checkpoint_if_due(self) -> None:
        if self.state.iteration % self.spec.checkpoint.every == 0 or self._newest_due():
            self.checkpoint()

    def _newest_due(self) -> bool:
        """Whether the newest state is worth writing between periodic checkpoints: the time
        since the last write is at least NEWEST_STATE_RATIO times what that write took."""
        return time.monotonic() - self._written_at >= NEWEST_STATE_RATIO * self._write_s

    def checkpoint(self) -> None:
        """Write the current state unless it is already on disk."""
        if self._saved_at == self.state.iteration and self.store.periodic():
            return
        t0 = time.monotonic()
        with self.signals.critical(), disk_errors(self.store.directory):
            self.store.save(self.state, self._counters(), self.spec_toml, self.policy_arrays,
                            self.provenance)
        self._saved_at = self.state.iteration
        self._written_at = time.monotonic()
        self._write_s = self._written_at - t0

    def _counters(self) -> dict[str, Any]:
        self.counters.time_s = round(self._elapsed(), 3)
        return asdict(self.counters)

    def _elapsed(self) -> float:
        return time.monotonic() - self._clock
