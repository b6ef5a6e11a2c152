"""Train, continue and evaluate the Table 1 runs: every job and seed, whatever is left.

    python -m experiments.table1 run [--table T] [--out DIR]  # train / resume / evaluate what is missing
    python -m experiments.table1 retrain [--match GLOB]  # each native run, again in portable numerics
    python -m experiments.table1 status [--out DIR]   # the plan's runs (escli.status), not started too
    python -m experiments.table1 verify [--out DIR] [--match GLOB] [--record]  # re-evaluate: as recorded?

Seeds 0-5 were fixed before any run; the order is the cheap environments first (all six
seeds), then Hopper and Walker2d seeds 0-2, then their seeds 3-5 as time allows. Each run is
`es train jobs/<job>.toml --seed N`, continued with `es resume` (exact) whenever it was
interrupted, and evaluated with `es evaluate --checkpoint RUN_DIR --episodes 10` (evaluation.json)
once its budget is spent (again if it trained on since). Safe to interrupt and run again.
`verify` leaves out the tuning runs below results/ (experiments.paths.TUNING).
`advance` does one run; experiments/table2.py uses it for the Pong run.

`--table beyond` runs the second Table 1 instead (es beyond the paper): jobs/beyond/hopper.toml
and jobs/beyond/walker2d.toml, seeds 0-5 each, alternating so both rows grow together;
`--table humanoid` the Humanoid seeds (issue 40): jobs/beyond/humanoid.toml, seeds 0-2, each
until its first evaluation at or above 6,000 (`budget.eval_return`) or its budget, and
`--table humanoid-more` its seeds 3-5 as time allows (experiments/figure1.py's runs go between);
`--table faithful` (the default) the plan above.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from fnmatch import fnmatch
from pathlib import Path

from escli import numerics, rundir
from escli.runlog import ProgressLog, made_on
from escli.spec import from_toml, load_spec
from escli.status import run_status
from experiments.paths import RESULTS, ROOT, shipped_runs

ES = str(Path(sys.executable).with_name("es"))
ORDER = [(job, seed) for job in ("inverted_pendulum", "swimmer", "half_cheetah",
                                 "inverted_double_pendulum") for seed in range(6)]
ORDER += [(job, seed) for seeds in (range(3), range(3, 6)) for seed in seeds
          for job in ("hopper", "walker2d")]
BEYOND = [(f"beyond/{job}", seed) for seed in range(6) for job in ("hopper", "walker2d")]
HUMANOID = [("beyond/humanoid", seed) for seed in range(6)]
TABLES = {"faithful": ORDER, "beyond": BEYOND, "humanoid": HUMANOID[:3],
          "humanoid-more": HUMANOID[3:]}
TABLE2 = ("pong", 0)  # experiments/table2.py's run (its own budget), shown by `status` too
GAMES = [(f"atari/{game}", 0) for game in ("beam_rider", "breakout", "enduro", "qbert",
                                           "seaquest", "space_invaders", "pong")]  # table2.py


def run_dir(job: str, seed: int, out: Path) -> Path:
    """Where `jobs/<job>.toml` with `seed` trains below `out` (the layout is escli.rundir's)."""
    return rundir.run_dir_for(load_spec(ROOT / "jobs" / f"{job}.toml").name, seed, out)


def progress(run: Path) -> tuple[int, int]:
    """(timesteps done, budget) of a run directory."""
    job = rundir.job_file(run)
    budget = from_toml(job.read_text(encoding="utf-8"), job).budget.timesteps
    return int(_last_row(run).get("timesteps") or 0), budget


def _last_row(run: Path) -> dict[str, str]:
    rows = ProgressLog(rundir.progress_file(run)).rows()
    return rows[-1] if rows else {}


def _evaluated(run: Path) -> bool:
    """evaluation.json exists and scores the run's last iteration (not an earlier θ)."""
    path = rundir.evaluation_file(run)
    return path.is_file() and (json.loads(path.read_text(encoding="utf-8"))["iteration"]
                               == int(_last_row(run)["iteration"]))


def run_all(out: Path, table: str = "faithful") -> None:
    for job, seed in TABLES[table]:
        advance(job, seed, out)


# Every shipped MuJoCo run trained natively, retrained start to end in portable numerics,
# cheapest first: the four quick environments, then walker2d-beyond, then Hopper and Walker2d
RETRAIN = [*ORDER[:24], *[("beyond/walker2d", s) for s in range(6)],
           *[(job, s) for s in range(4) for job in ("hopper", "walker2d")]]
NATIVE = ROOT / "runs" / "native"  # where a native run waits (ignored by git, outside results/)


def native(run: Path) -> bool:
    """Whether any part of `run` was computed in native numerics (its history, `made_on`)."""
    return rundir.is_run(run) and "native" in made_on(run).modes


def retrain(out: Path, match: str = "*", aside_root: Path = NATIVE) -> None:
    """Retrain each native run of RETRAIN (whose path under `out` matches `match`) from
    scratch in portable numerics, from its own job.toml (the same job, seed and budget) with
    `numerics = "portable"`: the native run is moved below `aside_root` (runs/native/, ignored
    by git; the history keeps it), and an interrupted retrain continues exactly when this runs
    again."""
    for job, seed in RETRAIN:
        run = run_dir(job, seed, out)
        if not fnmatch(str(run.relative_to(out)), match):
            continue
        aside = aside_root / run.relative_to(out)
        if native(run):
            aside.parent.mkdir(parents=True, exist_ok=True)
            print(f"{run.relative_to(out)}: native; moved to {aside}", flush=True)
            run.rename(aside)
        if not aside.is_dir():
            continue  # never native, or retrained before this folder was emptied
        if not rundir.job_file(run).is_file():
            args = [ES, "train", str(rundir.job_file(aside)), "--seed", str(seed), "--out",
                    str(out), "--set", 'numerics="portable"', "--quiet"]
            print(" ".join(["es", *args[1:]]), flush=True)
            run.parent.mkdir(parents=True, exist_ok=True)
            with open(run.with_name(f"{run.name}.log"), "a", encoding="utf-8") as f:
                subprocess.run(args, cwd=ROOT, check=True, stdout=f, stderr=subprocess.STDOUT)
        advance(job, seed, out, timesteps=progress(aside)[1])


def advance(job: str, seed: int, out: Path, timesteps: int | None = None) -> Path:
    """Train `jobs/<job>.toml` with `seed` into `out` (`timesteps`: a budget other than the
    job's), or resume it, until its budget is spent; then `es evaluate` it once. A run whose
    recorded budget is below the job file's (the budget raised there after a measurement) is
    continued to it with `es resume --timesteps`, exactly."""
    run = run_dir(job, seed, out)
    log = run.with_name(f"{run.name}.log")
    if not rundir.job_file(run).is_file():
        budget = [] if timesteps is None else ["--timesteps", str(timesteps)]
        args = [ES, "train", f"jobs/{job}.toml", "--seed", str(seed), "--out", str(out),
                "--quiet", *budget]
    else:
        run_budget = progress(run)[1]  # a run is done when its budget, or eval_return, is met
        if timesteps is None:  # the job file's budget, where it was raised since
            timesteps = max(run_budget, load_spec(ROOT / "jobs" / f"{job}.toml").budget.timesteps)
        more = run_status(run).state != "finished" or timesteps != run_budget  # or a new budget
        budget = [] if timesteps == run_budget else ["--timesteps", str(timesteps)]
        args = [ES, "resume", str(run), "--quiet", *budget] if more else None
    if args is not None:
        print(" ".join(["es", *args[1:]]), flush=True)
        run.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a", encoding="utf-8") as f:
            subprocess.run(args, cwd=ROOT, check=True, stdout=f, stderr=subprocess.STDOUT)
    if not _evaluated(run):
        args = [ES, "evaluate", "--checkpoint", str(run), "--episodes", "10"]
        print(" ".join(["es", *args[1:]]), flush=True)
        subprocess.run(args, cwd=ROOT, check=True)
    return run


def status(out: Path) -> None:
    for job, seed in [*ORDER, *BEYOND, *HUMANOID, *GAMES, TABLE2]:
        run = run_dir(job, seed, out)
        where = run.relative_to(out)
        if not rundir.progress_file(run).is_file():
            print(f"{where}: not started")
            continue
        st = run_status(run)
        evaluated = "evaluated" if rundir.evaluation_file(run).is_file() else "not evaluated"
        print(f"{where}: {st.state}, {st.timesteps:,} / {st.budget_timesteps:,} timesteps "
              f"({st.fraction or 0:.0%}), {evaluated}")


def verify(out: Path, match: str = "*", record: bool = False) -> None:
    """Re-run every recorded evaluation (of the runs whose path under `out` matches the glob
    `match`); any return that differs is reported and fails. Each line also says in which
    numerics the record was made, where the run was trained (`runlog.made_on`) and what a
    retrain on this CPU gives. `record`: rewrite each evaluation.json made outside portable
    numerics with this process's evaluation (run it in a portable process), after which the
    records verify on every x86-64 CPU with AVX2."""
    from escli.evaluation import evaluate, save_to

    here, bad = numerics.host(), 0
    if record and here["numerics"] != "portable":
        raise SystemExit("verify --record needs portable numerics: " + "; ".join(numerics.problems()))
    for run in shipped_runs(out):
        path = rundir.evaluation_file(run)
        if not path.is_file() or not fnmatch(str(run.relative_to(out)), match):
            continue
        saved = json.loads(path.read_text(encoding="utf-8"))
        got = evaluate(run / saved["checkpoint"], saved["episodes"], saved["seed"])
        same = got.returns == saved["returns"] and got.lengths == saved["lengths"]
        mode = (saved.get("numerics") or {}).get("numerics", "native")
        made = made_on(run)
        rewrite = record and mode != "portable"
        bad += not same and not rewrite
        print(f"{run.relative_to(out)}: {'same' if same else 'DIFFERENT'} "
              f"({saved['return_mean']:.2f} over {saved['episodes']} episodes; recorded in "
              f"{mode} numerics; trained {made}; a retrain here gives {made.retrain(here)})"
              + (f"; re-recorded in portable numerics: {got.as_dict()['return_mean']:.2f}"
                 if rewrite else ""), flush=True)
        if rewrite:
            save_to(got, run)
    if bad:
        raise SystemExit(f"{bad} runs did not evaluate to their evaluation.json")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["run", "retrain", "status", "verify"])
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--table", choices=sorted(TABLES), default="faithful",
                        help="run only: which table's runs")
    parser.add_argument("--record", action="store_true",
                        help="verify only: rewrite the evaluation.json files not recorded in "
                             "portable numerics with this (portable) process's evaluation")
    parser.add_argument("--match", default="*",
                        help="verify and retrain: the runs whose path under --out matches "
                             "this glob, e.g. 'atari-*/*'")
    a = parser.parse_args()
    if a.what == "run":
        try:
            run_all(a.out.resolve(), a.table)
        except subprocess.CalledProcessError as e:  # e.g. SIGTERM: the run's checkpoint is kept
            sys.exit(f"{' '.join(['es', *e.cmd[1:3]])}: stopped with exit status {e.returncode} "
                     "(its log beside the run says why); run this again to continue")
    elif a.what == "retrain":
        retrain(a.out.resolve(), a.match)
    elif a.what == "verify":
        verify(a.out.resolve(), a.match, a.record)
    else:
        status(a.out.resolve())
