"""A node that leaves mid-run, for real: `ray.cluster_utils.Cluster` runs several raylets on
this machine. Actors land on a node, the node is removed in the middle of an iteration, the
lost actors are replaced on a node added for them, and θ is what a serial run gives."""

import threading
from pathlib import Path

import pytest
from conftest import RecordingReporter, latest_theta, small_spec

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'escli[ray]')")
from ray.cluster_utils import Cluster  # noqa: E402

from escli.spec import override  # noqa: E402
from escli.training import run_dir_for, start_run  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def theta(spec, out: Path):
    return latest_theta(run_dir_for(spec, out))


class NodeLeaves(RecordingReporter):
    """After row 2: a spare node joins, and the node holding two actors leaves 0.3 s into
    iteration 3."""

    def __init__(self, cluster, leaving):
        super().__init__()
        self.cluster, self.leaving, self.removed = cluster, leaving, threading.Event()

    def iteration(self, row, counters):
        super().iteration(row, counters)
        if row["iteration"] == 2:
            self.cluster.add_node(num_cpus=2)
            self.cluster.wait_for_nodes()

            def leave():
                self.cluster.remove_node(self.leaving)
                self.removed.set()

            threading.Timer(0.3, leave).start()


@pytest.fixture
def cluster():
    """A head with 1 CPU and a node with 2 that a test may remove; the driver connected.
    The machine's own address: Ray canonicalises 127.0.0.1 to it when a driver connects."""
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1,
                                                            "include_dashboard": False})
    try:
        leaving = cluster.add_node(num_cpus=2)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False)
        yield cluster, leaving
    finally:
        ray.shutdown()
        cluster.shutdown()


def _leave_mid_run(tmp_path, cluster, workers: dict, who: str) -> None:
    """Train with `workers` while a node leaves mid-iteration; a `who` is lost and replaced,
    and θ is the serial run's."""
    cluster, leaving = cluster
    spec = small_spec(budget={"iterations": 6}, es={"population": 24},
                      workers={"backend": "ray", "task_timeout": 60.0, **workers})
    reporter = NodeLeaves(cluster, leaving)
    start_run(spec, tmp_path / "cluster", reporter)
    assert reporter.removed.is_set()
    assert any(who in w and "lost" in w for w in reporter.warnings), reporter.warnings
    start_run(override(spec, {"workers.backend": "serial"}), tmp_path / "serial",
              RecordingReporter())
    assert theta(spec, tmp_path / "cluster").tobytes() == theta(spec, tmp_path / "serial").tobytes()


def test_a_node_leaving_mid_iteration_loses_only_its_actors_tasks(tmp_path, cluster):
    # 3 actors on 3 CPUs: one on the head, two on the node that will leave
    _leave_mid_run(tmp_path, cluster, {"count": 3}, "Ray rollout actor")


def test_node_aggregators_give_the_same_theta_and_survive_a_node_leaving(tmp_path, cluster):
    """`workers.aggregate`: one aggregator per node runs the master's batches on its node's
    actors; a node that leaves mid-iteration loses only its aggregator's batches."""
    _leave_mid_run(tmp_path, cluster, {"aggregate": True}, "Ray node aggregator")
