"""The Python API: the public surface is docs/api.md's; train, resume, evaluate and report as
functions on a real run; `ES` on objectives of its own, converging and bit-for-bit
deterministic."""

import re
import runpy

import numpy as np
import pytest
from conftest import REPO, tiny_job_text

import escli
from escli.runlog import history, steppings


def test_the_public_surface_is_what_docs_api_md_documents():
    documented = re.findall(r"^### `([A-Za-z_]+)`$", (REPO / "docs" / "api.md").read_text(),
                            re.M)
    assert sorted(documented) == sorted(escli.__all__)
    for name in escli.__all__:
        assert getattr(escli, name) is not None, name
    with pytest.raises(AttributeError):
        escli.Trainer  # noqa: B018 — internal names are not exported


def test_train_resume_evaluate_report_from_python(tmp_path):
    job = tmp_path / "tiny.toml"
    job.write_text(tiny_job_text(budget="timesteps = 0\niterations = 2"))
    run = escli.train(job, out=tmp_path / "runs", overrides=["eval.every=1"])
    assert isinstance(run, escli.RunResult) and run.iterations == 2
    assert run.run_dir == tmp_path / "runs" / "tiny" / "seed-0" and run.best_eval is not None
    more = escli.resume(run.run_dir, iterations=3)
    assert more.iterations == 3 and more.timesteps > run.timesteps
    # how rollouts stepped the environment, in the start line and each resume's
    assert [(h["event"], h["stepping"]) for h in history(run.run_dir, starts=True)] \
        == [("start", "direct MuJoCo"), ("resume", "direct MuJoCo")]
    assert steppings(run.run_dir) == ("direct MuJoCo",)
    plain = escli.train(job, out=tmp_path / "plain", overrides=["env.direct=false"])
    assert history(plain.run_dir, starts=True)[0]["stepping"] == "gymnasium"
    lines = []
    ev = escli.evaluate(run.run_dir, episodes=2, said=lines.append)
    assert isinstance(ev, escli.Evaluation) and len(ev.returns) == 2 and ev.iteration == 3
    assert lines == [f"wrote {run.run_dir.resolve() / 'evaluation.json'}"]
    for periodic in (run.run_dir / "checkpoints").glob("ckpt-*.npz"):  # a run slimmed to best.npz
        periodic.unlink()
    best = escli.evaluate(run.run_dir, episodes=1, said=lines.append)
    assert best.checkpoint.name == "best.npz" and "no periodic checkpoint" in lines[1]
    report = escli.report(tmp_path / "runs")
    assert isinstance(report, escli.Report) and (tmp_path / "runs" / "report" / "index.md").is_file()
    both = escli.train(job, seeds=[1, 2], out=tmp_path / "runs")
    assert [r.run_dir.name for r in both] == ["seed-1", "seed-2"]
    with pytest.raises(escli.UsageError, match="a run already exists"):
        escli.train(job, out=tmp_path / "runs")
    with pytest.raises(escli.SpecError, match="unknown key"):
        escli.train(job, out=tmp_path / "other", overrides=["es.sigmaa=1"])


def test_es_on_the_rosenbrock_function_converges():
    example = runpy.run_path(str(REPO / "examples" / "rosenbrock.py"))
    opt = example["solve"]()
    f = float(example["rosenbrock"](opt.theta))
    # From f = 99 at θ = 0. The exact path depends on the CPU's float32 sums (BLAS picks its
    # kernel by CPU): f ended at 1.31 on one machine and 1.72 on another, whose last
    # coordinates, the far end of the valley that converges last, were still 0.4-0.9.
    assert f < 5.0 and np.median(np.abs(opt.theta - 1)) < 0.05, f


def test_es_is_deterministic_and_its_step_is_hand_checked():
    def run(seed):
        opt = escli.ES(np.zeros(10), seed=seed, population=4, noise_table_size=10_000)
        for _ in range(20):
            x = opt.ask()
            opt.tell(-np.sum((x - 3.0) ** 2, axis=-1))
        return opt.theta

    assert run(0).tobytes() == run(0).tobytes() and run(0).tobytes() != run(1).tobytes()
    opt = escli.ES(np.zeros(3), population=1, sigma=0.1, learning_rate=0.01,
                   noise_table_size=1000)
    x = opt.ask()
    eps = (x[0, 0] - x[0, 1]) / 0.2  # the pair is θ ± σε
    np.testing.assert_allclose(x[0, 0], 0.1 * eps, rtol=1e-6)
    opt.tell([[1.0, 0.0]])  # +ε better: Adam's first step is lr along sign(ε)
    np.testing.assert_allclose(opt.theta, 0.01 * np.sign(eps), rtol=1e-3)


def test_es_refuses_misuse_in_one_line():
    opt = escli.ES(np.zeros(3), population=2, noise_table_size=1000)
    with pytest.raises(escli.UsageError, match="call ask"):
        opt.tell([[0, 0], [0, 0]])
    opt.ask()
    with pytest.raises(escli.UsageError, match=r"shape \(2, 2\)"):
        opt.tell([1.0, 2.0])
    with pytest.raises(escli.SpecError, match="sigma"):
        escli.ES(np.zeros(3), sigma=-1.0)
    with pytest.raises(escli.SpecError, match="smaller than"):
        escli.ES(np.zeros(100), noise_table_size=10)
