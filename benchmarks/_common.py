"""Shared helpers for the benchmark scripts: machine facts, timing, result files."""

from __future__ import annotations

import datetime as dt
import json
import os
import platform
import re
import statistics
import time
from pathlib import Path

from escli.numerics import cpu_model

RESULTS = Path(__file__).resolve().parent / "results"


def shown_command(command: str) -> str:
    """A recorded command (a result file's "command") as it is run now: a record made when the
    scripts ran as files (`python benchmarks/NAME.py ...`) shows `python -m benchmarks.NAME ...`."""
    return re.sub(r"^python benchmarks/(\w+)\.py\b", r"python -m benchmarks.\1", command)


def machine() -> dict:
    return {"cores": len(os.sched_getaffinity(0)), "cpu": cpu_model(), "python": platform.python_version(),
            "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")}


def process_rate(loop, workers: int, seconds: float, *args) -> float:
    """Steps/s of `workers` spawned single-threaded processes, process i running
    `loop(*args, seconds, i, queue)`, which steps for `seconds` and puts its step count on the
    queue."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    os.environ.update({k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")})
    procs = [ctx.Process(target=loop, args=(*args, seconds, i, q)) for i in range(workers)]
    for p in procs:
        p.start()
    total = sum(q.get() for _ in procs)
    for p in procs:
        p.join()
    return total / seconds


def vs_neighbours(values: list[float], baselines: list[float]) -> list[float]:
    """Each of `values` (runs 0 … n-1) over the mean of its two neighbouring baseline runs
    (r and r + 1 of n + 1, measured B V B V … B), so the machine's drift hits both sides."""
    return [v / statistics.mean(baselines[r : r + 2]) for r, v in enumerate(values)]


def timed(fn, repeat: int = 3) -> float:
    """Median wall seconds of `repeat` calls of `fn`."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def es_run_rows(env_id: str, workers: int, seconds: float, population: int,
                iterations: int = 0) -> list[dict]:
    """progress.csv rows of an `es train` run of `seconds` wall time, or of `iterations`
    iterations if given (no evaluation, no periodic checkpoints), made in-process with the
    64-64 MLP and seed 0: runs of the same iterations do the same episodes, whatever W."""
    from escli.spec import validate

    spec = validate({"name": "bench", "env": {"id": env_id}, "es": {"population": population},
                     "budget": {"iterations": 1}}, "benchmark")  # spec_run_rows sets the budget
    return spec_run_rows(spec, workers, seconds, iterations)


def spec_run_rows(spec, workers: int, seconds: float, iterations: int = 0) -> list[dict]:
    """progress.csv rows of an in-process `es train` run of the job `spec` (a JobSpec) with
    `workers` workers for `seconds` wall time, or `iterations` iterations if given; no
    evaluation, no periodic checkpoints, in a temporary directory."""
    import csv
    import tempfile

    from escli.runlog import SilentReporter
    from escli.spec import override
    from escli.training import run_dir_for, start_run

    spec = override(spec, {"budget.timesteps": 0, "budget.iterations": iterations,
                           "budget.wall_seconds": 0.0 if iterations else seconds,
                           "workers.count": workers, "eval.every": 0, "eval.initial": False,
                           "checkpoint.every": 10**9}, "benchmark")
    with tempfile.TemporaryDirectory() as out:
        start_run(spec, Path(out), SilentReporter())
        with open(run_dir_for(spec, Path(out)) / "progress.csv") as f:
            return list(csv.DictReader(f))


def steady_rate(rows: list[dict]) -> float:
    """Timesteps per second from the end of the first iteration (start-up excluded) to the end
    of the last; a run of one iteration can only give its overall rate."""
    first, last = rows[0], rows[-1]
    if len(rows) < 2:
        return int(last["timesteps"]) / float(last["time_s"])
    return ((int(last["timesteps"]) - int(first["timesteps"]))
            / (float(last["time_s"]) - float(first["time_s"])))


def save(name: str, command: str, rows: list[dict], ratio_label: str, ratio: float,
         smoke: bool) -> None:
    """Print the closing ratio; outside smoke runs, record everything for the README."""
    print(f"ratio {ratio_label}: {ratio:.3f}")
    if smoke:
        return
    RESULTS.mkdir(exist_ok=True)
    record = {"name": name, "command": command, "machine": machine(), "rows": rows,
              "ratio_label": ratio_label, "ratio": ratio}
    (RESULTS / f"{name}.json").write_text(json.dumps(record, indent=2) + "\n")


def print_table(rows: list[dict]) -> None:
    if not rows:
        return
    cols = list(rows[0])
    width = {c: max(len(c), *(len(str(r[c])) for r in rows)) for c in cols}
    print("  ".join(c.rjust(width[c]) for c in cols))
    for r in rows:
        print("  ".join(str(r[c]).rjust(width[c]) for c in cols))
