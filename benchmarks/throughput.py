"""Throughput: `es train` steps/s against the machine's ceiling for the same env and cores.

The ceiling is W independent processes, each a plain loop of `gymnasium.make(id)` stepping a
numpy 64-64 tanh MLP of random weights, resets included. The weights are drawn as ES draws its
first population, normc θ0 plus σ = 0.02 Gaussian noise, a new draw per episode (from a pool
made before the clock starts): MuJoCo's cost per step depends on the actions, and a fixed θ0
alone acts almost not at all (output column norm 0.01). The second table measures that
effect: the same loop, in one process, alternating θ0 and θ0 ± σε episodes; a θ0-only
ceiling would charge the difference to es as overhead. `es train` runs the same env with W
workers and 40 pairs for the same wall time; its steps/s come from its own counters
(progress.csv, first iteration excluded). The machine's speed drifts (a shared VM: by 10 to 25 %
within minutes), so each `es` run is sandwiched between two ceiling runs, C E C E … C, and its ratio
is taken against the mean of its two neighbours; the reported ratio is the median of rounds.
The es policies also learn during the run, which the ceiling's do not; that difference stays.

The raw ceiling is the same loop without gymnasium: per step the same MLP, `data.ctrl[:] = a`,
`mujoco.mj_step(model, data, nstep=frame_skip)` (and `mj_rnePostConstraint` for Humanoid, whose
observation has the contact forces) and the observation built into a preallocated
buffer (`escli.envs.mujoco`'s `_observe`), episodes ended by the environment's health check
and its 1,000-step limit, reset by gymnasium's own `reset`. Nothing cheaper gives the same
episodes, so es/raw is the share of the physics' rate that es keeps, and es/ceiling can reach
at most raw/ceiling (the raw column over the ceiling column, with the policy's cost in both):
1.15 needs es/raw of at least 1.15 / (raw/ceiling). Each es run sits between ceiling and raw
runs (C R E C R E … C R).

    python -m benchmarks.throughput [--seconds 10] [--rounds 3] [--envs Hopper-v5 ...] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from benchmarks._common import (
    es_run_rows,
    print_table,
    process_rate,
    save,
    steady_rate,
    vs_neighbours,
)

ENVS = ("Hopper-v5", "HalfCheetah-v5", "Walker2d-v5")
SIGMA, POOL = 0.02, 64  # the jobs' σ; perturbed weight sets a ceiling process cycles through


def _ceiling_loop(env_id: str, seconds: float, seed: int, out) -> None:
    import gymnasium as gym
    import numpy as np


    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    o, a = env.observation_space.shape[0], env.action_space.shape[0]
    theta0 = _theta0(rng, o, a)
    pool = [[(p + SIGMA * rng.standard_normal(p.shape)).astype(np.float32) for p in theta0]
            for _ in range(POOL)]
    obs, _ = env.reset(seed=seed)
    w1, b1, w2, b2, w3, b3 = pool[0]
    steps, episodes, end = 0, 0, time.perf_counter() + seconds
    while time.perf_counter() < end:
        for _ in range(50):
            x = np.asarray(obs, np.float32)
            act = np.tanh(np.tanh(x @ w1 + b1) @ w2 + b2) @ w3 + b3
            obs, _, terminated, truncated, _ = env.step(act)
            steps += 1
            if terminated or truncated:
                obs, _ = env.reset()
                episodes += 1
                w1, b1, w2, b2, w3, b3 = pool[episodes % POOL]
    out.put(steps)


def _raw_loop(env_id: str, seconds: float, seed: int, out) -> None:
    import gymnasium as gym
    import mujoco
    import numpy as np

    from escli.envs.mujoco import DIRECT

    env = gym.make(env_id)
    u = env.unwrapped
    direct = DIRECT[type(u).__module__, type(u).__name__](u)
    model, data, nstep, limit = u.model, u.data, u.frame_skip, env.spec.max_episode_steps
    healthy = getattr(direct, "_is_healthy", lambda: True)
    rng = np.random.default_rng(seed)
    o, a = env.observation_space.shape[0], env.action_space.shape[0]
    theta0 = _theta0(rng, o, a)
    pool = [[(p + SIGMA * rng.standard_normal(p.shape)).astype(np.float32) for p in theta0]
            for _ in range(POOL)]
    u.reset(seed=seed)
    obs = direct._observe()
    w1, b1, w2, b2, w3, b3 = pool[0]
    steps, episodes, t, end = 0, 0, 0, time.perf_counter() + seconds
    while time.perf_counter() < end:
        for _ in range(50):
            x = np.asarray(obs, np.float32)
            data.ctrl[:] = np.tanh(np.tanh(x @ w1 + b1) @ w2 + b2) @ w3 + b3
            mujoco.mj_step(model, data, nstep=nstep)
            if direct.forces:  # Humanoid's observation has the contact forces
                mujoco.mj_rnePostConstraint(model, data)
            obs = direct._observe()
            steps, t = steps + 1, t + 1
            if t == limit or not healthy():
                u.reset()
                obs, t, episodes = direct._observe(), 0, episodes + 1
                w1, b1, w2, b2, w3, b3 = pool[episodes % POOL]
    out.put(steps)


def _theta0(rng, obs_dim: int, act_dim: int) -> list:
    """normc-initialised 64-64 MLP parameters (w1, b1, w2, b2, w3, b3), as ES starts."""
    import numpy as np

    from escli.policies import normc

    return [normc(rng, (obs_dim, 64), 1.0), np.zeros(64), normc(rng, (64, 64), 1.0),
            np.zeros(64), normc(rng, (64, act_dim), 0.01), np.zeros(act_dim)]


def physics_row(env_id: str, episodes: int) -> dict:
    """Per-step cost of the plain loop with θ0 weights against θ0 ± σε weights, alternating
    episodes in one process (same seeds, same code: only the actions differ)."""
    import gymnasium as gym
    import numpy as np


    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    o, a = env.observation_space.shape[0], env.action_space.shape[0]
    theta0 = _theta0(rng, o, a)
    cost = {"θ0": [0, 0.0], "θ0 ± σε": [0, 0.0]}
    for k in range(episodes):
        perturbed = [p + SIGMA * rng.standard_normal(p.shape) for p in theta0]
        for name, ws in (("θ0", theta0), ("θ0 ± σε", perturbed)):
            w1, b1, w2, b2, w3, b3 = (p.astype(np.float32) for p in ws)
            obs, _ = env.reset(seed=k)
            t0, done, n = time.perf_counter(), False, 0
            while not done:
                act = np.tanh(np.tanh(np.asarray(obs, np.float32) @ w1 + b1) @ w2 + b2) @ w3 + b3
                obs, _, terminated, truncated, _ = env.step(act)
                done, n = terminated or truncated, n + 1
            cost[name][0] += n
            cost[name][1] += time.perf_counter() - t0
    us = {name: 1e6 * s / n for name, (n, s) in cost.items()}
    return {"env": env_id, "episodes each": episodes, "µs/step, θ0": f"{us['θ0']:.1f}",
            "µs/step, θ0 ± σε": f"{us['θ0 ± σε']:.1f}",
            "θ0 ± σε / θ0": f"{us['θ0 ± σε'] / us['θ0']:.3f}"}


def ceiling(env_id: str, workers: int, seconds: float, loop=_ceiling_loop) -> float:
    """Steps/s of `workers` processes each running `loop` (the gymnasium or the raw one)."""
    return process_rate(loop, workers, seconds, env_id)


def sandwich(env_id: str, workers: int, seconds: float, population: int,
             rounds: int) -> tuple[list[float], list[float], list[list[dict]]]:
    """C R E C R E … C R: gymnasium and raw ceiling steps/s (rounds + 1 runs each) and the es
    runs' progress rows between them; es run r is compared with ceiling runs r and r + 1."""
    ceilings, raws, runs = [], [], []
    for r in range(rounds + 1):
        ceilings.append(ceiling(env_id, workers, seconds))
        raws.append(ceiling(env_id, workers, seconds, _raw_loop))
        if r < rounds:
            runs.append(es_run_rows(env_id, workers, seconds, population))
    return ceilings, raws, runs


def ratios(ceilings: list[float], runs: list[list[dict]]) -> list[float]:
    """es steps/s over the mean of its two neighbouring ceiling runs, per round."""
    return vs_neighbours([steady_rate(rows) for rows in runs], ceilings)


def row(env_id: str, workers: int, seconds: float, population: int, rounds: int) -> dict:
    ceilings, raws, runs = sandwich(env_id, workers, seconds, population, rounds)
    got, raw = ratios(ceilings, runs), ratios(raws, runs)
    return {"env": env_id, "W": workers,
            "ceiling steps/s": f"{statistics.median(ceilings):,.0f}",
            "raw steps/s": f"{statistics.median(raws):,.0f}",
            "es steps/s": f"{statistics.median(steady_rate(r) for r in runs):,.0f}",
            "es/ceiling": f"{statistics.median(got):.3f}",
            "rounds (min-max)": f"{min(got):.3f}-{max(got):.3f}",
            "es/raw": f"{statistics.median(raw):.3f}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--population", type=int, default=40)
    ap.add_argument("--envs", nargs="+", default=list(ENVS))
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    if args.smoke:
        args.seconds, args.rounds, args.population = 1.0, 1, 4
    rows = [row(env_id, workers, args.seconds, args.population, args.rounds)
            for env_id in args.envs for workers in (1, 2)]
    at_two = [float(r["es/ceiling"]) for r in rows if r["W"] == 2]
    raw_two = [float(r["es/raw"]) for r in rows if r["W"] == 2]
    rows += [physics_row(env_id, 2 if args.smoke else 30) for env_id in args.envs]
    print_table([r for r in rows if "W" in r])
    print_table([r for r in rows if "W" not in r])
    print(f"es/raw at W=2 (worst env, median of rounds): {min(raw_two):.3f} (target >= 0.90)")
    save("throughput", " ".join(["python -m benchmarks.throughput", *sys.argv[1:]]), rows,
         "es/ceiling at W=2 (worst env, median of rounds)", min(at_two), args.smoke)


if __name__ == "__main__":
    main()
