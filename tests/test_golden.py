"""Golden runs: θ and progress.csv of three tiny jobs, bit for bit, as recorded, on every CPU.

Refactors must not change θ: a run started before a refactor has to resume exactly after it.
`tests/golden.json` holds the SHA-256 of the final θ and of progress.csv without its
wall-clock columns, for a tiny Hopper (local backend, 2 workers), CartPole (serial) and Pong
(A3C with VBN, serial) job, and the versions they were recorded with. θ legitimately depends
on numpy, gymnasium, mujoco and ale-py, so on other versions the test is skipped, saying so.

The jobs run in portable numerics (escli/numerics.py), so there is one recording, and every
x86-64 CPU with AVX2 must match it: `recorded_on` names the CPU it was made on, `matched_on`
the other CPUs that have since reproduced it. Where this process cannot give portable numerics
(another architecture, a preset OPENBLAS_CORETYPE), the test is skipped, saying why.

Re-record (only for a change that is meant to change θ, said so in its commit):
    python tests/test_golden.py --record
Add this CPU to `matched_on` after the test passed on it:
    python tests/test_golden.py --matched
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

import escli  # noqa: F401  before numpy: the portable pins
from escli import numerics
from escli.numerics import cpu_model

HERE = Path(__file__).resolve().parent
GOLDEN = HERE / "golden.json"

# Every key that shapes θ is written out, so a change of a default does not move these runs.
ES_KEYS = {"sigma": 0.02, "learning_rate": 0.01, "optimizer": "adam", "l2_coeff": 0.005,
           "fitness_shaping": "centered_ranks", "noise_seed": 123, "noise_table_size": 2**20,
           "pair_seeds": "independent", "obs_norm_min": 0}
EVAL_KEYS = {"every": 2, "episodes": 2, "initial": True, "early": 1}
JOBS = {
    "hopper": {
        "name": "golden-hopper", "seed": 3, "env": {"id": "Hopper-v5"},
        "policy": {"kind": "mlp", "hidden": [16, 16], "activation": "tanh", "action": "bins",
                   "bins": 5},
        "es": {**ES_KEYS, "population": 6, "obs_norm_prob": 0.3, "episode_cap": "grow",
               "cap_initial": 40, "cap_threshold": 0.5, "cap_ratio": 2.0},
        "budget": {"iterations": 4}, "workers": {"backend": "local", "count": 2},
        "eval": EVAL_KEYS, "checkpoint": {"every": 2, "keep": 1},
    },
    "cartpole": {
        "name": "golden-cartpole", "seed": 1, "env": {"id": "CartPole-v1"},
        "policy": {"kind": "mlp", "hidden": [8], "activation": "relu", "action": "categorical"},
        "es": {**ES_KEYS, "population": 5, "obs_norm_prob": 0.5, "episode_cap": "adaptive",
               "pair_seeds": "shared"},
        "budget": {"iterations": 4}, "workers": {"backend": "serial"},
        "eval": EVAL_KEYS, "checkpoint": {"every": 2, "keep": 1},
    },
    "pong": {
        "name": "golden-pong", "seed": 0,
        "env": {"id": "ALE/Pong-v5", "frame_skip": 4, "noop_max": 30},
        "policy": {"kind": "cnn", "network": "a3c", "vbn": True, "vbn_batch": 8,
                   "vbn_ref_prob": 0.5, "action": "categorical"},
        "es": {**ES_KEYS, "population": 2, "sigma": 0.005, "obs_norm_prob": 0.0,
               "episode_cap": 60},
        "budget": {"iterations": 2}, "workers": {"backend": "serial"},
        "eval": {**EVAL_KEYS, "episodes": 1, "early": 0}, "checkpoint": {"every": 2, "keep": 1},
    },
}


def fingerprint(job: dict, out: Path) -> dict[str, str]:
    """Train `job` into `out`; SHA-256 of the final θ and of progress.csv minus time columns."""
    import csv

    from conftest import latest_theta

    from escli.runlog import TIME_COLUMNS
    from escli.spec import validate
    from escli.training import run_dir_for, start_run

    class Quiet:
        def start(self, info): ...
        def iteration(self, row, counters): ...
        def warn(self, message): ...
        def finish(self, summary): ...

    spec = validate(job, "golden job")
    start_run(spec, out, Quiet())
    run_dir = run_dir_for(spec, out)
    theta_d = latest_theta(run_dir)
    with open(run_dir / "progress.csv", newline="", encoding="utf-8") as f:
        rows = [{k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in csv.DictReader(f)]
    return {"theta_sha256": hashlib.sha256(theta_d.tobytes()).hexdigest(),
            "progress_sha256": hashlib.sha256(json.dumps(rows).encode()).hexdigest(),
            "iterations": str(len(rows))}


def _versions() -> dict:
    from escli.checkpoint import THETA_PACKAGES, software

    return {k: software()[k] for k in ("python", *THETA_PACKAGES)}


@pytest.mark.parametrize("name", list(JOBS))
def test_theta_and_progress_are_bit_identical_to_the_recording(name, tmp_path):
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    if golden["versions"] != _versions():
        pytest.skip(f"golden runs recorded with {golden['versions']}, this is {_versions()}")
    if numerics.problems():
        pytest.skip("portable numerics cannot be had here: " + "; ".join(numerics.problems()))
    assert fingerprint(JOBS[name], tmp_path) == golden["runs"][name], (
        f"θ differs from the portable recording made on {golden['recorded_on']} "
        f"(matched on {golden['matched_on'] or 'no other CPU yet'}); this CPU: "
        f"{numerics.kernels(numerics.host())}")


def _record() -> None:
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        os.environ.setdefault("ESCLI_CACHE_DIR", str(Path(tmp) / "cache"))
        os.chdir(tmp)
        runs = {name: fingerprint(job, Path(tmp) / name) for name, job in JOBS.items()}
    golden = {"versions": _versions(), "numerics": "portable", "recorded_on": cpu_model(),
              "matched_on": [], "runs": runs}
    GOLDEN.write_text(json.dumps(golden, indent=2) + "\n", encoding="utf-8")
    print(GOLDEN.read_text(encoding="utf-8"))


if __name__ == "__main__" and sys.argv[1:2] == ["--record"]:
    _record()
elif __name__ == "__main__" and sys.argv[1:2] == ["--matched"]:
    golden = json.loads(GOLDEN.read_text(encoding="utf-8"))
    if cpu_model() not in [golden["recorded_on"], *golden["matched_on"]]:
        golden["matched_on"].append(cpu_model())
    GOLDEN.write_text(json.dumps(golden, indent=2) + "\n", encoding="utf-8")
