"""A small environment of our own, registered with gymnasium on import: a point mass on a plane
pushed towards a target. It is what a lab's environment looks like to `es`.

    import reach_env            # registers Reach-v0
    gymnasium.make("Reach-v0")

The job file names it `id = "reach_env:Reach-v0"` (gymnasium's `module:Id`): `es train` finds
this file in the current folder or beside the job file, without PYTHONPATH.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

DT = 0.1  # seconds per step
ARENA = 1.0  # positions and targets lie in [-ARENA, ARENA]²


class Reach(gym.Env):
    """Observation: position (2), velocity (2), target (2). Action: a force in [-1, 1]². Reward:
    minus the distance to the target, minus a small cost of the force. 100 steps an episode."""

    metadata = {"render_modes": []}

    def __init__(self, friction: float = 0.5):
        self.friction = friction
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(6,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.pos, self.vel, self.target = np.zeros(2), np.zeros(2), np.zeros(2)

    def _obs(self) -> np.ndarray:
        return np.concatenate([self.pos, self.vel, self.target])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-ARENA, ARENA, 2)
        self.vel = np.zeros(2)
        self.target = self.np_random.uniform(-ARENA, ARENA, 2)
        return self._obs(), {}

    def step(self, action):
        force = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.vel = (1.0 - self.friction * DT) * self.vel + DT * force
        self.pos = self.pos + DT * self.vel
        reward = -float(np.linalg.norm(self.pos - self.target)) - 0.01 * float(force @ force)
        return self._obs(), reward, False, False, {}


gym.register("Reach-v0", entry_point=Reach, max_episode_steps=100)
