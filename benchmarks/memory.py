"""Memory and start-up with the paper's 250M-float (1 GB) noise table and 2 workers.

Peak memory is the peak, sampled every 50 ms, of the summed proportional set size (PSS,
/proc/PID/smaps_rollup) of `es train` and all its children: shared pages are split between
the processes that map them, so a table paid once counts once (the master reads the whole
table when it verifies the cache file's CRC, so all of it is counted). Start-up is the time
from launch to the first iteration (Python start, imports, worker spawn and one iteration
included), with the table's cache file absent (generated) and then present; the table's own
time is also measured in-process.

    python -m benchmarks.memory [--smoke]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks._common import print_table, save

JOB = """
name = "memory"
[env]
id = "Hopper-v5"
[es]
population = 10
noise_table_size = {size}
[budget]
timesteps = 0
iterations = 3
[workers]
count = 2
[eval]
every = 0
"""


def tree(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        with contextlib.suppress(OSError):
            todo += [int(c) for c in Path(f"/proc/{p}/task/{p}/children").read_text().split()]
    return out


def pss_bytes(pid: int) -> int:
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def one_run(job: Path, out: Path, cache: Path) -> tuple[float, int]:
    """(seconds from launch to the first iteration, peak total PSS)."""
    env = {**os.environ, "ESCLI_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    p = subprocess.Popen([sys.executable, "-m", "escli.cli", "train", str(job), "--out", str(out),
                          "--quiet"], env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    fd = p.stdout.fileno()
    os.set_blocking(fd, False)
    first, peak, buf = None, 0, b""
    while p.poll() is None:
        peak = max(peak, sum(pss_bytes(q) for q in tree(p.pid)))
        with contextlib.suppress(BlockingIOError):
            buf += os.read(fd, 65536)
        if first is None and b"iter 1 " in buf:
            first = time.perf_counter() - t0
        time.sleep(0.05)
    if p.returncode != 0:
        raise SystemExit(f"es train failed with exit status {p.returncode}")
    return first if first is not None else float("nan"), peak


def table_times(size: int, cache: Path) -> list[dict]:
    """In-process: the table alone, generated (cache absent) then mapped and verified."""
    from escli.noise import NoiseTable

    out = []
    for label in ("NoiseTable.cached, absent: generate", "NoiseTable.cached, present: map"):
        t0 = time.perf_counter()
        NoiseTable.cached(123, size, cache).close()
        out.append({"run": label, "table": f"{size * 4 / 1e9:.2f} GB",
                    "seconds": f"{time.perf_counter() - t0:.2f} for the table",
                    "peak PSS, master + 2 workers": "—"})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description="memory and start-up with a 1 GB noise table")
    ap.add_argument("--smoke", action="store_true", help="tiny sizes; records nothing")
    args = ap.parse_args()
    size = 250_000_000 if not args.smoke else 2**22
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        job = tmp / "job.toml"
        job.write_text(JOB.format(size=size))
        for label in ("cache absent (table generated)", "cache present (table mapped)"):
            first, peak = one_run(job, tmp / f"out-{len(rows)}", tmp / "cache")
            rows.append({"run": label, "table": f"{size * 4 / 1e9:.2f} GB",
                         "seconds": f"{first:.2f} to first iteration",
                         "peak PSS, master + 2 workers": f"{peak / 1e9:.2f} GB"})
        rows += table_times(size, tmp / "cache-inprocess")
    print_table(rows)
    peak_gb = max(float(r["peak PSS, master + 2 workers"].split()[0]) for r in rows
                  if r["peak PSS, master + 2 workers"] != "—")
    save("memory", " ".join(["python -m benchmarks.memory", *sys.argv[1:]]), rows,
         "peak PSS of master + 2 workers / table size", peak_gb / (size * 4 / 1e9), args.smoke)


if __name__ == "__main__":
    main()
