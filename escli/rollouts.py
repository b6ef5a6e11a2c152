"""One episode of one θ: the single code path for training workers and `es evaluate`.

This is the hot path. The policy is already bound to the parameter buffer and the observation
statistics; per step we do one forward pass and one `env.step`, nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from escli.es import STREAM_ACTION_NOISE


@dataclass(frozen=True)
class Episode:
    """Return (sum of rewards), length in steps and, if asked for, sums of the `length`
    observations acted on."""

    ret: float
    length: int
    obs_sum_o: np.ndarray | None = None
    obs_sumsq_o: np.ndarray | None = None


def _flat_dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.dot(a.reshape(-1), b.reshape(-1)))


def action_noise_rng(seed: int) -> np.random.Generator:
    """The action-noise stream of the episode reset with `seed`: not `default_rng(seed)`,
    which is the environment's own stream after `reset(seed=seed)`."""
    return np.random.default_rng([seed, STREAM_ACTION_NOISE])


def rollout(
    env: gym.Env,
    policy,
    *,
    seed: int,
    max_steps: int | None = None,
    action_noise_std: float = 0.0,
    collect_obs: bool = False,
) -> Episode:
    """Run one episode from `env.reset(seed=seed)` until it ends or after `max_steps` steps.

    A non-finite observation ends the episode with a NaN return, so the pair is dropped
    instead of poisoning θ or the observation statistics.
    Action noise (continuous actions only) is drawn from `default_rng([seed,
    STREAM_ACTION_NOISE])`, a stream of its own (the environment's is `default_rng(seed)`),
    so an episode is a pure function of (θ, obs statistics, seed).
    """
    policy.begin_episode()
    obs, _ = env.reset(seed=seed)
    noise_rng = action_noise_rng(seed) if action_noise_std > 0 else None
    if collect_obs:  # sums over the observations the policy acted on: count == length
        obs_sum, obs_sumsq = np.zeros(np.shape(obs)), np.zeros(np.shape(obs))
    ret, t, limit = 0.0, 0, max_steps if max_steps is not None else math.inf
    dot = np.dot if np.ndim(obs) == 1 else _flat_dot  # NaN/inf anywhere makes obs·obs non-finite
    isfinite, act, step = math.isfinite, policy.act, env.step
    if not isfinite(dot(obs, obs)):  # a reset state that is already broken
        limit, ret = 0, math.nan
    while t < limit:
        if collect_obs:
            obs_sum += obs
            obs_sumsq += np.square(obs)
        action = act(obs)
        if noise_rng is not None:  # continuous heads only (the spec enforces it)
            action = np.clip(action + action_noise_std * noise_rng.standard_normal(action.shape),
                             policy.head.low_a, policy.head.high_a)
        obs, reward, terminated, truncated, _ = step(action)
        ret += reward  # type: ignore[operator]  # SupportsFloat: a float or np.float64 here
        t += 1
        if terminated or truncated:
            break
        if not isfinite(dot(obs, obs)):
            ret = math.nan  # the rollout is dropped by the strategy, never fed to the policy
            break
    if not collect_obs:
        return Episode(float(ret), t)
    return Episode(float(ret), t, obs_sum, obs_sumsq)
