"""The direct MuJoCo stepping gives gymnasium's episodes bit for bit (conformance).

Both run side by side from the same seeded resets and the same actions; observations, rewards,
`terminated` and `truncated` must be equal at every step. Actions come from a seeded uniform
stream and from a policy-like MLP (θ0 plus noise, bins or continuous heads), which drives the
body into the falls and the saturations a trained policy produces.
"""

import gymnasium as gym
import numpy as np
import pytest

from escli.envs import make_rollout_env, stepping
from escli.envs import mujoco as mujoco_direct
from escli.policies import make_policy
from escli.spec import EnvSpec, PolicySpec

ENVS = ["Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Swimmer-v5", "InvertedPendulum-v5",
        "InvertedDoublePendulum-v5", "Humanoid-v5"]
STEPS = 400  # per episode at most (the env limits are 1000)


def _pair(env_id, kwargs=None):
    kwargs = kwargs or {}
    reference = gym.make(env_id, **kwargs).unwrapped  # gymnasium's own step
    direct, _ = make_rollout_env(EnvSpec(id=env_id, kwargs=kwargs))
    assert isinstance(direct, mujoco_direct.DirectEnv), type(direct)
    return reference, direct


def _same_episode(reference, direct, seed, act):
    o1, _ = reference.reset(seed=seed)
    o2, _ = direct.reset(seed=seed)
    assert np.array_equal(o1, o2)
    for t in range(STEPS):
        a = act(o1, t)
        o1, r1, term1, trunc1, _ = reference.step(a)
        o2, r2, term2, trunc2, _ = direct.step(a)
        assert np.array_equal(o1, o2), (seed, t)
        assert type(r1) is type(r2), (seed, t, type(r1), type(r2))  # np.float64, or int
        assert np.float64(r1).tobytes() == np.float64(r2).tobytes(), (seed, t)  # the same bits
        assert (term1, trunc1) == (term2, trunc2), (seed, t)
        if term1:
            return t + 1
    return STEPS


@pytest.mark.parametrize("env_id", ENVS)
def test_random_actions_give_the_same_episodes(env_id):
    reference, direct = _pair(env_id)
    rng = np.random.default_rng(0)
    space = reference.action_space
    for seed in range(12):
        _same_episode(reference, direct, seed, lambda o, t: rng.uniform(
            space.low, space.high).astype(np.float32))
    reference.close()
    direct.close()


@pytest.mark.parametrize("env_id", ENVS)
@pytest.mark.parametrize("action", ["continuous", "bins"])
def test_policy_like_actions_give_the_same_episodes(env_id, action):
    reference, direct = _pair(env_id)
    policy = make_policy(PolicySpec(action=action), reference.observation_space,
                         reference.action_space)
    rng = np.random.default_rng(1)
    theta0 = policy.init_theta(rng)
    lengths = []
    for seed in range(4):
        theta_d = (theta0 + 0.5 * rng.standard_normal(theta0.size)).astype(np.float32)
        policy.bind(theta_d)
        policy.begin_episode()
        lengths.append(_same_episode(reference, direct, 100 + seed,
                                     lambda o, t: np.asarray(policy.act(o)).copy()))
    assert sum(lengths) > 4  # the episodes did run
    reference.close()
    direct.close()


def test_kwargs_it_reads_from_the_instance():
    kwargs = {"ctrl_cost_weight": 0.01, "healthy_reward": 2.0, "reset_noise_scale": 0.02,
              "exclude_current_positions_from_observation": False, "frame_skip": 2}
    reference, direct = _pair("Hopper-v5", kwargs)
    rng = np.random.default_rng(2)
    for seed in range(4):
        _same_episode(reference, direct, seed, lambda o, t: rng.uniform(-1, 1, 3).astype(np.float32))


def test_humanoid_on_the_ground_with_the_contact_cost_clipped():
    """A Humanoid that may lie down (health range wide) runs whole episodes in contact with the
    floor, where the contact cost meets its clip; the positions stay in the observation."""
    kwargs = {"healthy_z_range": (-10.0, 10.0), "contact_cost_weight": 5e-4,
              "contact_cost_range": (0.0, 0.5), "exclude_current_positions_from_observation": False}
    reference, direct = _pair("Humanoid-v5", kwargs)
    rng = np.random.default_rng(3)
    clipped = []
    for seed in range(2):
        def act(o, t):
            clipped.append(reference.contact_cost == 0.5)  # the step before, as gymnasium saw it
            return rng.uniform(-0.4, 0.4, 17).astype(np.float32)
        assert _same_episode(reference, direct, seed, act) == STEPS
    assert any(clipped) and not all(clipped)
    assert direct.obs.size == reference.observation_space.shape[0] == 350


@pytest.mark.parametrize("state_range", [None, ([-100.0] * 10, [100.0] * 10), (-0.5, 0.5)])
def test_hopper_health_agrees_on_odd_states(state_range):
    """The health test by two reductions (scalar bounds) or elementwise (array bounds) says
    what gymnasium's says, for states in range, out of range, infinite and NaN."""
    kwargs = {} if state_range is None else {"healthy_state_range": state_range}
    reference, direct = _pair("Hopper-v5", kwargs)
    reference.reset(seed=0)
    for index, value in [(None, None), (4, 150.0), (4, -0.7), (7, np.inf), (7, -np.inf),
                         (5, np.nan), (1, np.nan)]:
        qpos, qvel = reference.init_qpos.copy(), reference.init_qvel.copy()
        if index is not None:
            (qpos if index < qpos.size else qvel)[index % qpos.size] = value
        reference.set_state(qpos, qvel)
        direct.unwrapped.set_state(qpos, qvel)
        assert direct._is_healthy() == reference.is_healthy, (index, value)


def test_gymnasium_where_not_conformance_tested():
    assert stepping(gym.make("Hopper-v5"), EnvSpec(id="Hopper-v5")) == "direct MuJoCo"
    for spec in (EnvSpec(id="Hopper-v5", direct=False), EnvSpec(id="Ant-v5"),
                 EnvSpec(id="Hopper-v5", kwargs={"xml_file": "hopper.xml"}),
                 EnvSpec(id="CartPole-v1")):
        env, _ = make_rollout_env(spec)
        assert not isinstance(env, mujoco_direct.DirectEnv), spec
        assert stepping(gym.make(spec.id, **spec.kwargs), spec) == "gymnasium"
        env.close()
