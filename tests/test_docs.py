"""docs/spec.md is generated from escli/spec.py by docs/make_spec.py: it must be current, and
every field it documents must have a description to document."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import BaseModel

from escli import spec

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / "docs" / "make_spec.py"
MODELS = [spec.EnvSpec, spec.PolicySpec, spec.ESSpec, spec.BudgetSpec, spec.WorkersSpec,
          spec.EvalSpec, spec.CheckpointSpec, spec.LogSpec, spec.JobSpec]


def _make_spec():
    loaded = importlib.util.spec_from_file_location("make_spec", SCRIPT)
    module = importlib.util.module_from_spec(loaded)
    loaded.loader.exec_module(module)
    return module


def test_spec_md_is_current():
    current = (REPO / "docs" / "spec.md").read_text(encoding="utf-8")
    assert current == _make_spec().generate(), \
        "docs/spec.md is out of date: run `python docs/make_spec.py`"


def test_check_flag_reports_the_state(tmp_path, monkeypatch):
    make_spec = _make_spec()
    assert make_spec.main(["--check"]) == 0
    stale = tmp_path / "spec.md"
    stale.write_text("stale\n", encoding="utf-8")
    monkeypatch.setattr(make_spec, "OUTPUT", stale)
    monkeypatch.setattr(make_spec, "ROOT", tmp_path)
    assert make_spec.main(["--check"]) == 1
    assert stale.read_text(encoding="utf-8") == "stale\n"  # --check never writes


def test_check_runs_as_a_script():
    r = subprocess.run([sys.executable, str(SCRIPT), "--check"], cwd=REPO,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_every_model_is_documented():
    tables = {info.annotation for info in spec.JobSpec.model_fields.values()
              if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel)}
    assert tables | {spec.JobSpec} == set(MODELS)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.__name__)
def test_every_field_has_a_description(model):
    assert (model.__doc__ or "").strip(), f"{model.__name__} has no docstring"
    missing = [name for name, info in model.model_fields.items()
               if not (info.description or "").strip()]
    assert not missing, f"{model.__name__}: fields without a description: {missing}"


def test_benchmarks_readme_is_what_make_readme_writes():
    """benchmarks/README.md is generated from benchmarks/results/*.json, never edited."""
    bench = Path(__file__).resolve().parents[1] / "benchmarks"
    spec = importlib.util.spec_from_file_location("make_readme", bench / "make_readme.py")
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(bench))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(bench))
    assert (bench / "README.md").read_text() == module.render()
