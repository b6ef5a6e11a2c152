"""Pong: `es train jobs/pong.toml` agent steps/s against the path it replaced and the raw emulator.

Three measurements on the same cores, each W processes (es: W workers) for `--seconds`:

- **es**: `jobs/pong.toml` trained in-process with W workers (no evaluation, no periodic
  checkpoints); its steps/s come from its own counters (progress.csv, first iteration excluded):
  the direct ALE path, the current CNN, VBN statistics per episode, the master's updates.
- **before**: the path this replaced (as of 4240d69, before issue 15's Atari work): the
  gymnasium wrapper stack (`env.direct = false`) with OpenCV's default thread pool, and the
  previous CNN forward (`PreviousCNN`: im2col as a float-by-float copy of a channels-last
  window view; checked here to give the current network's outputs bit for bit). Each process
  runs the job's episodes: θ0 + σε per episode, `begin_episode` (VBN), `rollout` capped at the
  job's 5,000 steps.
- **raw**: the emulator with the same network and nothing else: per agent step, `frame_skip`
  `ale.act` calls with a uniformly random action and the current network's forward pass on one
  fixed stacked observation (no screen read, no resize, no frame stack); `begin_episode` per
  episode. The ceiling for any preprocessing: raw/before bounds what work on the environment
  side can give with this network, the rest being the emulator and the forward pass.

The machine's speed drifts, so each es run sits between two runs of each of the others,
B R E B R E … B R, and is compared with the mean of its neighbours; figures are medians of
rounds.

    python -m benchmarks.atari_throughput [--seconds 60] [--rounds 3] [--workers 2] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks._common import print_table, process_rate, save, steady_rate, vs_neighbours

ROOT = Path(__file__).resolve().parent.parent
JOB = ROOT / "jobs" / "pong.toml"
SMOKE = {"es.population": 2, "es.episode_cap": 50, "policy.vbn_batch": 8, "policy.vbn_ref_prob": 0.5}


def job_spec(smoke: bool):
    """jobs/pong.toml, shrunk for a smoke run."""
    from escli.spec import load_spec, override

    return override(load_spec(JOB), SMOKE) if smoke else load_spec(JOB)


def _previous_im2col(x_nhwc: np.ndarray, k: int, s: int) -> np.ndarray:
    from numpy.lib.stride_tricks import sliding_window_view

    c = x_nhwc.shape[3]
    return sliding_window_view(x_nhwc, (k, k), axis=(1, 2))[:, ::s, ::s].reshape(-1, c * k * k)


def previous_cnn(*args):
    """The CNN policy as it was before issue 15: the same θ layout and arithmetic, channels-last
    activations, im2col copying one float at a time."""
    from escli.policies.cnn import CNNPolicy, conv_out

    class PreviousCNN(CNNPolicy):
        @staticmethod
        def _affine(layer, x):
            n = x.shape[0]
            if layer.k:
                oh, ow = conv_out(x.shape[1], layer.k, layer.s), conv_out(x.shape[2], layer.k, layer.s)
                return (_previous_im2col(x, layer.k, layer.s) @ layer.w).reshape(n, oh, ow, layer.out)
            return x.reshape(n, -1) @ layer.w

        def begin_episode(self):
            x = np.ascontiguousarray(self.reference_batch.transpose(0, 2, 3, 1))
            for layer in self.layers[:-1]:
                z = np.concatenate([self._affine(layer, x[i : i + 32]) for i in range(0, len(x), 32)])
                layer.fit_stats(z)
                x = layer.activate(z)

        def logits(self, x_nchw):
            x = np.asarray(x_nchw, np.float32).transpose(0, 2, 3, 1)
            for layer in self.layers:
                x = layer.activate(self._affine(layer, x))
            return x

    return PreviousCNN(*args)


def _setup(spec, previous: bool):
    """(rollout env, policy, θ0) for the job, as es builds them, with the previous CNN if asked."""
    from escli.envs import collect_reference_batch, make_env, make_rollout_env
    from escli.policies import make_head
    from escli.policies.cnn import CNNPolicy

    env = make_env(spec.env) if previous else make_rollout_env(spec.env)[0]
    ref, _ = collect_reference_batch(make_env(spec.env), spec.policy.vbn_batch,
                                     spec.policy.vbn_ref_prob, np.random.default_rng(0))
    head = make_head(env.action_space, spec.policy)
    args = (env.observation_space.shape, head, spec.policy.network, spec.policy.vbn, ref)
    policy = previous_cnn(*args) if previous else CNNPolicy(*args)
    return env, policy, policy.init_theta(np.random.default_rng(0))


def _loop(kind: str, smoke: bool, seconds: float, seed: int, out) -> None:
    from escli.rollouts import rollout

    spec = job_spec(smoke)
    env, policy, theta0 = _setup(spec, previous=kind == "before")
    rng, buf = np.random.default_rng(seed), np.empty_like(theta0)
    policy.bind(buf)
    steps, end = 0, time.perf_counter() + seconds
    if kind == "before":
        while time.perf_counter() < end:
            np.add(theta0, spec.es.sigma * rng.standard_normal(theta0.size, np.float32), out=buf)
            steps += rollout(env, policy, seed=int(rng.integers(2**31 - 1)),
                             max_steps=spec.es.episode_cap).length
    else:  # raw: the emulator and the network only
        obs = np.array(env.reset(seed=seed)[0])
        ale, actions, skip = env.ale, env.action_set, spec.env.frame_skip
        while time.perf_counter() < end:
            np.add(theta0, spec.es.sigma * rng.standard_normal(theta0.size, np.float32), out=buf)
            policy.begin_episode()
            env.reset(seed=int(rng.integers(2**31 - 1)))
            for _ in range(spec.es.episode_cap):
                policy.act(obs)
                a = actions[int(rng.integers(len(actions)))]
                for _ in range(skip):
                    ale.act(a, 1.0)
                steps += 1
                if ale.game_over(with_truncation=True) or time.perf_counter() > end:
                    break
    out.put(steps)


def loops(kind: str, workers: int, seconds: float, smoke: bool) -> float:
    """Agent steps/s of `workers` processes each running `_loop(kind)` for `seconds`."""
    return process_rate(_loop, workers, seconds, kind, smoke)


def es_rate(workers: int, seconds: float, smoke: bool) -> float:
    import csv

    from escli.runlog import SilentReporter
    from escli.spec import override
    from escli.training import run_dir_for, start_run

    spec = override(job_spec(smoke), {"budget.timesteps": 0, "budget.wall_seconds": seconds,
                                     "eval.every": 0, "eval.initial": False,
                                     "checkpoint.every": 10**9, "workers.count": workers})
    with tempfile.TemporaryDirectory() as out:
        start_run(spec, Path(out), SilentReporter())
        with open(run_dir_for(spec, Path(out)) / "progress.csv") as f:
            return steady_rate(list(csv.DictReader(f)))


def check_previous_cnn(smoke: bool) -> None:
    """The previous forward gives the current network's outputs exactly, on real frames."""
    spec = job_spec(smoke)
    env, now, theta = _setup(spec, previous=False)
    _, before, _ = _setup(spec, previous=True)
    theta = theta + spec.es.sigma * np.random.default_rng(1).standard_normal(theta.size, np.float32)
    for p in (now, before):
        p.bind(theta)
        p.begin_episode()
    obs, _ = env.reset(seed=0)
    for _ in range(50):
        a, b = now.logits(obs[None]), before.logits(obs[None])
        assert a.tobytes() == b.tobytes(), "PreviousCNN no longer matches the current network"
        obs, *_ = env.step(now.head(a[0]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    a = ap.parse_args()
    seconds, rounds = (3.0, 1) if a.smoke else (a.seconds, a.rounds)
    check_previous_cnn(a.smoke)
    before, raw, es = [], [], []
    for r in range(rounds + 1):
        before.append(loops("before", a.workers, seconds, a.smoke))
        raw.append(loops("raw", a.workers, seconds, a.smoke))
        if r < rounds:
            es.append(es_rate(a.workers, seconds, a.smoke))
    vs_before, vs_raw = vs_neighbours(es, before), vs_neighbours(es, raw)
    rows = [{"env": "ALE/Pong-v5", "W": a.workers,
             "before steps/s": f"{statistics.median(before):,.0f}",
             "es steps/s": f"{statistics.median(es):,.0f}",
             "raw steps/s": f"{statistics.median(raw):,.0f}",
             "es/before": f"{statistics.median(vs_before):.3f}",
             "es/before rounds": f"{min(vs_before):.3f}-{max(vs_before):.3f}",
             "es/raw": f"{statistics.median(vs_raw):.3f}"}]
    print_table(rows)
    save("atari_throughput", " ".join(["python -m benchmarks.atari_throughput", *sys.argv[1:]]),
         rows, "es/before agent steps/s, Pong, W=2 (median of rounds)",
         statistics.median(vs_before), a.smoke)


if __name__ == "__main__":
    main()
