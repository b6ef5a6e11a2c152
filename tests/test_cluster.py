"""cluster/aws.yaml, the Ray cluster launcher template of docs/cluster.md: what can be checked
without a cloud account."""

import pytest
from conftest import REPO

yaml = pytest.importorskip("yaml", reason="PyYAML comes with the ray extra")

TEMPLATE = REPO / "cluster" / "aws.yaml"


def test_the_template_parses_and_names_what_ray_up_requires():
    config = yaml.safe_load(TEMPLATE.read_text())
    for key in ("cluster_name", "max_workers", "provider", "auth", "available_node_types",
                "head_node_type", "setup_commands", "head_start_ray_commands",
                "worker_start_ray_commands"):
        assert key in config, key
    assert config["provider"]["type"] == "aws" and config["provider"]["region"]
    nodes = config["available_node_types"]
    assert config["head_node_type"] in nodes
    for node in nodes.values():
        assert node["node_config"]["InstanceType"] and "CPU" in node["resources"]
    assert nodes["head"]["resources"]["CPU"] == 0  # the master's core stays free
    workers = sum(n.get("max_workers", 0) * n["resources"]["CPU"] for n in nodes.values())
    assert workers == 80 * 18  # the paper's 1,440 cores


def test_its_setup_installs_this_package_and_starts_ray_without_a_dashboard():
    config = yaml.safe_load(TEMPLATE.read_text())
    setup = " ".join(config["setup_commands"])
    assert "pip install -e '/home/ubuntu/es[ray]' -c /home/ubuntu/es/constraints.txt" in setup
    assert config["file_mounts"]["/home/ubuntu/es"] == "."
    head = " ".join(config["head_start_ray_commands"])
    assert "ray start --head" in head and "--include-dashboard=false" in head
    assert "--address=$RAY_HEAD_IP:6379" in " ".join(config["worker_start_ray_commands"])
