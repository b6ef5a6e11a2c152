"""The rollout environment: same dynamics and rewards as `gymnasium.make`, fewer layers."""

import gymnasium as gym
import numpy as np
import pytest

from escli.envs import make_env, make_rollout_env
from escli.errors import SpecError
from escli.spec import EnvSpec


@pytest.mark.parametrize("env_id", ["Hopper-v5", "HalfCheetah-v5", "InvertedPendulum-v5"])
def test_fast_path_gives_the_returns_of_plain_gymnasium(env_id):
    """The wrappers peeled off (the direct MuJoCo stepping has its own conformance test)."""
    plain = gym.make(env_id)
    fast, limit = make_rollout_env(EnvSpec(id=env_id, direct=False))
    assert limit == plain.spec.max_episode_steps and type(fast) is type(plain.unwrapped)
    rng = np.random.default_rng(0)
    for seed in range(3):
        actions = rng.uniform(-1, 1, size=(limit + 5, *plain.action_space.shape)) * 0.3
        results = []
        for env in (plain, fast):
            obs, _ = env.reset(seed=seed)
            ret, steps, trace = 0.0, 0, [obs]
            for a in actions[:limit]:  # we enforce the limit the TimeLimit wrapper would
                obs, r, terminated, truncated, _ = env.step(a.astype(np.float32))
                ret, steps = ret + r, steps + 1
                trace.append(obs.copy())
                if terminated or truncated:
                    break
            results.append((ret, steps, np.array(trace)))
        assert results[0][0] == results[1][0] and results[0][1] == results[1][1]
        np.testing.assert_array_equal(results[0][2], results[1][2])


def test_wrappers_that_change_observations_are_kept():
    """On the gymnasium path (`direct = false`; the direct one copies the stack's spaces) the
    rollout env is the Atari stack itself: its observations are 4 stacked 84×84 frames in
    [0, 1], not the ALE's 210×160 colour screens."""
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    env, limit = make_rollout_env(EnvSpec(id="ALE/Pong-v5", direct=False))
    assert isinstance(env, FrameStackObservation) and limit is None
    assert any(isinstance(w, AtariPreprocessing) for w in _chain(env))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(0)
    assert np.shape(obs) == (4, 84, 84) and np.min(obs) >= 0.0 and np.max(obs) <= 1.0


def _chain(env):
    while hasattr(env, "env"):
        yield env
        env = env.env


def test_module_prefixed_ids_import_the_module():
    with pytest.raises(SpecError, match="cannot import module 'no_such_module'"):
        make_env(EnvSpec(id="no_such_module:Thing-v0"))
    with pytest.raises(SpecError, match="close matches: Hopper-v5"):
        make_env(EnvSpec(id="Hoper-v5"))
