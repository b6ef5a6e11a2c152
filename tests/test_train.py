"""The loop end to end on real MuJoCo environments and real worker processes."""

from pathlib import Path

import numpy as np
import pytest
from conftest import small_spec

from escli.checkpoint import CheckpointStore
from escli.errors import UsageError
from escli.runlog import TIME_COLUMNS, ProgressLog
from escli.spec import override
from escli.training import resume_run, run_dir_for, start_run


def final(run_dir: Path):
    ck = CheckpointStore(run_dir / "checkpoints", keep=1).latest()
    rows = [{k: v for k, v in r.items() if k not in TIME_COLUMNS}
            for r in ProgressLog(run_dir / "progress.csv").rows()]
    return ck, rows


def assert_same_run(a, b):
    (ca, ra), (cb, rb) = a, b
    assert ca.state.iteration == cb.state.iteration
    for x, y in [(ca.state.theta_d, cb.state.theta_d), (ca.state.opt.m_d, cb.state.opt.m_d),
                 (ca.state.opt.v_d, cb.state.opt.v_d),
                 (ca.state.obstat.sum_o, cb.state.obstat.sum_o),
                 (ca.state.obstat.sumsq_o, cb.state.obstat.sumsq_o)]:
        assert x.tobytes() == y.tobytes()
    assert ca.state.obstat.count == cb.state.obstat.count
    assert ca.state.episode_cap == cb.state.episode_cap
    assert ra == rb


def test_same_theta_with_one_or_two_workers_and_serial(tmp_path, reporter):
    runs = []
    for out, backend, workers in [("w1", "local", 1), ("w2", "local", 2), ("s", "serial", 1)]:
        spec = small_spec(workers={"backend": backend, "count": workers})
        start_run(spec, tmp_path / out, reporter)
        runs.append(final(run_dir_for(spec, tmp_path / out)))
    assert runs[0][0].state.obstat.count > 1  # statistics were gathered, so they are compared
    assert_same_run(runs[0], runs[1])
    assert_same_run(runs[0], runs[2])


def test_reward_shift_logs_the_environments_returns_and_keeps_theta_across_workers(
        tmp_path, reporter):
    """es.reward_shift = 1 on Hopper: the same θ with 1 and 2 workers; row 1's population
    returns (θ₀'s pairs, the same rollouts as unshifted) and θ₀'s evaluation are the unshifted
    run's, so nothing logged is shifted; θ after the first update is not (the ranking moved)."""
    runs = {}
    for name, shift, workers in [("plain", 0.0, 1), ("w1", 1.0, 1), ("w2", 1.0, 2)]:
        spec = small_spec(es={"reward_shift": shift}, workers={"count": workers},
                          budget={"iterations": 2}, eval={"every": 1, "episodes": 2})
        start_run(spec, tmp_path / name, reporter)
        runs[name] = final(run_dir_for(spec, tmp_path / name))
    assert_same_run(runs["w1"], runs["w2"])
    (plain_ck, plain), (shifted_ck, shifted) = runs["plain"], runs["w1"]
    assert shifted[0] == plain[0]  # θ₀'s evaluation
    for key in ("return_mean", "return_max", "return_min", "episode_len_mean"):
        assert shifted[1][key] == plain[1][key], key
    assert float(shifted[1]["return_mean"]) > 0.5 * float(shifted[1]["episode_len_mean"])
    assert shifted[1]["theta_norm"] != plain[1]["theta_norm"]
    assert plain_ck.state.theta_d.tobytes() != shifted_ck.state.theta_d.tobytes()


def test_exact_resume(tmp_path, reporter):
    spec = small_spec(budget={"iterations": 6}, checkpoint={"every": 4, "keep": 2})
    start_run(spec, tmp_path / "once", reporter)
    # the same job, stopped at 3 (a checkpoint is written when the budget ends), then resumed
    start_run(override(spec, {"budget.iterations": 3}), tmp_path / "twice", reporter)
    run_dir = run_dir_for(spec, tmp_path / "twice")
    (run_dir / "job.toml").write_text((run_dir / "job.toml").read_text().replace(
        "iterations = 3", "iterations = 6"))
    summary = resume_run(run_dir, reporter)
    assert summary.iterations == 6
    assert_same_run(final(run_dir_for(spec, tmp_path / "once")), final(run_dir))
    assert [int(r["iteration"]) for r in final(run_dir)[1]] == [0, 1, 2, 3, 4, 5, 6]


def test_resume_after_a_lost_iteration_recomputes_it(tmp_path, reporter):
    """Rows written after the newest checkpoint are dropped and recomputed, not duplicated."""
    spec = small_spec(budget={"iterations": 4}, checkpoint={"every": 2, "keep": 3})
    start_run(spec, tmp_path / "once", reporter)
    run_dir = run_dir_for(spec, tmp_path / "crashed")
    start_run(override(spec, {"budget.iterations": 3}), tmp_path / "crashed", reporter)
    (run_dir / "checkpoints" / "ckpt-00000003.npz").unlink()  # as if killed before writing it
    (run_dir / "job.toml").write_text((run_dir / "job.toml").read_text().replace(
        "iterations = 3", "iterations = 4"))
    resume_run(run_dir, reporter)
    assert_same_run(final(run_dir_for(spec, tmp_path / "once")), final(run_dir))


def test_a_run_stopped_during_theta0s_evaluation_resumes_with_row_0(tmp_path, reporter,
                                                                    monkeypatch):
    """A signal during θ0's evaluation: the loop checkpoints iteration 0 without row 0, and
    `es resume` evaluates θ0 then, so the run is the uninterrupted one."""
    import signal

    from escli import training as train
    from escli.errors import Interrupted
    from escli.interrupts import Signalled

    spec = small_spec(budget={"iterations": 2})
    start_run(spec, tmp_path / "once", reporter)
    real = train.Trainer._evaluate_if_due

    def interrupted(self, st, c):
        if st.iteration == 0:
            raise Signalled(signal.SIGTERM)
        return real(self, st, c)

    monkeypatch.setattr(train.Trainer, "_evaluate_if_due", interrupted)
    with pytest.raises(Interrupted):
        start_run(spec, tmp_path / "stopped", reporter)
    monkeypatch.setattr(train.Trainer, "_evaluate_if_due", real)
    run_dir = run_dir_for(spec, tmp_path / "stopped")
    assert ProgressLog(run_dir / "progress.csv").rows() == []
    resume_run(run_dir, reporter)
    assert_same_run(final(run_dir_for(spec, tmp_path / "once")), final(run_dir))
    assert [int(r["iteration"]) for r in final(run_dir)[1]] == [0, 1, 2]


def test_train_refuses_an_existing_run(tmp_path, reporter):
    spec = small_spec(budget={"iterations": 1})
    start_run(spec, tmp_path, reporter)
    with pytest.raises(UsageError, match="es resume"):
        start_run(spec, tmp_path, reporter)


def test_counters_and_rows(tmp_path, reporter):
    spec = small_spec(budget={"iterations": 4}, eval={"every": 2, "episodes": 3},
                      es={"episode_cap": "adaptive"})
    summary = start_run(spec, tmp_path, reporter)
    rows = reporter.rows
    assert [r["iteration"] for r in rows] == [0, 1, 2, 3, 4]  # row 0: θ0's evaluation
    assert rows[0]["eval_return_mean"] is not None and rows[0]["return_mean"] is None
    assert rows[1]["eval_return_mean"] is None and rows[2]["eval_return_mean"] is not None
    # every step is counted: 2 rollouts per pair, plus the evaluation episodes (θ0's too)
    assert summary.counters.episodes == 4 * 2 * 6 + 3 * 3
    assert rows[0]["timesteps"] == int(rows[0]["eval_len_mean"] * 3)
    assert rows[1]["episode_cap"] is None and rows[2]["episode_cap"] == int(
        2 * rows[1]["episode_len_mean"])
    logged = ProgressLog(run_dir_for(spec, tmp_path) / "progress.csv").rows()
    assert [int(r["iteration"]) for r in logged] == [0, 1, 2, 3, 4]
    assert (run_dir_for(spec, tmp_path) / "checkpoints" / "best.npz").is_file()


def test_categorical_policy_on_a_discrete_env(tmp_path, reporter):
    spec = small_spec(env={"id": "CartPole-v1"}, policy={"action": "categorical"},
                      workers={"backend": "serial"})
    summary = start_run(spec, tmp_path, reporter)
    assert summary.iterations == 4 and np.isfinite(reporter.rows[-1]["return_mean"])


@pytest.mark.slow
def test_inverted_pendulum_learns_within_a_step_budget(tmp_path, reporter):
    """A small ES solves InvertedPendulum-v5 (eval return ≥ 950) within 500k timesteps."""
    spec = small_spec(
        name="ip", env={"id": "InvertedPendulum-v5"}, policy={"action": "continuous"},
        es={"population": 20, "obs_norm_prob": 0.01},
        budget={"timesteps": 500_000, "iterations": 0},
        workers={"count": 2}, eval={"every": 5, "episodes": 5}, checkpoint={"every": 50},
    )
    summary = start_run(spec, tmp_path, reporter)
    assert summary.counters.best_eval >= 950, [r["eval_return_mean"] for r in reporter.rows]


def test_early_evaluations_then_every(tmp_path, reporter):
    spec = small_spec(budget={"iterations": 7}, eval={"every": 3, "episodes": 1, "early": 2})
    start_run(spec, tmp_path, reporter)
    assert [r["iteration"] for r in reporter.rows if r["eval_return_mean"] is not None] == [
        0, 1, 2, 3, 6]
    spec = small_spec(name="no-initial", budget={"iterations": 2},
                      eval={"every": 2, "episodes": 1, "initial": False})
    rep = type(reporter)()
    start_run(spec, tmp_path, rep)
    assert [r["iteration"] for r in rep.rows] == [1, 2]


def test_checkpoints_record_versions_and_resume_warns_when_they_differ(tmp_path, reporter,
                                                                      monkeypatch):
    import escli.checkpoint as ck

    spec = small_spec(budget={"iterations": 1})
    start_run(spec, tmp_path, reporter)
    run_dir = run_dir_for(spec, tmp_path)
    saved = CheckpointStore(run_dir / "checkpoints", 2).latest()
    assert saved.software["numpy"] == np.__version__ and saved.software["machine"]["cores"] >= 1
    other = {**ck.software(), "numpy": "0.0.1"}
    monkeypatch.setattr(ck, "software", lambda: other)
    resume_run(run_dir, reporter, iterations=2)
    assert any(f"numpy {np.__version__} → 0.0.1" in w for w in reporter.warnings), reporter.warnings


def test_local_batches_give_the_theta_of_serial(tmp_path, reporter):
    spec = small_spec(es={"population": 7}, workers={"backend": "serial"})
    start_run(spec, tmp_path / "serial", reporter)
    batched = override(spec, {"workers.backend": "local", "workers.count": 2, "workers.batch": 3})
    start_run(batched, tmp_path / "batched", reporter)
    assert_same_run(final(run_dir_for(spec, tmp_path / "serial")),
                    final(run_dir_for(spec, tmp_path / "batched")))


@pytest.mark.parametrize("totals, expected", [
    ((99, 3, 1.0, 5_999.9), None),
    ((99, 3, 1.0, 6_000.0), "evaluation return 6000.0 ≥ 6000"),
    ((99, 3, 1.0, None), None),  # no evaluation yet
    ((100, 3, 1.0, 6_500.0), "timesteps budget (100)"),  # the budgets are named first
])
def test_budget_spent_by_an_evaluation_return(totals, expected):
    budget = small_spec(budget={"timesteps": 100, "iterations": 0, "eval_return": 6000}).budget
    assert budget.spent(*totals) == expected
    assert small_spec().budget.spent(99, 3, 1.0, 1e9) is None  # no eval_return: no such stop


def test_a_run_stops_at_its_first_evaluation_at_or_above_eval_return(tmp_path, reporter):
    """The same run with `budget.eval_return` set to a return it reaches at iteration k stops
    right after k, with the rows of the run without it; `es status` calls it finished and a
    resume with more iterations stops at once."""
    from escli.status import run_status

    base = dict(budget={"iterations": 6}, eval={"every": 1, "episodes": 1, "initial": False},
                workers={"backend": "serial"})
    start_run(small_spec(**base), tmp_path / "plain", reporter)
    plain = final(run_dir_for(small_spec(**base), tmp_path / "plain"))[1]
    evals = [float(r["eval_return_mean"]) for r in plain]  # iterations 1, 2, …, 6
    target = max(evals[:4])
    k = evals.index(target) + 1  # at most 4, before the iteration budget
    spec = small_spec(**{**base, "budget": {"iterations": 6, "eval_return": target}})
    summary = start_run(spec, tmp_path / "target", reporter)
    run = run_dir_for(spec, tmp_path / "target")
    assert summary.iterations == k and summary.stopped_by.startswith("evaluation return")
    assert final(run)[1] == plain[:k]
    assert run_status(run).state == "finished"
    assert resume_run(run, reporter, iterations=10).iterations == k


def test_evaluations_record_the_share_of_episodes_that_reach_the_time_limit(tmp_path, reporter):
    """`eval_full_share`, hand-computed from the episode lengths and the env's limit: 2 of 4
    episodes at the limit of 3 steps is 0.5; a run on CartPole-v1 (limit 500) logs it."""
    from escli.training import Evaluated

    lengths = np.array([3, 1, 3, 2])
    got = Evaluated(np.zeros(4), lengths, np.zeros(4), False, 3).columns()["eval_full_share"]
    assert got == 0.5
    assert Evaluated(np.zeros(4), lengths, np.zeros(4), False).columns()["eval_full_share"] is None
    spec = small_spec(env={"id": "CartPole-v1"}, policy={"action": "categorical"},
                      workers={"backend": "serial"}, eval={"every": 2, "episodes": 3})
    start_run(spec, tmp_path, reporter)
    for r in ProgressLog(run_dir_for(spec, tmp_path) / "progress.csv").rows():
        if r["eval_return_mean"]:
            share = float(r["eval_full_share"])  # k of the 3 episodes
            assert round(share * 3, 9) in (0, 1, 2, 3)
            assert (share == 1) == (float(r["eval_len_mean"]) == 500)
        else:
            assert r["eval_full_share"] == ""


def test_a_run_started_before_a_column_existed_keeps_its_header(tmp_path, reporter):
    """A progress.csv without `eval_full_share` (a run from before it) resumes with its own
    header: every row has as many cells as the header, and the old rows are unchanged."""
    import csv

    spec = small_spec(budget={"iterations": 2})
    start_run(spec, tmp_path, reporter)
    run = run_dir_for(spec, tmp_path)
    path = run / "progress.csv"
    with open(path, newline="", encoding="utf-8") as f:
        old = [{k: v for k, v in r.items() if k != "eval_full_share"} for r in csv.DictReader(f)]
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(old[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(old)
    resume_run(run, reporter, iterations=4)
    with open(path, newline="", encoding="utf-8") as f:
        table = list(csv.reader(f))
    assert table[0] == list(old[0]) and {len(row) for row in table} == {len(table[0])}
    assert [dict(zip(table[0], row, strict=True)) for row in table[1:len(old) + 1]] == old
    assert len(table) == 1 + 5


def test_held_is_the_best_score_kept_for_eval_streak_evaluations_in_a_row():
    """Hand-computed: [5, 9, 7, 3, 8] holds 9 for one evaluation, 7 for two (9, 7), 5 for
    three (5, 9, 7), 3 for five; too few evaluations hold nothing."""
    evals = [5.0, 9.0, 7.0, 3.0, 8.0]
    held = {k: small_spec(budget={"eval_return": 6, "eval_streak": k}).budget.held(evals)
            for k in (1, 2, 3, 5, 6)}
    assert held == {1: 9.0, 2: 7.0, 3: 5.0, 5: 3.0, 6: None}


def test_a_run_with_an_eval_streak_stops_at_its_first_streak_at_or_above_eval_return(
        tmp_path, reporter):
    """eval_streak = 2: the run stops right after the first two evaluations in a row at or
    above the target, with the rows of the run without it; `es status` calls it finished."""
    from escli.status import run_status

    base = dict(budget={"iterations": 8}, eval={"every": 1, "episodes": 1, "initial": False},
                workers={"backend": "serial"})
    start_run(small_spec(**base), tmp_path / "plain", reporter)
    plain = final(run_dir_for(small_spec(**base), tmp_path / "plain"))[1]
    evals = [float(r["eval_return_mean"]) for r in plain]  # iterations 1, …, 8
    target = max(min(evals[i], evals[i + 1]) for i in range(5))  # held at or before iteration 6
    k = next(i for i in range(7) if min(evals[i], evals[i + 1]) >= target) + 2
    spec = small_spec(**{**base, "budget": {"iterations": 8, "eval_return": target,
                                             "eval_streak": 2}})
    summary = start_run(spec, tmp_path / "streak", reporter)
    run = run_dir_for(spec, tmp_path / "streak")
    assert summary.iterations == k and "2 evaluations in a row" in summary.stopped_by
    assert final(run)[1] == plain[:k]
    assert run_status(run).state == "finished"
    assert resume_run(run, reporter, iterations=10).iterations == k
