"""Stable-Baselines3 PPO and SAC with rl-baselines3-zoo's settings (hyperparams.py), trained for a
wall-clock budget; and the judge's loader of their snapshots.

The environments are built as the zoo builds them: `make_vec_env` (a DummyVecEnv of `n_envs`
copies, Monitor-wrapped, seeded with the run seed), VecNormalize where the zoo normalises
(observations and rewards, the algorithm's gamma), `make_atari_env` (AtariWrapper) and
VecFrameStack(4) for Pong. A callback checks the training clock at every environment step,
saves the model (and the VecNormalize statistics) at each mark, with the clock paused, and ends
`learn` at the budget. `learn` is given the zoo's n_timesteps only where a schedule decays over
it (Pong's `lin_` learning rate and clip range); otherwise the wall clock alone stops the run.
torch and SB3 are imported inside the functions.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.peers.common import (
    ATARI_KWARGS,
    ENVS,
    TrainClock,
    marks_passed,
    policy_name,
    save_snapshot,
    snapshot_dir,
    snapshot_record,
)
from benchmarks.peers.hyperparams import has_schedule, linear_schedule_start, settings

UNLIMITED = 10**12  # learn()'s total_timesteps where only the wall clock stops a run


class Linear:
    """The zoo's `linear_schedule`: `start` × the share of the run remaining (SB3's
    progress_remaining, 1 → 0 over learn's total_timesteps)."""

    def __init__(self, start: float):
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.start


def model_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The zoo's entry → keyword arguments of PPO/SAC (schedules and activations as objects)."""
    import torch.nn as nn

    skip = {"normalize", "n_envs", "policy", "n_timesteps", "atari_wrapper", "frame_stack"}
    kw: dict[str, Any] = {}
    for key, value in hp.items():
        if key in skip:
            continue
        start = linear_schedule_start(value)
        kw[key] = Linear(start) if start is not None else value
    if "policy_kwargs" in kw:
        pk = dict(kw["policy_kwargs"])
        pk["activation_fn"] = {"relu": nn.ReLU, "tanh": nn.Tanh}[pk.get("activation_fn", "tanh")]
        kw["policy_kwargs"] = pk
    return kw


def make_train_env(env: str, hp: dict[str, Any], seed: int):
    from stable_baselines3.common.env_util import make_atari_env, make_vec_env
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    e = ENVS[env]
    if hp.get("atari_wrapper"):
        import ale_py
        import gymnasium as gym

        gym.register_envs(ale_py)
        venv = make_atari_env(e.env_id, n_envs=hp["n_envs"], seed=seed, env_kwargs=ATARI_KWARGS)
        return VecFrameStack(venv, n_stack=hp["frame_stack"])
    venv = make_vec_env(e.env_id, n_envs=hp.get("n_envs", 1), seed=seed)
    if hp.get("normalize"):
        venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99))
    return venv


def _callback(rd: Path, method: str, env: str, budget_s: float, n: int, clock: TrainClock):
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    fps = ENVS[env].frames_per_step

    class WallClock(BaseCallback):
        taken = 0

        def save(self, index: int) -> None:
            clock.pause()
            name = policy_name(index, method, ".zip")
            self.model.save(snapshot_dir(rd) / name)
            extra = {}
            venv = self.model.get_env()
            if isinstance(venv, VecNormalize):
                extra["vecnormalize"] = policy_name(index, method, ".vecnormalize.pkl")
                venv.save(str(snapshot_dir(rd) / extra["vecnormalize"]))
            save_snapshot(rd, snapshot_record(index, budget_s, n, clock.elapsed(),
                                              self.model.num_timesteps, fps, name, **extra))
            self.taken = index
            clock.resume()

        def _on_step(self) -> bool:
            elapsed = clock.elapsed()
            due = marks_passed(elapsed, budget_s, n)
            if due > self.taken and due < n:
                self.save(due)
            return elapsed < budget_s

    return WallClock()


def train(rd: Path, method: str, env: str, seed: int, budget_s: float, n: int,
          torch_threads: int) -> dict:
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(torch_threads)
    hp = settings(method, env)
    snapshot_dir(rd).mkdir(parents=True, exist_ok=True)
    venv = make_train_env(env, hp, seed)
    algo = {"ppo": PPO, "sac": SAC}[method]
    model = algo(hp["policy"], venv, seed=seed, device="cpu", verbose=0, **model_kwargs(hp))
    clock = TrainClock()
    callback = _callback(rd, method, env, budget_s, n, clock)
    total = int(hp["n_timesteps"]) if has_schedule(hp) else UNLIMITED
    clock.start()
    model.learn(total_timesteps=total, callback=callback)
    elapsed = clock.elapsed()
    callback.save(n)
    stop = ("wall-clock budget" if elapsed >= budget_s
            else f"the zoo's n_timesteps ({total:,}), over which its schedules decay")
    return {"stop": stop, "train_seconds": round(elapsed, 3), "timesteps": int(model.num_timesteps)}


# ---- the judge's side -------------------------------------------------------------------------

_NO_SCHEDULES = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0, "clip_range": lambda _: 0.0}


class _AtariObs:
    """The judge's Pong env for an SB3 policy: AtariWrapper (no life loss, no reward clipping:
    the game's score) and 4 frames stacked, zero-padded at reset as VecFrameStack does, channels
    last as the policy saw them."""

    @staticmethod
    def make(env_id: str):
        import ale_py
        import gymnasium as gym
        from gymnasium.wrappers import FrameStackObservation
        from stable_baselines3.common.atari_wrappers import AtariWrapper

        gym.register_envs(ale_py)
        env = AtariWrapper(gym.make(env_id, **ATARI_KWARGS), terminal_on_life_loss=False,
                           clip_reward=False)
        return FrameStackObservation(env, 4, padding_type="zero")

    @staticmethod
    def obs(stacked: np.ndarray) -> np.ndarray:  # (4, 84, 84, 1) → (84, 84, 4)
        return np.moveaxis(np.asarray(stacked)[..., 0], 0, -1)


def load_policy(rd: Path, method: str, env: str, snap: dict):
    """(env, act, begin_episode) of a snapshot: deterministic actions, the saved
    VecNormalize's observation statistics where it has them."""
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC

    e = ENVS[env]
    algo = {"ppo": PPO, "sac": SAC}[method]
    model = algo.load(snapshot_dir(rd) / snap["policy"], device="cpu", custom_objects=_NO_SCHEDULES)
    normalize = None
    if snap.get("vecnormalize"):
        with open(snapshot_dir(rd) / snap["vecnormalize"], "rb") as f:
            normalize = pickle.load(f).normalize_obs  # uses only its saved statistics
    if e.atari:
        def act(obs):
            return int(model.predict(_AtariObs.obs(obs), deterministic=True)[0])
        return _AtariObs.make(e.env_id), act, None

    def act_mujoco(obs):
        x = normalize(np.asarray(obs, np.float32)) if normalize else obs
        return model.predict(x, deterministic=True)[0]
    return gym.make(e.env_id), act_mujoco, None
