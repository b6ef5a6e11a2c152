"""Humanoid-v5: es's direct MuJoCo step against gymnasium's, side by side.

Humanoid's cost is mostly physics (five `mj_step`s and the `mj_rnePostConstraint` its contact
forces need); the direct step (`escli.envs.mujoco.Humanoid`, conformance-tested bit for bit in
tests/test_mujoco_direct.py) removes gymnasium's Python around it: the observation's six fresh
copies and concatenation, the reward terms through properties, the info dict. Two measurements,
each alternating the two paths (G D G D … G) so the machine's drift hits both, each D compared
with the mean of its two neighbours, the median over rounds reported:

- the environment side, in one single-threaded process: `step` of gymnasium's `HumanoidEnv`
  against the direct `step`, the same seeded resets and actions (uniform in ±0.4, the falls a
  fresh policy makes), resets outside the clock; µs per step;
- end to end: `es train jobs/beyond/humanoid.toml` (the shipped job, its linear policy and 230
  pairs) with 2 workers for the same wall time, `env.direct = false` against `true`, the same
  seed and so the same episodes; steps/s from progress.csv, the first iteration excluded.

    python -m benchmarks.humanoid_step [--seconds 30] [--rounds 3] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # as a worker runs
    os.environ[_var] = "1"
import numpy as np  # noqa: E402  (after the thread settings, which numpy reads on import)

from benchmarks._common import print_table, save, spec_run_rows, steady_rate, vs_neighbours  # noqa: E402

JOB = Path(__file__).resolve().parents[1] / "jobs" / "beyond" / "humanoid.toml"
ENV = "Humanoid-v5"


def step_us(direct: bool, episodes: int) -> tuple[float, list[float]]:
    """µs per `step` over `episodes` seeded episodes (resets not timed), and their returns."""
    from escli.envs import make_rollout_env
    from escli.envs.mujoco import DirectEnv
    from escli.spec import EnvSpec

    env, _ = make_rollout_env(EnvSpec(id=ENV, direct=direct))
    env = env if direct else env.unwrapped  # gymnasium's own step, no wrappers
    assert isinstance(env, DirectEnv) == direct, type(env)
    rng = np.random.default_rng(0)
    seconds, steps, returns = 0.0, 0, []
    for seed in range(episodes):
        env.reset(seed=seed)
        actions = rng.uniform(-0.4, 0.4, (1000, 17)).astype(np.float32)
        total, t0 = 0.0, time.perf_counter()
        for a in actions:
            _, r, terminated, _, _ = env.step(a)
            total += r
            steps += 1
            if terminated:
                break
        seconds += time.perf_counter() - t0
        returns.append(total)
    env.close()
    return 1e6 * seconds / steps, returns


def _sandwich(measure, rounds: int) -> tuple[list[float], list[float], list[float]]:
    """G D G D … G: the gymnasium figures (rounds + 1), the direct ones (rounds), and each
    direct one over the mean of its two gymnasium neighbours."""
    gym_runs, direct_runs = [], []
    for r in range(rounds + 1):
        gym_runs.append(measure(False))
        if r < rounds:
            direct_runs.append(measure(True))
    return gym_runs, direct_runs, vs_neighbours(direct_runs, gym_runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="per es train run")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=400, help="per step measurement")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    if args.smoke:
        args.seconds, args.rounds, args.episodes = 3.0, 1, 4
    from escli.spec import load_spec, override

    returns: dict[bool, list[float]] = {}

    def env_side(direct: bool) -> float:
        us, returns[direct] = step_us(direct, args.episodes)
        return us

    g_us, d_us, us_ratios = _sandwich(env_side, args.rounds)
    if returns[True] != returns[False]:
        raise SystemExit("the direct step's episodes differ from gymnasium's")
    job = load_spec(JOB, ["seed=100"])  # a tuning seed: nothing here is a result

    def end_to_end(direct: bool) -> float:
        spec = override(job, {"env.direct": direct}, "benchmark")
        return steady_rate(spec_run_rows(spec, 2, args.seconds))

    g_rate, d_rate, rate_ratios = _sandwich(end_to_end, args.rounds)
    rows = [
        {"measure": "env step, µs (1 process)", "gymnasium": f"{statistics.median(g_us):.1f}",
         "direct": f"{statistics.median(d_us):.1f}",
         "direct speed-up": f"{1 / statistics.median(us_ratios):.3f}",
         "rounds (min-max)": f"{1 / max(us_ratios):.3f}-{1 / min(us_ratios):.3f}"},
        {"measure": "es train steps/s (W = 2)", "gymnasium": f"{statistics.median(g_rate):,.0f}",
         "direct": f"{statistics.median(d_rate):,.0f}",
         "direct speed-up": f"{statistics.median(rate_ratios):.3f}",
         "rounds (min-max)": f"{min(rate_ratios):.3f}-{max(rate_ratios):.3f}"},
    ]
    print_table(rows)
    save("humanoid_step", " ".join(["python -m benchmarks.humanoid_step", *sys.argv[1:]]), rows,
         "es train steps/s, direct over gymnasium (W = 2, median of rounds)",
         statistics.median(rate_ratios), args.smoke)


if __name__ == "__main__":
    main()
