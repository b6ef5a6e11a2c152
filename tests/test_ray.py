"""The Ray backend on a real local Ray instance: same θ as local, actor deaths, resume across
backends, the CLI joining a cluster and starting its own."""

import os
import signal
import subprocess
from pathlib import Path

import pytest
from conftest import ES, RecordingReporter, latest_theta, small_spec, tiny_job_text

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'escli[ray]')")

from escli.spec import override  # noqa: E402
from escli.training import resume_run, run_dir_for, start_run  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.slow]

TINY = tiny_job_text(budget="timesteps = 0\niterations = 2", workers=2)


def theta(spec, out: Path):
    return latest_theta(run_dir_for(spec, out))


def test_cli_starts_its_own_local_ray_instance(tmp_path):
    """Runs before the shared instance exists: `--backend ray` with no address starts one."""
    job = tmp_path / "tiny.toml"
    job.write_text(TINY)
    r = subprocess.run([*ES, "train", job, "--backend", "ray", "--out", tmp_path, "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert 'backend = "ray"' in (tmp_path / "tiny" / "seed-0" / "job.toml").read_text()


def _listening(pids: set[int]) -> list[tuple[str, str]]:
    """(local address, process) of every listening TCP socket of `pids` (`ss -ltnp`)."""
    import re

    out = subprocess.run(["ss", "-Htlnp"], capture_output=True, text=True, check=True).stdout
    found = []
    for line in out.splitlines():
        fields = line.split()
        for name, pid in re.findall(r'\("([^"]+)",pid=(\d+)', line):
            if int(pid) in pids:
                found.append((fields[3], name))
    return found


def test_a_local_ray_instance_listens_beyond_loopback(tmp_path):
    """What EXPOSED says, measured: during `es train --backend ray` (a local instance started on
    127.0.0.1), Ray's processes listen on addresses other than the loopback. If a Ray release
    binds them all to 127.0.0.1, this fails: then drop the warning and update docs/cluster.md."""
    from escli.backends.ray_backend import EXPOSED

    job = tmp_path / "tiny.toml"
    job.write_text(tiny_job_text(budget="timesteps = 0\niterations = 200", workers=2))
    p = subprocess.Popen([*ES, "train", job, "--backend", "ray", "--out", tmp_path, "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in p.stdout:  # iterations are running: the actors are up
            if line.startswith("iter 3 "):
                break
        family = _descendants(p.pid) | {p.pid}
        sockets = _listening(family)
    finally:
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=120)
    assert EXPOSED in err.replace("\n", " ") or EXPOSED[:60] in err
    names = {name for _, name in sockets}
    assert {"gcs_server", "raylet"} <= names, sockets
    beyond = [(a, n) for a, n in sockets if not a.startswith(("127.0.0.1:", "[::1]:"))]
    assert beyond, sockets


def _descendants(pid: int) -> set[int]:
    out = subprocess.run(["ps", "-eo", "pid=,ppid="], capture_output=True, text=True).stdout
    children: dict[int, list[int]] = {}
    for line in out.splitlines():
        c, parent = map(int, line.split())
        children.setdefault(parent, []).append(c)
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in found:
                found.add(c)
                todo.append(c)
    return found


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1",
             log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def test_ray_gives_the_theta_of_local(tmp_path, cluster):
    spec = small_spec(workers={"backend": "local", "count": 2})
    start_run(spec, tmp_path / "local", RecordingReporter())
    on_ray = override(spec, {"workers.backend": "ray"})
    start_run(on_ray, tmp_path / "ray", RecordingReporter())
    assert theta(spec, tmp_path / "local").tobytes() == theta(spec, tmp_path / "ray").tobytes()


def test_batched_tasks_give_the_theta_of_unbatched(tmp_path, cluster):
    """Pairs travel 3 (or the automatic number) to a message; θ is the serial run's."""
    spec = small_spec(es={"population": 10}, workers={"backend": "serial"})
    start_run(spec, tmp_path / "serial", RecordingReporter())
    for batch in (3, 0):
        on_ray = override(spec, {"workers.backend": "ray", "workers.count": 2,
                                 "workers.batch": batch})
        start_run(on_ray, tmp_path / f"ray-{batch}", RecordingReporter())
        assert theta(spec, tmp_path / "serial").tobytes() == theta(
            spec, tmp_path / f"ray-{batch}").tobytes()


class KillAnActor(RecordingReporter):
    """Kills one rollout actor's process (SIGKILL) after the second iteration."""

    def iteration(self, row, counters):
        super().iteration(row, counters)
        if row["iteration"] == 2:
            pids = [int(p.name) for p in Path("/proc").iterdir() if p.name.isdigit()
                    and b"ray::_Actor" in _cmdline(p)]
            assert pids, "no Ray actor process found"
            os.kill(pids[0], signal.SIGKILL)


def _cmdline(p: Path) -> bytes:
    try:
        return (p / "cmdline").read_bytes()
    except OSError:
        return b""


def test_a_killed_actor_is_replaced_and_theta_is_unchanged(tmp_path, cluster):
    spec = small_spec(budget={"iterations": 5}, workers={"backend": "ray", "count": 2,
                                                          "batch": 2})
    reporter = KillAnActor()  # a lost actor loses its batches, which run again
    start_run(spec, tmp_path / "killed", reporter)
    assert any("Ray rollout actor" in w and "restarted" in w for w in reporter.warnings)
    start_run(override(spec, {"workers.backend": "serial"}), tmp_path / "calm",
              RecordingReporter())
    assert theta(spec, tmp_path / "killed").tobytes() == theta(spec, tmp_path / "calm").tobytes()


def test_resume_moves_between_backends(tmp_path, cluster):
    spec = small_spec(budget={"iterations": 4}, checkpoint={"every": 2, "keep": 2})
    start_run(spec, tmp_path / "once", RecordingReporter())
    start_run(override(spec, {"budget.iterations": 2}), tmp_path / "moved",
              RecordingReporter())
    run = run_dir_for(spec, tmp_path / "moved")
    resume_run(run, RecordingReporter(), iterations=4, overrides=['workers.backend="ray"'])
    assert 'backend = "ray"' in (run / "job.toml").read_text()
    assert theta(spec, tmp_path / "once").tobytes() == theta(spec, tmp_path / "moved").tobytes()


def test_cli_joins_an_existing_cluster(tmp_path, cluster):
    """The `es train` process is a driver of *this* cluster (its GCS job table names its pid):
    with `--address` ignored it would start a Ray instance of its own and not appear there."""
    import ray._private.state as ray_state

    job = tmp_path / "tiny.toml"
    job.write_text(TINY)
    p = subprocess.Popen([*ES, "train", job, "--backend", "ray", "--address", cluster, "--out",
                          tmp_path, "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    _, err = p.communicate(timeout=300)
    assert p.returncode == 0, err[-3000:]
    assert [j for j in ray_state.jobs() if j["DriverPid"] == p.pid], ray_state.jobs()
