"""Stepping MuJoCo directly, past gymnasium's Python layer, with the same episodes bit for bit.

A gymnasium v5 MuJoCo step is `mj_step` plus a good deal of Python: an action-shape check that
builds an array, `mj_rnePostConstraint` (force quantities that only Humanoid reads),
an observation assembled from fresh copies, reward terms through properties, and an info dict
that rollouts throw away. `DirectEnv` does the same arithmetic on the same `MjModel`/`MjData`
with preallocated buffers: the model file, the `reset` (gymnasium's own, so the reset noise is
drawn from the same stream) and every parameter (reward weights, health ranges, frame skip,
observation options) are the gymnasium environment's own, read from its instance.

It is used only where it was conformance-tested (tests/test_mujoco_direct.py runs both side
by side and asserts equal observations, rewards and terminations at every step): the
environments in `DIRECT`, the gymnasium and mujoco versions in `TESTED`, and `env.kwargs`
limited to the keys in `KWARGS`. Anything else goes through gymnasium; `env.direct = false`
turns it off.
"""

from __future__ import annotations

import importlib.metadata
from typing import Any

import mujoco
import numpy as np

TESTED = {"gymnasium": ("1.4.0",), "mujoco": ("4.0.1",)}
# keyword arguments whose effect DirectEnv reads from the gymnasium instance
KWARGS = frozenset({"forward_reward_weight", "ctrl_cost_weight", "healthy_reward",
                    "contact_cost_weight", "contact_cost_range",
                    "terminate_when_unhealthy", "healthy_state_range", "healthy_z_range",
                    "healthy_angle_range", "reset_noise_scale", "frame_skip",
                    "exclude_current_positions_from_observation"})


# gymnasium's control cost is `np.sum(np.square(action))`; `np.add.reduce` is the reduction
# `np.sum` calls, the same bits, without its Python wrapper (about 1 µs a step)
_sum = np.add.reduce


def _versions_tested() -> bool:
    return all(importlib.metadata.version(p) in ok for p, ok in TESTED.items())


class DirectEnv:
    """The `reset`/`step` of a gymnasium MuJoCo v5 environment `env` (its unwrapped instance),
    returning what it returns. `step` reuses one observation buffer: the caller must not keep
    the array across steps (rollouts copy it into the policy's input)."""

    forces = False  # whether the observation or reward reads cfrc_ext (mj_rnePostConstraint)

    def __init__(self, env):
        self.env = env  # gymnasium's instance: the model, the reset, the parameters
        self.model, self.data = env.model, env.data
        self.frame_skip, self.nu = env.frame_skip, env.model.nu
        self.observation_space, self.action_space = env.observation_space, env.action_space
        self.spec, self.unwrapped = env.spec, env
        self._info: dict[str, Any] = {}

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options=options)

    def _simulate(self, action) -> None:
        if np.shape(action) != (self.nu,):
            raise ValueError(f"Action dimension mismatch. Expected {(self.nu,)}, found "
                             f"{np.shape(action)}")
        self.data.ctrl[:] = action
        mujoco.mj_step(self.model, self.data, nstep=self.frame_skip)
        if self.forces:  # gymnasium calls it after every step; only cfrc_ext's readers need it
            mujoco.mj_rnePostConstraint(self.model, self.data)

    def close(self) -> None:
        self.env.close()


class _Locomotion(DirectEnv):
    """Hopper, Walker2d, HalfCheetah, Swimmer: forward velocity of qpos[0], observation
    qpos[k:] then qvel (clipped to ±10 for Hopper and Walker2d)."""

    skip: int  # qpos entries left out of the observation
    clip_velocity: bool

    def __init__(self, env):
        super().__init__(env)
        self.qpos, self.qvel = self.data.qpos, self.data.qvel
        k = self.skip if env._exclude_current_positions_from_observation else 0
        self._k = k
        n = self.model.nq - k
        self.obs = np.empty(n + self.model.nv)
        self._obs_pos, self._obs_vel = self.obs[:n], self.obs[n:]
        self._fw, self._cw = env._forward_reward_weight, env._ctrl_cost_weight
        self._dt = env.model.opt.timestep * env.frame_skip  # gymnasium's `dt`

    def _observe(self) -> np.ndarray:
        self._obs_pos[:] = self.qpos[self._k:]
        if self.clip_velocity:
            np.clip(self.qvel, -10, 10, out=self._obs_vel)
        else:
            self._obs_vel[:] = self.qvel
        return self.obs


class Hopper(_Locomotion):
    skip, clip_velocity = 1, True

    def __init__(self, env):
        super().__init__(env)
        self._hr, self._terminate = env._healthy_reward, env._terminate_when_unhealthy
        self._z_range, self._angle_range = env._healthy_z_range, env._healthy_angle_range
        self._state_range = getattr(env, "_healthy_state_range", None)  # Hopper only
        self._nq2 = self.model.nq - 2
        self._state = np.empty(self._nq2 + self.model.nv)
        self._scalar_range = self._state_range is not None and np.ndim(self._state_range) == 1

    def _is_healthy(self) -> bool:  # gymnasium's `is_healthy`, term by term
        z, angle = self.qpos[1:3]
        min_z, max_z = self._z_range
        min_angle, max_angle = self._angle_range
        if not (min_z < z < max_z and min_angle < angle < max_angle):
            return False
        min_state, max_state = self._state_range
        state = self._state  # state_vector()[2:]
        state[: self._nq2] = self.qpos[2:]
        state[self._nq2 :] = self.qvel
        if self._scalar_range:
            # all(lo < s < hi) for scalar bounds, as two reductions; a NaN makes min and max
            # NaN and the comparison False, as it makes gymnasium's elementwise test False
            return bool(min_state < state.min() and state.max() < max_state)
        return bool(np.all(np.logical_and(min_state < state, state < max_state)))

    def step(self, action):
        x_before = self.qpos[0]
        self._simulate(action)
        x_velocity = (self.qpos[0] - x_before) / self._dt
        healthy = self._is_healthy()
        rewards = self._fw * x_velocity + healthy * self._hr
        reward = rewards - self._cw * _sum(np.square(action))
        return self._observe(), reward, (not healthy) and self._terminate, False, self._info


class Walker2d(Hopper):
    def _is_healthy(self) -> bool:
        z, angle = self.qpos[1:3]
        min_z, max_z = self._z_range
        min_angle, max_angle = self._angle_range
        return (min_z < z < max_z) and (min_angle < angle < max_angle)


class HalfCheetah(_Locomotion):
    skip, clip_velocity = 1, False

    def step(self, action):
        x_before = self.qpos[0]
        self._simulate(action)
        x_velocity = (self.qpos[0] - x_before) / self._dt
        reward = self._fw * x_velocity - self._cw * _sum(np.square(action))
        return self._observe(), reward, False, False, self._info


class Swimmer(_Locomotion):
    skip, clip_velocity = 2, False

    def step(self, action):
        xy_before = self.qpos[0:2].copy()
        self._simulate(action)
        x_velocity, _ = (self.qpos[0:2] - xy_before) / self._dt
        reward = self._fw * x_velocity - self._cw * _sum(np.square(action))
        return self._observe(), reward, False, False, self._info


class Humanoid(DirectEnv):
    """Humanoid-v5: forward velocity of the centre of mass, an alive bonus, control and contact
    costs, and an observation of qpos[2:], qvel, cinert, cvel, qfrc_actuator and cfrc_ext. The
    contact forces need `mj_rnePostConstraint` after the step, as gymnasium calls it. The
    `include_*_in_observation` keys are not in KWARGS: their defaults (all in) are assumed."""

    forces = True

    def __init__(self, env):
        super().__init__(env)
        d = self.data
        self.qpos, self._xipos, self._ctrl, self._cfrc_ext = d.qpos, d.xipos, d.ctrl, d.cfrc_ext
        k = 2 if env._exclude_current_positions_from_observation else 0
        parts = [d.qpos[k:], d.qvel, d.cinert[1:], d.cvel[1:], d.qfrc_actuator[6:],
                 d.cfrc_ext[1:]]  # gymnasium's `_get_obs`, in its order: views into MjData
        self.obs = np.empty(sum(x.size for x in parts))
        ends = np.cumsum([0, *(x.size for x in parts)])
        self._copies = [(self.obs[lo:hi], x.reshape(-1))
                        for lo, hi, x in zip(ends[:-1], ends[1:], parts, strict=True)]
        self._mass, self._mass_sum = self.model.body_mass, self.model.body_mass.sum()
        self._fw, self._cw = env._forward_reward_weight, env._ctrl_cost_weight
        self._contact_w, self._contact_range = env._contact_cost_weight, env._contact_cost_range
        self._hr, self._terminate = env._healthy_reward, env._terminate_when_unhealthy
        self._z_range = env._healthy_z_range
        self._dt = env.model.opt.timestep * env.frame_skip  # gymnasium's `dt`

    def _mass_center(self) -> np.ndarray:  # gymnasium's humanoid_v5.mass_center, the same einsum
        return np.einsum("b,bj->j", self._mass, self._xipos)[0:2] / self._mass_sum

    def _is_healthy(self):  # gymnasium's `is_healthy`: a numpy bool
        min_z, max_z = self._z_range
        return min_z < self.qpos[2] < max_z

    def _observe(self) -> np.ndarray:
        for obs_part, source in self._copies:
            obs_part[:] = source
        return self.obs

    def step(self, action):
        xy_before = self._mass_center()
        self._simulate(action)
        x_velocity, _ = (self._mass_center() - xy_before) / self._dt
        healthy = self._is_healthy()
        rewards = self._fw * x_velocity + healthy * self._hr
        ctrl_cost = self._cw * _sum(np.square(self._ctrl))
        contact_cost = np.clip(self._contact_w * _sum(np.square(self._cfrc_ext), axis=None),
                               *self._contact_range)
        reward = rewards - (ctrl_cost + contact_cost)
        return self._observe(), reward, (not healthy) and self._terminate, False, self._info


class InvertedPendulum(DirectEnv):
    def __init__(self, env):
        super().__init__(env)
        nq = self.model.nq
        self.obs = np.empty(nq + self.model.nv)
        self._pos, self._vel = self.obs[:nq], self.obs[nq:]

    def step(self, action):
        self._simulate(action)
        self._pos[:] = self.data.qpos
        self._vel[:] = self.data.qvel
        obs = self.obs
        terminated = bool(not np.isfinite(obs).all() or (np.abs(obs[1]) > 0.2))
        return obs, int(not terminated), terminated, False, self._info


class InvertedDoublePendulum(DirectEnv):
    def step(self, action):
        self._simulate(action)
        x, _, y = self.data.site_xpos[0]
        obs = self.env._get_obs()
        terminated = bool(y <= 1)
        reward, _ = self.env._get_rew(x, y, terminated)
        return obs, reward, terminated, False, self._info


DIRECT = {  # gymnasium class (module, name) → its direct stepping
    ("gymnasium.envs.mujoco.hopper_v5", "HopperEnv"): Hopper,
    ("gymnasium.envs.mujoco.walker2d_v5", "Walker2dEnv"): Walker2d,
    ("gymnasium.envs.mujoco.half_cheetah_v5", "HalfCheetahEnv"): HalfCheetah,
    ("gymnasium.envs.mujoco.swimmer_v5", "SwimmerEnv"): Swimmer,
    ("gymnasium.envs.mujoco.humanoid_v5", "HumanoidEnv"): Humanoid,
    ("gymnasium.envs.mujoco.inverted_pendulum_v5", "InvertedPendulumEnv"): InvertedPendulum,
    ("gymnasium.envs.mujoco.inverted_double_pendulum_v5", "InvertedDoublePendulumEnv"):
        InvertedDoublePendulum,
}


def direct_class(env, kwargs: dict) -> type[DirectEnv] | None:
    """The direct stepping for gymnasium env `env` made with `kwargs`, or None where it was
    not conformance-tested."""
    u = env.unwrapped
    cls = DIRECT.get((type(u).__module__, type(u).__name__))
    if cls is None or not set(kwargs) <= KWARGS or u.render_mode is not None:
        return None
    return cls if _versions_tested() else None
