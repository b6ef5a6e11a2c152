"""`es` through a real subprocess, as a user runs it."""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
from conftest import ES, tiny_job_text

pytestmark = [pytest.mark.slow]

TINY = tiny_job_text(extra="[eval]\nevery = 2\nepisodes = 2\n[checkpoint]\nevery = 2\n")


def es(*args, timeout=120, env_columns=None):
    env = {**os.environ, "COLUMNS": str(env_columns)} if env_columns else None
    return subprocess.run([*ES, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture
def job(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY)
    return p


@pytest.mark.parametrize("command", [["train"], ["resume"], ["evaluate"], ["report"]])
def test_help_explains_every_option(command):
    """Every option of every command has a help text: typer's rich panel gives each option
    a row `│ --name  TYPE  help… │`, and an option without help has nothing after its type."""
    from typer.main import get_command

    from escli.cli import app

    click_command = get_command(app).commands[command[0]]
    options = [p for p in click_command.params if p.param_type_name == "option"]
    assert options and all(p.help for p in options), [p.name for p in options if not p.help]
    r = es(*command, "--help", env_columns=200)
    assert r.returncode == 0
    for p in options:
        flag = p.opts[0]
        row = next(line for line in r.stdout.splitlines() if f" {flag} " in line)
        assert p.help.split()[0] in row, (flag, row)


def test_train_evaluate_resume(tmp_path, job):
    r = es("train", job, "--out", tmp_path / "results", "--quiet", "--set", "es.sigma=0.05")
    assert r.returncode == 0, r.stderr
    run = tmp_path / "results" / "tiny" / "seed-0"
    assert "es evaluate --checkpoint" in r.stdout and "es resume" in r.stdout
    rel = Path("results") / "tiny" / "seed-0"
    # piped, not a terminal: the next commands are printed whole, not wrapped at 80 columns
    assert any(line.startswith(f"next: es evaluate --checkpoint {tmp_path / rel}   ")
               and f"es resume {tmp_path / rel} --timesteps N" in line
               for line in r.stdout.splitlines()), r.stdout
    assert sorted(p.name for p in run.iterdir()) == ["checkpoints", "history.jsonl", "job.toml",
                                                     "progress.csv"]
    assert "sigma = 0.05" in (run / "job.toml").read_text()
    r = es("evaluate", "--checkpoint", run, "--episodes", "3", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["episodes"] == 3 and len(out["returns"]) == 3 and len(out["lengths"]) == 3
    assert set(out) >= {"episodes", "return_mean", "return_std", "returns", "lengths"}
    saved = json.loads((run / "evaluation.json").read_text())  # no path of this machine in it
    assert saved["checkpoint"] == f"checkpoints/ckpt-{saved['iteration']:08d}.npz"
    assert saved["returns"] == out["returns"]
    before = (run / "progress.csv").read_text().splitlines()
    steps = int(before[-1].split(",")[1])
    r = es("resume", run, "--timesteps", steps + 500, "--quiet")
    assert r.returncode == 0, r.stderr
    after = (run / "progress.csv").read_text().splitlines()
    assert after[: len(before)] == before and len(after) > len(before)
    iterations = [line.split(",")[0] for line in after[1:]]
    assert len(iterations) == len(set(iterations))
    r = es("train", job, "--out", tmp_path / "results")
    assert r.returncode == 2 and "es resume" in r.stderr


MINIMAL = 'name = "x"\n[env]\nid = "Hopper-v5"\n[budget]\ntimesteps = 300\n'
BAD = [
    ("syntax", 'name = "x"\n[es\n', [], "line 2"),
    ("unknown key", MINIMAL + '[es]\nsigmaa = 0.1\n', [], "did you mean 'es.sigma'"),
    ("wrong type", MINIMAL + '[es]\nsigma = "big"\n', [], "es.sigma"),
    ("negative sigma", MINIMAL + '[es]\nsigma = -1.0\n', [], "es.sigma"),
    ("zero population", MINIMAL + '[es]\npopulation = 0\n', [], "es.population"),
    ("bins < 2", MINIMAL + '[policy]\nbins = 1\n', [], "policy.bins"),
    ("unknown env", MINIMAL.replace('"Hopper-v5"', '"Hoper-v5"'), [], "Hopper-v5"),
    ("no env.id", 'name = "x"\n[budget]\ntimesteps = 300\n', [], "missing required key 'env'"),
    ("--set key", MINIMAL, ["--set", "es.sigmaa=1"], "es.sigma"),
    ("--set value", MINIMAL, ["--set", "es.population=[1,"], "cannot parse"),
    ("--workers 0", MINIMAL, ["--workers", "0"], "--workers"),
]


@pytest.mark.parametrize("label, text, extra, expected", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_line_exit_2_and_no_run_dir(tmp_path, label, text, extra, expected):
    job = tmp_path / "bad.toml"
    job.write_text(text)
    r = es("train", job, "--out", tmp_path / "results", *extra)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert expected in lines[0]
    if label not in ("--set key", "--set value", "--workers 0"):
        assert str(job) in lines[0] or "env.id" in lines[0]
    assert not (tmp_path / "results").exists()


def test_missing_paths_are_usage_errors(tmp_path):
    r = es("train", tmp_path / "nope.toml")
    assert r.returncode == 2 and "nope.toml" in r.stderr
    r = es("resume", tmp_path)
    assert r.returncode == 2 and "not a run directory" in r.stderr
    r = es("evaluate", "--checkpoint", tmp_path / "missing.npz")
    assert r.returncode == 2 and "missing.npz" in r.stderr and "Traceback" not in r.stderr


def test_unwritable_output_directory(tmp_path, job):
    if os.geteuid() == 0:
        blocker = tmp_path / "file"
        blocker.write_text("")
        out = blocker / "results"  # a path below a regular file cannot be created, even by root
    else:
        out = tmp_path / "ro"
        out.mkdir(mode=0o500)
    r = es("train", job, "--out", out)
    assert r.returncode == 2 and "cannot create the run directory" in r.stderr


def test_sigint_writes_a_checkpoint_and_says_how_to_resume(tmp_path, job):
    long_job = job.read_text().replace("timesteps = 300", "timesteps = 100000000")
    job.write_text(long_job)
    p = subprocess.Popen([*ES, "train", job, "--out", tmp_path, "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline, seen = time.time() + 60, False
    while time.time() < deadline and not seen:
        line = p.stdout.readline()
        seen = line.startswith("iter 5 ")
        assert line or p.poll() is None, p.stderr.read()
    assert seen, "training never reached iteration 5"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    run = tmp_path / "tiny" / "seed-0"
    assert f"es resume {run}" in err
    r = es("resume", run, "--timesteps", "1", "--quiet")  # budget reached at once
    assert r.returncode == 0, r.stderr


def test_python_dash_m_escli_and_one_version():
    import importlib.metadata
    import sys

    from escli import __version__

    r = subprocess.run([sys.executable, "-m", "escli", "--version"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"es {__version__}"
    assert importlib.metadata.version("escli") == __version__


def test_seeds_option_parses_ranges_and_lists():
    from escli.cli import parse_seeds
    from escli.errors import UsageError

    assert parse_seeds("0-5") == [0, 1, 2, 3, 4, 5]
    assert parse_seeds("0,2,7") == [0, 2, 7] and parse_seeds("0-1,9") == [0, 1, 9]
    for bad in ("a", "3-1", "1,1", ""):
        with pytest.raises(UsageError):
            parse_seeds(bad)
