"""The jobs that ship in the package: `es train NAME` from any folder, `es jobs`, `es jobs show`."""

import subprocess
import tomllib
from pathlib import Path

import pytest
from conftest import ES

from escli import jobs
from escli.errors import SpecError

REPO = Path(__file__).resolve().parents[1]


def test_every_job_file_is_a_packaged_job_by_its_path_without_toml():
    on_disk = sorted(p.relative_to(REPO / "jobs").with_suffix("").as_posix()
                     for p in (REPO / "jobs").rglob("*.toml"))
    assert sorted(jobs.names()) == on_disk
    assert {"hopper", "beyond/humanoid", "atari/pong", "cartpole"} <= set(jobs.names())


def test_a_name_resolves_from_any_folder_and_an_existing_path_wins(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("hopper", "hopper.toml", "jobs/hopper.toml", "./jobs/hopper.toml"):
        assert jobs.resolve(name) == jobs.root() / "hopper.toml"
    assert jobs.resolve("beyond/humanoid") == jobs.root() / "beyond" / "humanoid.toml"
    own = tmp_path / "hopper"
    own.write_text("name = 'mine'\n")
    assert jobs.resolve("hopper") == Path("hopper")  # the user's file, not the packaged one


@pytest.mark.parametrize("name, hint", [("hoper", "did you mean hopper"),
                                        ("beyond/humanoi", "beyond/humanoid"),
                                        ("../pyproject", "no packaged job")])
def test_an_unknown_name_is_one_spec_error_with_close_matches(name, hint, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError, match=hint):
        jobs.resolve(name)


def test_the_catalogue_describes_each_job_from_its_file():
    by_name = {e.name: e for e in jobs.catalogue()}
    hopper = by_name["hopper"]
    assert (hopper.env, hopper.policy, hopper.population) == ("Hopper-v5", "mlp 64-64 tanh, 10 bins",
                                                               40)
    assert by_name["beyond/humanoid"].policy == "linear, continuous"
    assert by_name["atari/pong"].policy == "cnn a3c + vbn, categorical"
    assert by_name["cartpole"].budget == "200,000 timesteps"
    assert all(e.about for e in by_name.values())


def test_header_line_is_the_first_sentence_of_the_leading_comments():
    text = "# Hopper-v5 (Table 1), bins. One set of\n# hyperparameters.\nname = 'x'\n# later\n"
    assert jobs.header_line(text) == "Hopper-v5 (Table 1), bins"
    assert jobs.header_line("# a long\n# one.\n") == "a long one"
    assert jobs.header_line("name = 'x'\n") == ""
    assert jobs.header_line("# " + "w" * 150) == "w" * 99 + "…"


def test_the_wheel_carries_every_job_and_subpackage():
    """pyproject.toml lists escli's packages by hand (jobs/ is mapped to `escli._jobs`): every
    folder of escli with Python files and every subfolder of jobs/ must be in the list."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    expected = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "escli").rglob("*.py")
                if "__pycache__" not in p.parts}
    expected |= {"escli.reporting.data", "escli._jobs"}
    expected |= {"escli._jobs." + p.name for p in (REPO / "jobs").iterdir() if p.is_dir()}
    assert set(config["packages"]) == expected
    assert config["package-dir"] == {"escli._jobs": "jobs"}


@pytest.mark.slow
def test_es_jobs_lists_and_shows_and_es_train_names_a_job(tmp_path):
    listing = subprocess.run([*ES, "jobs"], capture_output=True, text=True, cwd=tmp_path,
                             env={"COLUMNS": "300", "PATH": "/usr/bin:/bin"})
    assert listing.returncode == 0, listing.stderr
    assert all(name in listing.stdout for name in jobs.names())
    shown = subprocess.run([*ES, "jobs", "show", "beyond/humanoid"], capture_output=True,
                           text=True, cwd=tmp_path)
    assert shown.stdout == (REPO / "jobs" / "beyond" / "humanoid.toml").read_text(encoding="utf-8")
    bad = subprocess.run([*ES, "train", "hoper"], capture_output=True, text=True, cwd=tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "did you mean hopper" in bad.stderr
    assert "Traceback" not in bad.stderr and not (tmp_path / "runs").exists()
    run = subprocess.run([*ES, "train", "cartpole", "--timesteps", "3000", "--quiet"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "runs" / "cartpole" / "seed-0" / "progress.csv").is_file()
