"""experiments/hopper.py, the plateau queues of issue 41 (Hopper's, and experiments/walker2d.py's):
their variants are valid job specs (a continuous Hopper head included), they run seed by seed,
their sections follow the Humanoid one at the end of docs/ablations.md, and a tiny real queue
trains, evaluates and is written up."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import pytest
from test_humanoid_queue import check_scored

from escli import rundir
from escli.policies.heads import make_head
from escli.reporting import paper
from escli.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
JOB = ROOT / "jobs" / "beyond" / "hopper.toml"


@pytest.fixture
def mh():
    from experiments import hopper

    return hopper


@pytest.fixture
def walker(mh):
    from experiments.walker2d import WALKER2D

    return WALKER2D


def test_every_variant_is_a_valid_spec(mh):
    space, q = gym.make("Hopper-v5").action_space, mh.HOPPER
    for sets in q.variants.values():
        spec = load_spec(JOB, [f"{k}={v}" for k, v in mh.overrides(sets).items()])
        assert spec.checkpoint.keep == 1 and spec.es.reward_shift == 1
        # binned but where a variant says otherwise, whatever head the shipped job has
        assert (spec.policy.action, spec.policy.bins) == (sets.get("policy.action", "bins"), 10)
        make_head(space, spec.policy)  # raises on an action head Hopper cannot take
    assert q.budget == 12_500_000  # each run's `--timesteps`, whatever the shipped job's budget
    head = make_head(space, load_spec(JOB, ["policy.action=continuous"]).policy)
    assert head.kind == "continuous" and head.out_dim == space.shape[0]
    assert load_spec(JOB, ["es.top_directions=20"]).es.top_directions == 20
    assert {lv.progress_pct: lv.trpo_score for lv in paper.levels_for("Hopper-v5")} == q.trpo
    assert round(q.trpo[100]) == 3403  # TRPO's final Hopper score, from table3.csv
    assert mh.run_dir("base", 100) == ROOT / "results/ablations/hopper/base/hopper-beyond/seed-100"


def test_walker2ds_queue_is_its_shipped_job_to_12_5_and_25_million(mh, walker):
    """Walker2d's queue runs jobs/beyond/walker2d.toml as it is (no head written out), and its
    base-long is base continued to Hopper's longer budget."""
    shipped = load_spec(ROOT / "jobs" / "beyond" / "walker2d.toml")
    assert walker.base == shipped and mh.overrides({}, walker) == {"checkpoint.keep": "1"}
    assert (walker.variants, walker.longer) == ({"base": {}}, {"base": 25_000_000})
    assert (walker.seeds, walker.budget, walker.env) == ((100, 101, 102), 12_500_000, "Walker2d")
    assert round(walker.trpo[100]) == 3830  # TRPO's final Walker2d score, from table3.csv
    assert mh.runs(walker) == [("base", "base", 12_500_000), ("base-long", "base", 25_000_000)]
    assert mh.run_dir("base-long", 101, walker) == (
        ROOT / "results/ablations/walker2d/base-long/walker2d-beyond/seed-101")
    lines = mh.section(walker)
    assert lines[1] == "## Walker2d-v5: a longer budget"
    assert "es train jobs/beyond/walker2d.toml --seed 102 --timesteps 12500000 --out " \
           "results/ablations/walker2d/base --workers 2 --quiet --set checkpoint.keep=1" in lines
    assert any(line.startswith("- Every run: `jobs/beyond/walker2d.toml` (Walker2d-v5,")
               for line in lines)


def test_the_queue_runs_seed_by_seed(mh, monkeypatch):
    """Through experiments.pages.run_variant, the queue's one step (shared with the Humanoid
    queue): its run loop, evaluation and fork, recorded here instead of run."""
    from experiments import pages

    calls = []
    monkeypatch.setattr(pages, "advance", lambda *a: calls.append(a)
                        or rundir.run_dir_for("hopper-beyond", a[1], a[2]))
    monkeypatch.setattr(pages, "evaluate_final", lambda run, budget: calls.append(("eval", budget)))
    monkeypatch.setattr(pages, "finished", lambda run, budget: True)
    monkeypatch.setattr(pages, "fork", lambda run, copy: calls.append(("fork", run.parts[-3],
                                                                       copy.parts[-3])))
    mh.run_all()
    q = mh.HOPPER
    trains = [c for c in calls if c[0] == "beyond/hopper"]
    # seed by seed: each variant, and right after a LONGER one its -long continuation
    assert [(c[1], c[2].name) for c in trains] == [
        (s, label) for s in q.seeds for v in q.variants
        for label in [v, *([f"{v}-long"] if v in q.longer else [])]]
    assert q.longer == {"continuous": 25_000_000}
    assert [c[4] for c in trains] == [q.longer.get(c[2].name.removesuffix("-long"), 0)
                                      if c[2].name.endswith("-long") else q.budget
                                      for c in trains]
    assert all(c[5] == 2 for c in trains)
    assert all(c[3] == {"policy.action": "bins", "policy.bins": "10",
                        **q.variants[c[2].name.removesuffix("-long")], "checkpoint.keep": "1"}
               for c in trains)
    assert calls.count(("fork", "continuous", "continuous-long")) == len(q.seeds)
    evals = [c for c in calls if c[0] == "eval"]
    assert evals == [("eval", c[4]) for c in trains]  # each run scored after it


@pytest.mark.slow
def test_a_tiny_queue_trains_evaluates_and_is_written(mh, tmp_path):
    small = {"es.population": "4", "eval.every": "2"}
    queue = {v: {**mh.HOPPER.variants[v], **small} for v in ("base", "continuous")}
    seeds = (100, 101)
    tiny = replace(mh.HOPPER, out=tmp_path, budget=2000, variants=queue, seeds=seeds,
                   longer={"continuous": 4000})
    mh.run_all(tiny)
    q = replace(tiny, levels={25: 1, 50: 1, 75: 1, 100: 10**6})  # all reach 1, none 10**6
    for variant in queue:
        for seed in seeds:
            path = mh.run_dir(variant, seed, q)
            assert load_spec(rundir.job_file(path)).policy.action == (
                "continuous" if variant == "continuous" else "bins")
            check_scored(lambda path, budget: mh.measures(path, budget, q), path, 2000)
    for seed in seeds:  # continuous-long: the finished 2,000-timestep run, resumed to 4,000
        long_progress = check_scored(lambda path, budget: mh.measures(path, budget, q),
                                     mh.run_dir("continuous-long", seed, q), 4000)
        assert len(long_progress) > len(rundir.progress_file(
            mh.run_dir("continuous", seed, q)).read_text().splitlines()) - 1
    lines = mh.section(q)
    assert _row(lines, "continuous-long", "; to 0.004 M timesteps | 2 of 2 |")
    assert any(line.startswith("es resume ") and "continuous-long" in line for line in lines)
    assert lines[1] == "## Hopper-v5: what lifts the plateau"
    assert any("--seed 101" in line and "--set policy.action=continuous" in line for line in lines)
    assert _row(lines, "base", "| 2 of 2 | 0 of 2 | 0 of 2 |")  # summary: finished, past, past
    assert lines[-1] == "Outcome so far: no run kind has every seed's final θ past 1,000,000."
    lines = mh.section(replace(q, levels={25: 1, 50: 1, 75: 1, 100: 1}, budget=10**6,  # all past
                               variants={**queue, "top-20": mh.HOPPER.variants["top-20"]},
                               seeds=(*seeds, 102)))
    assert _row(lines, "base*", "| 0 of 3 | 2 of 3* | 2 of 3* |")  # unfinished: marked
    assert sum(line.startswith("| continuous* | ") for line in lines) == 3  # summary, 2 seeds
    assert _row(lines, "continuous", "| 102 | not started |")
    assert _row(lines, "top-20", "| 0 of 3 | 0 of 3 | 0 of 3 | — / — / — |")  # not started


def test_the_outcome_names_the_kinds_with_every_seed_past_and_the_one_shipped(mh):
    """Hand-made figures: continuous-long with both seeds past 3,403 is the shipped job
    (jobs/beyond/hopper.toml: continuous actions, 25 M); base with one seed short is not won."""
    def seeds(*finals):
        return {100 + i: {"status": "finished", "evaluate": f} for i, f in enumerate(finals)}

    kinds = [("base", "base", 12_500_000), ("continuous-long", "continuous", 25_000_000)]
    table = {"base": seeds(3500.0, 3100.0), "continuous-long": seeds(3681.0, 3564.0)}
    assert mh._outcome(table, kinds) == [
        "Outcome so far: every seed's final θ past 3,403 for continuous-long (2 of 2). "
        "`jobs/beyond/hopper.toml`, the second Table 1's Hopper job, ships continuous-long's "
        "setting (`policy.action = continuous`, 25,000,000 timesteps)."]
    table["base"] = seeds(3500.0, 3450.0)  # base now won too, but it is not the shipped job
    assert mh._outcome(table, kinds)[0].startswith(
        "Outcome so far: every seed's final θ past 3,403 for base (2 of 2), continuous-long")
    table["continuous-long"][101]["status"] = "at 20,000,000 timesteps"  # unfinished: not won
    assert mh._outcome(table, kinds) == [
        "Outcome so far: every seed's final θ past 3,403 for base (2 of 2)."]


def _row(lines: list[str], label: str, cells: str) -> bool:
    return any(line.startswith(f"| {label} | ") and cells in line for line in lines)
