"""docs/make_figure1.py, Figure 1 at this machine's scale: a tiny real queue of Humanoid runs
with 1 and 2 workers stops at the same iteration with the same θ, and is written up."""

from __future__ import annotations

import json

import pytest

from escli.numerics import cpu_model

TINY = {"es.population": "4", "eval.every": "2", "eval.initial": "false",
        "eval.episodes": "1"}


@pytest.fixture
def mf(monkeypatch):
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "docs"))
    import make_figure1

    return make_figure1


@pytest.mark.slow
def test_a_tiny_queue_stops_both_worker_counts_at_the_same_theta(mf, tmp_path):
    level = -1e9  # every evaluation reaches it: each run stops at its first, iteration 2
    mf.run_all(tmp_path, (0,), level, TINY)
    (row,) = mf.measured(tmp_path, (0,), level)
    assert row["seed"] == 0 and row["iteration"] == 2 and row["h1"] > 0 and row["h2"] > 0
    assert row["speed_up"] == pytest.approx(row["h1"] / row["h2"])
    lines = mf.section([row], level, (0,), tmp_path)
    assert lines[0] == "# Figure 1 at this machine's scale"
    assert row["cpu"] == cpu_model() and any(line.startswith(f"| 0 | {cpu_model()} | 2 |")
                                             for line in lines)
    assert any("--workers 1" in line for line in lines) and any("--workers 2" in line
                                                                 for line in lines)
    mf.plot([row], level, tmp_path / "figure1.png")
    assert (tmp_path / "figure1.png").stat().st_size > 10_000

    # the 1-worker run's history as if it had been made on another CPU model: no speed-up
    history = mf.run_dir(1, 0, tmp_path) / "history.jsonl"
    history.write_text(history.read_text().replace(json.dumps(cpu_model()), '"Other CPU"'))
    (row,) = mf.measured(tmp_path, (0,), level)
    assert row["cpu"] is None and "Other CPU" in row["made_on"][1]
    text = "\n".join(mf.section([row], level, (0,), tmp_path))
    assert "Seed 0: not compared" in text and "| median |" not in text


def test_runs_that_differ_in_theta_are_refused(mf, tmp_path):
    """Seed 0's two runs with different populations reach the level with different θ."""
    level = -1e9
    for w, pop in ((1, "4"), (2, "6")):
        mf.advance(mf.JOB, 0, tmp_path / f"w{w}", mf.sets(level, {**TINY, "es.population": pop}),
                   mf.BASE.budget.timesteps, w)
    with pytest.raises(SystemExit, match="differ in θ"):
        mf.measured(tmp_path, (0,), level)
