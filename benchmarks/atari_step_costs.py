"""Pong: where the time of an es rollout goes, piece by piece, in one process.

Each episode is what a worker runs for `jobs/pong.toml`: θ0 + σε, `begin_episode` (the VBN
statistics of the reference batch under that θ), then `rollout` capped at the job's 5,000 steps
on the direct ALE path, single-threaded as a worker is. Proxies time every call of the policy's
forward pass (`act`), of the environment's `reset` and `step`, and, inside `step`, of the
emulator (`ale.act`, frame-skip calls per agent step); preprocessing is `step` less the
emulator (screen reads, max-pool, resize, frame stack), the loop is the rollout less its
forward passes and steps. Each mode plays the same episodes (the same θs and seeds; the script
fails if any return or length differs): with every seeded reset reloading the ROM, as
`AtariEnv.reset` does, and with `AtariDirect`'s restored resets (`atari.SeededReset`). The ratio
is the agent steps/s of the second over the first.

    python -m benchmarks.atari_step_costs [--episodes 24] [--rounds 2] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # as a worker runs
    os.environ[_var] = "1"
import numpy as np  # noqa: E402  (after the thread settings, which numpy reads on import)

from benchmarks._common import print_table, save  # noqa: E402
from benchmarks.atari_throughput import _setup, job_spec  # noqa: E402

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


def measure(episodes: int, smoke: bool, reload: bool) -> tuple[dict[str, float], int, list]:
    """Time `episodes` episodes (the same θs and seeds on every call); `reload`: every seeded
    reset reloads the ROM, as AtariEnv.reset does, instead of restoring a state. Returns the
    times, the agent steps and the episodes' (return, length)."""
    from escli.envs.atari import SeededReset
    from escli.rollouts import rollout

    spec = job_spec(smoke)
    env, policy, theta0 = _setup(spec, previous=False)
    if reload:
        env._reseed = SeededReset.off()  # every reset is a real one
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
    steps, played = 0, []
    for _ in range(episodes):
        np.add(theta0, spec.es.sigma * rng.standard_normal(theta0.size, np.float32), out=buf)
        t0 = clock()
        ep = rollout(timed_env, timed_policy, seed=int(rng.integers(2**31 - 1)),
                     max_steps=spec.es.episode_cap)
        t["rollout"] += clock() - t0
        steps += ep.length
        played.append((ep.ret, ep.length))
    return t, steps, played


def pieces_of(t: dict[str, float]) -> dict[str, float]:
    return {
        "emulator (ale.act in step)": t["emulator"],
        "forward pass (act)": t["forward"],
        "VBN statistics (begin_episode)": t["vbn"],
        "preprocessing (step less emulator)": t["step"] - t["emulator"],
        "reset (no-ops, FIRE, first screen)": t["reset"],
        "rollout loop (the rest)": t["rollout"] - t["forward"] - t["step"] - t["reset"] - t["vbn"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=24, help="per mode and round")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--smoke", action="store_true")
    a = parser.parse_args()
    episodes, rounds = (2, 1) if a.smoke else (a.episodes, a.rounds)
    totals = {mode: dict.fromkeys(("vbn", "forward", "reset", "step", "emulator", "rollout"), 0.0)
              for mode in ("reload", "restore")}
    steps, played = {}, {}
    for _ in range(rounds):  # alternated, so a drift of the machine's speed hits both
        for mode in totals:
            t, steps[mode], played[mode] = measure(episodes, a.smoke, reload=mode == "reload")
            for k, v in t.items():
                totals[mode][k] += v
    if played["reload"] != played["restore"]:
        raise SystemExit("the restored resets played other episodes than the ROM reloads")
    n = steps["restore"] * rounds
    before, after = pieces_of(totals["reload"]), pieces_of(totals["restore"])
    rows = [{"piece": k, "µs per agent step, ROM reloads": f"{1e6 * before[k] / n:,.0f}",
             "share": f"{before[k] / totals['reload']['rollout']:.1%}",
             "µs per agent step, restored": f"{1e6 * after[k] / n:,.0f}",
             "share, restored": f"{after[k] / totals['restore']['rollout']:.1%}"} for k in before]
    print(f"{episodes} episodes × {rounds} rounds per mode, {n:,} agent steps each, the same "
          "episodes in both")
    print_table(rows)
    save("atari_step_costs", " ".join(["python", "-m", "benchmarks.atari_step_costs", *sys.argv[1:]]),
         rows, "agent steps/s, restored resets over ROM reloads",
         totals["reload"]["rollout"] / totals["restore"]["rollout"], a.smoke)


if __name__ == "__main__":
    main()
