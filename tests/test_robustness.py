"""Runs that survive: real `es train` processes, real worker processes, real signals."""

import csv
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ES, RecordingReporter, latest_theta, small_spec

from escli import checkpoint
from escli.checkpoint import CheckpointStore
from escli.training import run_dir_for, start_run

pytestmark = [pytest.mark.slow]

HERE = Path(__file__).resolve().parent


def job_file(tmp_path: Path, env_id="Hopper-v5", iterations=10, extra="") -> Path:
    p = tmp_path / "job.toml"
    p.write_text(f"""
name = "robust"
[env]
id = "{env_id}"
[policy]
action = "{'bins' if env_id.startswith('Hopper') else 'continuous'}"
[es]
population = 8
noise_table_size = 1048576
obs_norm_prob = 0.5
[budget]
timesteps = 0
iterations = {iterations}
[workers]
count = 2
{extra}
[eval]
every = 3
episodes = 2
[checkpoint]
every = 3
""")
    return p


def launch(job: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(HERE)}
    return subprocess.Popen([*ES, "train", job, "--out", out, "--quiet"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_line(p: subprocess.Popen, prefix: str, timeout=60) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        line = p.stdout.readline()
        if line.startswith(prefix):
            return
        assert line or p.poll() is None, f"es train ended early: {p.stderr.read()}"
    raise AssertionError(f"no line starting {prefix!r}")


def worker_pids(pid: int) -> list[int]:
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(c) for c in children
            if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


def undisturbed_theta(tmp_path: Path, env_id="Hopper-v5", iterations=10) -> np.ndarray:
    """The same job in-process on the serial backend (θ is the same for any backend)."""
    spec = small_spec(name="robust", env={"id": env_id},
                      es={"population": 8, "obs_norm_prob": 0.5},
                      budget={"iterations": iterations}, workers={"backend": "serial"},
                      eval={"every": 3, "episodes": 2}, checkpoint={"every": 3})
    start_run(spec, tmp_path / "reference", RecordingReporter())
    return latest_theta(run_dir_for(spec, tmp_path / "reference"))


def test_killed_worker_is_replaced_and_the_result_is_unchanged(tmp_path):
    p = launch(job_file(tmp_path, iterations=12), tmp_path / "out")
    wait_for_line(p, "iter 3 ")
    victim = worker_pids(p.pid)[0]
    os.kill(victim, signal.SIGKILL)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, (out, err)
    assert f"rollout worker {victim} lost" in err and "restarted" in err
    run = tmp_path / "out" / "robust" / "seed-0"
    assert latest_theta(run).tobytes() == undisturbed_theta(tmp_path, iterations=12).tobytes()


def test_an_env_that_always_crashes_stops_the_run_with_a_checkpoint(tmp_path):
    job = job_file(tmp_path, env_id="faulty_envs:Segfault-v0")
    p = launch(job, tmp_path / "out")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1, err
    assert "died 3 times on the same task" in err and "es resume" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    ckpts = CheckpointStore(tmp_path / "out" / "robust" / "seed-0" / "checkpoints", 3)
    assert ckpts.latest().state.iteration == 0


def test_a_hung_worker_is_killed_after_the_timeout_and_replaced(tmp_path):
    flag = tmp_path / "hung-once"
    job = job_file(tmp_path, env_id="faulty_envs:HangOnce-v0", iterations=4,
                   extra=f'task_timeout = 3.0\n[env.kwargs]\nflag = "{flag}"\n')
    p = launch(job, tmp_path / "out")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    hung_pid = int(flag.read_text())
    assert f"rollout worker {hung_pid} lost (no answer for 3 s)" in err
    assert not Path(f"/proc/{hung_pid}").exists()


def test_non_finite_rewards_and_observations_are_dropped_and_counted(tmp_path):
    p = launch(job_file(tmp_path, env_id="faulty_envs:NonFinite-v0", iterations=5),
               tmp_path / "out")
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    run = tmp_path / "out" / "robust" / "seed-0"
    with open(run / "progress.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["iteration"] != "0"]  # row 0: θ0's evaluation
    assert sum(int(r["dropped_pairs"]) for r in rows) > 0
    assert "non-finite returns" in err
    ck = CheckpointStore(run / "checkpoints", 3).latest()
    assert np.isfinite(ck.state.theta_d).all() and np.isfinite(ck.state.obstat.sum_o).all()
    assert all(np.isfinite(float(r["return_mean"])) for r in rows)


def test_sigterm_checkpoints_and_exits_143(tmp_path):
    p = launch(job_file(tmp_path, iterations=10_000), tmp_path / "out")
    wait_for_line(p, "iter 4 ")
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    run = tmp_path / "out" / "robust" / "seed-0"
    assert f"es resume {run}" in err
    last_row = (run / "progress.csv").read_text().splitlines()[-1]
    ck = CheckpointStore(run / "checkpoints", 3).latest()
    assert ck.state.iteration == int(last_row.split(",")[0]) >= 4


def past_newest(run: Path, at_least: int) -> int:
    """A resume target past the newest checkpoint, which the disk's speed placed
    (training.NEWEST_STATE_RATIO): at least `at_least`, two iterations past it."""
    return max(at_least, CheckpointStore(run / "checkpoints", 3).latest().state.iteration + 2)


def wait_for_newest_checkpoint(p: subprocess.Popen, run: Path, timeout=120) -> int:
    """Read `p`'s iteration lines until a checkpoint after iteration 0 is on disk; its iteration."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        line = p.stdout.readline()
        assert line or p.poll() is None, f"es train ended early: {p.stderr.read()}"
        if line.startswith("iter "):
            store = CheckpointStore(run / "checkpoints", 3)
            newest = store.latest().state.iteration if store.periodic() else 0
            if newest > 0:
                return newest
    raise AssertionError("no checkpoint after iteration 0")


def test_a_sigkilled_master_loses_at_most_the_iteration_in_flight(tmp_path):
    """`es train` itself killed (SIGKILL: a power cut, a machine shut down): with no periodic
    checkpoint due after iteration 0 (`every = 1000`), the newest state is still written between
    them, so `es resume` recomputes only what came after it and gives the uninterrupted run's θ.

    When it is written depends on the disk (once the time since the last write is
    NEWEST_STATE_RATIO times that write's cost), so the test kills once one is on disk, not at
    a fixed iteration, and resumes to two iterations past it."""
    job = job_file(tmp_path, iterations=100_000)
    job.write_text(job.read_text().replace("[checkpoint]\nevery = 3", "[checkpoint]\nevery = 1000"))
    p = launch(job, tmp_path / "out")
    run = tmp_path / "out" / "robust" / "seed-0"
    seen = wait_for_newest_checkpoint(p, run)
    p.kill()
    p.communicate(timeout=60)
    newest = CheckpointStore(run / "checkpoints", 3).latest().state.iteration
    assert 0 < seen <= newest < 1000  # a newest-state checkpoint, not a periodic one
    target = newest + 2
    r = subprocess.run([*ES, "resume", run, "--iterations", str(target), "--quiet"],
                       capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(HERE)})
    assert r.returncode == 0, r.stderr
    assert latest_theta(run).tobytes() == undisturbed_theta(tmp_path, iterations=target).tobytes()


def test_second_ctrl_c_exits_at_once_and_damages_nothing(tmp_path):
    p = launch(job_file(tmp_path, iterations=10_000), tmp_path / "out")
    wait_for_line(p, "iter 4 ")
    p.send_signal(signal.SIGINT)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert p.returncode in (130, -signal.SIGINT)
    directory = tmp_path / "out" / "robust" / "seed-0" / "checkpoints"
    for path in CheckpointStore(directory, 3).periodic():
        checkpoint.load(path)  # every checkpoint on disk verifies
    env = {**os.environ, "PYTHONPATH": str(HERE)}
    r = subprocess.run([*ES, "resume", directory.parent, "--iterations", "6", "--quiet"],
                       capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, r.stderr


def test_resume_falls_back_past_a_corrupt_checkpoint(tmp_path):
    p = launch(job_file(tmp_path, iterations=7), tmp_path / "out")
    assert p.wait(timeout=120) == 0
    run = tmp_path / "out" / "robust" / "seed-0"
    store = CheckpointStore(run / "checkpoints", 3)
    newest = store.periodic()[-1]
    newest.write_bytes(newest.read_bytes()[:1000])  # truncated
    (run / "checkpoints" / ".ckpt-00000009.npz.tmp-1").write_bytes(b"half a write")
    (run / "job.toml").write_text((run / "job.toml").read_text().replace(
        "iterations = 7", "iterations = 10"))
    r = subprocess.run([*ES, "resume", run, "--quiet"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "skipping bad checkpoint" in r.stderr and newest.name in r.stderr
    assert latest_theta(run).tobytes() == undisturbed_theta(tmp_path).tobytes()


def test_evaluate_refuses_a_checkpoint_that_does_not_fit_its_spec(tmp_path, reporter):
    spec = small_spec(budget={"iterations": 1}, workers={"backend": "serial"})
    start_run(spec, tmp_path, reporter)
    ck = CheckpointStore(run_dir_for(spec, tmp_path) / "checkpoints", 2).latest()
    wrong = ck.spec_toml.replace('id = "Hopper-v5"', 'id = "Walker2d-v5"')
    bad = tmp_path / "mismatch.npz"
    bad.write_bytes(checkpoint.encode(ck.state, ck.counters, wrong))
    r = subprocess.run([*ES, "evaluate", "--checkpoint", bad], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Walker2d-v5" in r.stderr


def test_disk_full_during_a_checkpoint_keeps_the_previous_one(tmp_path, reporter, monkeypatch):
    spec = small_spec(budget={"iterations": 6}, workers={"backend": "serial"},
                      checkpoint={"every": 2, "keep": 5})
    real_fsync, written = os.fsync, []

    def fsync(fd):  # counts checkpoint files only, not every fsync in the process
        name = os.readlink(f"/proc/self/fd/{fd}")
        if ".ckpt-" in name and ".tmp-" in name:
            written.append(name)
            if len(written) > 2:  # two checkpoints succeed, then the disk is full
                raise OSError(28, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(checkpoint.os, "fsync", fsync)
    import pytest

    from escli.errors import CheckpointError
    with pytest.raises(CheckpointError, match="No space left on device"):
        start_run(spec, tmp_path / "full", reporter)
    monkeypatch.setattr(checkpoint.os, "fsync", real_fsync)
    run = run_dir_for(spec, tmp_path / "full")
    assert len(written) == 3  # iterations 0 and 2 written, the one at 4 hit the full disk
    assert [p.name for p in CheckpointStore(run / "checkpoints", 5).periodic()] == [
        "ckpt-00000000.npz", "ckpt-00000002.npz"]
    from escli.training import resume_run
    resume_run(run, RecordingReporter())
    start_run(spec, tmp_path / "clean", RecordingReporter())
    assert latest_theta(run).tobytes() == latest_theta(run_dir_for(spec, tmp_path / "clean")).tobytes()
