"""`es report` on synthetic runs with hand-computed answers, and on a real tiny run."""

import csv
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import ES

from escli import reporting as report
from escli.reporting import paper, tables
from escli.runlog import ProgressLog
from escli.spec import to_toml, validate

SHARED = Path(__file__).resolve().parents[2] / "shared" / "paper"
REPO = Path(__file__).resolve().parents[1]
REACHING = "seeds reaching TRPO's final score"


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def fake_run(root: Path, seed: int, evals: list[tuple[int, float]], env_id="InvertedPendulum-v5",
             name="ip", extra_rows=0, env: dict | None = None, es: dict | None = None,
             policy: dict | None = None) -> Path:
    """A run directory with the given (timesteps, eval return) rows, written as `es` writes them;
    `env`, `es`, `policy`: more [env], [es] and [policy] keys."""
    spec = validate({"name": name, "seed": seed, "env": {"id": env_id, **(env or {})},
                     "es": es or {}, "policy": policy or {}, "budget": {"timesteps": 1}},
                    "synthetic")
    run = root / name / f"seed-{seed}"
    run.mkdir(parents=True)
    (run / "job.toml").write_text(to_toml(spec))
    log = ProgressLog(run / "progress.csv")
    log.create()
    for i, (t, r) in enumerate(evals, start=1):
        log.append({"iteration": i, "timesteps": t, "eval_return_mean": r})
    for j in range(extra_rows):
        log.append({"iteration": len(evals) + j + 1, "timesteps": evals[-1][0] + 1000 * (j + 1)})
    return run


def test_mean_curve_and_crossings_are_hand_computed(tmp_path):
    fake_run(tmp_path, 0, [(100_000, 0.0), (200_000, 600.0), (300_000, 900.0)])
    fake_run(tmp_path, 1, [(100_000, 200.0), (200_000, 400.0), (300_000, 800.0),
                           (400_000, 1000.0)])  # longer seed: the mean stops at 300k
    warnings = []
    runs = report.find_runs(tmp_path, warnings)
    t, m = tables.mean_curve(runs)
    assert t.tolist() == [100_000, 200_000, 300_000] and m.tolist() == [100.0, 500.0, 850.0]
    # TRPO 25 % = 276.59: between (100k, 100) and (200k, 500)
    assert tables.first_crossing(t, m, 276.59) == pytest.approx(100_000 + 176.59 / 400 * 100_000)
    assert tables.first_crossing(t, m, 50.0) == 100_000
    assert tables.first_crossing(t, m, 1000.0) is None

    out = report.build(tmp_path)
    rows = read_csv(tmp_path / "report" / "table1.csv")
    by_level = {r["level"]: r for r in rows}
    expected = {"25%": (144_147.5, 221_000), "50%": (200_000 + 19.15 / 350 * 100_000, 273_000),
                "75%": (200_000 + 253.17 / 350 * 100_000, 325_000)}
    for level, (ts, trpo) in expected.items():
        assert by_level[level]["our ES timesteps"] == f"{ts:,.0f}"
        assert by_level[level]["our ratio"] == f"{ts / trpo:.2f}"
        assert by_level[level]["seeds"] == "2"
    assert by_level["100%"]["our ES timesteps"] == (
        "not reached by 300,000 (max 850.0 at 300,000 steps)")
    assert by_level["100%"]["our ratio"] == "—"
    assert by_level["25%"]["paper ratio"] == "0.28" and by_level["25%"]["TRPO score"] == "276.59"
    layout = (tmp_path / "report" / "table1.md").read_text()
    # beside each mean ratio, the range of the seeds' own ones (hand-computed: seed 1 crosses
    # 276.59 at 138,295 (/221,000 = 0.63), seed 0 at 146,098 (0.66); at 100 % only seed 1
    # reaches 1,000, at 400,000 (/517,000 = 0.77)), and the seeds that reach TRPO's final score
    assert "gymnasium v5" in layout and ("| 0.28 | 0.52 | 0.78 | 0.88 | 0.65 (0.63–0.66) | "
                                         "0.75 (0.68–0.84) | 0.84 (0.77–0.89) | — (0.77–n.r.) | "
                                         "1 of 2 | independent |") in layout
    assert [(by_level[lv]["seeds reaching"], by_level[lv]["seeds' ratios: median (min–max)"])
            for lv in ("25%", "50%", "75%", "100%")] == [
        ("2 of 2", "0.64 (0.63–0.66)"), ("2 of 2", "0.76 (0.68–0.84)"),
        ("2 of 2", "0.83 (0.77–0.89)"), ("1 of 2", "n.r. (0.77–n.r.)")]
    # 25 %: 0.65 > 0.28, 50 % and 75 %: above too (hand-computed above), 100 %: not reached
    assert ("Levels where our ratio is above the paper's or not reached: InvertedPendulum (ip) "
            "25%, InvertedPendulum (ip) 50%") in layout and "InvertedPendulum (ip) 100%" in layout
    assert "| independent |" in layout and "'pair seeds'" in layout
    assert not out.warnings


def test_a_reward_shifted_job_is_the_second_table_and_other_rows_repeat_table_1(tmp_path):
    # faithful Hopper and InvertedPendulum; a shifted Hopper: Table 1 keeps the faithful rows
    # only, the beyond table has the shifted Hopper and InvertedPendulum's row again
    bins = {"action": "bins"}  # the paper's Hopper head
    fake_run(tmp_path, 0, [(1_000_000, 1000.0), (2_000_000, 1000.0)], "Hopper-v5", "hopper",
             policy=bins)
    fake_run(tmp_path, 0, [(1_000_000, 1877.45), (2_000_000, 3403.46)], "Hopper-v5",
             "hopper-beyond", es={"reward_shift": 1.0}, policy=bins)
    fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 1000.0)])
    out = report.build(tmp_path)
    faithful = read_csv(tmp_path / "report" / "table1_layout.csv")
    beyond = read_csv(tmp_path / "report" / "table1_beyond_layout.csv")
    assert [r["environment (job)"] for r in faithful] == ["Hopper (hopper)",
                                                          "InvertedPendulum (ip)"]
    assert [(r["environment (job)"], r["differs from the paper"]) for r in beyond] == [
        ("Hopper (hopper-beyond)", "es.reward_shift = 1"),
        ("InvertedPendulum (ip)", "nothing (Table 1's row)")]
    assert beyond[1] == {**faithful[1], "differs from the paper": "nothing (Table 1's row)"}
    # hand-computed: 877.45 (25 %) lies below the first point, so the curve's first
    # timesteps, 1,000,000 / 729,000 = 1.37; 100 % (3,403.46) at 2,000,000 / 4,560,000 = 0.44
    assert beyond[0]["ours 25%"] == "1.37 (1.37–1.37)" and beyond[0]["ours 100%"] == (
        "0.44 (0.44–0.44)") and faithful[0]["ours 25%"] == "1.37 (1.37–1.37)"
    assert faithful[0]["ours 50%"] == "—" and beyond[0][REACHING] == "1 of 1"
    runs = read_csv(tmp_path / "report" / "table1_runs.csv")
    assert {r["job"] for r in runs} == {"hopper", "ip"}
    assert [r["job"] for r in read_csv(tmp_path / "report" / "table1_beyond_runs.csv")] == [
        "hopper-beyond"]
    index = (tmp_path / "report" / "index.md").read_text()
    assert "table1_beyond.md" in index and "table1-beyond-grid.png" in index
    assert (tmp_path / "report" / "figures" / "table1-beyond-grid.svg").is_file()
    assert [t.title for t in out.tables if t.rows][3].startswith("Table 1, es beyond the paper")


def test_another_action_head_than_the_papers_is_a_departure_named_with_the_others(tmp_path):
    """Continuous actions on Hopper (the paper binned it) make a run the second table's, alone
    or beside a reward shift; on InvertedPendulum (continuous in the paper) they do not."""
    fake_run(tmp_path, 0, [(1_000_000, 1000.0)], "Hopper-v5", "hopper", policy={"action": "bins"})
    fake_run(tmp_path, 0, [(1_000_000, 3500.0)], "Hopper-v5", "hopper-continuous")
    fake_run(tmp_path, 0, [(1_000_000, 3500.0)], "Hopper-v5", "hopper-beyond",
             es={"reward_shift": 1.0, "top_directions": 20})
    fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 1000.0)])
    report.build(tmp_path)
    faithful = read_csv(tmp_path / "report" / "table1_layout.csv")
    beyond = read_csv(tmp_path / "report" / "table1_beyond_layout.csv")
    assert [r["environment (job)"] for r in faithful] == ["Hopper (hopper)",
                                                          "InvertedPendulum (ip)"]
    assert {r["environment (job)"]: r["differs from the paper"] for r in beyond} == {
        "Hopper (hopper-beyond)": "es.reward_shift = 1, es.top_directions = 20, "
                                  "policy.action = continuous (the paper: bins)",
        "Hopper (hopper-continuous)": "policy.action = continuous (the paper: bins)",
        "InvertedPendulum (ip)": "nothing (Table 1's row)"}


def test_without_a_departure_there_is_no_second_table(tmp_path):
    fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 1000.0)])
    out = report.build(tmp_path)
    assert not (tmp_path / "report" / "table1_beyond.md").exists()
    assert not out.tables.beyond.rows and "beyond" not in (
        tmp_path / "report" / "index.md").read_text()


def test_a_run_without_evaluation_rows_is_skipped_with_a_warning(tmp_path):
    fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 600.0)])
    run = tmp_path / "ip" / "seed-1"
    spec = validate({"name": "ip", "seed": 1, "env": {"id": "InvertedPendulum-v5"},
                     "budget": {"timesteps": 1}}, "x")
    run.mkdir(parents=True)
    (run / "job.toml").write_text(to_toml(spec))
    log = ProgressLog(run / "progress.csv")
    log.create()
    log.append({"iteration": 1, "timesteps": 5000})
    out = report.build(tmp_path)
    assert any("seed-1" in w and "no evaluation rows" in w for w in out.warnings)
    rows = read_csv(tmp_path / "report" / "table1.csv")
    assert {r["seeds"] for r in rows} == {"1"}


def test_table2_reads_evaluation_json_and_the_papers_scores(tmp_path):
    run = fake_run(tmp_path, 0, [(1000, -20.0)], env_id="ALE/Pong-v5", name="pong")
    (run / "evaluation.json").write_text(json.dumps(
        {"return_mean": -15.5, "episodes": 10, "training_frames": 120_000_000}))
    fake_run(tmp_path, 0, [(1000, 1.0)], env_id="ALE/Skiing-v5", name="skiing")  # no evaluation
    out = report.build(tmp_path)
    rows = read_csv(tmp_path / "report" / "table2.csv")
    assert len(rows) == 1
    pong = rows[0]
    assert pong["game"] == "Pong" and pong["our score"] == "-15.5"
    assert pong["our training frames"] == "120,000,000" and pong["ES FF 1 hour (paper)"] == "21.0"
    assert pong["of the paper's frames"] == "12.0%"
    assert pong["HyperNEAT"] == "17.4" and pong["DQN"] == "16.2"
    assert "1,000,000,000 frames" in (tmp_path / "report" / "table2.md").read_text()
    assert any("skiing" in w and "es evaluate" in w for w in out.warnings)
    # what each Atari run cost and reached, evaluated or not; no MuJoCo run among them
    runs = read_csv(tmp_path / "report" / "table2_runs.csv")
    assert [(r["job"], r["final evaluation (es evaluate)"], r["best training evaluation"])
            for r in runs] == [("pong", "-15.5 (10 episodes)", "-20.0"), ("skiing", "—", "1.0")]
    assert "table2_runs.csv" in (tmp_path / "report" / "index.md").read_text()


def test_reference_data_in_the_package_matches_the_shared_csvs():
    if not SHARED.is_dir():
        pytest.skip("../shared/paper is not beside this checkout")
    with open(SHARED / "table3.csv") as f:
        shared3 = list(csv.DictReader(f))
    assert [(lv.gym_id, lv.progress_pct, lv.trpo_score, lv.trpo_timesteps, lv.es_timesteps,
             lv.ratio) for lv in paper.table3()] == [
        (r["gym_id"], int(r["progress_pct"]), float(r["trpo_score"]), int(r["trpo_timesteps"]),
         int(r["es_timesteps"]), float(r["ratio"])) for r in shared3]
    with open(SHARED / "table2.csv") as f:
        shared2 = list(csv.DictReader(f))
    assert len(paper.table2()) == len(shared2) == 51
    for ours, theirs in zip(paper.table2(), shared2, strict=True):
        assert ours.ale_id == theirs["ale_id"]
        for key in ("dqn", "a3c_ff_1day", "hyperneat", "es_ff_1hour", "a2c_ff"):
            value = getattr(ours, key)
            assert (value is None) == (theirs[key] == "") and (
                value is None or value == float(theirs[key]))
    assert (REPO / "escli" / "reporting" / "data" / "table2.csv").read_bytes() == (
        SHARED / "table2.csv").read_bytes()


@pytest.mark.slow
def test_a_run_keeps_every_updates_population_mean_for_the_atari_curves(tmp_path):
    run = fake_run(tmp_path, 0, [(1000, -20.0)], env_id="ALE/Pong-v5", name="pong")
    log = ProgressLog(run / "progress.csv")
    log.append({"iteration": 2, "timesteps": 2500, "return_mean": -19.5})
    log.append({"iteration": 3, "timesteps": 4000, "return_mean": -18.0, "eval_return_mean": -17.0})
    loaded = report.load_run(run)
    assert loaded.population.timesteps_k.tolist() == [2500.0, 4000.0]  # rows without one skipped
    assert loaded.population.values_k.tolist() == [-19.5, -18.0]
    assert loaded.population.iterations_k.tolist() == [2, 3]
    assert loaded.eval_k.tolist() == [-20.0, -17.0]
    report.build(tmp_path)
    assert (tmp_path / "report" / "figures" / "pong-ALE_Pong-v5.png").is_file()


def test_figure2_sets_are_atari_runs_side_by_side_at_several_frame_skips(tmp_path):
    pong = {"env_id": "ALE/Pong-v5", "extra_rows": 1}
    for k, evals in ((2, [(500, -21.0), (900, -19.0)]), (1, [(300, -20.0)])):
        fake_run(tmp_path / "figure2", 0, evals, name=f"pong-fs{k}", env={"frame_skip": k}, **pong)
    fake_run(tmp_path, 0, [(100, -21.0)], name="pong", **pong)  # fs 4, but not beside them
    fake_run(tmp_path / "other", 1, [(100, -21.0)], name="pong-fs1", env={"frame_skip": 1},
             **pong)  # alone at one frame skip: no figure
    warnings: list[str] = []
    sets = report.frame_skip_sets(report.find_runs(tmp_path, warnings))
    assert list(sets) == [("ALE/Pong-v5", 0)]
    assert [r.frame_skip for r in sets["ALE/Pong-v5", 0]] == [1, 2]
    fs2 = sets["ALE/Pong-v5", 0][1]
    assert fs2.evaluations.iterations_k.tolist() == [1, 2]  # Figure 2's x axis: updates
    assert fs2.evaluations.values_k.tolist() == [-21.0, -19.0]
    built = report.build(tmp_path)
    # Figure 2's runs are not Table 2 candidates: no row of theirs, no "evaluate it" warning
    no_eval = [w for w in built.warnings if "left out of Table 2" in w]
    assert no_eval and all(str(tmp_path / "figure2") not in w for w in no_eval)
    png = tmp_path / "report" / "figures" / "figure2-pong-seed-0.png"
    import matplotlib.image

    assert np.ptp(matplotlib.image.imread(png)) > 0
    index = (tmp_path / "report" / "index.md").read_text()
    assert "## Figure 2: frame skip" in index and "figures/figure2-pong-seed-0.png" in index
    assert not (tmp_path / "report" / "figures" / "figure2-pong-seed-1.png").exists()


def test_a_real_tiny_run_through_es_report(tmp_path):
    job = tmp_path / "ip.toml"
    job.write_text('name = "ip"\n[env]\nid = "InvertedPendulum-v5"\n[es]\npopulation = 10\n'
                   'noise_table_size = 1048576\n[budget]\ntimesteps = 20000\n[workers]\ncount = 2\n'
                   '[eval]\nevery = 2\nepisodes = 2\n')
    r = subprocess.run([*ES, "train", job, "--seeds", "0-1", "--out", tmp_path / "results",
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "results" / "ip" / "seed-1" / "progress.csv").is_file()
    r = subprocess.run([*ES, "report", tmp_path / "results"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "results" / "report"
    assert "Table 1" in r.stdout and (out / "table1.md").is_file() and (out / "index.md").is_file()
    png = out / "figures" / "ip-InvertedPendulum-v5.png"
    import matplotlib.image

    pixels = matplotlib.image.imread(png)  # decodes
    assert pixels.shape[:2] == (540, 840) and np.ptp(pixels) > 0
    index = (out / "index.md").read_text()
    assert "ip-InvertedPendulum-v5.png" in index and "table1-grid.png" in index
    assert matplotlib.image.imread(out / "figures" / "table1-grid.png").shape[:2] == (850, 1500)
    runs = read_csv(out / "table1_runs.csv")
    assert [r["seed"] for r in runs] == ["0", "1"] and runs[0]["machine"].endswith(" cores")
    assert runs[0]["budget"] == "20,000" and runs[0]["final evaluation (es evaluate)"] == "—"
    for f in out.rglob("*"):  # shipped files hold no path of this machine
        if f.is_file():
            assert str(tmp_path) not in f.read_text(errors="replace"), f


def test_seeds_that_do_not_overlap_give_a_warning_not_a_crash(tmp_path):
    fake_run(tmp_path, 0, [(100, 1.0), (200, 2.0)])
    fake_run(tmp_path, 1, [(300, 1.0), (400, 2.0)])
    out = report.build(tmp_path)
    assert any("do not overlap" in w for w in out.warnings)
    assert read_csv(tmp_path / "report" / "table1.csv") == []


def test_report_does_not_import_the_environments():
    """`es report` needs file names from rundir, not gymnasium (a slow import)."""
    import sys

    r = subprocess.run([sys.executable, "-c", "import sys, escli.reporting; "
                        "assert 'gymnasium' not in sys.modules"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_a_run_whose_job_no_longer_validates_is_skipped_with_a_warning(tmp_path):
    fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 600.0)])
    bad = fake_run(tmp_path, 1, [(100_000, 300.0)])
    (bad / "job.toml").write_text('name = "ip"\n[es]\nsigmaa = 1.0\n')
    out = report.build(tmp_path)
    assert any("seed-1" in w and "skipped, unreadable run" in w for w in out.warnings)
    assert {r["seeds"] for r in read_csv(tmp_path / "report" / "table1.csv")} == {"1"}


def test_the_final_evaluation_closes_a_curve_that_ends_without_an_evaluation_row(tmp_path):
    run = fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 600.0)], extra_rows=2)
    (run / "evaluation.json").write_text(json.dumps(
        {"return_mean": 1000.0, "episodes": 10, "training_timesteps": 202_000}))
    (loaded,) = report.find_runs(tmp_path, [])
    assert loaded.timesteps_k.tolist() == [100_000, 200_000, 202_000]
    assert loaded.eval_k.tolist() == [300.0, 600.0, 1000.0]


def test_complete_leaves_out_runs_that_have_not_used_their_budget(tmp_path):
    import tomllib

    import tomli_w

    done = fake_run(tmp_path, 0, [(100_000, 300.0), (200_000, 600.0)])
    going = fake_run(tmp_path, 1, [(50_000, 100.0)])
    for run, budget in ((done, 200_000), (going, 200_000)):
        raw = tomllib.loads((run / "job.toml").read_text())
        raw["budget"]["timesteps"] = budget
        (run / "job.toml").write_text(tomli_w.dumps(raw))
    out = report.build(tmp_path, complete=True)
    assert any("seed-1: left out, 50,000 of 200,000" in w for w in out.warnings)
    assert {r["seeds"] for r in read_csv(tmp_path / "report" / "table1.csv")} == {"1"}


def test_complete_keeps_a_run_stopped_by_its_eval_return(tmp_path):
    """Short of its timesteps budget, but its best evaluation (600) reached budget.eval_return
    (600): finished, as `es status` says, so in the report; 599 would leave it out."""
    import tomllib

    import tomli_w

    for seed, target in ((0, 600.0), (1, 600.5)):
        run = fake_run(tmp_path, seed, [(100_000, 300.0), (200_000, 600.0)])
        raw = tomllib.loads((run / "job.toml").read_text())
        raw["budget"].update(timesteps=1_000_000, eval_return=target)
        (run / "job.toml").write_text(tomli_w.dumps(raw))
    out = report.build(tmp_path, complete=True)
    assert [w for w in out.warnings if "left out" in w] == [
        f"{tmp_path / 'ip' / 'seed-1'}: left out, 200,000 of 1,000,000 timesteps so far"]
    assert {r["seeds"] for r in read_csv(tmp_path / "report" / "table1.csv")} == {"1"}


def test_the_same_runs_give_the_same_figure_bytes(tmp_path):
    for seed in (0, 1):
        fake_run(tmp_path / "runs", seed, [(100_000, 200.0), (200_000, 900.0 + seed)])
    figures = []
    for out in ("a", "b"):
        report.build(tmp_path / "runs", tmp_path / out)
        figures.append({p.name: p.read_bytes() for p in (tmp_path / out / "figures").iterdir()})
    assert any(name.endswith(".svg") for name in figures[0]) and figures[0] == figures[1]


def test_table2_human_normalised_scores_their_median_and_theta0(tmp_path):
    """Hand-computed with dqn_zoo's random/human scores: Pong (−20.7, 14.6), Breakout (1.7,
    30.5). Pong −6.2 → (−6.2 + 20.7) / 35.3 = 0.41 (the paper's ES 21.0 → 1.18); Breakout 13.2
    → 11.5 / 28.8 = 0.40 (ES 9.5 → 0.27). Medians over the two: 0.41 and 0.73."""
    for game, score, first in (("Pong", -6.2, -20.5), ("Breakout", 13.2, 1.5)):
        run = fake_run(tmp_path, 0, [(1000, first)], env_id=f"ALE/{game}-v5",
                       name=game.lower())
        rows = (run / "progress.csv").read_text().splitlines()
        (run / "progress.csv").write_text("\n".join([rows[0], rows[1].replace("1,", "0,", 1)])
                                          + "\n")  # the evaluation is row 0: θ₀'s
        (run / "evaluation.json").write_text(json.dumps(
            {"return_mean": score, "episodes": 10, "training_frames": 40_000_000}))
    long = fake_run(tmp_path, 0, [(1000, -20.5)], env_id="ALE/Pong-v5", name="pong-long")
    (long / "evaluation.json").write_text(json.dumps(  # Pong again, longer: not in the median
        {"return_mean": 14.6, "episodes": 10, "training_frames": 120_000_000}))
    report.build(tmp_path)
    table = read_csv(tmp_path / "report" / "table2.csv")
    assert [(r["job"], r["ours, human-normalised"]) for r in table if r["game"] == "Pong"] == [
        ("pong", "0.41"), ("pong-long", "1.00")]
    by_game = {r["game"]: r for r in table if r["job"] != "pong-long"}
    assert [(by_game[g]["θ₀'s score"], by_game[g]["ours, human-normalised"],
             by_game[g]["ES (paper), human-normalised"]) for g in ("Pong", "Breakout")] == [
        ("-20.5", "0.41", "1.18"), ("1.5", "0.40", "0.27")]
    assert by_game["Pong"]["of the paper's frames"] == "4.0%"
    md = (tmp_path / "report" / "table2.md").read_text()
    assert ("Median human-normalised score over the 2 games above: ours 0.41, the paper's ES 0.73 "
            "on the same games (one row per game: of a game's several rows, the one trained on "
            "the fewest frames).") in md
    assert "4%–12% of its 1,000,000,000 frames per game" in md and "against its 5,000" in md


def test_the_random_and_human_scores_cover_every_table2_game_and_match_the_shared_csv():
    assert all(paper.atari_slug(r.ale_id) in paper.random_human() for r in paper.table2())
    if SHARED.is_dir():
        assert (REPO / "escli" / "reporting" / "data" / "atari_random_human.csv").read_bytes() == (
            SHARED / "atari_random_human.csv").read_bytes()
