"""One writer, one history: the run-directory lock, the job-file check on resume, evaluation
records that a look does not rewrite, and the disk and signal gaps (real processes, real files).
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ES, RecordingReporter, latest_theta, small_spec
from test_robustness import job_file, launch, past_newest, wait_for_line
from test_train import final

from escli import checkpoint, runlog
from escli.checkpoint import CheckpointStore
from escli.errors import DiskError, Interrupted
from escli.reporting import load_run
from escli.training import resume_run, run_dir_for, start_run

HERE = Path(__file__).resolve().parent


def es(*args, timeout=120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(HERE)}
    return subprocess.run([*ES, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env=env)


def wait_for_lock(run: Path, pid: int, timeout=60) -> None:
    deadline = time.time() + timeout
    lock = run / ".lock"
    while time.time() < deadline:
        if lock.is_file() and f'"pid": {pid}' in lock.read_text():
            return
        time.sleep(0.05)
    raise AssertionError(f"process {pid} never took {lock}")


def hold_lock(run: Path) -> subprocess.Popen:
    """A real process that holds `run`'s lock (as a running `es resume` does) until killed."""
    code = ("import sys, time; from pathlib import Path; from escli import runlock\n"
            "p = Path(sys.argv[1]); p.mkdir(parents=True, exist_ok=True)\n"
            "with runlock.holding(p, print):\n    print('locked', flush=True); time.sleep(120)\n")
    p = subprocess.Popen([sys.executable, "-c", code, str(run)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_two_resumes_at_once_one_is_refused_and_the_run_is_one_uninterrupted_run(tmp_path):
    job = job_file(tmp_path, iterations=2)
    assert es("train", job, "--out", tmp_path / "out", "--quiet").returncode == 0
    run = tmp_path / "out" / "robust" / "seed-0"
    first = subprocess.Popen([*ES, "resume", run, "--iterations", "40", "--quiet"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wait_for_lock(run, first.pid)
    second = es("resume", run, "--iterations", "40", "--quiet")
    still_running = first.poll() is None
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert still_running, "the first resume ended before the second tried: the test proved nothing"
    assert second.returncode == 2 and "Traceback" not in second.stderr
    assert len(second.stderr.strip().splitlines()) == 1
    assert f"another es process is writing this run (pid {first.pid} on " in second.stderr
    assert len(runlog.history(run)) == 1  # only the first resume ran
    assert not (run / ".lock").exists()  # released cleanly: the file is gone
    spec = small_spec(name="robust", es={"population": 8, "obs_norm_prob": 0.5},
                      budget={"iterations": 40}, workers={"backend": "serial"},
                      eval={"every": 3, "episodes": 2}, checkpoint={"every": 3})
    start_run(spec, tmp_path / "once", RecordingReporter())
    (a, rows_a), (b, rows_b) = final(run), final(run_dir_for(spec, tmp_path / "once"))
    assert a.state.theta_d.tobytes() == b.state.theta_d.tobytes()
    assert rows_a == rows_b and [int(r["iteration"]) for r in rows_a] == list(range(41))


def test_a_lock_left_by_a_killed_train_is_taken_over(tmp_path):
    p = launch(job_file(tmp_path, iterations=10_000), tmp_path / "out")
    wait_for_line(p, "iter 4 ")
    run = tmp_path / "out" / "robust" / "seed-0"
    assert f'"pid": {p.pid}' in (run / ".lock").read_text()
    p.kill()  # SIGKILL: no handler runs, the lock file still names the dead process
    p.wait(timeout=30)
    assert f'"pid": {p.pid}' in (run / ".lock").read_text()
    target = past_newest(run, 8)
    r = es("resume", run, "--iterations", target, "--quiet")
    assert r.returncode == 0, r.stderr
    assert f"took over the lock of a writer that is gone (pid {p.pid} on " in r.stderr
    rows = final(run)[1]
    assert [int(x["iteration"]) for x in rows] == list(range(target + 1))


def test_train_seeds_refuses_when_one_seed_directory_is_locked(tmp_path):
    job = tmp_path / "job.toml"
    job.write_text(job_file(tmp_path, iterations=2).read_text())
    holder = hold_lock(tmp_path / "out" / "robust" / "seed-1")
    try:
        r = es("train", job, "--seeds", "0-2", "--out", tmp_path / "out", "--quiet")
    finally:
        holder.kill()
        holder.wait()
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"pid {holder.pid}" in r.stderr and "seed-1" in r.stderr
    assert not (tmp_path / "out" / "robust" / "seed-0").exists()  # nothing was trained


def test_a_changed_job_file_is_refused_listing_each_key_unless_accepted(tmp_path):
    job = job_file(tmp_path, iterations=2)
    assert es("train", job, "--out", tmp_path / "out", "--quiet").returncode == 0
    run = tmp_path / "out" / "robust" / "seed-0"
    before = {p: p.read_bytes() for p in [run / "progress.csv", *run.glob("checkpoints/*")]}
    text = (run / "job.toml").read_text()
    assert "sigma = 0.02\n" in text
    (run / "job.toml").write_text(text.replace("sigma = 0.02\n", "sigma = 0.05\n"))
    r = es("resume", run, "--iterations", "4", "--set", "es.l2_coeff=0.01", "--quiet")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "es.sigma: 0.02 → 0.05" in r.stderr and "es.l2_coeff: 0.005 → 0.01" in r.stderr
    assert "--accept-changes" in r.stderr and "budget" not in r.stderr.split("shape θ")[1]
    assert {p: p.read_bytes() for p in before} == before and not runlog.history(run)
    (run / "job.toml").write_text(text)  # keys that cannot change θ change freely
    r = es("resume", run, "--iterations", "3", "--set", "workers.task_timeout=60",
           "--set", "eval.every=1", "--quiet")
    assert r.returncode == 0, r.stderr
    text = (run / "job.toml").read_text()
    (run / "job.toml").write_text(text.replace("sigma = 0.02\n", "sigma = 0.05\n"))
    r = es("resume", run, "--iterations", "4", "--accept-changes", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "accepted es.sigma: 0.02 → 0.05 from iteration 3" in r.stderr
    history = runlog.history(run)
    assert [h["accepted"] for h in history] == [[], ["es.sigma"]]
    assert history[1]["changes"] == {"es.sigma": [0.02, 0.05], "budget.iterations": [3, 4]}
    assert history[1]["iteration"] == 3
    assert set(history[0]["changes"]) == {"budget.iterations", "workers.task_timeout",
                                          "eval.every"}
    assert load_run(run).changed == [(3, "es.sigma")]
    from escli.reporting import build

    runs_table = build(tmp_path / "out").tables.table1_runs
    assert [row[2] for row in runs_table.rows] == ["0 (changed at resume: es.sigma at iteration 3)"]
    assert "sigma = 0.05" in CheckpointStore(run / "checkpoints", 1).latest().spec_toml
    assert es("resume", run, "--iterations", "5", "--quiet").returncode == 0  # now the record


def test_a_resume_may_rename_a_run_and_its_theta_is_the_unrenamed_ones(tmp_path):
    """`name` is the run's label, drawn on by nothing: it changes freely (no --accept-changes),
    is recorded, and the renamed run's θ is the one the unrenamed run reaches."""
    job = job_file(tmp_path, iterations=2)
    for out in ("a", "b"):
        assert es("train", job, "--out", tmp_path / out, "--quiet").returncode == 0
    run_a, run_b = (tmp_path / out / "robust" / "seed-0" for out in ("a", "b"))
    r = es("resume", run_a, "--iterations", "3", "--set", "name=renamed", "--quiet")
    assert r.returncode == 0, r.stderr
    assert es("resume", run_b, "--iterations", "3", "--quiet").returncode == 0
    assert "name = \"renamed\"" in (run_a / "job.toml").read_text()
    history = runlog.history(run_a)
    assert history[0]["changes"]["name"] == ["robust", "renamed"] and history[0]["accepted"] == []
    assert load_run(run_a).name == "renamed" and load_run(run_a).changed == []
    assert np.array_equal(latest_theta(run_a), latest_theta(run_b))


def test_evaluate_writes_a_record_only_when_none_or_the_same_protocol_or_save(tmp_path):
    job = job_file(tmp_path, iterations=2)
    assert es("train", job, "--out", tmp_path / "out", "--quiet").returncode == 0
    run = tmp_path / "out" / "robust" / "seed-0"
    record = run / "evaluation.json"
    r = es("evaluate", "--checkpoint", run, "--episodes", "2")
    assert r.returncode == 0 and f"wrote {record}" in r.stderr
    kept = record.read_bytes()
    r = es("evaluate", "--checkpoint", run, "--episodes", "3", "--seed", "9876", "--json")
    assert r.returncode == 0 and record.read_bytes() == kept
    assert "left" in r.stderr and "2 episodes with --seed 0" in r.stderr and "--save" in r.stderr
    assert json.loads(r.stdout)["episodes"] == 3 and json.loads(r.stdout)["seed"] == 9876
    r = es("evaluate", "--checkpoint", run, "--episodes", "2")  # the record's own protocol
    assert r.returncode == 0 and f"{record}: the same returns as recorded" in r.stderr
    assert record.read_bytes() == kept
    r = es("evaluate", "--checkpoint", run, "--episodes", "2", "--seed", "5", "--save")
    assert r.returncode == 0 and f"replaced {record} (--save)" in r.stderr
    r = es("evaluate", "--checkpoint", run, "--episodes", "2", "--seed", "5")  # now its own
    assert r.returncode == 0 and "the same returns as recorded" in r.stderr
    r = es("evaluate", "--checkpoint", run, "--episodes", "3", "--seed", "9876", "--save")
    assert r.returncode == 0 and f"replaced {record} (--save)" in r.stderr
    assert json.loads(record.read_text())["episodes"] == 3


def _failing_fsync(monkeypatch, name_part: str, after: int = 0):
    """os.fsync raising ENOSPC for files whose name has `name_part`, after `after` good ones."""
    real, seen = os.fsync, []

    def fsync(fd):
        name = os.readlink(f"/proc/self/fd/{fd}")
        if name_part in name:
            seen.append(name)
            if len(seen) > after:
                raise OSError(28, "No space left on device")
        real(fd)

    monkeypatch.setattr(checkpoint.os, "fsync", fsync)
    return real


def test_a_failed_progress_row_is_one_line_and_leaves_no_half_row(tmp_path, monkeypatch):
    spec = small_spec(budget={"iterations": 6}, workers={"backend": "serial"},
                      checkpoint={"every": 2, "keep": 5})
    real = _failing_fsync(monkeypatch, "progress.csv", after=4)  # header, rows 0-2; 3 fails
    with pytest.raises(DiskError, match="progress.csv: cannot write iteration 3's row "
                                        r"\(No space left on device\); no half row is left; "
                                        "stopped after iteration 2, checkpoint written"):
        start_run(spec, tmp_path / "full", RecordingReporter())
    monkeypatch.setattr(checkpoint.os, "fsync", real)
    run = run_dir_for(spec, tmp_path / "full")
    lines = (run / "progress.csv").read_text().splitlines()
    assert len(lines) == 4 and all(line.count(",") == lines[0].count(",") for line in lines)
    resume_run(run, RecordingReporter())
    start_run(spec, tmp_path / "clean", RecordingReporter())
    assert final(run)[0].state.theta_d.tobytes() == \
        final(run_dir_for(spec, tmp_path / "clean"))[0].state.theta_d.tobytes()
    assert final(run)[1] == final(run_dir_for(spec, tmp_path / "clean"))[1]


def test_a_failed_evaluation_record_is_one_line_and_keeps_the_old_one(tmp_path, monkeypatch):
    from escli import evaluation as ev

    spec = small_spec(budget={"iterations": 1}, workers={"backend": "serial"})
    start_run(spec, tmp_path, RecordingReporter())
    run = run_dir_for(spec, tmp_path)
    result = ev.evaluate(run, 1)
    ev.save_to(result, run)
    kept = (run / "evaluation.json").read_bytes()
    _failing_fsync(monkeypatch, "evaluation.json")
    with pytest.raises(DiskError, match=r"evaluation.json \(No space left on device\)"):
        ev.record(ev.evaluate(run, 2), run, save=True, candidate=True)
    assert (run / "evaluation.json").read_bytes() == kept
    assert not list(run.glob(".evaluation.json.tmp-*"))


class _SignalOnNewBest(RecordingReporter):
    """SIGTERMs its own process as the row of the first new best evaluation after θ₀ is shown,
    the moment between a row and best.npz in the loop before they were committed together."""

    def iteration(self, row, counters):
        super().iteration(row, counters)
        if row["iteration"] > 0 and counters.best_iteration == row["iteration"]:
            os.kill(os.getpid(), signal.SIGTERM)


def test_best_npz_agrees_with_the_checkpoint_after_a_signal(tmp_path):
    spec = small_spec(budget={"iterations": 30}, workers={"backend": "serial"},
                      eval={"every": 1, "episodes": 2}, checkpoint={"every": 100})
    with pytest.raises(Interrupted):
        start_run(spec, tmp_path, _SignalOnNewBest())
    store = CheckpointStore(run_dir_for(spec, tmp_path) / "checkpoints", 1)
    latest = store.latest()
    best = checkpoint.load(store.directory / "best.npz")
    assert latest.counters["best_iteration"] == latest.state.iteration > 0
    assert best.state.iteration == latest.state.iteration
    assert best.counters["best_eval"] == latest.counters["best_eval"]


def test_non_finite_evaluation_episodes_are_counted_and_left_out_of_the_mean(tmp_path):
    reporter = RecordingReporter()
    spec = small_spec(env={"id": "faulty_envs:NonFinite-v0"}, policy={"action": "continuous"},
                      budget={"iterations": 3}, workers={"backend": "serial"},
                      eval={"every": 1, "episodes": 12, "initial": True})
    start_run(spec, tmp_path, reporter)
    noted = [w for w in reporter.warnings if "evaluation episodes had a non-finite return" in w]
    assert noted, reporter.warnings
    rows = final(run_dir_for(spec, tmp_path))[1]
    assert all(np.isfinite(float(r["eval_return_mean"])) for r in rows)
