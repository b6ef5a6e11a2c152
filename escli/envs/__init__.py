"""Environments: building them from `[env]` (`build`), the Atari setup (`atari`) and MuJoCo
stepped directly (`mujoco`; imported only for a MuJoCo environment, since it loads MuJoCo).

    build   make_env, make_rollout_env, stepping, check_env_id, registered_id, is_mujoco,
            episode_limit, collect_reference_batch
    atari   make_atari, FireReset, AtariDirect, direct_atari, ATARI_MAX_FRAMES
    mujoco  DirectEnv and one class per Table 1 v5 environment, direct_class
"""

from escli.envs.atari import ATARI_MAX_FRAMES, FireReset, make_atari
from escli.envs.build import (
    check_env_id,
    collect_reference_batch,
    episode_limit,
    is_mujoco,
    make_env,
    make_rollout_env,
    registered_id,
    resolve_module,
    stepping,
)

__all__ = ["ATARI_MAX_FRAMES", "FireReset", "check_env_id", "collect_reference_batch",
           "episode_limit", "is_mujoco", "make_atari", "make_env", "make_rollout_env",
           "registered_id", "resolve_module", "stepping"]
