"""Atari CNN forward passes per second, both networks, with and without VBN, against a plain
numpy reference implementation (a loop over output positions) in the same run; also the VBN
statistics cost per episode and the gradient step's share of a capped iteration.

    python -m benchmarks.atari_forward [--steps 300] [--population 20] [--smoke]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks._common import print_table, save, timed
from escli.envs import (
    collect_reference_batch,
    make_env,
)
from escli.es import estimate_gradient
from escli.noise import NoiseTable
from escli.policies import make_head
from escli.policies.cnn import CNNPolicy
from escli.spec import EnvSpec, PolicySpec


def reference_logits(policy: CNNPolicy, obs_chw: np.ndarray) -> np.ndarray:
    """The same network, one output position at a time (no im2col, no batching)."""
    x = obs_chw.transpose(1, 2, 0)
    for layer in policy.layers:
        if layer.k:
            k, s = layer.k, layer.s
            oh, ow = (x.shape[0] - k) // s + 1, (x.shape[1] - k) // s + 1
            w = layer.w.reshape(x.shape[2], k, k, layer.out)
            z = np.empty((oh, ow, layer.out), np.float32)
            for i in range(oh):
                for j in range(ow):
                    patch = x[i * s : i * s + k, j * s : j * s + k, :].transpose(2, 0, 1)
                    z[i, j] = np.tensordot(patch, w, axes=3)
        else:
            z = x.reshape(-1) @ layer.w
        if layer.last:
            return z + layer.b
        z = (z - layer.mean) * layer.inv_std * layer.gamma + layer.beta if layer.vbn else z + layer.b
        x = np.maximum(z, 0.0)
    raise AssertionError("no output layer")


def main() -> None:
    ap = argparse.ArgumentParser(description="Atari CNN forward passes per second")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    if args.smoke:
        args.steps, args.population = 5, 2
    env = make_env(EnvSpec(id="ALE/Pong-v5"))
    ref, _ = collect_reference_batch(env, 128 if not args.smoke else 8, 0.1,
                                     np.random.default_rng(0))
    obs, _ = env.reset(seed=0)
    head = make_head(env.action_space, PolicySpec(action="categorical"))
    rows, speedups, forward_s = [], [], {}
    for network in ("a3c", "dqn"):
        for vbn in (True, False):
            policy = CNNPolicy(env.observation_space.shape, head, network, vbn, ref)
            policy.bind(policy.init_theta(np.random.default_rng(0)))
            stats = timed(policy.begin_episode, 3) if vbn else 0.0
            x = obs[None]
            np.testing.assert_allclose(policy.logits(x)[0], reference_logits(policy, obs),
                                       rtol=1e-3, atol=1e-4)
            ours = timed(lambda p=policy: p.act(obs), args.steps)
            slow = timed(lambda p=policy: reference_logits(p, obs), max(3, args.steps // 30))
            forward_s[network, vbn] = ours
            speedups.append(slow / ours)
            rows.append({"network": network, "vbn": vbn, "params": f"{policy.num_params:,}",
                         "forward/s": f"{1 / ours:,.0f}", "reference forward/s": f"{1 / slow:,.0f}",
                         "speed-up": f"{slow / ours:.1f}", "VBN stats ms": f"{stats * 1e3:.1f}"})
    print_table(rows)
    dim = CNNPolicy(env.observation_space.shape, head, "dqn", True, ref).num_params
    noise = NoiseTable.local(123, 2**25 if not args.smoke else 2**21)
    idx = noise.sample_index(np.random.default_rng(0), dim, args.population)
    w = np.random.default_rng(1).normal(size=args.population).astype(np.float32)
    grad = timed(lambda: estimate_gradient(w, idx, noise, dim), 3)
    forwards = 2 * args.population * 5000 * forward_s["dqn", True]
    print(f"gradient step, {args.population} pairs x {dim:,} params: {grad * 1e3:.1f} ms = "
          f"{100 * grad / forwards:.3f}% of the policy forwards of one capped iteration "
          f"({forwards:.0f} s)")
    save("atari_forward", " ".join(["python -m benchmarks.atari_forward", *sys.argv[1:]]), rows,
         "ours / reference forward passes per second (worst case)", min(speedups), args.smoke)


if __name__ == "__main__":
    main()
