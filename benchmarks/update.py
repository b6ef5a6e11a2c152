"""Update: one gradient estimate plus Adam step, for an MLP-sized and an Atari-CNN-sized θ, at
100, 1,000 and 10,000 pairs, against this machine's numpy copy bandwidth.

The step reads n·dim noise floats; reading them at the copy rate is the physical limit.

    python -m benchmarks.update [--smoke]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from benchmarks._common import print_table, save, timed
from escli.es import estimate_gradient
from escli.noise import NoiseTable
from escli.optim import OptState, adam


def copy_bandwidth(n_floats: int) -> float:
    """Bytes per second numpy copies between two large float32 arrays (bytes read)."""
    src, dst = np.ones(n_floats, np.float32), np.empty(n_floats, np.float32)
    return src.nbytes / timed(lambda: np.copyto(dst, src), 5)


def main() -> None:
    ap = argparse.ArgumentParser(description="gradient + Adam step vs memory bandwidth")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    dims = (10_000, 1_700_000) if not args.smoke else (1_000, 20_000)
    pops = (100, 1_000, 10_000) if not args.smoke else (10, 100)
    table_size = 2**25 if not args.smoke else 2**18
    noise = NoiseTable.local(123, table_size)
    bandwidth = copy_bandwidth(2**26 if not args.smoke else 2**20)
    rows, worst = [], 1e9
    for dim in dims:
        theta = np.zeros(dim, np.float32)
        for n in pops:
            rng = np.random.default_rng(n)
            idx, w = noise.sample_index(rng, dim, n), rng.normal(size=n).astype(np.float32)

            def step(idx=idx, w=w, dim=dim, theta=theta, n=n):
                g = estimate_gradient(w, idx, noise, dim) / (2 * n)
                adam(OptState.zeros(dim), -g + 0.005 * theta, 0.01)

            seconds = timed(step, 1 if n * dim > 10**9 else 3)
            gbs = n * dim * 4 / seconds
            worst = min(worst, gbs / bandwidth)
            rows.append({"dim": f"{dim:,}", "pairs": f"{n:,}", "ms": f"{seconds * 1e3:.1f}",
                         "noise read": f"{n * dim * 4 / 1e9:.2f} GB", "GB/s": f"{gbs / 1e9:.2f}",
                         "of copy rate": f"{100 * gbs / bandwidth:.0f}%"})
    print(f"numpy copy bandwidth: {bandwidth / 1e9:.2f} GB/s")
    print_table(rows)
    save("update", " ".join(["python -m benchmarks.update", *sys.argv[1:]]), rows,
         "achieved / copy bandwidth (worst case)", worst, args.smoke)


if __name__ == "__main__":
    main()
