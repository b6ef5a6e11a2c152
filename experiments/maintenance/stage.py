"""Stage run directories for a commit, as the project ships them.

    python -m experiments.maintenance.stage [DIR ...]     # default: results/

For every run below each DIR (escli.rundir.find_runs: job.toml and progress.csv):
job.toml, progress.csv, evaluation.json, history.jsonl and checkpoints/best.npz if present,
and the newest periodic checkpoint, force-added because .gitignore leaves periodic checkpoints
out; older periodic checkpoints are removed from the index (never from disk). `es resume`
needs only the newest one. Runs under a `scratch` folder are left alone.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from escli import rundir
from escli.checkpoint import BEST, CheckpointStore
from experiments.paths import RESULTS


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=RESULTS, check=True, capture_output=True,
                          text=True).stdout


def stage(root: Path) -> None:
    for run in rundir.find_runs(root):
        if "scratch" in run.relative_to(root).parts:
            continue
        ckpts = rundir.checkpoint_dir(run)
        files = [rundir.job_file(run), rundir.progress_file(run), rundir.evaluation_file(run),
                 rundir.history_file(run), ckpts / BEST]
        periodic = CheckpointStore(ckpts, keep=1).periodic()
        git("add", "-f", "--", *[str(f) for f in files if f.is_file()])
        if periodic:
            git("add", "-f", "--", str(periodic[-1]))
        tracked = git("ls-files", "--", str(ckpts)).split()
        newest = periodic[-1].name if periodic else None
        old = [t for t in tracked if Path(t).name.startswith("ckpt-") and Path(t).name != newest]
        if old:
            git("rm", "--cached", "-q", "--", *old)
        print(f"{run}: staged" + (f" (newest checkpoint {periodic[-1].name})" if periodic else ""))


def main() -> None:
    for root in [Path(a).resolve() for a in sys.argv[1:]] or [RESULTS]:
        stage(root)


if __name__ == "__main__":
    main()
