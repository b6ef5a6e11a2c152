"""Train, continue and evaluate the Table 2 run: Pong (`jobs/pong.toml`), seed 0, for hours.

    python results/table2.py run [--out DIR] [--timesteps N]   # train / resume / evaluate

`jobs/pong.toml`'s own budget (2·10⁶ agent steps) is the short default; the Table 2 run trains
the same job, with the settings docs/pong-tuning.md chose on a tuning seed, for
`--timesteps` agent steps (default 3·10⁷, i.e. 1.2·10⁸ frames, 12 % of the paper's 10⁹:
about 3.5 hours on 2 cores). It is continued with `es resume` (exact) whenever a session ended
it. Once the budget is spent, `es evaluate --checkpoint RUN_DIR --episodes 10` scores it with
the paper's protocol (up to 30 no-ops). Another `--timesteps` changes the budget: a larger one
trains on, one at or below what is done ends the run there; either way the final θ is
evaluated again. `python results/table1.py status` and `verify` cover this run too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from table1 import ROOT, TABLE2, advance

TIMESTEPS = 30_000_000

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["run"])
    parser.add_argument("--out", type=Path, default=ROOT / "results")
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS)
    a = parser.parse_args()
    print(advance(*TABLE2, a.out.resolve(), a.timesteps))
