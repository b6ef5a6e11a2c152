"""experiments/humanoid.py, the Humanoid measurement queue: its variants are valid job specs, its
section ends docs/ablations.md, and a tiny real queue trains, evaluates and is written up."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from escli import rundir
from escli.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def mh():
    from experiments import humanoid

    return humanoid


def test_every_variant_is_a_valid_spec(mh):
    for sets in mh.VARIANTS.values():
        spec = load_spec(ROOT / "jobs" / "humanoid.toml",
                         [f"{k}={v}" for k, v in {**sets, **mh.KEEP}.items()])
        assert spec.checkpoint.keep == 1
    assert load_spec(ROOT / "jobs" / "humanoid.toml", ["policy.hidden=[]"]).policy.hidden == []


@pytest.mark.parametrize("module", ["humanoid", "hopper", "walker2d"])
def test_write_prints_the_section_and_ablations_appends_each(module, monkeypatch):
    """Each queue's `write` (`python -m experiments.<module> write`) prints its section and
    leaves docs/ablations.md as it is; the page that experiments.ablations writes holds the
    hand-written reading after its tables, and ends with the Humanoid section, the Humanoid
    judging section, then the Hopper one, then Walker2d's."""
    from experiments import ablations, hopper, humanoid, humanoid_judging, walker2d

    page = (ROOT / "docs" / "ablations.md").read_bytes()
    out = subprocess.run([sys.executable, "-m", f"experiments.{module}", "write"], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    section = {"humanoid": humanoid.section, "hopper": hopper.section,
               "walker2d": lambda: hopper.section(walker2d.WALKER2D)}[module]
    assert out == "\n".join(section()) + "\n"
    assert (ROOT / "docs" / "ablations.md").read_bytes() == page  # printed, not written
    pages, plots = [], []
    monkeypatch.setattr(ablations, "write_page", lambda *a: pages.append(a))
    monkeypatch.setattr(ablations, "humanoid_plot", lambda: plots.append(1))
    ablations.write()
    assert plots == [1]  # the page comes with its Humanoid figure
    tail = [*humanoid.section(), *humanoid_judging.section(), *hopper.section(),
            *hopper.section(walker2d.WALKER2D)]
    assert pages[0][0] == "ablations" and pages[0][2][-len(tail):] == tail
    assert pages[0][1][-1] == ablations.CONCLUSIONS  # the reading, after the tables
    assert ablations.CONCLUSIONS.startswith("## Decision rule")


def check_scored(measures, path: Path, budget: int) -> list[dict[str, str]]:
    """A finished queue run: scored once by `es evaluate` (10 episodes, its last iteration),
    and `measures` with levels 1 (reached at the first evaluation) and 10**6 (never). Returns
    its progress rows."""
    record = json.loads(rundir.evaluation_file(path).read_text(encoding="utf-8"))
    with open(rundir.progress_file(path), newline="", encoding="utf-8") as f:
        progress = list(csv.DictReader(f))
    assert record["episodes"] == 10 and record["iteration"] == int(progress[-1]["iteration"])
    first = next(r for r in progress if r["eval_return_mean"])
    m = measures(path, budget)
    assert m["status"] == "finished" and m["evaluate"] == record["return_mean"]
    assert m[1] == (int(first["timesteps"]), float(first["time_s"]) / 60)
    assert m[10**6] is None
    return progress


@pytest.mark.slow
def test_a_tiny_queue_trains_evaluates_and_is_written(mh, tmp_path, monkeypatch):
    small = {"es.population": "4", "eval.every": "2", "eval.episodes": "5"}  # a tiny budget
    queue = {v: {**mh.VARIANTS[v], **small} for v in ("mlp-240", "linear-240")}
    longer = {"linear-240": 4000}
    mh.run_all(tmp_path, 2000, queue, longer)
    monkeypatch.setattr(mh, "LEVELS", (1, 10**6))  # every evaluation reaches 1, none 10**6
    for variant in queue:
        path = mh.run_dir(variant, tmp_path)
        progress = check_scored(mh.measures, path, 2000)
        assert mh.measures(path, 10**6)["status"] == f"at {int(progress[-1]['timesteps']):,} timesteps"
    # linear-240-long: the finished 2,000-timestep run, copied and resumed to 4,000
    long_progress = check_scored(mh.measures, mh.run_dir("linear-240-long", tmp_path), 4000)
    assert long_progress[:len(progress)] == progress and len(long_progress) > len(progress)
    # the figure's curves: linear-240's from its -long run, which holds the 5 M rows and more
    drawn = mh.curves(tmp_path, {**queue, "mlp-1000": mh.VARIANTS["mlp-1000"]})
    assert list(drawn) == ["mlp-240", "linear-240"]  # mlp-1000 not started: no curve
    assert drawn["linear-240"] == [(int(r["timesteps"]), float(r["eval_return_mean"]))
                                   for r in long_progress if r["eval_return_mean"]]
    assert mh.plot(tmp_path, tmp_path / "curves.png", queue).read_bytes()[:4] == b"\x89PNG"
    lines = mh.section(tmp_path, 10**6, {**queue, "mlp-1000": mh.VARIANTS["mlp-1000"]}, longer)
    assert any(line.startswith("| linear-240-long |") and "to 0.004 M" in line
               for line in lines)
    assert any(line.startswith("linear-240-long: finished; best evaluation ")
               and "first reached 1 at 0.0 M timesteps" in line for line in lines)
    ranked = mh.section(tmp_path, 2000, queue, longer)
    assert any(line.startswith("At 0.002 M timesteps, the finished runs by their final θ's "
                               "10-episode evaluation: ") for line in ranked)
    assert lines[1] == "## Humanoid-v5: choosing the job"
    # every run here was stepped directly (Humanoid's direct step), mlp-1000 not at all
    assert any(line.startswith("Stepping: ") and line.endswith(
        "Stepped directly (in part or whole): mlp-240, linear-240, linear-240-long.")
        for line in lines)
    assert any("--set 'policy.hidden=[]'" in line for line in lines)
    assert sum(line.startswith("| mlp-240* |") for line in lines) == 2  # unfinished: marked
    assert any(line.startswith("| mlp-1000 |") and "not started" in line for line in lines)


def _run_with_evaluations(root: Path, eval_return: float | None, rows) -> Path:
    """A run directory as `es` writes one (job.toml, progress.csv) whose job has
    `budget.eval_return`, and (timesteps, evaluation or None) rows."""
    from escli.runlog import ProgressLog
    from escli.spec import to_toml, validate

    budget = {"timesteps": 1000, **({} if eval_return is None else {"eval_return": eval_return})}
    run = root / "seed-0"
    run.mkdir(parents=True)
    spec = validate({"name": "h", "env": {"id": "Hopper-v5"}, "budget": budget}, "test")
    (run / "job.toml").write_text(to_toml(spec))
    log = ProgressLog(run / "progress.csv")
    log.create()
    for i, (t, r) in enumerate(rows):
        log.append({"iteration": i, "timesteps": t, "time_s": float(i),
                    **({} if r is None else {"eval_return_mean": r})})
    return run


def test_a_docs_run_stopped_by_its_eval_return_is_finished(tmp_path):
    """`pages.finished` (which `evaluate_final` asks): the timesteps budget, or an
    evaluation at or above the job's `budget.eval_return`; 599.9 is not 600."""
    from experiments.pages import finished

    assert finished(_run_with_evaluations(tmp_path / "a", 600, [(0, 100), (400, 600)]), 1000)
    assert not finished(_run_with_evaluations(tmp_path / "b", 600, [(0, 100), (400, 599.9)]), 1000)
    assert not finished(_run_with_evaluations(tmp_path / "c", None, [(0, 100), (400, 9e9)]), 1000)
    assert finished(_run_with_evaluations(tmp_path / "d", None, [(0, None), (1000, None)]), 1000)
    assert not finished(_run_with_evaluations(tmp_path / "e", None, [(0, None), (999, None)]), 1000)
