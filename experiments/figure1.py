"""The paper's Figure 1 at this machine's scale (issue 40): Humanoid's wall-clock time to a
return that every seed reaches, with 1 worker and with 2 on the same seeds, drawn beside
docs/scaling.md's model out to 1,440 cores and the paper's two quoted times.

    python -m experiments.figure1 run     # trains jobs/beyond/humanoid.toml for each seed of
                                          # SEEDS with 2 workers, then 1, until its first
                                          # evaluation at or above LEVEL (budget.eval_return),
                                          # one run at a time, resuming (exactly) any stopped
                                          # one; then each seed's check: both runs copied and
                                          # continued CHECK more updates, 1 worker first (the
                                          # other order)
    python -m experiments.figure1 write   # writes docs/figure1.md and docs/figure1.png

Runs: results/figure1/w<W>/humanoid-beyond/seed-<N>/. The same spec and seed give the same θ
whatever the number of workers, so a seed's two runs stop after the same updates and the same
episodes: the ratio of their wall-clock times is the speed-up on identical work. `write`
checks that (the same iterations and θ, bit for bit) and fails if not.
"""

from __future__ import annotations

import os
import statistics
from pathlib import Path

import escli
from benchmarks.cluster_costs import PAIRS, recorded_cost
from escli import rundir, runlog
from escli.checkpoint import CheckpointStore
from escli.numerics import cpu_model
from escli.reporting import paper
from escli.runlog import SilentReporter
from escli.spec import load_spec
from experiments.pages import KEEP, advance, fork, main, rows, shown, train_command
from experiments.paths import DOCS, FIGURE1, JOBS, RESULTS

# LEVEL: a seed's two runs must both be made on one CPU model, so the six runs go one after
# another on one machine, and a low level keeps that stretch short. Shipped seed 0 (2 workers,
# direct stepping, AMD EPYC) first evaluated at or above 600 at 3.4 M timesteps and 1,000 at
# 23.4 M: 1,000 would cost about 2.7 h a seed with 1 worker and 2, 600 about 25 minutes.
# Chosen before seeds 1-2 ran.
JOB, SEEDS, WORKERS, LEVEL = "beyond/humanoid", (0, 1, 2), (2, 1), 600
BASE = load_spec(JOBS / f"{JOB}.toml")
OUT = FIGURE1
PAGE = DOCS / "figure1.md"


def run_dir(workers: int, seed: int, out: Path = OUT) -> Path:
    return rundir.run_dir_for(BASE.name, seed, out / f"w{workers}")


def sets(level: float, extra: dict[str, str] | None = None) -> dict[str, str]:
    return {"budget.eval_return": f"{level:g}", **KEEP, **(extra or {})}


def run_all(out: Path = OUT, seeds=SEEDS, level: float = LEVEL,
            extra: dict[str, str] | None = None) -> None:
    """Each seed with each worker count of WORKERS, in turn, to its first evaluation at or
    above `level`, then its side-by-side check (`extra`: more --set items, for a test's tiny
    job)."""
    for seed in seeds:
        for w in WORKERS:
            advance(JOB, seed, out / f"w{w}", sets(level, extra), BASE.budget.timesteps, w)
        run_check(seed, out)


CHECK = 10  # updates of each seed's side-by-side check


def check_dir(workers: int, seed: int, out: Path = OUT) -> Path:
    return run_dir(workers, seed, out / "check")


def run_check(seed: int, out: Path = OUT, updates: int = CHECK) -> None:
    """A seed's two runs, each copied where it stopped (`check_dir`) and continued `updates`
    more updates in a fresh process, in the opposite order: 1 worker first. The level runs
    always go 2 workers first, so a drift in this shared machine's speed over the hours turns
    into their speed-up; the check's order turns it the other way, and the two estimates
    bracket it."""
    for w in reversed(WORKERS):
        src, dst = run_dir(w, seed, out), check_dir(w, seed, out)
        fork(src, dst)
        target = int(rows(src)[-1]["iteration"]) + updates
        if int(rows(dst)[-1]["iteration"]) < target:
            print(f"{shown(dst)}: resume to update {target}", flush=True)
            escli.resume(dst, iterations=target, workers=w,
                         overrides=["budget.eval_return=1e9"], reporter=SilentReporter())


def check_hours(seed: int, workers: int, out: Path = OUT) -> float | None:
    """The wall-clock hours of the check's updates (their progress rows' time_s after the
    copied run's last), None until it has them all."""
    src, dst = rows(run_dir(workers, seed, out)), rows(check_dir(workers, seed, out))
    if len(dst) < len(src) + CHECK:
        return None
    return (float(dst[len(src) - 1 + CHECK]["time_s"]) - float(src[-1]["time_s"])) / 3600


def crossing(run: Path, level: float) -> dict | None:
    """The run's first evaluation at or above `level`: iteration, timesteps, hours; None if
    it has none yet."""
    for r in rows(run):
        if r["eval_return_mean"] and float(r["eval_return_mean"]) >= level:
            return {"iteration": int(r["iteration"]), "timesteps": int(r["timesteps"]),
                    "hours": float(r["time_s"]) / 3600}
    return None


def same_theta(a: Path, b: Path) -> bool:
    """Whether two runs' newest checkpoints hold the same iteration and θ, bit for bit."""
    ca, cb = (CheckpointStore(rundir.checkpoint_dir(r), 1).latest() for r in (a, b))
    return (ca.state.iteration == cb.state.iteration
            and ca.state.theta_d.tobytes() == cb.state.theta_d.tobytes())


def one_cpu(made: runlog.MadeOn) -> str | None:
    """The CPU model every train and resume of a run computed on; None if more than one, or
    one not recorded (a time made on two CPU models measures neither)."""
    cpus = made.cpus
    return cpus[0] if len(cpus) == 1 and cpus[0] != "unrecorded" else None


def measured(out: Path = OUT, seeds=SEEDS, level: float = LEVEL) -> list[dict]:
    """One row per seed whose runs both reached `level`: the crossing of each and the
    speed-up; raises if a seed's two runs did not compute the same θ. A seed whose two runs
    were not both made on one and the same CPU model has "cpu": None and no speed-up: its
    times compare two machines, not two worker counts."""
    table = []
    for seed in seeds:
        runs = {w: run_dir(w, seed, out) for w in WORKERS}
        found = {w: crossing(r, level) for w, r in runs.items()}
        if not all(found.values()):
            continue
        if not same_theta(runs[1], runs[2]):
            raise SystemExit(f"experiments.figure1: seed {seed}'s 1- and 2-worker runs differ in θ")
        made = {w: runlog.made_on(r) for w, r in runs.items()}
        cpu = {one_cpu(m) for m in made.values()}
        if len(cpu) > 1 or None in cpu:
            table.append({"seed": seed, "cpu": None,
                          "made_on": {w: str(m) for w, m in made.items()}})
            continue
        check = {w: check_hours(seed, w, out) for w in WORKERS}
        table.append({"seed": seed, "cpu": cpu.pop(), "iteration": found[1]["iteration"],
                      "timesteps": found[1]["timesteps"], "h1": found[1]["hours"],
                      "h2": found[2]["hours"], "speed_up": found[1]["hours"] / found[2]["hours"],
                      "check": check[1] / check[2] if all(check.values()) else None})
    return table


def duration(hours: float) -> str:
    """Hours as a page says them: hours from one hour up, then minutes, then seconds."""
    if hours >= 1:
        return f"{hours:.2f} h"
    return f"{hours * 60:.1f} minutes" if hours * 60 >= 1 else f"{hours * 3600:.1f} s"


def per_worker(row: dict, workers: int) -> float:
    """A measured row's timesteps per second per worker with `workers` workers."""
    return row["timesteps"] / (row[f"h{workers}"] * 3600) / workers


def medians(table: list[dict]) -> dict | None:
    """The median over seeds of the compared rows (those made on one CPU model): hours with 1
    and 2 workers (h1, h2), the speed-up, and the check's speed-up (None where no seed has
    one). None where no row compares."""
    rows = [r for r in table if r["cpu"] is not None]
    if not rows:
        return None
    med = {k: statistics.median(r[k] for r in rows) for k in ("h1", "h2", "speed_up")}
    checks = [r["check"] for r in rows if r.get("check") is not None]
    med["check"] = statistics.median(checks) if checks else None
    return med


def dim() -> int:
    """The job's policy size (parameters), for the model's update and broadcast."""
    from escli.envs import make_env
    from escli.policies import make_policy

    env = make_env(BASE.env)
    try:
        return make_policy(BASE.policy, env.observation_space, env.action_space).num_params
    finally:
        env.close()


SHIPPED = RESULTS / "humanoid-beyond" / "seed-0"  # the job's shipped seed 0


def why_level(level: float, shipped: Path = SHIPPED) -> list[str]:
    """Why the level is far below the paper's 6,000: a seed's two runs must be made on one CPU
    model, so on one machine, one run after another; the shipped seed 0's timesteps to the
    level and to 1,000 say what a higher level would cost."""
    at = {lv: crossing(shipped, lv) for lv in (level, 1_000)}
    if not all(at.values()):
        return []
    return [f"Why {level:,.0f}: a seed's two runs must be made on one CPU model, so all six "
            "runs are trained on one machine, one after another, and the level sets how long "
            f"that takes. The shipped seed 0 (`{shown(shipped)}`) first evaluated at or above "
            f"{level:,.0f} at "
            f"{at[level]['timesteps'] / 1e6:.1f} M timesteps and at or above 1,000 at "
            f"{at[1_000]['timesteps'] / 1e6:.1f} M, "
            f"{at[1_000]['timesteps'] / at[level]['timesteps']:.1f} times as many."]


def section(table: list[dict], level: float = LEVEL, seeds=SEEDS, out: Path = OUT) -> list[str]:
    mixed = [r for r in table if r["cpu"] is None]
    table = [r for r in table if r["cpu"] is not None]
    pairs = BASE.es.population
    model = recorded_cost(pairs, dim())
    lines = [
        "# Figure 1 at this machine's scale", "",
        f"Generated by `python -m experiments.figure1 write` from the runs that `python -m "
        f"experiments.figure1 run` trains into `{shown(out)}/w<W>/` (one run at a time, on "
        f"{os.cpu_count()} cores where it was written, {cpu_model()}). The paper's "
        "Figure 1 plots the time to a Humanoid score of 6,000 against cores, from 18 to "
        "1,440. Here: the time to a return of "
        f"{level:,.0f}, which every seed reaches, with 1 worker and with 2, on seeds "
        f"{', '.join(map(str, seeds))} of `jobs/{JOB}.toml`. A seed's two runs compute the "
        "same θ (checked: the same iterations and θ, bit for bit), so the ratio of their "
        "times is the speed-up on identical work, where both were made on one CPU model (the "
        "table's CPU, from each run's history.jsonl).", "", *why_level(level), "",
        "```sh",
    ]
    for seed in seeds:
        for w in WORKERS:
            lines.append(train_command(JOB, seed, BASE.budget.timesteps, out / f"w{w}",
                                       sets(level), w))
    lines += ["```", "",
              "| seed | CPU | iteration | timesteps | 1 worker (h) | 2 workers (h) | speed-up | "
              "timesteps/s per worker, 1 worker | timesteps/s per worker, 2 workers | "
              f"check: speed-up over {CHECK} more updates, 1 worker first |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in table:
        check = "—" if r["check"] is None else f"{r['check']:.2f}"
        lines.append(f"| {r['seed']} | {r['cpu']} | {r['iteration']} | {r['timesteps']:,} | "
                     f"{r['h1']:.3f} | {r['h2']:.3f} | {r['speed_up']:.2f} | "
                     f"{per_worker(r, 1):,.0f} | {per_worker(r, 2):,.0f} | {check} |")
    if table:
        med = medians(table)
        med_check = "—" if med["check"] is None else f"{med['check']:.2f}"
        lines.append(f"| median | {' / '.join(sorted({r['cpu'] for r in table}))} | — | — | "
                     f"{med['h1']:.3f} | {med['h2']:.3f} | {med['speed_up']:.2f} | — | — | "
                     f"{med_check} |")
        lines += ["", "Timesteps/s per worker: the run's timesteps to the level over its hours "
                  "and workers, evaluations and the master's work included. The check: both "
                  f"runs copied where they stopped (`{shown(out)}/check/`) and continued "
                  f"{CHECK} more updates in fresh processes, 1 worker first, the opposite of "
                  "the level runs' order (`python -m experiments.figure1 run` does it after each "
                  "seed's two runs). This machine is a shared virtual machine whose speed "
                  "drifts over hours; a drift between a seed's 2-worker run and its later "
                  "1-worker run enters the speed-up, and the check's order moves it the other "
                  "way. Two workers cannot do the same work more than twice as fast as one on two "
                  "cores, so a speed-up above 2 measures such a drift."]
        at = {w: med["h1"] * model.speed_up(1) / model.speed_up(w) for w in (18, 1_440)}
        lines += ["", f"The model gives 2 workers a speed-up of "
                  f"{model.speed_up(2) / model.speed_up(1):.2f} (measured: "
                  f"{med['speed_up']:.2f} to the level, {med_check} in the check). Through the "
                  f"1-worker median it projects {duration(at[18])} to {level:,.0f} on 18 cores "
                  f"and {duration(at[1_440])} on 1,440, where the population would grow to one "
                  "pair per worker."]
    for r in mixed:
        lines += ["", f"Seed {r['seed']}: not compared, its runs were made on different or "
                  f"several CPU models (1 worker: {r['made_on'][1]}; 2 workers: "
                  f"{r['made_on'][2]}); retrain one of them on the other's CPU."]
    missing = [s for s in seeds if s not in {r["seed"] for r in table + mixed}]
    if missing:
        lines += ["", f"Not yet measured (a run not at {level:,.0f} yet): seed "
                  f"{', '.join(map(str, missing))}."]
    lines += [
        "", "![time to a score against cores](figure1.png)", "",
        f"The model line is docs/scaling.md's cost model (`benchmarks/cluster_costs.py`'s "
        f"measured costs, recorded in benchmarks/results/cluster_costs.json) for this job: "
        f"{pairs} pairs an iteration, at least one per worker, each pair two full 1,000-step "
        "episodes, the update and broadcast of this policy's size; it is drawn "
        "through the measured median with 1 worker. The paper's points are its two quoted "
        "times to 6,000 (section 4.3), a higher score than the level here, so they compare "
        "in slope, not in height.",
    ]
    return lines


CLUSTER_PAIRS, CLUSTER_CORES = PAIRS, 1_440  # the reference's Humanoid iteration, the paper's cluster


def cluster_example(table: list[dict], level: float = LEVEL) -> list[str]:
    """docs/cluster.md's worked example (its generated block, written by
    experiments/maintenance/readme.py): the cost model's iteration of this job at the paper's
    scale, and beside it what `measured` found on this machine (`table`), where it found
    anything."""
    d = dim()
    hidden = BASE.policy.hidden
    policy = f"a {'-'.join(map(str, hidden))} MLP" if hidden else "a linear policy"
    model = recorded_cost(CLUSTER_PAIRS, d)
    p = model.parts(CLUSTER_CORES)
    share = {a: model.row(CLUSTER_CORES)[k] for a, k in
             ((False, "inside rollouts"), (True, "inside rollouts, node aggregators"))}
    lines = [
        f"`jobs/{JOB}.toml` is the measured Humanoid job ({BASE.name}: {policy} of "
        f"{d:,} parameters, {BASE.es.population} pairs an iteration, chosen in "
        "[ablations.md](ablations.md#humanoid-v5-choosing-the-job)). For the reference code's "
        f"{CLUSTER_PAIRS:,} pairs per iteration on {CLUSTER_CORES:,} workers, the cost model of "
        "[scaling.md](scaling.md) (measured costs from this machine, `python -m "
        "benchmarks.cluster_costs`) predicts about "
        f"{p['rollouts']:.1f} s of rollouts per iteration, {p['update'] * 1e3:.0f} ms for the "
        f"update, and {share[False]} of an iteration inside rollouts without aggregators, "
        f"{share[True]} with `workers.aggregate = true`: a speed-up of about "
        f"{model.speed_up(CLUSTER_CORES):,.0f} over one worker, "
        f"{model.speed_up(CLUSTER_CORES, aggregate=True):,.0f} with aggregators.",
    ]
    done = [r for r in table if r["cpu"] is not None]
    med = medians(table)
    if med:
        check = (f" ({med['check']:.2f} over {CHECK} more updates in the other "
                 "order, the check for this shared machine's drift)") if med["check"] is not None else ""
        cpus = " / ".join(sorted({r["cpu"] for r in done}))
        lines.append(
            f"Measured on this machine ([figure1.md](figure1.md)): 2 workers against 1 reach "
            f"a return of {level:,.0f} {med['speed_up']:.2f} times as fast{check}, the median over seeds "
            f"{', '.join(str(r['seed']) for r in done)} ({cpus}), where the model says "
            f"{model.speed_up(2):.2f}.")
    lines.append(
        "The paper reports Humanoid at a score of 6,000 in about 10 minutes on 1,440 cores. For "
        f"its pairs, set `es.population = {CLUSTER_PAIRS}`; the job's {BASE.es.population} are "
        "sized for a small machine, and its step size (`es.learning_rate`) was measured only "
        "there.")
    return [" ".join(lines)]


def plot(table: list[dict], level: float = LEVEL, path: Path = DOCS / "figure1.png") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    table = [r for r in table if r["cpu"] is not None]
    fig, ax = plt.subplots(figsize=(6.5, 4.5), dpi=110)
    if table:
        model = recorded_cost(BASE.es.population, dim())
        med = medians(table)
        h1 = med["h1"]
        w = np.unique(np.geomspace(1, 1_440, 50).astype(int))
        ax.plot(w, [h1 * model.speed_up(1) / model.speed_up(x) for x in w], color="black",
                label=f"es model through the 1-worker median ({BASE.es.population} pairs, "
                      "at least one per worker)")
        for r in table:
            ax.plot([1, 2], [r["h1"], r["h2"]], color="tab:blue", alpha=0.4, marker="o", ms=3)
        ax.plot([1, 2], [h1, med["h2"]], color="tab:blue",
                marker="o", lw=2, label=f"es, measured: median over seeds, to {level:,.0f}")
    quoted = paper.PAPER_HUMANOID
    ax.plot([t.cores for t in quoted], [t.hours for t in quoted], color="tab:red", marker="s",
            lw=2, alpha=0.7, label="paper, section 4.3: to 6,000 (18 and 1,440 cores)")
    ax.set(xscale="log", yscale="log", xlabel="CPU cores (workers)", ylabel="hours",
           title=f"Humanoid-v5: wall-clock time to a score ({BASE.name})")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def write() -> str:
    table = measured()
    plot(table)
    PAGE.write_text("\n".join(section(table)) + "\n", encoding="utf-8")
    return str(PAGE)


if __name__ == "__main__":
    main("experiments.figure1", run_all, write)
