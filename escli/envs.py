"""Environment construction from `[env]`, with errors that name the key."""

from __future__ import annotations

import difflib
import importlib

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from escli.errors import SpecError
from escli.spec import EnvSpec


def check_env_id(env_id: str) -> None:
    """Raise a `SpecError` with close matches if `env_id` is not registered.

    `module:EnvId` (gymnasium's own syntax) first imports `module`, which registers `EnvId`.
    """
    module, sep, name = env_id.rpartition(":")
    if sep:
        try:
            importlib.import_module(module)
        except ImportError as e:
            raise SpecError(f"env.id: cannot import module '{module}' for '{env_id}': {e}") from None
        env_id = name
    if env_id in gym.registry:
        return
    close = difflib.get_close_matches(env_id, list(gym.registry), n=3, cutoff=0.6)
    hint = f" (close matches: {', '.join(close)})" if close else ""
    raise SpecError(f"env.id: unknown environment '{env_id}'{hint}")


ATARI_MAX_FRAMES = 108_000  # 30 minutes of play at 60 Hz, the evaluation protocol's limit


def _register_atari() -> None:
    try:
        import ale_py
    except ImportError:
        raise SpecError("env.id: Atari ids need ale-py (pip install ale-py)") from None
    gym.register_envs(ale_py)


class FireReset(gym.Wrapper):
    """Press FIRE (then RIGHT/UP, action 2) after reset, for games that wait for it."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        for action in (1, 2):
            obs, _, terminated, truncated, info = self.env.step(action)
            if terminated or truncated:
                obs, info = self.env.reset(**kwargs)
        return obs, info


def make_atari(spec: EnvSpec) -> gym.Env:
    """The 2017 setup, not the v5 defaults: no sticky actions, frame skip done by the
    Mnih et al. preprocessing (max over the last two frames, grayscale, 84×84, [0, 1]),
    up to `noop_max` no-ops and FIRE at reset, 4 stacked frames, no reward clipping."""
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    kwargs = {"frameskip": 1, "repeat_action_probability": 0.0, "full_action_space": False,
              "max_num_frames_per_episode": ATARI_MAX_FRAMES, **spec.kwargs}
    env = gym.make(spec.id, **kwargs)
    env = AtariPreprocessing(env, noop_max=spec.noop_max, frame_skip=spec.frame_skip,
                             screen_size=84, terminal_on_life_loss=False, grayscale_obs=True,
                             scale_obs=True)
    meanings = env.unwrapped.get_action_meanings()
    if "FIRE" in meanings:
        assert meanings[1] == "FIRE" and len(meanings) >= 3, meanings  # ALE's minimal sets
        env = FireReset(env)
    return FrameStackObservation(env, 4)


def make_env(spec: EnvSpec) -> gym.Env:
    """`gymnasium.make(spec.id, **spec.kwargs)`; a failure is a `SpecError` naming env.id."""
    if spec.is_atari:
        _register_atari()
    check_env_id(spec.id)
    try:
        return make_atari(spec) if spec.is_atari else gym.make(spec.id, **spec.kwargs)
    except (TypeError, ValueError) as e:
        raise SpecError(f"env.kwargs: {spec.id} rejected the keyword arguments: {e}") from None
    except gym.error.Error as e:
        raise SpecError(f"env.id: cannot make '{spec.id}': {e}") from None


def episode_limit(env: gym.Env) -> int | None:
    """The environment's own episode step limit, or None if it has none."""
    return env.spec.max_episode_steps if env.spec is not None else None


_PASS_THROUGH = (TimeLimit, OrderEnforcing, PassiveEnvChecker)


def make_rollout_env(spec: EnvSpec) -> tuple[gym.Env, int | None]:
    """The environment for rollouts, and the step limit the caller must enforce.

    Where `stepping(spec)` is "direct", a MuJoCo environment is stepped by
    `escli.mujoco_direct` instead of gymnasium's own `step` (the same episodes, bit for bit).

    The wrappers `gymnasium.make` adds around a plain environment only check the API, enforce
    reset-before-step, or count steps to truncate: they never change observations, rewards or
    dynamics. Each costs a Python call per step, so rollouts peel them off and enforce the
    step limit themselves (tests/test_envs.py shows returns are identical). Wrappers that do
    change things, such as the Atari preprocessing, stay.
    """
    env = make_env(spec)
    limit = episode_limit(env)
    while isinstance(env, _PASS_THROUGH):
        env = env.env
    if spec.is_atari:
        direct = _direct_atari(env, spec)
        return (env if direct is None else direct), limit
    direct = _direct_class(env, spec)
    return (env if direct is None else direct(env.unwrapped)), limit


def _direct_atari(env: gym.Env, spec: EnvSpec):
    if not spec.direct:
        return None
    from escli.atari_direct import direct_atari

    return direct_atari(env, spec)


def _direct_class(env: gym.Env, spec: EnvSpec):
    if not spec.direct or spec.is_atari or env.unwrapped is not env:
        return None
    if "mujoco" not in type(env).__module__:
        return None
    from escli.mujoco_direct import direct_class  # imports mujoco: only for MuJoCo envs

    return direct_class(env, spec.kwargs)


def stepping(env: gym.Env, spec: EnvSpec) -> str:
    """How rollouts step `spec`'s environment (`env`, as `make_env` made it): "direct MuJoCo"
    or "gymnasium"."""
    while isinstance(env, _PASS_THROUGH):
        env = env.env
    if spec.is_atari:
        return "gymnasium" if _direct_atari(env, spec) is None else "direct ALE"
    return "gymnasium" if _direct_class(env, spec) is None else "direct MuJoCo"


def collect_reference_batch(env, size: int, prob: float, rng: np.random.Generator):
    """The VBN reference batch: `size` observations of an Atari environment under uniformly
    random actions, each kept with probability `prob`.

    Returns (batch, steps taken). Seeded by `rng`, so the batch is a function of the run seed.
    """
    kept, steps = [], 0
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    while len(kept) < size:
        if rng.random() < prob:
            kept.append(np.array(obs, np.float32))  # a copy: direct envs reuse their buffer
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        steps += 1
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    return np.stack(kept), steps
