"""Train, continue and evaluate the Table 2 runs: the seven classic games at 10⁷ agent steps,
and the long Pong run.

    python results/table2.py games [--out DIR]              # the seven games, one at a time
    python results/table2.py run [--out DIR] [--timesteps N]   # the long Pong run

`games`: the seven games of Mnih et al. 2013, all in the paper's Table 2 (Beam Rider,
Breakout, Enduro, Q*bert, Seaquest, Space Invaders, then Pong), each `jobs/atari/<game>.toml`
as jobs/make_atari_jobs.py generates it (one setting for every game, its header says where
each value comes from), seed 0, its own budget of 10⁷ agent steps (4·10⁷ frames, 4 % of the
paper's 10⁹: about 70 minutes each on 2 cores). Pong comes last: its job's θ is jobs/pong.toml's,
and the long run below already shows Pong.

`run`: Pong (`jobs/pong.toml`), seed 0, for hours. `jobs/pong.toml`'s own budget (2·10⁶ agent
steps) is the short default; the Table 2 run trains the same job, with the settings
docs/pong-tuning.md chose on a tuning seed, for `--timesteps` agent steps (default 3·10⁷, i.e.
1.2·10⁸ frames, 12 % of the paper's 10⁹: about 3.5 hours on 2 cores). Another `--timesteps`
changes the budget: a larger one trains on, one at or below what is done ends the run there;
either way the final θ is evaluated again.

Every run is continued with `es resume` (exact) whenever a session ended it, and once its
budget is spent `es evaluate --checkpoint RUN_DIR --episodes 10` scores it with the paper's
protocol (up to 30 no-ops). `python results/table1.py status` and `verify` cover these runs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from table1 import GAMES, ROOT, TABLE2, advance

TIMESTEPS = 30_000_000

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["games", "run"])
    parser.add_argument("--out", type=Path, default=ROOT / "results")
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS, help="run only")
    a = parser.parse_args()
    if a.what == "games":
        for job, seed in GAMES:
            print(advance(job, seed, a.out.resolve()))
    else:
        print(advance(*TABLE2, a.out.resolve(), a.timesteps))
