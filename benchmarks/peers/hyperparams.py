"""The peers' settings, copied as values from where each method's users get them. Plain data: the
method modules turn the names (`"relu"`, `"lin_2.5e-4"`) into objects.

Stable-Baselines3: rl-baselines3-zoo (github.com/DLR-RM/rl-baselines3-zoo), hyperparams/ppo.yml
and hyperparams/sac.yml, as read at commit 208b6fd (ppo.yml) and c94924e (sac.yml). The zoo
tunes the MuJoCo v4 environments (ppo.yml: `Hopper-v4`, `Humanoid-v4`, in its "Tuned" block);
sac.yml's copy read keys them `Hopper-v3`/`Humanoid-v3` under `&mujoco-defaults` (n_timesteps 1e6,
learning_starts 10000; Humanoid n_timesteps 2e6), SB3's defaults for everything else. We use
them unchanged on v5, as the zoo carries v3 values over to v4. `normalize: true` is the zoo's
VecNormalize of observations and rewards with the algorithm's gamma (exp_manager.py,
"Use the same discount factor as for the algorithm"). Pong is the zoo's `atari` entry
(AtariWrapper, 4 stacked frames), which it runs on PongNoFrameskip-v4: ALE/Pong-v5 with
common.ATARI_KWARGS is that environment.

EvoTorch: examples/scripts/rl_clipup.py of github.com/nnaisense/evotorch (the ClipUp paper's
experiments, Toklu et al. 2020, ported to gymnasium v4), its `humanoid` named config for Humanoid
and, since it has no Hopper config, its `walker` config (Walker2d-v4: the same alive bonus of 1
per step as Hopper, a linear policy) for Hopper; plus the script's defaults: ClipUp with
momentum 0.9 and a step of 0.75 x max_speed, radius_init = 15 x max_speed, stdev_learning_rate
0.1, stdev_max_change 0.2, observation normalisation. examples/scripts/rl_gym.py, EvoTorch's
short Humanoid example, uses the same values but radius_init 0.27 and no stdev_max_change.
"""

from __future__ import annotations

from typing import Any

_ZOO_MUJOCO_POLICY = {"log_std_init": -2, "ortho_init": False, "activation_fn": "relu",
                      "net_arch": {"pi": [256, 256], "vf": [256, 256]}}

PPO: dict[str, dict[str, Any]] = {
    # ppo.yml, Hopper-v4
    "hopper": {"normalize": True, "n_envs": 1, "policy": "MlpPolicy", "n_timesteps": 1e6,
               "batch_size": 32, "n_steps": 512, "gamma": 0.999, "learning_rate": 9.80828e-05,
               "ent_coef": 0.00229519, "clip_range": 0.2, "n_epochs": 5, "gae_lambda": 0.99,
               "max_grad_norm": 0.7, "vf_coef": 0.835671, "policy_kwargs": _ZOO_MUJOCO_POLICY},
    # ppo.yml, Humanoid-v4
    "humanoid": {"normalize": True, "n_envs": 1, "policy": "MlpPolicy", "n_timesteps": 1e7,
                 "batch_size": 256, "n_steps": 512, "gamma": 0.95, "learning_rate": 3.56987e-05,
                 "ent_coef": 0.00238306, "clip_range": 0.3, "n_epochs": 5, "gae_lambda": 0.9,
                 "max_grad_norm": 2, "vf_coef": 0.431892, "policy_kwargs": _ZOO_MUJOCO_POLICY},
    # ppo.yml, atari (env_wrapper AtariWrapper, frame_stack 4)
    "pong": {"atari_wrapper": True, "frame_stack": 4, "policy": "CnnPolicy", "n_envs": 8,
             "n_steps": 128, "n_epochs": 4, "batch_size": 256, "n_timesteps": 1e7,
             "learning_rate": "lin_2.5e-4", "clip_range": "lin_0.1", "vf_coef": 0.5,
             "ent_coef": 0.01},
}

SAC: dict[str, dict[str, Any]] = {
    # sac.yml, &mujoco-defaults (Hopper)
    "hopper": {"policy": "MlpPolicy", "n_timesteps": 1e6, "learning_starts": 10_000},
    # sac.yml, Humanoid: <<: *mujoco-defaults, n_timesteps 2e6
    "humanoid": {"policy": "MlpPolicy", "n_timesteps": 2e6, "learning_starts": 10_000},
}


def _clipup(env: str, popsize: int, popsize_max: int, decrease_rewards_by: float,
            max_speed: float = 0.015) -> dict[str, Any]:
    return {"env": env, "network": "Linear(obs_length, act_length)",
            "observation_normalization": True, "decrease_rewards_by": decrease_rewards_by,
            "popsize": popsize, "popsize_max": popsize_max,
            "num_interactions": int(0.75 * 1000 * popsize), "optimizer": "clipup",
            "max_speed": max_speed, "center_learning_rate": 0.75 * max_speed, "momentum": 0.9,
            "radius_init": 15 * max_speed, "stdev_learning_rate": 0.1, "stdev_max_change": 0.2}


EVOTORCH: dict[str, dict[str, Any]] = {
    "hopper": _clipup("rl_clipup.py walker (Walker2d-v4)", popsize=100, popsize_max=800,
                      decrease_rewards_by=1.0),
    "humanoid": _clipup("rl_clipup.py humanoid (Humanoid-v4)", popsize=200, popsize_max=3200,
                        decrease_rewards_by=5.0),
}

TABLES = {"ppo": PPO, "sac": SAC, "evotorch": EVOTORCH}


def settings(method: str, env: str) -> dict[str, Any]:
    """The method's settings for an env (a copy); es's are its packaged job's."""
    return dict(TABLES[method][env])


def linear_schedule_start(value: Any) -> float | None:
    """The zoo's `lin_X` schedule string → X (it decays linearly from X to 0 over the zoo's
    n_timesteps); None for a constant."""
    if isinstance(value, str) and value.startswith("lin_"):
        return float(value.removeprefix("lin_"))
    return None


def has_schedule(hp: dict[str, Any]) -> bool:
    return any(linear_schedule_start(v) is not None for v in hp.values())
