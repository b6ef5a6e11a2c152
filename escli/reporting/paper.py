"""The paper's reference data, shipped in the package: Table 3 (behind Table 1) and Table 2.

The CSVs are the cleaned copies of the paper's tables (see their `notes` column); they are
read, never edited, here.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from functools import cache
from importlib import resources

PAPER_TIMESTEPS_NOTE = ("The paper used OpenAI Gym v1 MuJoCo environments; this project uses "
                        "gymnasium v5, whose reward definitions are close but not identical.")
PAPER_ATARI_FRAMES = 1_000_000_000  # ES FF 1 hour: 1 billion training frames on 720 CPUs


@dataclass(frozen=True)
class TrpoLevel:
    """One row of Table 3: TRPO's score at a level of its progress and who got there when."""

    env: str
    gym_id: str
    progress_pct: int
    trpo_score: float
    trpo_timesteps: int
    es_timesteps: int
    ratio: float


@dataclass(frozen=True)
class AtariScores:
    """One row of Table 2; None where the paper (or its sources) gave no score."""

    game: str
    ale_id: str
    dqn: float | None
    a3c_ff_1day: float | None
    hyperneat: float | None
    es_ff_1hour: float | None
    a2c_ff: float | None


def _rows(name: str) -> list[dict[str, str]]:
    text = (resources.files("escli.reporting") / "data" / name).read_text(encoding="utf-8")
    return list(csv.DictReader(io.StringIO(text)))


def _number(cell: str) -> float | None:
    return float(cell) if cell.strip() else None


@cache
def table3() -> tuple[TrpoLevel, ...]:
    return tuple(
        TrpoLevel(r["env"], r["gym_id"], int(r["progress_pct"]), float(r["trpo_score"]),
                  int(float(r["trpo_timesteps"])), int(float(r["es_timesteps"])), float(r["ratio"]))
        for r in _rows("table3.csv"))


@cache
def table2() -> tuple[AtariScores, ...]:
    return tuple(
        AtariScores(r["game"], r["ale_id"], _number(r["dqn"]), _number(r["a3c_ff_1day"]),
                    _number(r["hyperneat"]), _number(r["es_ff_1hour"]), _number(r["a2c_ff"]))
        for r in _rows("table2.csv"))


def levels_for(env_id: str) -> list[TrpoLevel]:
    """Table 3's four levels for a gymnasium id (empty if the paper has none)."""
    return sorted((lv for lv in table3() if lv.gym_id == env_id), key=lambda lv: lv.progress_pct)


def atari_for(env_id: str) -> AtariScores | None:
    return next((row for row in table2() if row.ale_id == env_id), None)
