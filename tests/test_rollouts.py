"""`rollout()` itself: one episode, the code path shared by training and `es evaluate`."""

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding

from escli.policies import make_policy
from escli.rollouts import action_noise_rng, rollout
from escli.spec import PolicySpec


def _pendulum(action_noise_std=0.0):
    env = gym.make("InvertedPendulum-v5")
    spec = PolicySpec(action_noise_std=action_noise_std)
    policy = make_policy(spec, env.observation_space, env.action_space)
    theta_d = policy.init_theta(np.random.default_rng(0))
    policy.bind(theta_d)
    return env, policy


def test_action_noise_stream_is_not_the_environments():
    """gymnasium seeds its own stream as default_rng(seed) at reset(seed=seed); drawing
    action noise from the same numbers would correlate it with the reset state."""
    for seed in (0, 1, 12345):
        env_rng, _ = seeding.np_random(seed)
        env_draws = env_rng.standard_normal(8)
        assert np.array_equal(env_draws, np.random.default_rng(seed).standard_normal(8))
        assert not np.allclose(action_noise_rng(seed).standard_normal(8), env_draws)


def test_rollout_uses_the_action_noise_stream_and_is_a_function_of_its_seed():
    env, policy = _pendulum(action_noise_std=0.3)
    a = rollout(env, policy, seed=3, max_steps=200, action_noise_std=0.3)
    b = rollout(env, policy, seed=3, max_steps=200, action_noise_std=0.3)
    assert (a.ret, a.length) == (b.ret, b.length)
    # the same episode by hand, with the documented stream
    obs, _ = env.reset(seed=3)
    rng, ret, t = action_noise_rng(3), 0.0, 0
    low, high = env.action_space.low, env.action_space.high
    while t < 200:
        action = np.clip(policy.act(obs) + 0.3 * rng.standard_normal(1), low, high)
        obs, reward, terminated, truncated, _ = env.step(action)
        ret, t = ret + reward, t + 1
        if terminated or truncated:
            break
    assert (a.ret, a.length) == (ret, t)
    env.close()


def test_rollout_caps_steps_and_sums_the_observations_acted_on():
    env, policy = _pendulum()
    ep = rollout(env, policy, seed=0, max_steps=5, collect_obs=True)
    assert ep.length == 5 and ep.ret == 5.0  # +1 per step alive
    obs, _ = env.reset(seed=0)
    seen = [obs]
    for _ in range(4):
        obs = env.step(policy.act(obs))[0]
        seen.append(obs)
    np.testing.assert_allclose(ep.obs_sum_o, np.sum(seen, axis=0))
    np.testing.assert_allclose(ep.obs_sumsq_o, np.sum(np.square(seen), axis=0))
    env.close()


class _BrokenReset(gym.Wrapper):
    """InvertedPendulum-v5 whose reset state is NaN, as a broken simulator's would be."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return np.full_like(obs, np.nan), info


def test_a_non_finite_reset_state_is_a_nan_return_without_a_step():
    env, policy = _pendulum()
    broken = _BrokenReset(env)
    ep = rollout(broken, policy, seed=0, max_steps=50, collect_obs=True)
    assert np.isnan(ep.ret) and ep.length == 0
    assert not ep.obs_sum_o.any()  # nothing reached the statistics
    env.close()
