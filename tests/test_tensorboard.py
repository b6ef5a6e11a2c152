"""`es train --tensorboard`: event files read back, equal to progress.csv, each step once
across a kill and a resume; without tensorboardX, one line naming the extra."""

import os
import struct
import subprocess

import numpy as np
import pytest
from conftest import ES as ES_CMD
from test_robustness import job_file, launch, past_newest, wait_for_line
from test_runlock import es

from escli.runlog import ProgressLog

pytest.importorskip("tensorboardX", reason="the tensorboard extra is not installed")


def read_events(directory) -> list[tuple[str, int, float]]:
    """(tag, step, value) of every scalar in the run's event files (TFRecord framing: length,
    its CRC, the Event protobuf, its CRC)."""
    from tensorboardX.proto import event_pb2

    out = []
    for path in sorted(directory.glob("events.out.tfevents.*")):
        data, i = path.read_bytes(), 0
        while i < len(data):
            (n,) = struct.unpack("<Q", data[i : i + 8])
            event = event_pb2.Event()
            event.ParseFromString(data[i + 12 : i + 12 + n])
            i += 12 + n + 4
            out += [(v.tag, event.step, v.simple_value) for v in event.summary.value]
    return out


def expected(run) -> list[tuple[str, int, float]]:
    """What the events must hold: progress.csv's columns, and ‖Δθ‖ from update_ratio."""
    from escli.tensorboard import SCALARS, UPDATE_NORM

    out, norm = [], None
    for row in ProgressLog(run / "progress.csv").rows():
        step = int(row["timesteps"])
        out += [(tag, step, float(np.float32(row[c]))) for c, tag in SCALARS.items() if row[c]]
        if row["update_ratio"] and norm is not None:
            out.append((UPDATE_NORM, step, float(np.float32(float(row["update_ratio"]) * norm))))
        norm = float(row["theta_norm"]) if row["theta_norm"] else norm
    return sorted(out)


def test_events_are_progress_csv_and_a_resume_repeats_no_step(tmp_path):
    job = job_file(tmp_path, iterations=10_000, extra="[log]\ntensorboard = true")
    p = launch(job, tmp_path / "out")
    run = tmp_path / "out" / "robust" / "seed-0"
    wait_for_line(p, "iter 7 ")  # the rows after the newest checkpoint are recomputed on resume
    p.kill()
    p.wait(timeout=30)
    before = read_events(run / "tensorboard")
    assert {t for t, _, _ in before} >= {"population/return_mean", "eval/return_mean",
                                         "theta/norm", "update/norm", "speed/steps_per_s"}
    target = past_newest(run, 12)
    r = es("resume", run, "--iterations", target, "--quiet")
    assert r.returncode == 0, r.stderr
    events = read_events(run / "tensorboard")
    tags_steps = [(t, s) for t, s, _ in events]
    assert len(tags_steps) == len(set(tags_steps))  # every (tag, step) once
    got, want = sorted(events), expected(run)
    assert [(t, s) for t, s, _ in got] == [(t, s) for t, s, _ in want]
    np.testing.assert_allclose([v for *_, v in got], [v for *_, v in want], rtol=1e-6)
    steps = sorted({s for t, s, _ in events if t == "theta/norm"})
    assert len(steps) == target + 1  # θ₀'s evaluation row and `target` updates


def test_without_tensorboardx_the_flag_names_the_extra(tmp_path):
    blocker = tmp_path / "blocker"
    blocker.mkdir()
    (blocker / "tensorboardX.py").write_text("raise ImportError('not installed')\n")
    env = {**os.environ, "PYTHONPATH": str(blocker)}
    job = job_file(tmp_path, iterations=2)
    r = subprocess.run([*ES_CMD, "train", job, "--out", tmp_path / "out", "--tensorboard"],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "pip install 'escli[tensorboard]'" in r.stderr
    assert not (tmp_path / "out").exists()

