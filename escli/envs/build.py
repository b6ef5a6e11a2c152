"""Building environments from `[env]`, with errors that name the key: id checks, the
rollout environment (gymnasium's, or a direct one where conformance-tested), the VBN
reference batch."""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from escli.envs.atari import direct_atari, make_atari, register_atari
from escli.errors import SpecError
from escli.spec import EnvSpec, JobSpec


def registered_id(env_id: str, module_dir: str = "") -> str:
    """The gymnasium id of `env_id`. For `module:EnvId` (gymnasium's own syntax) `module` is
    imported first, which registers `EnvId`; from `module_dir` when given (`env.module_dir`:
    where `resolve_module` found it). The one parser of that syntax."""
    module, sep, name = env_id.rpartition(":")
    if not sep:
        return env_id
    if module_dir and module_dir not in sys.path:
        sys.path.insert(0, module_dir)
    try:
        importlib.import_module(module)
    except ImportError as e:
        where = f" (imported from env.module_dir {module_dir})" if module_dir else ""
        raise SpecError(f"env.id: cannot import module '{module}' for '{env_id}'{where}: "
                        f"{e}") from None
    return name


def resolve_module(spec: JobSpec, job_file: Path) -> JobSpec:
    """For an `env.id` of `module:Id` whose module is not importable as it is, the spec with
    `env.module_dir` set to the folder that holds it: the current folder, else the job file's
    (as pytest and uvicorn find a user's modules). A module in neither is a `SpecError` that
    says where it looked."""
    module, sep, _ = spec.env.id.rpartition(":")
    top = module.split(".")[0]
    if not sep or spec.env.module_dir:
        return spec
    places = list(dict.fromkeys([Path.cwd().resolve(), Path(job_file).resolve().parent]))
    for place in places:  # here first, even if importable: `python -m` puts the cwd on the path
        if (place / f"{top}.py").is_file() or (place / top / "__init__.py").is_file():
            return spec.model_copy(update={"env": spec.env.model_copy(
                update={"module_dir": str(place)})})
    if importlib.util.find_spec(top) is not None:  # installed, or on PYTHONPATH
        return spec
    raise SpecError(f"env.id: cannot import module '{module}' for '{spec.env.id}': no {top}.py "
                    f"or {top}/ package in the current folder ({places[0]})"
                    + (f" or beside the job file ({places[1]})" if len(places) > 1 else "")
                    + ", and it is not installed (not on the Python path)")


def check_env_id(env_id: str, module_dir: str = "") -> None:
    """Raise a `SpecError` with close matches if `env_id` is not registered."""
    name = registered_id(env_id, module_dir)
    if name in gym.registry:
        return
    close = difflib.get_close_matches(name, list(gym.registry), n=3, cutoff=0.6)
    hint = f" (close matches: {', '.join(close)})" if close else ""
    raise SpecError(f"env.id: unknown environment '{name}'{hint}")


def is_mujoco(env_id: str, module_dir: str = "") -> bool:
    """Whether `env_id` is registered with a MuJoCo entry point (without importing MuJoCo)."""
    try:
        entry = gym.spec(registered_id(env_id, module_dir)).entry_point
    except (SpecError, gym.error.Error):
        return False  # make_env reports it
    return "mujoco" in (entry if isinstance(entry, str) else getattr(entry, "__module__", ""))


def make_env(spec: EnvSpec) -> gym.Env:
    """`gymnasium.make(spec.id, **spec.kwargs)`; a failure is a `SpecError` naming env.id."""
    if spec.is_atari:
        register_atari()
    check_env_id(spec.id, spec.module_dir)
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
    `escli.envs.mujoco` instead of gymnasium's own `step` (the same episodes, bit for bit).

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
    return direct_atari(env, spec) if spec.direct else None


def _direct_class(env: gym.Env, spec: EnvSpec):
    if not spec.direct or spec.is_atari or env.unwrapped is not env:
        return None
    if "mujoco" not in type(env).__module__:
        return None
    from escli.envs.mujoco import direct_class  # imports mujoco: only for MuJoCo envs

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
    kept: list[np.ndarray] = []
    steps = 0
    obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    while len(kept) < size:
        if rng.random() < prob:
            kept.append(np.array(obs, np.float32))  # a copy: direct envs reuse their buffer
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        steps += 1
        if terminated or truncated:
            obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
    return np.stack(kept), steps
