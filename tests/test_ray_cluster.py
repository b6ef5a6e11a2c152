"""A node that leaves mid-run, for real: `ray.cluster_utils.Cluster` runs several raylets on
this machine. Actors land on a node, the node is removed in the middle of an iteration, the
lost actors are replaced on a node added for them, and θ is what a serial run gives."""

import threading
from pathlib import Path

import pytest
from conftest import RecordingReporter, small_spec

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'escli[ray]')")
from ray.cluster_utils import Cluster  # noqa: E402

from escli.checkpoint import CheckpointStore  # noqa: E402
from escli.spec import override  # noqa: E402
from escli.train import run_dir_for, start_run  # noqa: E402

pytestmark = [pytest.mark.ray, pytest.mark.slow]


def theta(spec, out: Path):
    return CheckpointStore(run_dir_for(spec, out) / "checkpoints", 1).latest().state.theta_d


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


def test_a_node_leaving_mid_iteration_loses_only_its_actors_tasks(tmp_path):
    # the machine's own address: Ray canonicalises 127.0.0.1 to it when a driver connects
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1,
                                                            "include_dashboard": False})
    try:
        leaving = cluster.add_node(num_cpus=2)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False)
        # 3 actors on 3 CPUs: one on the head, two on the node that will leave
        spec = small_spec(budget={"iterations": 6}, es={"population": 24},
                          workers={"backend": "ray", "count": 3, "task_timeout": 60.0})
        reporter = NodeLeaves(cluster, leaving)
        start_run(spec, tmp_path / "cluster", reporter)
        assert reporter.removed.is_set()
        lost = [w for w in reporter.warnings if "Ray rollout actor" in w and "lost" in w]
        assert lost, reporter.warnings
    finally:
        ray.shutdown()
        cluster.shutdown()
    start_run(override(spec, {"workers.backend": "serial"}), tmp_path / "serial",
              RecordingReporter())
    assert theta(spec, tmp_path / "cluster").tobytes() == theta(spec, tmp_path / "serial").tobytes()


def test_node_aggregators_give_the_same_theta_and_survive_a_node_leaving(tmp_path):
    """`workers.aggregate`: one aggregator per node runs the master's batches on its node's
    actors; a node that leaves mid-iteration loses only its aggregator's batches."""
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1,
                                                            "include_dashboard": False})
    try:
        leaving = cluster.add_node(num_cpus=2)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False)
        spec = small_spec(budget={"iterations": 6}, es={"population": 24},
                          workers={"backend": "ray", "aggregate": True, "task_timeout": 60.0})
        reporter = NodeLeaves(cluster, leaving)
        start_run(spec, tmp_path / "aggregated", reporter)
        assert reporter.removed.is_set()
        assert any("Ray node aggregator" in w and "lost" in w for w in reporter.warnings), \
            reporter.warnings
    finally:
        ray.shutdown()
        cluster.shutdown()
    start_run(override(spec, {"workers.backend": "serial"}), tmp_path / "serial",
              RecordingReporter())
    assert theta(spec, tmp_path / "aggregated").tobytes() == theta(
        spec, tmp_path / "serial").tobytes()
