"""`es evaluate`: episodes of a checkpoint's unperturbed θ, measured as training measures them."""

from __future__ import annotations

import contextlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from escli import numerics, rundir
from escli.checkpoint import BEST, Checkpoint, CheckpointStore, load
from escli.envs import make_rollout_env
from escli.errors import CheckpointError, UsageError
from escli.interrupts import write_errors
from escli.policies import make_policy
from escli.rollouts import rollout
from escli.spec import from_toml

if TYPE_CHECKING:
    from escli.video import Recorder


@dataclass(frozen=True)
class Evaluation:
    checkpoint: Path
    iteration: int
    env_id: str
    returns: list[float]
    lengths: list[int]  # agent steps
    frames_per_step: int  # emulator frames per agent step (Atari frame skip; else 1)
    training_timesteps: int
    seed: int
    numerics: dict | None = None  # the evaluating process's `numerics.host()`

    def as_dict(self, relative_to: Path | None = None) -> dict:
        """The JSON record; `checkpoint` relative to `relative_to` (a run directory) if given,
        so a shipped evaluation.json holds no path of the machine it was made on."""
        r = np.asarray(self.returns, float)
        finite = r[np.isfinite(r)]  # a non-finite episode is counted, not averaged in
        stat = (lambda f: float(f(finite))) if finite.size else (lambda f: float("nan"))
        where = Path(self.checkpoint)
        if relative_to is not None:
            where = where.resolve().relative_to(Path(relative_to).resolve())
        return {
            "checkpoint": where.as_posix(),
            "iteration": self.iteration,
            "env_id": self.env_id,
            "episodes": len(self.returns),
            "return_mean": stat(np.mean),
            "return_std": stat(np.std),
            "return_min": stat(np.min),
            "return_max": stat(np.max),
            "returns": self.returns,
            "lengths": self.lengths,
            "frames": [n * self.frames_per_step for n in self.lengths],
            "training_timesteps": self.training_timesteps,
            "training_frames": self.training_timesteps * self.frames_per_step,
            "seed": self.seed,
            **({"numerics": self.numerics} if self.numerics else {}),
        } | ({"non_finite_episodes": int(r.size - finite.size)} if finite.size < r.size else {})


def find_checkpoint(path: Path, warn=lambda msg: None) -> Checkpoint:
    """A checkpoint file, or a run directory's newest valid checkpoint: its `best.npz` where it
    keeps no periodic one (a shipped run slimmed to what evaluation needs)."""
    path = Path(path)
    if path.is_dir():
        directory = rundir.checkpoint_dir(path) if rundir.checkpoint_dir(path).is_dir() else path
        store = CheckpointStore(directory, keep=1)
        if not store.periodic() and (directory / BEST).is_file():
            warn(f"{directory}: no periodic checkpoint; evaluating {BEST}")
            return load(directory / BEST)
        return store.latest(warn)
    if not path.exists():  # a path the user typed: a usage error (2), as every other one
        raise UsageError(f"--checkpoint {path}: no such checkpoint file or run directory")
    return load(path)


def evaluate(path: Path, episodes: int, seed: int = 0, warn=lambda msg: None,
             recorder: Recorder | None = None) -> Evaluation:
    """Run `episodes` full episodes: no action noise, no training cap, only the environment's
    own limit (for Atari, 108,000 frames with up to `noop_max` random no-ops at the start).

    With a `recorder` (escli.video) the episodes are also rendered into its file: the
    environment is made with `render_mode="rgb_array"` and wrapped, the episodes are the same.
    """
    ckpt = find_checkpoint(path, warn)
    spec = from_toml(ckpt.spec_toml, f"{ckpt.path} (embedded job spec)")
    env, limit = make_rollout_env(spec.env if recorder is None else recorder.env_spec(spec.env))
    try:
        policy = make_policy(spec.policy, env.observation_space, env.action_space,
                             ckpt.reference_batch)
        theta_d = ckpt.state.theta_d
        if theta_d.shape != (policy.num_params,) or ckpt.state.obstat.sum_o.shape != (policy.obs_dim,):
            raise CheckpointError(
                f"{ckpt.path}: θ has {theta_d.size} parameters and {ckpt.state.obstat.sum_o.size} "
                f"observation statistics, but {spec.env.id} with the spec's policy needs "
                f"{policy.num_params} and {policy.obs_dim}")
        policy.bind(np.array(theta_d, np.float32))
        policy.set_obs_norm(ckpt.state.obstat.mean_o,
                            ckpt.state.obstat.std(spec.policy.obs_std_floor))
        seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, episodes)
        recording = (contextlib.nullcontext(env) if recorder is None
                     else recorder.recording(env, spec.env, episodes, limit))
        with recording as episode_env:
            eps = [rollout(episode_env, policy, seed=int(s), max_steps=limit) for s in seeds]
    finally:
        env.close()
    return Evaluation(ckpt.path, ckpt.state.iteration, spec.env.id, [e.ret for e in eps],
                      [e.length for e in eps], spec.env.frames_per_step,
                      int(ckpt.counters.get("timesteps", 0)), seed, numerics.host())


def save_to(evaluation: Evaluation, run_dir: Path) -> Path:
    """Write `RUN_DIR/evaluation.json` (read by `es report`), atomically; an `OSError` is one
    line (`DiskError`) and the old record stays whole."""
    path = rundir.evaluation_file(run_dir)
    data = (json.dumps(evaluation.as_dict(relative_to=run_dir), indent=2) + "\n").encode()
    with write_errors(run_dir, rundir.EVALUATION_FILE, "the previous record, if any, is intact"):
        rundir.atomic_write(path, data)
    return path


def record(evaluation: Evaluation, checkpoint_arg: Path, save: bool, candidate: bool) -> str:
    """Decide whether `evaluation` becomes its run's `evaluation.json`, write it if so, and say
    what was done (one line, or "" when there was nothing to decide).

    `save` (`--save`): always written. Otherwise only a `candidate` (a run directory given as
    `--checkpoint`, no video) is written, and only if the run has no record yet or its record
    has this evaluation's protocol (episodes and seed): a look with other seeds or episodes
    never rewrites the record that Tables 1 and 2 are built from.
    """
    run_dir = rundir.run_dir_of(evaluation.checkpoint)
    if run_dir is None:
        return (f"warning: --save: {checkpoint_arg} is not inside a run directory; nothing saved"
                if save else "")
    if not (save or candidate):
        return ""
    path = rundir.evaluation_file(run_dir)
    old = _protocol_of(path)
    new = (len(evaluation.returns), evaluation.seed)
    if save or old is None or old == new:
        before = path.read_bytes() if old is not None else None
        save_to(evaluation, run_dir)
        if before is not None and path.read_bytes() == before:
            return f"{path}: the same returns as recorded (unchanged)"
        what = ("wrote" if old is None else "replaced") + f" {path}"
        why = " (--save)" if save and old not in (None, new) else ""
        return f"{what}{why}"
    return (f"left {path} as it is: it records {old[0]} episode{'s' * (old[0] != 1)} with "
            f"--seed {old[1]}, this look {new[0]} with --seed {new[1]}; --save replaces it")


def _protocol_of(path: Path) -> tuple[int, int] | None:
    """(episodes, seed) of an existing record; None if there is none (or it is unreadable)."""
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        return int(d["episodes"]), int(d["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
