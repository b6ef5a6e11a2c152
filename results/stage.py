"""Stage the run directories below results/ for a commit, as the project ships them.

    python results/stage.py

For every run (a directory with job.toml): job.toml, progress.csv, evaluation.json and
checkpoints/best.npz if present, and the newest periodic checkpoint, force-added because
.gitignore leaves periodic checkpoints out; older periodic checkpoints are removed from the
index (never from disk). `es resume` needs only the newest one.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
PERIODIC = re.compile(r"^ckpt-(\d{8})\.npz$")


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=HERE, check=True, capture_output=True,
                          text=True).stdout


def main() -> None:
    for job in sorted(HERE.rglob("job.toml")):
        run = job.parent
        if "scratch" in run.relative_to(HERE).parts:
            continue
        files = [run / n for n in ("job.toml", "progress.csv", "evaluation.json")]
        files.append(run / "checkpoints" / "best.npz")
        periodic = sorted(p for p in (run / "checkpoints").glob("ckpt-*.npz") if PERIODIC.match(p.name))
        git("add", "--", *[str(f) for f in files if f.is_file()])
        if periodic:
            git("add", "-f", "--", str(periodic[-1]))
        tracked = git("ls-files", "--", str(run / "checkpoints")).split()
        old = [t for t in tracked if PERIODIC.match(Path(t).name)
               and Path(t).name != (periodic[-1].name if periodic else None)]
        if old:
            git("rm", "--cached", "-q", "--", *old)
        print(f"{run.relative_to(HERE)}: staged"
              + (f" (newest checkpoint {periodic[-1].name})" if periodic else ""))


if __name__ == "__main__":
    main()
