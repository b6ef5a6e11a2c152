"""`es status` on real runs: running only while the writer lives, stopped, finished."""

import json
import signal
import subprocess

from conftest import ES
from test_robustness import job_file, launch, wait_for_line
from test_runlock import es, wait_for_lock

from escli.status import bar, count, duration


def status(root) -> dict[str, dict]:
    r = es("status", root, "--json")
    assert r.returncode == 0, r.stderr
    return {row["run_dir"].split("/out/")[-1]: row for row in json.loads(r.stdout)}


def test_running_stopped_finished_and_a_killed_writer(tmp_path):
    out = tmp_path / "out"
    assert es("train", job_file(tmp_path, iterations=2), "--out", out, "--quiet",
              "--seed", "1").returncode == 0
    p = launch(job_file(tmp_path, iterations=10_000), out)  # seed 0, runs until stopped
    run = out / "robust" / "seed-0"
    wait_for_lock(run, p.pid)
    wait_for_line(p, "iter 4 ")
    now = status(out)
    assert now["robust/seed-1"]["state"] == "finished" and now["robust/seed-1"]["fraction"] == 1.0
    running = now["robust/seed-0"]
    assert running["state"] == "running" and running["writer"]["pid"] == p.pid
    assert running["iteration"] >= 4 and running["eta_seconds"] > 0
    assert running["budget_iterations"] == 10_000 and 0 < running["fraction"] < 0.01
    table = es("status", out)
    assert table.returncode == 0 and "running" in table.stdout and "finished" in table.stdout
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=60)
    assert status(out)["robust/seed-0"]["state"] == "stopped"
    p = subprocess.Popen([*ES, "resume", run, "--quiet"], stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL)
    wait_for_lock(run, p.pid)
    assert status(out)["robust/seed-0"]["state"] == "running"
    p.kill()  # the lock file stays behind, naming a dead process: not running
    p.wait(timeout=30)
    assert (run / ".lock").is_file()
    after = status(out)["robust/seed-0"]
    assert after["state"] == "stopped" and after["writer"] is None and after["eta_seconds"] is None


def test_bad_directory_is_one_line_exit_2(tmp_path):
    r = es("status", tmp_path / "nowhere")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "no such directory" in r.stderr


def test_formatting_hand_checked():
    assert bar(0.5, width=4) == "██░░  50%" and bar(None) == "—"
    assert count(646_942) == "647k" and count(39_520_355) == "39.5M" and count(950) == "950"
    assert duration(45) == "45 s" and duration(600) == "10 min" and duration(4 * 3600) == "4.0 h"


def test_a_table_wider_than_a_pipe_is_printed_whole(capsys):
    """`es status` and `es report` print to a log or a file at the table's own width: a pipe's
    80 columns (or any fixed width) would cut the widest cells to "…"."""
    from rich.table import Table

    from escli.cli import _print_whole

    table = Table("run", "made on")
    made_on = "native on " + ", ".join(f"CPU model {i} @ 2.00GHz" for i in range(12))  # 300 wide
    table.add_row("walker2d/seed-3", made_on)
    _print_whole(table)
    printed = capsys.readouterr().out
    assert made_on in printed and "…" not in printed


def test_exclude_leaves_out_the_runs_below_matching_folders(tmp_path):
    """`--exclude` of es report and es status: a glob on a folder's path relative to the root
    leaves out every run below it, at any depth; other runs stay."""
    from escli import rundir

    for rel in ("hopper/seed-0", "ablations/humanoid/v1/humanoid/seed-100", "figure1/w2/seed-0",
                "pong/seed-0"):
        (tmp_path / rel).mkdir(parents=True)
        (tmp_path / rel / "job.toml").write_text("")
        (tmp_path / rel / "progress.csv").write_text("")
    found = [r.relative_to(tmp_path).as_posix() for r in rundir.find_runs(tmp_path)]
    assert len(found) == 4
    kept = [r.relative_to(tmp_path).as_posix()
            for r in rundir.find_runs(tmp_path, ["ablations", "figure1/", "*/seed-1"])]
    assert kept == ["hopper/seed-0", "pong/seed-0"]
    assert [r.relative_to(tmp_path).as_posix() for r in rundir.find_runs(tmp_path, ["*/seed-0"])] \
        == ["ablations/humanoid/v1/humanoid/seed-100"]
