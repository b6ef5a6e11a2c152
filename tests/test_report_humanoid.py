"""`es report`'s Humanoid time to a score (issue 40), on hand-written runs with hand-computed
answers: each run's first evaluation at or above 1,000/3,000/5,000/6,000, its hours and
core-hours, the medians over seeds, "k of n", the paper's section 4.3 rows, and no Humanoid
page without a Humanoid run."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from escli import checkpoint, rundir
from escli import reporting as report
from escli.es import ESState
from escli.reporting import paper
from escli.runlog import ProgressLog
from escli.spec import to_toml, validate


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def humanoid_run(root: Path, name: str, seed: int, cores: int,
                 rows: list[tuple[int, float, float | None]], monkeypatch,
                 env_id: str = "Humanoid-v5") -> Path:
    """A run directory as `es` writes one: job.toml, progress.csv with the given (timesteps,
    time_s, eval return or None) rows after row 0 (θ₀: 0 timesteps, 0 s, evaluation 100), and a
    checkpoint made on a machine of `cores` cores."""
    spec = validate({"name": name, "seed": seed, "env": {"id": env_id},
                     "budget": {"timesteps": 5_000_000}}, "synthetic")
    run = root / name / f"seed-{seed}"
    run.mkdir(parents=True)
    (run / "job.toml").write_text(to_toml(spec))
    log = ProgressLog(run / "progress.csv")
    log.create()
    log.append({"iteration": 0, "timesteps": 0, "time_s": 0.0, "eval_return_mean": 100.0})
    for i, (t, s, r) in enumerate(rows, start=1):
        log.append({"iteration": i, "timesteps": t, "time_s": s,
                    **({} if r is None else {"eval_return_mean": r})})
    start = {"event": "start", "iteration": 0,  # as training writes it: mode and CPU
             "provenance": {"numerics": "portable", "master": {"cpu": "AMD EPYC"}}}
    (run / "history.jsonl").write_text(json.dumps(start) + "\n")
    machine = {"machine": {"cores": cores, "arch": "x86_64", "system": "Linux"}}
    monkeypatch.setattr(checkpoint, "software", lambda: machine)
    state = ESState.initial(np.zeros(4, dtype=np.float32), 4)
    checkpoint.CheckpointStore(rundir.checkpoint_dir(run), keep=1).save(
        state, {"timesteps": rows[-1][0]}, to_toml(spec))
    return run


@pytest.fixture
def two_seeds(tmp_path, monkeypatch):
    """Seed 0 on 2 cores reaches every level; seed 1 on 4 cores all but 6,000 (its best is
    5,200). Levels are reached at equality (seed 1's 1,000.0, seed 0's 6,000.0), and a row
    without an evaluation (seed 0's 3,000,000) is no crossing."""
    results = tmp_path / "results"
    s0 = humanoid_run(results, "humanoid", 0, 2, [
        (1_000_000, 1800.0, 900.0),
        (2_000_000, 3600.0, 3100.0),  # 1,000 and 3,000: 1.00 h, × 2 cores = 2.00 core-hours
        (3_000_000, 5400.0, None),
        (4_000_000, 7200.0, 6000.0),  # 5,000 and 6,000: 2.00 h, 4.00 core-hours
        (5_000_000, 9000.0, 5500.0)], monkeypatch)
    (s0 / "evaluation.json").write_text(json.dumps(
        {"return_mean": 6100.5, "episodes": 10, "training_timesteps": 5_000_000}))
    humanoid_run(results, "humanoid", 1, 4, [
        (1_000_000, 1440.0, 1000.0),  # 1,000: 0.40 h, × 4 cores = 1.60 core-hours
        (2_000_000, 2700.0, 2000.0),
        (3_000_000, 4680.0, 5200.0),  # 3,000 and 5,000: 1.30 h, 5.20 core-hours
        (3_500_000, 5400.0, None)], monkeypatch)
    return results


def test_each_runs_first_evaluation_at_each_level_its_hours_and_core_hours(two_seeds):
    out = report.build(two_seeds)
    rows = read_csv(two_seeds / "report" / "humanoid.csv")
    s0, s1, median, *paper_rows = rows
    assert [(r["job"], r["seed"], r["cores"]) for r in rows[:3]] == [
        ("humanoid", "0", "2"), ("humanoid", "1", "4"), ("humanoid", "median over seeds", "2/4")]

    def cells(row, level):
        return tuple(row[f"{level}: {what}"] for what in ("timesteps", "hours", "core-hours"))

    assert (s0["timesteps"], s0["wall-clock (h)"]) == ("5,000,000", "2.50")
    assert [cells(s0, lv) for lv in ("1,000", "3,000", "5,000", "6,000")] == [
        ("2,000,000", "1.00", "2.00"), ("2,000,000", "1.00", "2.00"),
        ("4,000,000", "2.00", "4.00"), ("4,000,000", "2.00", "4.00")]
    assert (s0["best training evaluation"], s0["final evaluation (es evaluate)"]) == (
        "6000.0", "6100.5 (10 episodes)")
    assert (s1["timesteps"], s1["wall-clock (h)"]) == ("3,500,000", "1.50")
    assert [cells(s1, lv) for lv in ("1,000", "3,000", "5,000", "6,000")] == [
        ("1,000,000", "0.40", "1.60"), ("3,000,000", "1.30", "5.20"),
        ("3,000,000", "1.30", "5.20"), ("not reached", "—", "—")]
    assert (s1["best training evaluation"], s1["final evaluation (es evaluate)"]) == (
        "5200.0", "—")
    # medians of two seeds: the means of the pairs above; 6,000: only seed 0 reached it
    assert [cells(median, lv) for lv in ("1,000", "3,000", "5,000", "6,000")] == [
        ("1,500,000", "0.70", "1.80"), ("2,500,000", "1.15", "3.60"),
        ("3,500,000", "1.65", "4.60"), ("1 of 2 seeds", "—", "—")]
    # the paper's section 4.3, at 6,000 only: 10 minutes on 1,440 cores, 11 hours on 18
    assert [(r["job"], r["cores"], *cells(r, "6,000"), r["5,000: hours"]) for r in paper_rows] == [
        ("the paper (section 4.3)", "1,440 (80 machines)", "—", "0.17 (10 minutes)", "240", "—"),
        ("the paper (section 4.3)", "18 (1 machine)", "—", "11.00 (about 11 hours)", "198", "—")]
    md = (two_seeds / "report" / "humanoid.md").read_text()
    assert md.startswith("## Humanoid: time to a score\n")
    assert ("Humanoid (humanoid): 1 of 2 seeds reached 6,000, so no median yet (it needs every "
            "seed); the paper took 198 core-hours on 18 cores (about 11 hours) and 240 on "
            "1,440 (10 minutes).") in md
    assert "'Solving 3D Humanoid with ES on one 18-core machine takes about 11 hours'" in md
    index = (two_seeds / "report" / "index.md").read_text()
    assert "[Humanoid](humanoid.md) ([CSV](humanoid.csv))" in index
    assert out.tables.humanoid.rows and {two_seeds / "report" / f"humanoid.{x}"
                                          for x in ("md", "csv")} <= set(out.files)


def test_the_time_to_a_score_figure_draws_each_seed_and_the_median(two_seeds):
    """The figure's points, from the fixture's hand-computed crossings: each seed's hours and
    core-hours at the levels it reached, the median where every seed did; written as PNG and
    SVG, linked from humanoid.md, the same bytes from the same runs."""
    from escli.reporting.figures import humanoid_points
    from escli.reporting.runs import find_runs, group_runs
    from escli.reporting.tables import humanoid

    (job,) = humanoid(group_runs(find_runs(two_seeds, [])))
    seeds, median = humanoid_points(job, "hours")
    assert seeds == [[(1_000.0, 1.0), (3_000.0, 1.0), (5_000.0, 2.0), (6_000.0, 2.0)],
                     [(1_000.0, 0.4), (3_000.0, 1.3), (5_000.0, 1.3)]]
    def flat(points):  # pytest.approx compares flat sequences only
        return [v for p in points for v in p]

    assert flat(median) == pytest.approx([1_000.0, 0.7, 3_000.0, 1.15, 5_000.0, 1.65])
    seeds, median = humanoid_points(job, "core_hours")
    assert flat(seeds[1]) == pytest.approx([1_000.0, 1.6, 3_000.0, 5.2, 5_000.0, 5.2])
    assert flat(median) == pytest.approx([1_000.0, 1.8, 3_000.0, 3.6, 5_000.0, 4.6])

    out = report.build(two_seeds)
    figures = two_seeds / "report" / "figures"
    png, svg = (figures / f"humanoid-time-to-score.{x}" for x in ("png", "svg"))
    assert {png, svg} <= set(out.files) and png.stat().st_size > 10_000
    assert "![time to a score](figures/humanoid-time-to-score.png)" in (
        two_seeds / "report" / "humanoid.md").read_text()
    first = png.read_bytes(), svg.read_bytes()
    report.build(two_seeds)
    assert (png.read_bytes(), svg.read_bytes()) == first


def test_humanoid_runs_are_found_by_env_id_and_each_job_has_its_median(two_seeds, monkeypatch):
    humanoid_run(two_seeds, "walker-named-job", 0, 2, [
        (3_000_000, 7200.0, 6500.0)], monkeypatch)  # every level at its one evaluation
    humanoid_run(two_seeds, "humanoid-ish", 0, 2, [(1_000_000, 60.0, 7000.0)], monkeypatch,
                 env_id="Walker2d-v5")  # a Humanoid-sounding name on another env: not here
    report.build(two_seeds)
    rows = read_csv(two_seeds / "report" / "humanoid.csv")
    assert [(r["job"], r["seed"]) for r in rows] == [
        ("humanoid", "0"), ("humanoid", "1"), ("humanoid", "median over seeds"),
        ("walker-named-job", "0"), ("walker-named-job", "median over seeds"),
        ("the paper (section 4.3)", "—"), ("the paper (section 4.3)", "—")]
    assert rows[4]["6,000: core-hours"] == "4.00" and rows[4]["6,000: timesteps"] == "3,000,000"
    md = (two_seeds / "report" / "humanoid.md").read_text()
    assert ("Humanoid (walker-named-job): 1 of 1 seed reached 6,000; the median took 4.00 "
            "core-hours (2.00 hours on 2 cores), against the paper's 198 on 18 cores (about 11 "
            "hours) and 240 on 1,440 (10 minutes).") in md


def test_no_humanoid_run_no_humanoid_page_and_the_other_files_unchanged(tmp_path, monkeypatch):
    from test_report import fake_run

    runs = tmp_path / "runs"
    fake_run(runs, 0, [(100_000, 300.0), (200_000, 1000.0)])
    out = report.build(runs, tmp_path / "a")
    assert not (tmp_path / "a" / "humanoid.md").exists()
    assert not (tmp_path / "a" / "humanoid.csv").exists()
    assert not out.tables.humanoid.rows and "umanoid" not in (
        tmp_path / "a" / "index.md").read_text()
    # a Humanoid run beside it adds its page and the index's link, and changes no other table
    humanoid_run(runs, "humanoid", 0, 2, [(1_000_000, 3600.0, 1200.0)], monkeypatch)
    report.build(runs, tmp_path / "b")
    for f in (tmp_path / "a").glob("*.*"):
        if f.name != "index.md":
            assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name
    assert ("Humanoid (humanoid): 0 of 1 seed reached 6,000; the best training evaluation is "
            "1,200.0; the paper took 198 core-hours") in (tmp_path / "b" / "humanoid.md").read_text()


def test_the_papers_humanoid_figures_are_its_text():
    fast, one = paper.PAPER_HUMANOID
    assert (fast.machines, fast.cores, fast.core_hours) == (80, 1_440, pytest.approx(240))
    assert (one.machines, one.cores, one.core_hours) == (1, 18, pytest.approx(198))
    assert paper.HUMANOID_SOLVED == 6_000 and paper.HUMANOID_ID == "Humanoid-v5"
    shared = Path(__file__).resolve().parents[2] / "shared" / "paper" / "paper.md"
    if not shared.is_file():
        pytest.skip("../shared/paper is not beside this checkout")
    text = " ".join(shared.read_text(encoding="utf-8").split())
    for quote in ("Solving 3D Humanoid with ES on one 18-core machine takes about 11 hours",
                  "1,440 CPU cores, ES can solve 3D Humanoid in just 10 minutes",
                  "Time to reach a score of 6000 on 3D Humanoid",
                  "Experiments are repeated 7 times and median time is reported"):
        assert quote in text, quote


def _update_readme():
    from experiments.maintenance import readme

    return readme


def test_the_readme_block_has_the_humanoid_table_only_with_a_humanoid_run(two_seeds, tmp_path,
                                                                          monkeypatch):
    """The shipped report's files without a Humanoid page: no Humanoid table in the block; with
    one, its rows are humanoid.csv's, a selection of its columns, and the README stays under
    200 lines."""
    update = _update_readme()
    report_dir = tmp_path / "shipped-report"
    report_dir.mkdir()
    for f in update.REPORT.glob("*.*"):
        if f.name not in ("humanoid.md", "humanoid.csv"):
            (report_dir / f.name).write_bytes(f.read_bytes())
    monkeypatch.setattr(update, "REPORT", report_dir)
    assert "**Humanoid-v5**" not in update.block()
    report.build(two_seeds)
    (report_dir / "humanoid.csv").write_bytes((two_seeds / "report" / "humanoid.csv").read_bytes())
    lines = update.block().splitlines()
    first = lines.index("**Humanoid-v5** ([results/report/humanoid.md](results/report/humanoid.md))")
    head = [c.strip() for c in lines[first + 2].strip("|").split("|")]
    assert head == ["job", "seed", "cores", "timesteps", "6,000: hours", "6,000: core-hours",
                    "best training evaluation", "final evaluation (es evaluate)"]
    with open(report_dir / "humanoid.csv", newline="", encoding="utf-8") as f:
        expected = ["| " + " | ".join(r[c] for c in head) + " |" for r in csv.DictReader(f)]
    assert lines[first + 4:first + 4 + len(expected)] == expected
    readme = update.README.read_text(encoding="utf-8")
    assert update.render_readme(readme).count("\n") < 200


def test_the_humanoid_seeds_table_says_where_each_seed_stands(tmp_path, monkeypatch):
    """docs/results.md's Humanoid table: each seed's state, timesteps, numerics mode and CPU,
    last and best evaluation, and its projection: seed 0's evaluations 100, 300, 400, 500 at
    0-3 M climb 100 per M in their second half, reaching 6,000 at 58 M; seed 1 (θ₀'s 100 only)
    has none. No seed: one line."""
    update = _update_readme()
    seeds = tmp_path / "humanoid-beyond"
    humanoid_run(seeds, "humanoid", 0, 2, [(1_000_000, 100.0, 300.0), (2_000_000, 200.0, 400.0),
                                           (3_000_000, 300.0, 500.0)], monkeypatch)
    humanoid_run(seeds, "humanoid", 1, 2, [(500_000, 50.0, None)], monkeypatch)
    assert update.humanoid_seeds_block(seeds).splitlines()[2:] == [
        "| 0 | stopped | 3.0 M | portable on AMD EPYC | 500 | 500 | 100 per M, 6,000 at 58 M |",
        "| 1 | stopped | 0.5 M | portable on AMD EPYC | 100 | 100 | — |"]
    assert update.humanoid_seeds_block(tmp_path / "no-seeds") == "No Humanoid seed has started."


def test_the_projection_is_a_line_through_the_second_half():
    """Evaluations 0, 100, 200, 300 at 0-3 M timesteps: the second half climbs 100 per M and
    reaches 6,000 at 60 M; a flat or falling half gives none."""
    from experiments import humanoid as mh

    proj = mh.projection([(0, 0.0), (1_000_000, 100.0), (2_000_000, 200.0), (3_000_000, 300.0)])
    assert proj is not None and abs(proj[0] - 100) < 1e-6 and abs(proj[1] - 60e6) < 1
    assert mh.projection([(0, 5.0), (1, 4.0), (2, 3.0), (3, 2.0)]) is None
    assert mh.projection([(0, 1.0), (1, 2.0)]) is None  # too few evaluations
    assert mh.projected([]) == ""


def test_report_videos_include_the_humanoid_groups(two_seeds):
    """`es report --videos` renders a Humanoid group's seed 0 as it does a Table 1 group's:
    chosen, here without a best.npz, so warned about instead of skipped in silence."""
    from escli.reporting.runs import find_runs, group_runs
    from escli.reporting.videos import video_runs

    warnings = []
    groups = group_runs(find_runs(two_seeds, warnings))
    assert video_runs(groups, warnings) == {}
    assert warnings == [f"{two_seeds / 'humanoid' / 'seed-0'}: no checkpoints/best.npz, so no video"]
