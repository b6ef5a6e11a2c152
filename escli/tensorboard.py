"""TensorBoard event files for a run (`log.tensorboard`, `es train --tensorboard`), written with
tensorboardX (the `tensorboard` extra; no deep-learning framework needed).

The events are a view of progress.csv: one scalar per column of interest per iteration, with
timesteps as the x axis. When a run starts or resumes, `RUN_DIR/tensorboard/` is rewritten from
progress.csv's rows (which `es resume` has just cut back to the checkpoint's iteration), then
each new row is appended as it is committed, so a resumed run's events hold every iteration
once, never the abandoned tail of an interrupted session twice.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from escli.errors import UsageError

DIRECTORY = "tensorboard"
INSTALL = "pip install 'escli[tensorboard]' (tensorboardX)"
# progress.csv column → TensorBoard tag
SCALARS = {
    "return_mean": "population/return_mean", "return_max": "population/return_max",
    "return_min": "population/return_min", "episode_len_mean": "population/episode_len_mean",
    "eval_return_mean": "eval/return_mean", "eval_return_std": "eval/return_std",
    "eval_len_mean": "eval/episode_len_mean", "eval_full_share": "eval/full_share",
    "steps_per_s": "speed/steps_per_s",
    "theta_norm": "theta/norm", "grad_norm": "update/grad_norm",
}
UPDATE_NORM = "update/norm"  # ‖Δθ‖ = update_ratio × the previous row's ‖θ‖


def check_available() -> None:
    """A `UsageError` naming the extra when tensorboardX is not installed."""
    try:
        import tensorboardX  # noqa: F401
    except ImportError:
        raise UsageError(f"--tensorboard / log.tensorboard: needs tensorboardX; {INSTALL}"
                         ) from None


class TensorBoardLog:
    """The event files of one run directory, rebuilt from `rows` and then appended to."""

    def __init__(self, run_dir: Path, rows: list[dict[str, Any]]):
        check_available()
        from tensorboardX import SummaryWriter

        self.directory = Path(run_dir) / DIRECTORY
        shutil.rmtree(self.directory, ignore_errors=True)  # a view of progress.csv: remade
        self.writer = SummaryWriter(str(self.directory), flush_secs=3600)
        self._theta_norm: float | None = None
        for row in rows:
            self._add(row)
        self.writer.flush()

    def add(self, row: dict[str, Any]) -> None:
        """One committed progress.csv row, flushed at once."""
        self._add(row)
        self.writer.flush()

    def _add(self, row: dict[str, Any]) -> None:
        step = int(row["timesteps"])
        for column, tag in SCALARS.items():
            value = row.get(column)
            if value not in (None, ""):
                self.writer.add_scalar(tag, float(value), step)
        ratio, norm = row.get("update_ratio"), row.get("theta_norm")
        if ratio not in (None, "") and self._theta_norm is not None:
            self.writer.add_scalar(UPDATE_NORM, float(ratio) * self._theta_norm, step)
        if norm not in (None, ""):
            self._theta_norm = float(norm)

    def close(self) -> None:
        self.writer.close()
