"""The paper's reference data, shipped in the package: Table 3 (behind Table 1), Table 2, and
the Humanoid times of its section 4.3.

The CSVs are the cleaned copies of the paper's tables (see their `notes` column); they are
read, never edited, here.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from functools import cache
from importlib import resources

PAPER_TIMESTEPS_NOTE = ("The paper used OpenAI Gym v1 MuJoCo environments; this project uses "
                        "gymnasium v5, whose reward definitions are close but not identical.")
PAPER_ATARI_FRAMES = 1_000_000_000  # ES FF 1 hour: 1 billion training frames on 720 CPUs
PAPER_ATARI_CPUS = 720
PAPER_ATARI_EPISODES = 5_000  # episodes per update of the paper's Atari runs

# The paper's Humanoid scaling experiment, from its text (there is no table of it). Abstract:
# "This allows us to solve 3D humanoid walking in 10 minutes". Section 4.3, Parallelization:
# "Solving 3D Humanoid with ES on one 18-core machine takes about 11 hours, which is on par
# with RL. However, when distributed across 80 machines and 1,440 CPU cores, ES can solve 3D
# Humanoid in just 10 minutes". Figure 1: "Time to reach a score of 6000 on 3D Humanoid with
# different number of CPU cores. Experiments are repeated 7 times and median time is reported."
HUMANOID_ID = "Humanoid-v5"  # gymnasium's; the paper used OpenAI Gym's Humanoid-v1
HUMANOID_SOLVED = 6_000.0  # "solve": Figure 1's score of 6000
HUMANOID_REPEATS = 7  # Figure 1's times are medians over 7 repeats


@dataclass(frozen=True)
class HumanoidTime:
    """One of the paper's times to a score of 6,000 on Humanoid (section 4.3)."""

    machines: int
    cores: int
    hours: float
    quoted: str  # the paper's own words for the time

    @property
    def core_hours(self) -> float:
        return self.cores * self.hours


PAPER_HUMANOID = (
    HumanoidTime(machines=80, cores=1_440, hours=10 / 60, quoted="10 minutes"),  # 240 core-hours
    HumanoidTime(machines=1, cores=18, hours=11.0, quoted="about 11 hours"),  # 198 core-hours
)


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
    """A data CSV's rows; lines starting with '#' (its source and notes) are skipped."""
    text = (resources.files("escli.reporting") / "data" / name).read_text(encoding="utf-8")
    lines = [line for line in text.splitlines(keepends=True) if not line.startswith("#")]
    return list(csv.DictReader(io.StringIO("".join(lines))))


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


# Section 4.1: "For the hopping and swimming tasks, we discretized the actions for ES into 10
# bins for each action component"; every other Table 1 task maps to continuous actions
BINNED = frozenset({"Hopper-v5", "Swimmer-v5"})


def paper_action(env_id: str) -> str | None:
    """The paper's ES action head for a Table 1 environment (`policy.action`: "bins" or
    "continuous"); None outside Table 1."""
    if not levels_for(env_id):
        return None
    return "bins" if env_id in BINNED else "continuous"


def levels_for(env_id: str) -> list[TrpoLevel]:
    """Table 3's four levels for a gymnasium id (empty if the paper has none)."""
    return sorted((lv for lv in table3() if lv.gym_id == env_id), key=lambda lv: lv.progress_pct)


def atari_for(env_id: str) -> AtariScores | None:
    return next((row for row in table2() if row.ale_id == env_id), None)


def atari_slug(ale_id: str) -> str:
    """ALE/BankHeist-v5 → bank_heist: the game's name in jobs/atari/ and in the random and
    human scores."""
    name = ale_id.removeprefix("ALE/").rsplit("-v", 1)[0]
    return re.sub(r"(?<!^)(?=[A-Z])", "_", name).lower()


@cache
def random_human() -> dict[str, tuple[float, float]]:
    """game slug → (random score, human score): data/atari_random_human.csv, DeepMind's dqn_zoo
    table (`dqn_zoo/atari_data.py`; 1-30 no-ops, 108,000 frames, a professional tester)."""
    return {r["game"]: (float(r["random"]), float(r["human"]))
            for r in _rows("atari_random_human.csv")}


def human_normalised(ale_id: str, score: float | None) -> float | None:
    """(score − random) / (human − random), the way Atari results are read today; None
    without a score or without the game's random and human scores."""
    ref = random_human().get(atari_slug(ale_id))
    if score is None or ref is None:
        return None
    return (score - ref[0]) / (ref[1] - ref[0])
