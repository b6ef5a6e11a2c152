"""benchmarks/peers (issue 61), the harness's own code, without torch, Stable-Baselines3 or
EvoTorch (CI never installs them): the snapshot schedule and training clock, es's overrides, the
judge's episode loop and point format, the report's level crossings, medians over seeds and
table, the plan's runs, and that importing every module imports none of the peers."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks.peers import common, hyperparams, judge, method_es, plan, report, run

REPO = Path(__file__).resolve().parents[1]
MODULES = ("common", "hyperparams", "method_es", "method_sb3", "method_evotorch", "judge", "run",
           "report", "plan")


def test_importing_the_harness_imports_no_peer():
    code = ("import sys\n"
            + "".join(f"import benchmarks.peers.{m}\n" for m in MODULES)
            + "print([m for m in ('torch', 'stable_baselines3', 'evotorch', 'ray') "
              "if m in sys.modules])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


# ---- schedule, clock, records -------------------------------------------------------------

@pytest.mark.parametrize("elapsed,expected", [(0, 0), (4.99, 0), (5, 1), (5.01, 1), (50, 10),
                                              (99.9, 19), (100, 20), (1e6, 20), (-1, 0)])
def test_marks_passed_every_5_percent_of_100_s(elapsed, expected):
    assert common.marks_passed(elapsed, 100.0, 20) == expected


def test_marks_passed_of_an_hour_in_snapshots_of_180_s():
    assert [common.marks_passed(t, 3600.0) for t in (179.9, 180.0, 360.0, 3599.0, 3600.0)] == \
        [0, 1, 2, 19, 20]


def test_train_clock_leaves_out_paused_spans():
    t = [10.0]
    clock = common.TrainClock(now=lambda: t[0])
    assert clock.elapsed() == 0.0
    clock.start()
    t[0] = 15.0
    assert clock.elapsed() == 5.0
    clock.pause()
    t[0] = 40.0  # saving a snapshot: 25 s that do not count
    assert clock.elapsed() == 5.0
    clock.resume()
    t[0] = 42.0
    assert clock.elapsed() == 7.0


def test_snapshot_record():
    r = common.snapshot_record(3, 3600.0, 20, 541.23456, 1_234_567, 4, "03-es.npz", iteration=7)
    assert r == {"index": 3, "mark_s": 540.0, "train_seconds": 541.235, "timesteps": 1_234_567,
                 "frames": 4_938_268, "policy": "03-es.npz", "iteration": 7}


def test_snapshots_are_read_in_order(tmp_path):
    for i in (10, 2, 1):
        common.save_snapshot(tmp_path, common.snapshot_record(i, 100.0, 20, i * 5.0, i, 1, f"p{i}"))
    assert [s["index"] for s in common.snapshots(tmp_path)] == [1, 2, 10]
    assert common.snapshots(tmp_path / "none") == []


def test_envs_and_methods():
    assert common.ENVS["hopper"].env_id == "Hopper-v5" and common.ENVS["hopper"].levels == (1000, 2000, 3000)
    assert common.ENVS["humanoid"].levels == (1000, 3000, 5000, 6000)
    assert common.ENVS["pong"].levels == (-20, -10, 0) and common.ENVS["pong"].frames_per_step == 4
    assert common.ENVS["pong"].methods == ("es", "ppo") and common.ENVS["pong"].atari
    assert list(common.EVAL_SEEDS) == list(range(10_000, 10_010))
    with pytest.raises(SystemExit, match="no setting"):
        common.check_pair("pong", "sac")


# ---- the settings -------------------------------------------------------------------------

def test_zoo_schedules():
    assert hyperparams.linear_schedule_start("lin_2.5e-4") == 2.5e-4
    assert hyperparams.linear_schedule_start(3e-4) is None
    assert hyperparams.has_schedule(hyperparams.PPO["pong"])
    assert not hyperparams.has_schedule(hyperparams.PPO["hopper"])
    assert not hyperparams.has_schedule(hyperparams.SAC["humanoid"])


def test_clipup_settings_follow_the_example():
    h, u = hyperparams.EVOTORCH["hopper"], hyperparams.EVOTORCH["humanoid"]
    assert h["center_learning_rate"] == pytest.approx(0.01125)
    assert h["radius_init"] == pytest.approx(0.225)
    assert (h["popsize"], h["popsize_max"], h["num_interactions"]) == (100, 800, 75_000)
    assert (u["popsize"], u["popsize_max"], u["num_interactions"]) == (200, 3200, 150_000)
    assert (h["decrease_rewards_by"], u["decrease_rewards_by"]) == (1.0, 5.0)
    assert hyperparams.settings("ppo", "hopper") is not hyperparams.PPO["hopper"]  # a copy


# ---- es -----------------------------------------------------------------------------------

@pytest.mark.parametrize("env", list(common.ENVS))
def test_es_overrides_give_a_wall_clock_job_without_evaluation(env):
    from escli.jobs import resolve
    from escli.spec import load_spec

    items = method_es.overrides(3600.0)
    assert items[::2] == ["--set"] * (len(items) // 2)
    spec = load_spec(resolve(common.ENVS[env].es_job), items[1::2])
    assert spec.budget.wall_seconds == 3600.0
    assert (spec.budget.timesteps, spec.budget.iterations) == (0, 0)
    assert (spec.eval.every, spec.eval.initial, spec.eval.early) == (0, False, 0)
    assert (spec.checkpoint.every, spec.checkpoint.keep) == (1, 3)
    cmd = method_es.command(env, 2, 3600.0, 2, Path("/x"))
    assert cmd[1:6] == ["-m", "escli", "train", common.ENVS[env].es_job, "--seed"]
    assert cmd[cmd.index("--workers") + 1] == "2"


def test_last_time_s_reads_the_last_whole_row(tmp_path):
    p = tmp_path / "progress.csv"
    assert method_es.last_time_s(p) is None
    p.write_text("iteration,timesteps,time_s,x\n")
    assert method_es.last_time_s(p) is None
    p.write_text("iteration,timesteps,time_s,x\n0,10,0.5,\n1,20,4.25,a\n")
    assert method_es.last_time_s(p) == 4.25
    p.write_text("iteration,timesteps,time_s,x\n0,10,0.5,\n1,20,4.2")  # a row being written
    assert method_es.last_time_s(p) == 0.5


# ---- the judge ----------------------------------------------------------------------------

class FakeEnv:
    """Episodes of seed % 5 + 1 steps, reward = the action."""

    def __init__(self):
        self.t, self.n, self.closed = 0, 0, False

    def reset(self, seed):
        self.t, self.n = 0, seed % 5 + 1
        return float(seed), {}

    def step(self, action):
        self.t += 1
        return 0.0, action, self.t >= self.n, False, {}

    def close(self):
        self.closed = True


def test_episode_loop():
    begun = []
    assert judge.episode(FakeEnv(), lambda obs: 2.0, 10_003, lambda: begun.append(1)) == (8.0, 4)
    assert begun == [1]


INFO = {"run_id": "r1", "method": "es", "env": "hopper", "env_id": "Hopper-v5", "seed": 1,
        "hours": 1.0, "machine": {"cpu": "CPU A"}, "versions": {"escli": "0.1.0"}}


def test_point_format():
    snap = common.snapshot_record(4, 3600.0, 20, 720.0, 5000, 1, "04-es.npz")
    p = judge.make_point(INFO, snap, [1.0, 3.0], [10, 20], "CPU B", "now", seeds=(7, 8))
    assert p == {"method": "es", "env": "hopper", "env_id": "Hopper-v5", "seed": 1, "run_id": "r1",
                 "budget_hours": 1.0, "snapshot": 4, "train_seconds": 720.0, "train_hours": 0.2,
                 "timesteps": 5000, "frames": 5000, "episodes": 2, "eval_seeds": [7, 8],
                 "return_mean": 2.0, "return_std": 1.0, "return_min": 1.0, "return_max": 3.0,
                 "returns": [1.0, 3.0], "lengths": [10, 20], "cpu": "CPU A", "judge_cpu": "CPU B",
                 "judged": "now", "versions": {"escli": "0.1.0"}}


def _fake_run(root: Path, done: bool = True, run_id: str = "r1", method: str = "es") -> Path:
    rd = common.run_dir(root, "hopper", method, 1)
    common.write_json(rd / "run.json", {**INFO, "run_id": run_id, "method": method})
    for i in (1, 2):
        common.save_snapshot(rd, common.snapshot_record(i, 3600.0, 2, 1800.0 * i, 1000 * i, 1, f"{i}"))
    if done:
        common.write_json(rd / "done.json", {})
    return rd


def test_judge_appends_each_snapshot_once(tmp_path, monkeypatch):
    envs = []

    def fake_load(rd, info, snap):
        envs.append(FakeEnv())
        return envs[-1], (lambda obs: float(snap["index"])), None

    monkeypatch.setattr(judge, "load_policy", fake_load)
    _fake_run(tmp_path / "runs")
    _fake_run(tmp_path / "runs", done=False, run_id="r2", method="ppo")
    results = tmp_path / "peers.json"
    new = judge.judge(tmp_path / "runs", results)
    assert [(p["run_id"], p["snapshot"]) for p in new] == [("r1", 1), ("r1", 2)]
    assert all(e.closed for e in envs)
    stored = json.loads(results.read_text())
    assert stored["name"] == "peers" and len(stored["points"]) == 2
    lengths = [s % 5 + 1 for s in common.EVAL_SEEDS]
    assert stored["points"][1]["returns"] == [2.0 * n for n in lengths]
    assert stored["points"][1]["lengths"] == lengths
    assert judge.judge(tmp_path / "runs", results) == []  # judged already
    assert [p["run_id"] for p in judge.judge(tmp_path / "runs", results, partial=True)] == ["r2", "r2"]
    assert len(json.loads(results.read_text())["points"]) == 4


# ---- the report ---------------------------------------------------------------------------

CURVE = [(0.05, 100_000, 500.0), (0.10, 200_000, 1_200.0), (0.15, 300_000, 900.0),
         (0.20, 400_000, 2_100.0)]


def test_first_reach():
    assert report.first_reach(CURVE, 1_000) == (0.10, 200_000)
    assert report.first_reach(CURVE, 2_000) == (0.20, 400_000)
    assert report.first_reach(CURVE, 500) == (0.05, 100_000)  # at the level counts
    assert report.first_reach(CURVE, 3_000) == (math.inf, math.inf)
    assert report.first_reach([(0.1, 5, -21.0), (0.2, 9, -19.5)], -20) == (0.2, 9)


def test_median_range_counts_never_as_largest():
    assert report.median_range([3.0, 1.0, 2.0]) == (2.0, 1.0, 3.0)
    assert report.median_range([1.0, math.inf, 2.0]) == (2.0, 1.0, math.inf)
    assert report.median_range([1.0, math.inf, math.inf])[0] == math.inf
    assert report.median_range([1.0, 2.0]) == (1.5, 1.0, 2.0)


def test_value_at_and_band_over_seeds():
    a = [(0.1, 1, 10.0), (0.3, 3, 30.0)]
    b = [(0.2, 2, 20.0), (0.4, 4, 0.0)]
    assert report.value_at(a, 0.05) is None and report.value_at(a, 0.2) == 10.0
    assert report.band([a, b]) == [(0.2, 15.0, 10.0, 20.0), (0.3, 25.0, 20.0, 30.0),
                                   (0.4, 15.0, 0.0, 30.0)]
    c = [(0.2, 2, 50.0)]
    assert report.band([a, b, c])[0] == (0.2, 20.0, 10.0, 50.0)


def test_level_cells():
    assert report.level_cell([(0.5, 1.5e6), (0.25, 1e6), (1.0, 3e6)], 1.0) == \
        "0.50 h (0.25–1.00) · 1.50 M"
    assert report.level_cell([(0.5, 1.5e6), (math.inf, math.inf), (0.25, 1e6)], 1.0) == \
        "0.50 h (0.25–n.r.) · 1.50 M; 2 of 3"
    assert report.level_cell([(0.5, 1.5e6), (math.inf, math.inf), (math.inf, math.inf)], 4.0) == \
        "n.r. (0.50–n.r.); 1 of 3"
    assert report.level_cell([(math.inf, math.inf)] * 2, 4.0) == "not reached in 4 h (0 of 2)"
    assert report.level_cell([(2.0, 4e6)], 4.0) == "2.00 h · 4.00 M"


def _point(method, seed, hours, ret, run_id=None, env="hopper", timesteps=None):
    return {"method": method, "env": env, "seed": seed, "run_id": run_id or f"{method}{seed}",
            "train_seconds": hours * 3600, "timesteps": timesteps or int(hours * 1e6),
            "return_mean": ret, "budget_hours": 1.0, "cpu": "CPU A"}


POINTS = [_point("es", 0, 0.5, 1_500.0), _point("es", 0, 1.0, 3_100.0),
          _point("es", 1, 0.5, 900.0), _point("es", 1, 1.0, 2_500.0),
          _point("sac", 0, 0.5, 2_000.0, run_id="old"), _point("sac", 0, 1.0, 500.0, run_id="old"),
          _point("sac", 0, 0.5, 800.0, run_id="new"), _point("sac", 0, 1.0, 1_100.0, run_id="new")]


def test_group_takes_each_seeds_last_judged_run():
    g = report.group(POINTS)
    assert set(g) == {("hopper", "es"), ("hopper", "sac")}
    assert [p["return_mean"] for p in g[("hopper", "sac")][0]] == [800.0, 1_100.0]
    assert sorted(g[("hopper", "es")]) == [0, 1]


def test_table():
    lines = report.table("hopper", report.group(POINTS)).splitlines()
    assert lines[0] == ("| method | seeds | hours | to 1,000: hours · M timesteps | to 2,000: hours · "
                        "M timesteps | to 3,000: hours · M timesteps | final return |")
    assert lines[2] == ("| es | 2 | 1 | 0.75 h (0.50–1.00) · 0.75 M | 1.00 h (1.00–1.00) · 1.00 M | "
                        "n.r. (1.00–n.r.); 1 of 2 | 2,800.0 (2,500.0 – 3,100.0) |")
    assert lines[3] == ("| SB3 SAC (zoo) | 1 | 1 | 1.00 h · 1.00 M | not reached in 1 h (0 of 1) | "
                        "not reached in 1 h (0 of 1) | 1,100.0 |")
    assert len(lines) == 4


def test_report_writes_the_table_and_a_figure_per_env(tmp_path):
    results = tmp_path / "peers.json"
    results.write_text(json.dumps({"points": [*POINTS, _point("ppo", 0, 0.5, -20.5, env="pong")]}))
    report.main(["--results", str(results), "--out", str(tmp_path / "out")])
    md = (tmp_path / "out" / "peers.md").read_text()
    assert "## Hopper-v5" in md and "## ALE/Pong-v5" in md and "## Humanoid-v5" not in md
    assert "| SB3 PPO (zoo) | 1 | 1 | not reached in 1 h (0 of 1) | not reached" in md
    assert (tmp_path / "out" / "hopper.png").stat().st_size > 0
    assert (tmp_path / "out" / "pong.png").stat().st_size > 0


# ---- the plan and the run directory -------------------------------------------------------

def test_the_plan():
    runs = plan.plan()
    hopper = [(p.method, p.seed) for p in runs if p.env == "hopper"]
    assert hopper == [(m, s) for s in (0, 1, 2) for m in ("es", "ppo", "sac", "evotorch")]
    humanoid = [(p.method, p.seed) for p in runs if p.env == "humanoid"]
    assert humanoid == [("es", 0), ("ppo", 0), ("sac", 0), ("evotorch", 0),
                        ("es", 1), ("sac", 1), ("evotorch", 1)]
    assert [(p.method, p.seed, p.hours) for p in runs if p.env == "pong"] == \
        [("es", 0, 2.0), ("ppo", 0, 2.0)]
    assert {p.env: p.hours for p in runs} == {"hopper": 1.0, "humanoid": 4.0, "pong": 2.0}
    assert sum(p.hours for p in runs) == 44.0
    assert [p.env for p in runs][::7] == ["hopper", "hopper", "humanoid"]
    assert all(p.method in common.ENVS[p.env].methods for p in runs)
    assert plan.command(runs[0], Path("R")) == [
        "python", "-m", "benchmarks.peers.run", "--method", "es", "--env", "hopper", "--seed", "0",
        "--hours", "1", "--out", "R"]


def test_plan_threads():
    assert plan.parse_threads(["ppo=1", "sac=2"]) == {"ppo": 1, "sac": 2}
    with pytest.raises(SystemExit):
        plan.parse_threads(["es=1"])
    with pytest.raises(SystemExit):
        plan.parse_threads(["ppo=0"])
    runs = plan.plan()
    assert plan.command(runs[1], Path("R"), {"ppo": 1})[-2:] == ["--torch-threads", "1"]
    assert plan.command(runs[0], Path("R"), {"ppo": 1})[-1] == "R"  # es: no torch


def test_plan_status_and_listing(tmp_path, capsys):
    first, second, third, fourth = plan.plan()[:4]
    for p, hours in ((first, 1.0), (fourth, 0.005)):
        rd = common.run_dir(tmp_path, p.env, p.method, p.seed)
        common.write_json(rd / "run.json", {"hours": hours})
        common.write_json(rd / "done.json", {})
    common.write_json(common.run_dir(tmp_path, second.env, second.method, second.seed) / "run.json", {})
    assert [plan.status(p, tmp_path) for p in (first, second, third, fourth)] == \
        ["done", "unfinished", "to do", "other budget"]
    plan.main(["--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert out.startswith("21 runs, 44 hours of training; 20 not done (43 hours)")
    assert " 1. done " in out and " 2. unfinished " in out and " 3. to do " in out
    assert " 4. other budget " in out


def test_run_directory_is_refused_or_moved_aside(tmp_path):
    rd = common.run_dir(tmp_path, "hopper", "es", 0)
    run.prepare(rd, restart=False)
    assert rd.is_dir()
    (rd / "run.json").write_text("{}")
    with pytest.raises(SystemExit, match="unfinished run"):
        run.prepare(rd, restart=False)
    run.prepare(rd, restart=True)
    assert list(rd.iterdir()) == []
    assert [p.name.split(".partial-")[0] for p in rd.parent.glob("seed-0.partial-*")] == ["seed-0"]


def test_run_refuses_a_pair_without_settings(tmp_path):
    with pytest.raises(SystemExit, match="no setting"):
        run.main(["--method", "evotorch", "--env", "pong", "--seed", "0", "--hours", "1",
                  "--out", str(tmp_path)])
    assert not (tmp_path / "pong").exists()


def test_plan_runs_what_is_not_done_in_order(tmp_path, monkeypatch):
    done, partial = plan.plan()[0], plan.plan()[1]
    rd = common.run_dir(tmp_path, done.env, done.method, done.seed)
    common.write_json(rd / "run.json", {"hours": done.hours})
    common.write_json(rd / "done.json", {})
    common.write_json(common.run_dir(tmp_path, partial.env, partial.method, partial.seed) / "log.txt", {})
    calls = []
    monkeypatch.setattr(plan.subprocess, "run", lambda argv, check: calls.append(argv[1:]))
    plan.execute(tmp_path, judge=True, threads={"sac": 1})
    assert len(calls) == 2 * 20  # each run not done, then its judge
    assert calls[0][:5] == ["-m", "benchmarks.peers.run", "--method", "ppo", "--env"]
    assert calls[0][-1] == "--restart"
    assert calls[1] == ["-m", "benchmarks.peers.judge", str(common.run_dir(tmp_path, "hopper", "ppo", 0))]
    assert calls[2][-3:] == [str(tmp_path), "--torch-threads", "1"]
