"""`es sweep`: a grid × seeds as real runs, the table from their files, a second call that
trains nothing, a sweep stopped mid-run and continued, one-line errors for bad grids."""

import signal
import subprocess
import time

import pytest
from conftest import ES, tiny_job_text
from test_runlock import es

from escli import runlog
from escli.runlog import ProgressLog

JOB = tiny_job_text(budget="timesteps = 0\niterations = 2",
                    extra="[eval]\nevery = 1\nepisodes = 2\n")


def _job(tmp_path, text=JOB):
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return path


def _table(out) -> dict[str, list[str]]:
    lines = (out / "sweep.csv").read_text().splitlines()[1:]
    return {line.split(",")[0]: line.split(",") for line in lines}


def test_a_grid_times_seeds_then_nothing_to_do(tmp_path):
    out = tmp_path / "sweep"
    r = es("sweep", _job(tmp_path), "--grid", "es.sigma=0.02,0.05", "--grid",
           "es.learning_rate=0.01", "--seeds", "100-101", "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    runs = sorted(p.parent for p in out.rglob("progress.csv"))
    assert [p.relative_to(out).as_posix() for p in runs] == [
        f"tiny--es.sigma_{s}--es.learning_rate_0.01/seed-{seed}"
        for s in ("0.02", "0.05") for seed in (100, 101)]
    table = _table(out)
    for sigma in ("0.02", "0.05"):
        finals = [float(ProgressLog(out / f"tiny--es.sigma_{sigma}--es.learning_rate_0.01"
                                    / f"seed-{seed}" / "progress.csv").rows()[-1]
                        ["eval_return_mean"]) for seed in (100, 101)]
        row = table[f"es.sigma={sigma} es.learning_rate=0.01"]
        assert row[1] == "2 of 2"
        assert row[2:5] == [f"{sum(finals) / 2:.1f}", f"{min(finals):.1f}", f"{max(finals):.1f}"]
    assert "| setting | seeds finished |" in r.stdout
    stamps = {p: (p / "progress.csv").stat().st_mtime_ns for p in runs}
    again = es("sweep", _job(tmp_path), "--grid", "es.sigma=0.02,0.05", "--grid",
               "es.learning_rate=0.01", "--seeds", "100-101", "--out", out, "--quiet")
    assert again.returncode == 0 and {p: (p / "progress.csv").stat().st_mtime_ns
                                      for p in runs} == stamps  # nothing retrained
    assert not any(runlog.history(p) for p in runs)


def test_a_stopped_sweep_continues_where_it_was(tmp_path):
    job = _job(tmp_path, tiny_job_text(budget="timesteps = 0\niterations = 25",
                                       extra="[eval]\nevery = 5\nepisodes = 2\n"))
    out = tmp_path / "sweep"
    args = [*ES, "sweep", job, "--grid", "es.sigma=0.02,0.05", "--seeds", "100", "--out", out,
            "--quiet"]
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    first = out / "tiny--es.sigma_0.02" / "seed-100" / "progress.csv"
    deadline = time.time() + 120
    while time.time() < deadline and not (first.is_file() and len(first.read_text().splitlines()) > 4):
        time.sleep(0.05)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=60) == 143, p.stderr.read()
    assert not (out / "tiny--es.sigma_0.05").exists()
    r = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    interrupted = first.parent
    assert len(runlog.history(interrupted)) == 1  # resumed once, exactly
    rows = ProgressLog(first).rows()
    assert [int(x["iteration"]) for x in rows] == list(range(26))
    assert _table(out)["es.sigma=0.02"][1] == _table(out)["es.sigma=0.05"][1] == "1 of 1"


@pytest.mark.parametrize("grid, message", [
    (["es.sigmaa=0.1"], "unknown key 'es.sigmaa' (did you mean 'es.sigma'?)"),
    (["es.population=a,b"], "es.population"),
    (["es.sigma="], "expected KEY=V1,V2"),
])
def test_bad_grids_are_one_line_exit_2_and_train_nothing(tmp_path, grid, message):
    out = tmp_path / "sweep"
    r = es("sweep", _job(tmp_path), *[a for g in grid for a in ("--grid", g)], "--out", out)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert message in r.stderr and "--grid" in r.stderr and not out.exists()


def test_a_target_on_a_sweep_without_evaluations(tmp_path):
    job = _job(tmp_path, tiny_job_text(budget="timesteps = 0\niterations = 2",
                                       extra="[eval]\nevery = 0\ninitial = false\n"))
    r = es("sweep", job, "--grid", "es.sigma=0.02", "--target", "100", "--out", tmp_path / "s")
    assert r.returncode == 2 and "never evaluates" in r.stderr and not (tmp_path / "s").exists()
