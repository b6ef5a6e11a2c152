"""Rewrite shipped `best.npz` files in checkpoint format 2, without Adam's moments.

    python -m experiments.maintenance.slim [RUN_DIR ...]   # default: the Atari runs below results/

A format-1 `best.npz` is a whole second checkpoint: θ and both of Adam's moments, stored raw.
Nothing resumes from it (`es resume` reads the newest periodic checkpoint), so it needs only
what evaluation and video read. Each file is re-encoded with `escli.checkpoint.encode(...,
moments=False)` from its own loaded contents, then loaded back and compared array by array,
bit for bit (θ, the observation statistics, the policy's arrays, the counters, the spec and
the iteration), before it replaces the old file atomically. `python -m experiments.table1
verify` then re-evaluates every record from the rewritten files.

The Atari runs only: their θ has 678 k parameters, so best.npz drops from 8.2 MB to 2.4 MB
each; a MuJoCo best.npz is tens of kB, and rewriting it would add history for nothing. (The
newest periodic checkpoints stay in format 1: format 2 would take them only from 8.2 to
6.6 MB, since Adam's moments stay, and each rewrite adds its bytes to the history.)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from escli import rundir
from escli.checkpoint import BEST, encode, load
from escli.words import plural
from experiments.paths import RESULTS

DEFAULT = sorted([*RESULTS.glob("atari-*/seed-*"), *RESULTS.glob("pong/seed-*")])


def slim(run: Path) -> tuple[int, int]:
    """Rewrite `run`'s best.npz; (bytes before, bytes after). Raises if anything differs."""
    path = rundir.checkpoint_dir(run) / BEST
    old = load(path)
    data = encode(old.state, old.counters, old.spec_toml, old.policy_arrays, old.provenance,
                  moments=False)
    before = path.stat().st_size
    tmp = path.with_name(".slim-" + BEST)
    tmp.write_bytes(data)
    new = load(tmp)
    pairs = [(old.state.theta_d, new.state.theta_d), (old.state.obstat.sum_o, new.state.obstat.sum_o),
             (old.state.obstat.sumsq_o, new.state.obstat.sumsq_o),
             *[(old.policy_arrays[k], new.policy_arrays[k]) for k in old.policy_arrays]]
    same = (all(a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
                for a, b in pairs)
            and sorted(old.policy_arrays) == sorted(new.policy_arrays)
            and (old.counters, old.spec_toml, old.state.iteration, old.state.obstat.count,
                 old.state.episode_cap) == (new.counters, new.spec_toml, new.state.iteration,
                                            new.state.obstat.count, new.state.episode_cap))
    if not same:
        tmp.unlink()
        raise SystemExit(f"{path}: the rewritten file does not load to the same arrays")
    rundir.atomic_write(path, data)
    tmp.unlink()
    assert np.array_equal(load(path).state.theta_d, old.state.theta_d)
    return before, len(data)


if __name__ == "__main__":
    runs = [Path(p) for p in sys.argv[1:]] or DEFAULT
    total = [0, 0]
    for run in runs:
        before, after = slim(run)
        total[0] += before
        total[1] += after
        print(f"{run}: best.npz {before / 1e6:.1f} MB → {after / 1e6:.1f} MB, same arrays")
    print(f"{plural(len(runs), 'file')}: {total[0] / 1e6:.1f} MB → {total[1] / 1e6:.1f} MB")
