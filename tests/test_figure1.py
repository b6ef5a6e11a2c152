"""experiments/figure1.py, Figure 1 at this machine's scale: a tiny real queue of Humanoid runs
with 1 and 2 workers stops at the same iteration with the same θ, and is written up."""

from __future__ import annotations

import json

import pytest

from escli.numerics import cpu_model

TINY = {"es.population": "4", "eval.every": "2", "eval.initial": "false",
        "eval.episodes": "1"}


@pytest.fixture
def mf():
    from experiments import figure1

    return figure1


@pytest.mark.slow
def test_a_tiny_queue_stops_both_worker_counts_at_the_same_theta(mf, tmp_path):
    level = -1e9  # every evaluation reaches it: each run stops at its first, iteration 2
    mf.run_all(tmp_path, (0,), level, TINY)
    (row,) = mf.measured(tmp_path, (0,), level)
    assert row["seed"] == 0 and row["iteration"] == 2 and row["h1"] > 0 and row["h2"] > 0
    assert row["speed_up"] == pytest.approx(row["h1"] / row["h2"])
    # the check: each run copied at update 2 and continued 10 more, the same θ in both
    checks = [mf.check_dir(w, 0, tmp_path) for w in (1, 2)]
    assert [int(mf.rows(c)[-1]["iteration"]) for c in checks] == [12, 12]
    assert mf.same_theta(*checks) and row["check"] > 0
    assert row["check"] == pytest.approx(mf.check_hours(0, 1, tmp_path)
                                         / mf.check_hours(0, 2, tmp_path))
    assert int(mf.rows(mf.run_dir(1, 0, tmp_path))[-1]["iteration"]) == 2  # the original stays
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


def test_the_cluster_example_is_the_cost_model_and_the_measured_speed_up(mf):
    """docs/cluster.md's worked example: the job's size and the model at 5,000 pairs on 1,440
    workers, computed here by hand from the model's parts; the measured sentence only for a
    seed compared on one CPU model."""
    from benchmarks.cluster_costs import recorded_cost

    model = recorded_cost(5_000, mf.dim())
    parts = model.parts(1_440)
    assert parts["pairs"] == 5_000 and parts["batch"] >= 1
    (line,) = mf.cluster_example([])
    assert line.startswith(f"`jobs/beyond/humanoid.toml` is the measured Humanoid job "
                           f"(humanoid-beyond: a linear policy of {mf.dim():,} parameters, "
                           f"{mf.BASE.es.population} pairs")
    assert f"about {parts['rollouts']:.1f} s of rollouts per iteration" in line
    assert "Measured on this machine" not in line
    rows = [{"seed": 0, "cpu": "Some CPU", "h1": 0.3, "h2": 0.2, "speed_up": 1.5, "check": 1.8},
            {"seed": 1, "cpu": "Some CPU", "h1": 0.35, "h2": 0.2, "speed_up": 1.75, "check": None},
            {"seed": 2, "cpu": "Some CPU", "h1": 0.38, "h2": 0.2, "speed_up": 1.9, "check": 2.0},
            {"seed": 3, "cpu": None}]  # made on two CPU models: not in the median
    (line,) = mf.cluster_example(rows, 600)
    assert ("2 workers against 1 reach a return of 600 1.75 times as fast (1.90 over 10 more "
            "updates in the other order, the check for this shared machine's drift), the "
            "median over seeds 0, 1, 2 (Some CPU)") in line
    assert f"where the model says {model.speed_up(2):.2f}" in line


def test_medians_are_over_the_compared_seeds_only(mf):
    """One median per column, over the seeds made on one CPU model; the check's median over
    the seeds that have one; nothing where no seed compares (hand-computed)."""
    rows = [{"seed": 0, "cpu": "A", "h1": 0.30, "h2": 0.10, "speed_up": 3.0, "check": 1.8},
            {"seed": 1, "cpu": "A", "h1": 0.20, "h2": 0.10, "speed_up": 2.0, "check": None},
            {"seed": 2, "cpu": "A", "h1": 0.40, "h2": 0.25, "speed_up": 1.6, "check": 2.2},
            {"seed": 3, "cpu": None, "h1": 9.0, "h2": 9.0, "speed_up": 9.0, "check": 9.0}]
    assert mf.medians(rows) == {"h1": 0.30, "h2": 0.10, "speed_up": 2.0, "check": 2.0}
    assert mf.medians(rows[1:2]) == {"h1": 0.20, "h2": 0.10, "speed_up": 2.0, "check": None}
    assert mf.medians(rows[3:]) is None and mf.medians([]) is None
