"""Portable numerics (escli/numerics.py) reach every process kind, and runs say where they
were made. Real processes throughout: the `es` command, spawned local workers, a Ray actor, a
fresh interpreter for the Python API; only `made_on`'s wording is checked on hand-made files."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import ES, RecordingReporter, small_spec, tiny_job_text

from escli import numerics, runlog
from escli.errors import NumericsMismatch
from escli.spec import override
from escli.training import start_run

portable_here = pytest.mark.skipif(bool(numerics.problems()), reason="portable numerics cannot "
                                   "be had here: " + "; ".join(numerics.problems()))


def _env(**extra: str) -> dict[str, str]:
    """The test process's environment without the pins `import escli` set in it, so a child
    pins (or does not) by itself."""
    env = {k: v for k, v in os.environ.items() if k not in numerics._pinned}
    env.pop(numerics.ENV_VAR, None)
    return {**env, **extra}


def _start(run_dir) -> dict:
    return runlog.history(run_dir, starts=True)[0]


def _job(tmp_path, workers: int = 2, extra: str = ""):
    job = tmp_path / "tiny.toml"
    job.write_text(tiny_job_text(workers=workers, extra=extra))
    return job


@portable_here
def test_the_master_and_local_workers_compute_with_the_same_portable_kernels(tmp_path):
    r = subprocess.run([*ES, "train", _job(tmp_path), "--out", tmp_path, "--quiet"], env=_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "2 workers · " in r.stdout and " · portable numerics · new run" in r.stdout
    made = _start(tmp_path / "tiny" / "seed-0")["provenance"]
    assert made["numerics"] == "portable"
    assert made["workers"] == [made["master"]]  # two workers, one distinct record: the master's
    assert (made["master"]["blas_core"], made["master"]["simd"]) == ("Haswell", "X86_V3")
    assert 'numerics = "portable"' in (tmp_path / "tiny" / "seed-0" / "job.toml").read_text()


@portable_here
def test_es_evaluate_and_a_fresh_interpreter_api_run_record_the_same_kernels(tmp_path):
    code = ("import escli, json, sys; r = escli.train(sys.argv[1], out=sys.argv[2]); "
            "print(json.dumps(escli.evaluate(r.run_dir).as_dict()['numerics']))")
    api = subprocess.run([sys.executable, "-c", code, _job(tmp_path, workers=1), tmp_path],
                         env=_env(), capture_output=True, text=True, timeout=300)
    assert api.returncode == 0, api.stderr
    run = tmp_path / "tiny" / "seed-0"
    evaluated = subprocess.run([*ES, "evaluate", "--checkpoint", run, "--episodes", "1"],
                               env=_env(), capture_output=True, text=True, timeout=300)
    assert evaluated.returncode == 0, evaluated.stderr
    made = _start(run)["provenance"]
    recorded = json.loads((run / "evaluation.json").read_text())["numerics"]
    assert json.loads(api.stdout.splitlines()[-1]) == recorded == made["master"] == numerics.host()
    assert recorded["numerics"] == "portable"


@pytest.mark.ray
@pytest.mark.slow
@portable_here
def test_ray_actors_get_the_pins_before_their_python_starts(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'escli[ray]')")
    r = subprocess.run([*ES, "train", _job(tmp_path, workers=1), "--backend", "ray", "--out",
                        tmp_path, "--quiet"], env=_env(), capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    made = _start(tmp_path / "tiny" / "seed-0")["provenance"]
    assert made["numerics"] == "portable" and made["workers"] == [made["master"]]


def test_a_native_job_runs_the_command_again_in_a_native_interpreter(tmp_path):
    r = subprocess.run([*ES, "train", _job(tmp_path, workers=1), "--out", tmp_path, "--quiet",
                        "--set", "numerics=native"], env=_env(), capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert " · native numerics · new run" in r.stdout
    made = _start(tmp_path / "tiny" / "seed-0")["provenance"]
    assert made["numerics"] == "native" and made["master"]["numerics"] == "native"


def test_the_api_refuses_a_native_job_in_a_portable_process_naming_the_variable(tmp_path):
    if numerics.requested() != "portable":
        pytest.skip(f"this test process runs with {numerics.ENV_VAR}=native")
    with pytest.raises(NumericsMismatch, match="ES_NUMERICS=native"):
        start_run(override(small_spec(), {"numerics": "native"}), tmp_path, RecordingReporter())
    assert not (tmp_path / "tiny").exists()


def test_a_preset_coretype_is_kept_and_the_run_says_it_trained_native(tmp_path):
    r = subprocess.run([*ES, "train", _job(tmp_path, workers=1), "--out", tmp_path, "--quiet"],
                       env=_env(OPENBLAS_CORETYPE="Sandybridge"), capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "numerics" in line]
    assert len(warnings) == 1 and "OPENBLAS_CORETYPE=Sandybridge was set before" in warnings[0]
    run = tmp_path / "tiny" / "seed-0"
    assert 'numerics = "native"' in (run / "job.toml").read_text()
    assert _start(run)["provenance"]["master"]["blas_core"] == "Sandybridge"


@portable_here
def test_a_resume_onto_other_kernels_is_refused_in_one_line_and_accepted_when_asked(tmp_path):
    job = _job(tmp_path, workers=1)
    assert subprocess.run([*ES, "train", job, "--out", tmp_path, "--quiet"], env=_env(),
                          capture_output=True, timeout=300).returncode == 0
    run = tmp_path / "tiny" / "seed-0"
    resume = [*ES, "resume", run, "--timesteps", "600", "--quiet"]
    other = _env(OPENBLAS_CORETYPE="Sandybridge")
    refused = subprocess.run(resume, env=other, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and refused.stderr.count("\n") == 1, refused.stderr
    assert "a portable run, but here BLAS runs Sandybridge kernels" in refused.stderr
    assert "--accept-changes" in refused.stderr and "Traceback" not in refused.stderr
    assert runlog.history(run) == []  # nothing written
    accepted = subprocess.run([*resume, "--accept-changes"], env=other, capture_output=True,
                              text=True, timeout=300)
    assert accepted.returncode == 0, accepted.stderr
    (entry,) = runlog.history(run)
    assert "Sandybridge" in entry["accepted_numerics"]
    assert entry["provenance"]["numerics"] == "native"
    assert runlog.made_on(run).retrain(numerics.host()) == "another θ"


def test_an_es_numerics_value_naming_no_mode_is_one_line_exit_2(tmp_path):
    r = subprocess.run([*ES, "status", tmp_path], env=_env(ES_NUMERICS="fast"),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip() == (
        "error: ES_NUMERICS: expected one of portable, native, got 'fast'")


def test_pin_never_overrides_a_value_the_environment_set():
    code = "import os, escli; print(os.environ['OPENBLAS_NUM_THREADS'], " \
           "os.environ['OPENBLAS_CORETYPE'])"
    r = subprocess.run([sys.executable, "-c", code], env=_env(OPENBLAS_NUM_THREADS="3"),
                       capture_output=True, text=True, timeout=120)
    assert r.stdout.split() == ["3", "Haswell"]


def _history(run, *entries):
    run.mkdir(parents=True)
    (run / "history.jsonl").write_text("".join(json.dumps(e) + "\n" for e in entries))


HOST = {"cpu": "AMD EPYC", "arch": "x86_64", "blas_core": "Haswell", "simd": "X86_V3",
        "numerics": "portable"}
XEON = {"cpu": "Intel Xeon", "arch": "x86_64", "blas_core": "SkylakeX", "simd": "X86_V4",
        "numerics": "native"}


def test_made_on_reads_each_session_of_a_history(tmp_path):
    (tmp_path / "legacy").mkdir()  # trained before history.jsonl had start lines
    legacy = runlog.made_on(tmp_path / "legacy")
    assert str(legacy) == "native on unrecorded"
    assert legacy.retrain(HOST) == "unknown"
    assert legacy.retrain_anywhere() == "unknown (CPU not recorded)"

    _history(tmp_path / "p", {"event": "start", "provenance": {
        "numerics": "portable", "master": HOST, "workers": [HOST]}})
    portable = runlog.made_on(tmp_path / "p")
    assert str(portable) == "portable on AMD EPYC"
    assert portable.retrain(HOST) == "the same θ"
    assert portable.retrain({**XEON, "numerics": "portable"}) == "the same θ"
    assert portable.retrain(XEON) == "another θ"
    assert portable.retrain_anywhere() == "its θ on any x86-64 CPU with AVX2"

    _history(tmp_path / "n", {"event": "start", "provenance": {
        "numerics": "native", "master": XEON, "workers": [XEON]}},
        {"event": "resume", "iteration": 40, "provenance": {
            "numerics": "native", "master": {**HOST, "numerics": "native"}, "workers": []}})
    crossed = runlog.made_on(tmp_path / "n")
    assert str(crossed) == "native on Intel Xeon, AMD EPYC"
    assert crossed.retrain(HOST) == "another θ"
    assert crossed.retrain_anywhere() == "its θ on no single CPU"

    _history(tmp_path / "a", {"event": "start", "provenance": {
        "numerics": "portable", "master": HOST, "workers": []}},
        {"event": "resume", "iteration": 4, "accepted_numerics": "a portable run, but ...",
         "provenance": {"numerics": "native", "master": XEON, "workers": []}})
    accepted = runlog.made_on(tmp_path / "a")
    assert str(accepted) == "portable+native on AMD EPYC, Intel Xeon"
    assert accepted.retrain(HOST) == "another θ"
    assert accepted.retrain_anywhere() == "not from job.toml alone"
    assert runlog.history(tmp_path / "a") == [runlog.history(tmp_path / "a", starts=True)[1]]

    _history(tmp_path / "r", {"event": "recorded", "iteration": 0, "to_iteration": 9, "recorded": {
        "numerics": "native", "master": {"cpu": "Intel Xeon"}, "workers": []}, "commit": "0123abc",
        "date": "2026-12-13 11:46", "how": "inferred from the commit's date"})
    written_in = runlog.made_on(tmp_path / "r")  # covers iteration 0: no unrecorded session
    assert str(written_in) == "native on Intel Xeon"
    assert written_in.retrain_anywhere() == "its θ on Intel Xeon only"
    assert runlog.history(tmp_path / "r") == []  # resumes only


def _segment(a: int, b: int, **extra) -> dict:
    return {"from_iteration": a, "to_iteration": b, "cpu": "AMD EPYC", "confidence": "known",
            "commit": "0123abc", "date": "2026-12-17 23:13",
            "how": "inferred from the commit's date", **extra}


def test_annotate_checks_the_provenance_schema(tmp_path):
    """A segment is its iterations, CPU, confidence, the commit that holds its last checkpoint,
    that commit's date and how the CPU is known; a "recorded" one must be what the run's own
    history.jsonl records, and gets no line written for it."""
    from experiments.maintenance import annotate

    run = tmp_path / "run"
    _history(run, {"event": "resume", "iteration": 5, "provenance": {
        "numerics": "native", "master": HOST, "workers": []}})
    (run / "progress.csv").write_text("iteration\n" + "".join(f"{i}\n" for i in range(10)))
    segments = [_segment(0, 5), _segment(6, 9, how="recorded")]
    assert annotate._checked("run", run, segments) == segments
    line = annotate.recorded_line(segments[0])
    assert (line["commit"], line["date"], line["how"]) == ("0123abc", "2026-12-17 23:13",
                                                           "inferred from the commit's date")
    written = annotate.annotated("", segments).splitlines()
    assert [json.loads(h)["to_iteration"] for h in written] == [5]  # the history has 6-9

    old = {k: v for k, v in _segment(0, 5).items() if k not in ("commit", "date", "how")}
    for bad in ([{**old, "evidence": "..."}, segments[1]],  # the old schema
                [_segment(0, 5, commit="HEAD"), segments[1]],
                [_segment(0, 5, how=""), segments[1]],
                [_segment(0, 5), _segment(6, 9, how="recorded", cpu="Intel Xeon")],
                [_segment(0, 4), _segment(5, 9, how="recorded")],  # nothing records 5
                [_segment(0, 5), _segment(6, 9, how="recorded", confidence="likely")]):
        with pytest.raises(SystemExit):
            annotate._checked("run", run, bad)


def test_the_shipped_provenance_is_commits_dates_and_cpus(capsys):
    """results/provenance.json passes annotate's checks, its lines are in every history.jsonl
    already, it speaks of commits, dates and CPUs only, and (in a git checkout) each commit
    exists with the date given."""
    from experiments.maintenance import annotate

    assert annotate.main(["--check"]) == 0
    assert " 0 history.jsonl files would change" in capsys.readouterr().out
    text = annotate.PROVENANCE.read_text(encoding="utf-8")
    for word in ("session", "stop ", "note", "this VM", "evidence"):
        assert word not in text.lower()
    segments = [s for run in json.loads(text).values() for s in run]
    assert all(s["how"] == "recorded" or "inferred" in s["how"] for s in segments)
    git = annotate.RESULTS.parent / ".git"
    if not git.exists():
        return
    for commit, date in sorted({(s["commit"], s["date"]) for s in segments}):
        shown = subprocess.run(["git", "log", "-1", "--format=%cd", "--date=format:%Y-%m-%d %H:%M",
                                commit], capture_output=True, text=True, cwd=git.parent)
        assert (shown.returncode, shown.stdout.strip()) == (0, date), commit
