"""examples/: your own environment, trained by `es train` from its own folder with 2 real
worker processes, without PYTHONPATH; resumed, evaluated and reported from elsewhere; and the
environments es cannot train, each one line."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from escli.runlog import ProgressLog

EXAMPLE = REPO / "examples" / "reach"
ES = [str(Path(sys.executable).with_name("es"))]  # the console script: the cwd is not on its path


def run(args, cwd, timeout=300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    return subprocess.run([*ES, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def test_your_own_environment_from_its_folder(tmp_path):
    folder = tmp_path / "reach"
    shutil.copytree(EXAMPLE, folder)
    r = run(["train", "reach.toml", "--out", "runs", "--quiet"], cwd=folder)
    assert r.returncode == 0, r.stderr
    runs = folder / "runs" / "reach" / "seed-0"
    assert f'module_dir = "{folder}"' in (runs / "job.toml").read_text()  # where it was found
    rows = ProgressLog(runs / "progress.csv").rows()
    first, last = float(rows[0]["eval_return_mean"]), float(rows[-1]["eval_return_mean"])
    assert last > first + 20, (first, last)  # it learns: θ₀ about −93, after 100 updates −50
    # from another folder: the run says where the module is, for es evaluate and es resume
    r = run(["evaluate", "--checkpoint", runs, "--episodes", "3", "--json"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["env_id"] == "reach_env:Reach-v0"
    r = run(["resume", runs, "--iterations", "102", "--quiet"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run(["report", folder / "runs"], cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (folder / "runs" / "report" / "figures" / "reach-reach_env_Reach-v0.png").is_file()


def test_a_module_found_nowhere_says_where_it_looked(tmp_path):
    job = tmp_path / "jobs" / "job.toml"
    job.parent.mkdir()
    job.write_text('name = "x"\n[env]\nid = "my_envs:Reach-v0"\n[budget]\niterations = 1\n')
    r = run(["train", job, "--out", tmp_path / "runs"], cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f"current folder ({tmp_path})" in r.stderr and f"job file ({job.parent})" in r.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("env_id, status, message", [
    ("DictObs-v0", 2, "'mlp' needs a flat Box observation space, not Dict"),
    ("MultiDisc-v0", 2, "es supports Box (continuous, bins) and Discrete (categorical) actions"),
    ("Raises-v0", 1, "a rollout failed in a worker: RuntimeError: the simulator lost its mind"),
])
def test_environments_es_cannot_train_get_one_line(tmp_path, env_id, status, message):
    shutil.copy(REPO / "tests" / "bad_envs.py", tmp_path / "bad_envs.py")
    (tmp_path / "bad.toml").write_text(
        f'name = "bad"\n[env]\nid = "bad_envs:{env_id}"\n[policy]\naction = "continuous"\n'
        '[es]\npopulation = 2\nnoise_table_size = 100000\n[budget]\niterations = 1\n'
        '[workers]\ncount = 2\n')
    r = run(["train", "bad.toml", "--out", "runs", "--quiet"], cwd=tmp_path)
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert r.returncode == status and len(errors) == 1 and message in errors[0], r.stderr
    assert "Traceback" not in r.stderr
