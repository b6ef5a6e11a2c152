"""Train, continue and evaluate the Table 2 runs: the seven classic games at 10⁷ agent steps,
and the long Pong run.

    python -m experiments.table2 games [--out DIR]              # the seven games, one at a time
    python -m experiments.table2 pong-prefix CKPT [--out DIR]   # Pong's 10⁷ row from the long run
    python -m experiments.table2 run [--out DIR] [--timesteps N]   # the long Pong run

`games`: the seven games of Mnih et al. 2013, all in the paper's Table 2 (Beam Rider,
Breakout, Enduro, Q*bert, Seaquest, Space Invaders, then Pong), each `jobs/atari/<game>.toml`
as experiments/atari_jobs.py generates it (one setting for every game, its header says where
each value comes from), seed 0, its own budget of 10⁷ agent steps (4·10⁷ frames, 4 % of the
paper's 10⁹: 76 to 271 minutes each on 2 cores). Pong comes
last: its job's θ is jobs/pong.toml's, and the long run below already shows Pong.

`pong-prefix CKPT`: jobs/atari/pong.toml is jobs/pong.toml but for its name and budget, neither
of which θ depends on, so its run is the first 10⁷ agent steps of the long run. CKPT is one of
the long run's own periodic checkpoints from before 10⁷ (the project's history has
ckpt-00000345.npz, 7.1 M agent steps: `git show 4f17919:results/pong/seed-0/checkpoints/
ckpt-00000345.npz > /tmp/p/ckpt-00000345.npz`, and its best.npz of then, iteration 170, beside it
as /tmp/p/best.npz, which is copied too). The run directory `atari-pong/seed-0` starts as
the long run's job.toml and progress.csv with that checkpoint, is resumed with `--set
name=atari-pong --timesteps 10000000` (`es resume`: exact), and then checked: its job.toml must
be jobs/atari/pong.toml's, and every progress row it trained must agree with the long run's row
of the same iteration (everything but the wall-clock columns), or the command fails. `games`
then only evaluates it.

`run`: Pong (`jobs/pong.toml`), seed 0, for hours. `jobs/pong.toml`'s own budget (2·10⁶ agent
steps) is the short default; the Table 2 run trains the same job, with the settings
docs/pong-tuning.md chose on a tuning seed, for `--timesteps` agent steps (default 3·10⁷, i.e.
1.2·10⁸ frames, 12 % of the paper's 10⁹: about 3.5 hours on 2 cores). Another `--timesteps`
changes the budget: a larger one trains on, one at or below what is done ends the run there;
either way the final θ is evaluated again.

Every run is continued with `es resume` (exact) whenever it was interrupted, and once its
budget is spent `es evaluate --checkpoint RUN_DIR --episodes 10` scores it with the paper's
protocol (up to 30 no-ops). `python -m experiments.table1 status` and `verify` cover these runs.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

from escli import rundir
from escli.checkpoint import BEST
from escli.runlog import ProgressLog
from escli.spec import from_toml, load_spec
from experiments.paths import RESULTS
from experiments.table1 import ES, GAMES, ROOT, TABLE2, advance, run_dir

TIMESTEPS = 30_000_000
CLOCK = {"time_s", "steps_per_s", "worker_busy"}  # progress columns that are wall-clock


def pong_prefix(checkpoint: Path, out: Path) -> Path:
    """atari-pong/seed-0 from the long Pong run's `checkpoint`, resumed to jobs/atari/pong.toml's
    budget, then checked against the job and the long run's rows (see the module docstring)."""
    long_run, run = run_dir(*TABLE2, out), run_dir("atari/pong", 0, out)
    job = load_spec(ROOT / "jobs" / "atari" / "pong.toml")
    if not rundir.job_file(run).is_file():
        rundir.checkpoint_dir(run).mkdir(parents=True)
        for path in (checkpoint, checkpoint.with_name(BEST)):  # best.npz: its best θ so far
            if path.is_file():
                shutil.copy(path, rundir.checkpoint_dir(run) / path.name)
        for path in (rundir.progress_file(long_run), rundir.job_file(long_run)):
            shutil.copy(path, run / path.name)
    args = [ES, "resume", str(run), "--set", f"name={job.name}", "--timesteps",
            str(job.budget.timesteps), "--quiet"]
    print(" ".join(["es", *args[1:]]), flush=True)
    with open(run.with_name(f"{run.name}.log"), "a", encoding="utf-8") as f:
        subprocess.run(args, cwd=ROOT, check=True, stdout=f, stderr=subprocess.STDOUT)
    spec = from_toml(rundir.job_file(run).read_text(encoding="utf-8"), rundir.job_file(run))
    if spec != job:
        raise SystemExit(f"{run}/job.toml is not jobs/atari/pong.toml's spec")
    first = int(checkpoint.stem.split("-")[1])
    mine = {r["iteration"]: r for r in ProgressLog(rundir.progress_file(run)).rows()}
    theirs = {r["iteration"]: r for r in ProgressLog(rundir.progress_file(long_run)).rows()}
    trained = [i for i in mine if int(i) > first]
    bad = [i for i in trained if {k: v for k, v in mine[i].items() if k not in CLOCK}
           != {k: v for k, v in theirs[i].items() if k not in CLOCK}]
    if bad or not trained:
        raise SystemExit(f"{run}: rows {bad or 'none'} differ from the long run's")
    print(f"{run}: job.toml is jobs/atari/pong.toml's; iterations {trained[0]}-{trained[-1]} "
          "agree with the long run's rows")
    return advance("atari/pong", 0, out)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["games", "pong-prefix", "run"])
    parser.add_argument("checkpoint", type=Path, nargs="?", help="pong-prefix only")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--timesteps", type=int, default=TIMESTEPS, help="run only")
    a = parser.parse_args()
    if a.what == "pong-prefix":
        print(pong_prefix(a.checkpoint.resolve(), a.out.resolve()))
    elif a.what == "games":
        for job, seed in GAMES:
            print(advance(job, seed, a.out.resolve()))
    else:
        print(advance(*TABLE2, a.out.resolve(), a.timesteps))
