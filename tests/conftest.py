"""Shared fixtures and helpers: small real jobs (`small_spec`, `tiny_job_text`, `TINY_PONG`), a
reporter that records rows, `latest_theta` of a run, run directories in tmp."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# isort: off
import escli  # noqa: F401  first: `import escli` pins the portable kernels before numpy loads
import numpy as np
import pytest
# isort: on

from escli.spec import JobSpec, validate

SMALL_NOISE = 2**20  # 4 MiB: plenty for a 64-64 MLP on MuJoCo, quick to build


class RecordingReporter:
    """Collects what the train loop reports, prints nothing."""

    def __init__(self):
        self.rows, self.warnings, self.info, self.summary = [], [], None, None

    def start(self, info):
        self.info = info

    def iteration(self, row, counters):
        self.rows.append(row)

    def warn(self, message):
        self.warnings.append(message)

    def finish(self, summary):
        self.summary = summary


def small_spec(**tables) -> JobSpec:
    """A quick Hopper job; `tables` override whole keys per table, e.g. es={"population": 4}."""
    raw = {
        "name": "tiny",
        "env": {"id": "Hopper-v5"},
        "policy": {"action": "bins", "bins": 10},
        "es": {"population": 6, "noise_table_size": SMALL_NOISE, "obs_norm_prob": 0.5},
        "budget": {"timesteps": 0, "iterations": 4},
        "workers": {"count": 1, "backend": "local"},
        "eval": {"every": 2, "episodes": 2},
        "checkpoint": {"every": 2, "keep": 2},
    }
    for table, values in tables.items():
        if isinstance(values, dict):
            raw.setdefault(table, {}).update(values)
        else:
            raw[table] = values
    return validate(raw, "test spec")


@pytest.fixture
def reporter():
    return RecordingReporter()


@pytest.fixture(autouse=True, scope="session")
def _noise_cache(tmp_path_factory):
    """Noise tables cached once for the session, never in the user's ~/.cache."""
    os.environ["ESCLI_CACHE_DIR"] = str(tmp_path_factory.mktemp("escli-cache"))
    yield


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Run every test in its own directory, so MUJOCO_LOG.TXT and results/ never land in the repo."""
    monkeypatch.chdir(tmp_path)
    yield


REPO = Path(__file__).resolve().parents[1]
ES = [sys.executable, "-m", "escli.cli"]  # `es` through a real subprocess


def tiny_job_text(budget: str = "timesteps = 300", workers: int = 1, extra: str = "") -> str:
    """A job file for a seconds-long InvertedPendulum run through the CLI."""
    return (f'name = "tiny"\n[env]\nid = "InvertedPendulum-v5"\n[es]\npopulation = 4\n'
            f'noise_table_size = 1048576\n[budget]\n{budget}\n[workers]\ncount = {workers}\n'
            f"{extra}")


# `es train jobs/pong.toml` shrunk to seconds: 2 pairs, 100-step episodes, 2 updates, one
# evaluation episode, a 16-frame VBN batch, a small noise table, 2 workers
TINY_PONG = ["--set", "es.population=2", "--set", "es.episode_cap=100",
             "--set", "budget.iterations=2", "--set", "eval.every=2", "--set", "eval.episodes=1",
             "--set", "policy.vbn_batch=16", "--set", "policy.vbn_ref_prob=0.5",
             "--set", "es.noise_table_size=1000000", "--workers", "2"]


def latest_theta(run_dir) -> np.ndarray:
    """θ of a run directory's newest valid checkpoint."""
    from escli.checkpoint import CheckpointStore

    return CheckpointStore(Path(run_dir) / "checkpoints", keep=1).latest().state.theta_d

