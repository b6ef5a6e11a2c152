"""The shipped runs (results/) evaluate to the numbers their evaluation.json records.

`es evaluate` is a pure function of the checkpoint, the episode count and the seed, so on the
versions a run was made with, anyone re-running it gets the same returns bit for bit. The
quick environments are checked here (a few seconds); every shipped run is checked the same way
by `python -m experiments.table1 verify`.
"""

import json
from pathlib import Path

import pytest

from escli.checkpoint import THETA_PACKAGES, software
from escli.evaluation import evaluate, find_checkpoint

RESULTS = Path(__file__).resolve().parents[1] / "results"
QUICK = sorted((RESULTS / "inverted_pendulum").glob("seed-*/evaluation.json"))


@pytest.mark.parametrize("record", QUICK, ids=[p.parent.name for p in QUICK])
def test_a_shipped_run_evaluates_to_its_recorded_returns(record):
    saved = json.loads(record.read_text())
    run = record.parent
    made_with = find_checkpoint(run).software
    here = software()
    if any(made_with.get(k) != here[k] for k in ("python", *THETA_PACKAGES)):
        pytest.skip(f"{run.name} was made with {made_with}; this is {here}")
    result = evaluate(run / saved["checkpoint"], saved["episodes"], saved["seed"])
    assert result.returns == saved["returns"] and result.lengths == saved["lengths"]
    assert result.iteration == saved["iteration"]
