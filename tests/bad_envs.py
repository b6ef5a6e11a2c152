"""Environments a user might bring that es cannot train as they are: a Dict observation, a
MultiDiscrete action, a step that raises. Imported by tests/test_examples.py as `bad_envs:…`."""

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class DictObs(gym.Env):
    observation_space = spaces.Dict({"a": spaces.Box(-1, 1, (2,))})
    action_space = spaces.Box(-1, 1, (1,))
    def reset(self, *, seed=None, options=None):
        return {"a": np.zeros(2)}, {}
    def step(self, a):
        return {"a": np.zeros(2)}, 0.0, False, False, {}

class MultiDisc(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,))
    action_space = spaces.MultiDiscrete([3, 3])
    def reset(self, *, seed=None, options=None):
        return np.zeros(2), {}
    def step(self, a):
        return np.zeros(2), 0.0, False, False, {}

class Raises(gym.Env):
    observation_space = spaces.Box(-1, 1, (2,))
    action_space = spaces.Box(-1, 1, (1,))
    def reset(self, *, seed=None, options=None):
        return np.zeros(2), {}
    def step(self, a):
        raise RuntimeError("the simulator lost its mind")

gym.register("DictObs-v0", entry_point=DictObs, max_episode_steps=10)
gym.register("MultiDisc-v0", entry_point=MultiDisc, max_episode_steps=10)
gym.register("Raises-v0", entry_point=Raises, max_episode_steps=10)
