"""Pong: where the time of an es rollout goes, piece by piece, in one process.

Each episode is what a worker runs for `jobs/pong.toml`: θ0 + σε, `begin_episode` (the VBN
statistics of the reference batch under that θ), then `rollout` capped at the job's 5,000 steps
on the direct ALE path, single-threaded as a worker is. Proxies time every call of the policy's
forward pass (`act`), of the environment's `reset` and `step`, and, inside `step`, of the
emulator (`ale.act`, frame-skip calls per agent step); preprocessing is `step` less the
emulator (screen reads, max-pool, resize, frame stack), the loop is the rollout less its
forward passes and steps. The ratio is the largest share of the pieces outside the emulator and
the forward pass: at most what removing that piece altogether would save (issue 24 takes a cut
only above 10 %, and one that changes θ only before the Table 2 runs start).

    python benchmarks/atari_step_costs.py [--seconds 40] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # as a worker runs
    os.environ[_var] = "1"
import numpy as np  # noqa: E402  (after the thread settings, which numpy reads on import)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import print_table, save  # noqa: E402
from atari_throughput import _setup, job_spec  # noqa: E402

clock = time.perf_counter


class _Timed:
    """`obj` with the named methods timed into `totals[label]` (seconds)."""

    def __init__(self, obj, totals: dict[str, float], **methods: str):
        self._obj = obj
        for name, label in methods.items():
            setattr(self, name, self._wrap(getattr(obj, name), totals, label))

    @staticmethod
    def _wrap(fn, totals, label):
        def timed(*args, **kwargs):
            t0 = clock()
            out = fn(*args, **kwargs)
            totals[label] += clock() - t0
            return out
        return timed

    def __getattr__(self, name):
        return getattr(self._obj, name)


def measure(seconds: float, smoke: bool) -> tuple[dict[str, float], int, int]:
    from escli.rollouts import rollout

    spec = job_spec(smoke)
    env, policy, theta0 = _setup(spec, previous=False)
    rng, buf = np.random.default_rng(0), np.empty_like(theta0)
    policy.bind(buf)
    t = dict.fromkeys(("vbn", "forward", "reset", "step", "emulator", "rollout"), 0.0)
    env.ale = _Timed(env.ale, t, act="emulator")  # the direct path calls self.ale.act
    timed_env = _Timed(env, t, reset="reset", step="step")
    reset = timed_env.reset

    def reset_apart(**kwargs):  # its no-op and FIRE frames count as reset, not as emulator
        before = t["emulator"]
        out = reset(**kwargs)
        t["emulator"] = before
        return out

    timed_env.reset = reset_apart
    timed_policy = _Timed(policy, t, act="forward", begin_episode="vbn")
    steps = episodes = 0
    end = clock() + seconds
    while clock() < end:
        np.add(theta0, spec.es.sigma * rng.standard_normal(theta0.size, np.float32), out=buf)
        t0 = clock()
        steps += rollout(timed_env, timed_policy, seed=int(rng.integers(2**31 - 1)),
                         max_steps=spec.es.episode_cap).length
        t["rollout"] += clock() - t0
        episodes += 1
    return t, steps, episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--smoke", action="store_true")
    a = parser.parse_args()
    t, steps, episodes = measure(2.0 if a.smoke else a.seconds, a.smoke)
    pieces = {
        "emulator (ale.act in step)": t["emulator"],
        "forward pass (act)": t["forward"],
        "VBN statistics (begin_episode)": t["vbn"],
        "preprocessing (step less emulator)": t["step"] - t["emulator"],
        "reset (no-ops, FIRE, first screen)": t["reset"],
        "rollout loop (the rest)": t["rollout"] - t["forward"] - t["step"] - t["reset"] - t["vbn"],
    }
    total = t["rollout"]
    rows = [{"piece": k, "seconds": f"{v:.2f}", "share": f"{v / total:.1%}",
             "µs per agent step": f"{1e6 * v / max(steps, 1):,.0f}"} for k, v in pieces.items()]
    print(f"{episodes} episodes, {steps:,} agent steps, {total:.1f} s")
    print_table(rows)
    outside = {k: v for k, v in pieces.items() if not k.startswith(("emulator", "forward"))}
    worst = max(outside, key=outside.__getitem__)
    save("atari_step_costs", " ".join(["python", "benchmarks/atari_step_costs.py", *sys.argv[1:]]),
         rows, f"largest share outside the emulator and the forward pass ({worst})",
         outside[worst] / total, a.smoke)


if __name__ == "__main__":
    main()
