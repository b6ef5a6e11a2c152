"""EvoTorch: PGPE with ClipUp on its GymNE problem, with the settings of its rl_clipup.py example
(hyperparams.py), trained for a wall-clock budget; and the judge's loader of its snapshots.

GymNE runs its rollouts on `actors` Ray actors (the example's `num_actors="max"`: one per core,
so 2 here; 0 runs them in this process). The training clock counts `searcher.step()` only (Ray's
start-up before the first step is left out, as es's worker start is not: es's `time_s` starts
before its workers); a snapshot is `problem.save_solution(center)`, EvoTorch's own pickle of the
search distribution's centre as a policy module with its observation normalisation and action
clipping. Timesteps are GymNE's interaction count (every environment step of every rollout).
torch, Ray and EvoTorch are imported inside the functions.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np

from benchmarks.peers.common import (
    ENVS,
    TrainClock,
    marks_passed,
    policy_name,
    save_snapshot,
    snapshot_dir,
    snapshot_record,
)
from benchmarks.peers.hyperparams import settings


def _problem(env: str, actors: int, torch_threads: int):
    from evotorch.neuroevolution import GymNE

    hp = settings("evotorch", env)
    if actors > 0:
        import ray

        # Ray's workers inherit this process's environment: one BLAS/OpenMP thread each unless
        # told otherwise (a linear policy's forward pass is far below torch's threading grain)
        os.environ.update({k: str(torch_threads) for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS")})
        if not ray.is_initialized():
            ray.init(num_cpus=actors, include_dashboard=False, log_to_driver=False,
                     configure_logging=False)
    return GymNE(env=ENVS[env].env_id, network=hp["network"],
                 observation_normalization=hp["observation_normalization"],
                 decrease_rewards_by=hp["decrease_rewards_by"],
                 num_actors=actors if actors > 0 else None), hp


def _searcher(problem, hp: dict):
    from evotorch.algorithms import PGPE

    return PGPE(problem, popsize=hp["popsize"], center_learning_rate=hp["center_learning_rate"],
                stdev_learning_rate=hp["stdev_learning_rate"],
                stdev_max_change=hp["stdev_max_change"], optimizer=hp["optimizer"],
                optimizer_config={"max_speed": hp["max_speed"], "momentum": hp["momentum"]},
                radius_init=hp["radius_init"], num_interactions=hp["num_interactions"],
                popsize_max=hp["popsize_max"], distributed=False)


def train(rd: Path, env: str, seed: int, budget_s: float, n: int, torch_threads: int,
          actors: int) -> dict:
    import torch

    torch.set_num_threads(torch_threads)
    # the global generators: EvoTorch 0.6.1's actors call `Problem.seed`, which does not exist,
    # where the problem has a generator of its own (`problem.manual_seed`); PGPE's samples and
    # the actors' seeds are drawn from the global torch generator instead
    torch.manual_seed(seed)
    np.random.seed(seed)
    problem, hp = _problem(env, actors, torch_threads)
    searcher = _searcher(problem, hp)
    snapshot_dir(rd).mkdir(parents=True, exist_ok=True)
    clock, taken, generations = TrainClock(), 0, 0

    def save(index: int) -> None:
        name = policy_name(index, "evotorch", ".pickle")
        problem.save_solution(searcher.status["center"], snapshot_dir(rd) / name)
        save_snapshot(rd, snapshot_record(index, budget_s, n, clock.elapsed(),
                                          problem.interaction_count, 1, name,
                                          generation=generations))

    clock.start()
    while clock.elapsed() < budget_s:
        searcher.step()
        generations += 1
        clock.pause()
        due = marks_passed(clock.elapsed(), budget_s, n)
        if taken < due < n:
            save(due)
            taken = due
        clock.resume()
    clock.pause()
    save(n)
    if actors > 0:
        problem.kill_actors()
    return {"stop": "wall-clock budget", "train_seconds": round(clock.elapsed(), 3),
            "timesteps": int(problem.interaction_count), "generations": generations}


def load_policy(rd: Path, env: str, snap: dict):
    """(env, act, begin_episode): the pickled policy module (observation normalisation and
    action clipping inside), its output as the action, as GymNE acts."""
    import gymnasium as gym
    import torch

    with open(snapshot_dir(rd) / snap["policy"], "rb") as f:
        policy = pickle.load(f)["policy"]
    policy.eval()

    def act(obs):
        with torch.no_grad():
            return policy(torch.as_tensor(obs, dtype=torch.float32)).numpy()
    return gym.make(ENVS[env].env_id), act, None
