"""Atari stepping: `es`'s direct ALE path against the gymnasium wrapper stack it replaces.

Both run Pong (ALE/Pong-v5, `make_atari`'s settings: frame skip 4, up to 30 no-ops, FIRE at
reset, 84×84 grey, 4 stacked frames) with the same seeded random actions, in one process,
alternating G D G D … G for `--rounds` rounds of `--seconds` each, so a drift of the machine
hits both; each direct run is compared with the mean of its two neighbours. No policy: this
measures the environment side of an agent step only (tests/test_atari_direct.py shows the two
give the same frames bit for bit).

    python -m benchmarks.atari_preprocessing [--seconds S] [--rounds R] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from benchmarks._common import print_table, save, vs_neighbours
from escli.envs import make_env, make_rollout_env
from escli.spec import EnvSpec

SPEC = EnvSpec(id="ALE/Pong-v5")


def agent_steps_per_s(env, seconds: float) -> float:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    t0, n = time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        _, _, terminated, truncated, _ = env.step(int(rng.integers(6)))
        n += 1
        if terminated or truncated:
            env.reset(seed=n)
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    a = ap.parse_args()
    seconds, rounds = (0.5, 1) if a.smoke else (a.seconds, a.rounds)
    wrapped, direct = make_env(SPEC), make_rollout_env(SPEC)[0]
    gym_rates = [agent_steps_per_s(wrapped, seconds)]
    direct_rates = []
    for _ in range(rounds):
        direct_rates.append(agent_steps_per_s(direct, seconds))
        gym_rates.append(agent_steps_per_s(wrapped, seconds))
    got = vs_neighbours(direct_rates, gym_rates)
    fs = SPEC.frame_skip
    rows = [{"env": SPEC.id, "gymnasium steps/s": f"{statistics.median(gym_rates):,.0f}",
             "direct steps/s": f"{statistics.median(direct_rates):,.0f}",
             "direct frames/s": f"{fs * statistics.median(direct_rates):,.0f}",
             "direct/gymnasium": f"{statistics.median(got):.3f}",
             "rounds (min-max)": f"{min(got):.3f}-{max(got):.3f}"}]
    print_table(rows)
    save("atari_preprocessing",
         f"python -m benchmarks.atari_preprocessing --seconds {a.seconds:g} --rounds {a.rounds}",
         rows, "direct/gymnasium agent steps/s, Pong (median of rounds)",
         statistics.median(got), a.smoke)


if __name__ == "__main__":
    main()
