"""What portable numerics costs: the same work in a native and in a portable process, side by
side, alternating, in one run.

Three measurements, each in a fresh interpreter per mode (the mode is fixed when numpy loads):
- `train`: `es train` HalfCheetah-v5 with 2 local workers, timesteps/s after the first
  iteration (MuJoCo physics plus the 64-64 MLP's small matrix products);
- `forward`: the Atari A3C network with VBN, forward passes/s in one process (the largest
  matrix products of any job; one BLAS thread in both modes, as in a worker);
- `gradient`: the update's weighted sum of noise slices (`es.estimate_gradient`) for the DQN
  network's parameters, 20 pairs, in the master: native with OpenBLAS's own thread count,
  portable with its one thread.
Each child prints its rate and the kernels it ran (`numerics.host()`); the ratio is portable
over native for each measurement, the medians over `--rounds`. Where this CPU's own kernels
are Haswell's and X86_V3, both modes run the same code and the ratio is 1 up to noise.

    python -m benchmarks.numerics [--rounds 3] [--iterations 6] [--smoke]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from escli import numerics  # pins this process, which measures nothing; each child chooses

ROOT = Path(__file__).resolve().parent.parent  # the child runs as `python -m benchmarks.numerics`
KINDS = ("train", "forward", "gradient")


def child(kind: str, iterations: int, smoke: bool) -> None:
    """Measure one `kind` in this process and print {"rate": …, "host": …} as JSON."""
    import numpy as np  # after escli, imported above: its pins (or ES_NUMERICS=native) first

    from benchmarks._common import es_run_rows, steady_rate, timed
    from escli import numerics
    from escli.envs import collect_reference_batch, make_env
    from escli.es import estimate_gradient
    from escli.noise import NoiseTable
    from escli.policies import make_head
    from escli.policies.cnn import CNNPolicy
    from escli.spec import EnvSpec, PolicySpec

    if kind == "train":
        rate = steady_rate(es_run_rows("HalfCheetah-v5", 2, 0.0, 4 if smoke else 40,
                                       iterations=2 if smoke else iterations))
    else:
        env = make_env(EnvSpec(id="ALE/Pong-v5"))
        ref, _ = collect_reference_batch(env, 8 if smoke else 128, 0.1, np.random.default_rng(0))
        obs, _ = env.reset(seed=0)
        head = make_head(env.action_space, PolicySpec(action="categorical"))
        if kind == "forward":
            policy = CNNPolicy(env.observation_space.shape, head, "a3c", True, ref)
            policy.bind(policy.init_theta(np.random.default_rng(0)))
            rate = 1 / timed(lambda: policy.act(obs), 5 if smoke else 400)
        else:
            dim = CNNPolicy(env.observation_space.shape, head, "dqn", True, ref).num_params
            noise = NoiseTable.local(123, 2**21 if smoke else 2**25)
            idx = noise.sample_index(np.random.default_rng(0), dim, 2 if smoke else 20)
            w = np.random.default_rng(1).normal(size=idx.size).astype(np.float32)
            rate = 1 / timed(lambda: estimate_gradient(w, idx, noise, dim), 3)
    print(json.dumps({"rate": rate, "host": numerics.host()}))


def measure(kind: str, mode: str, iterations: int, smoke: bool) -> dict:
    env = {**os.environ, "ES_NUMERICS": mode}
    if mode == "native":  # the pins this process may hold are not the child's
        for key in numerics.PINS:
            env.pop(key, None)
    if kind == "forward":
        env["OPENBLAS_NUM_THREADS"] = "1"  # as in a worker, in both modes
    args = [sys.executable, "-m", "benchmarks.numerics", "--child", kind, "--iterations",
            str(iterations)]
    out = subprocess.run([*args, *(["--smoke"] if smoke else [])], env=env, check=True,
                         capture_output=True, text=True, cwd=ROOT).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description="portable against native numerics, side by side")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=6, help="es train iterations per run")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    ap.add_argument("--child", choices=KINDS, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return child(a.child, a.iterations, a.smoke)
    rounds = 1 if a.smoke else a.rounds
    rows, ratios = [], []
    for kind in KINDS:
        rates: dict[str, list[float]] = {"native": [], "portable": []}
        hosts = {}
        for r in range(rounds):  # alternate, so a drift of the machine's speed hits both
            for mode in ("native", "portable") if r % 2 == 0 else ("portable", "native"):
                got = measure(kind, mode, a.iterations, a.smoke)
                rates[mode].append(got["rate"])
                hosts[mode] = got["host"]
        native, portable = (statistics.median(rates[m]) for m in ("native", "portable"))
        ratios.append(portable / native)
        rows.append({"measurement": kind, "native": f"{native:,.1f}",
                     "native kernels": f"{hosts['native']['blas_core']}/{hosts['native']['simd']}",
                     "portable": f"{portable:,.1f}",
                     "portable kernels":
                         f"{hosts['portable']['blas_core']}/{hosts['portable']['simd']}",
                     "portable / native": f"{portable / native:.3f}"})
    from benchmarks._common import print_table, save

    print_table(rows)
    save("numerics", " ".join(["python -m benchmarks.numerics", *sys.argv[1:]]), rows,
         "portable / native, the slowest of train, forward and gradient", min(ratios), a.smoke)


if __name__ == "__main__":
    main()
