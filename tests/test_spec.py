from pathlib import Path

import pytest

from escli.errors import SpecError
from escli.spec import JobSpec, apply_override, from_toml, load_spec, to_toml

REPO = Path(__file__).resolve().parents[1]


MINIMAL = 'name = "x"\n[env]\nid = "Hopper-v5"\n[budget]\ntimesteps = 1000\n'


def write(tmp_path, text):
    p = tmp_path / "job.toml"
    p.write_text(text)
    return p


def test_defaults_are_the_papers():
    s = JobSpec(name="x", env={"id": "Hopper-v5"}, budget={"timesteps": 1})
    assert (s.es.sigma, s.es.learning_rate, s.es.l2_coeff, s.es.obs_norm_prob) == (
        0.02, 0.01, 0.005, 0.01)
    assert s.policy.hidden == [64, 64] and s.policy.activation == "tanh"
    assert s.es.noise_table_size == 2**25 and s.es.fitness_shaping == "centered_ranks"


def test_resolved_spec_round_trips():
    s = load_spec(REPO / "jobs" / "inverted_pendulum.toml", ["es.sigma=0.05"])
    assert from_toml(to_toml(s), "x") == s and s.es.sigma == 0.05


@pytest.mark.parametrize("text, expected", [
    (MINIMAL + '[es]\nsigmaa = 0.1\n', r"job.toml: unknown key 'es.sigmaa' \(did you mean 'es.sigma'\?\)"),
    (MINIMAL + '[es]\nsigma = -0.1\n', r"job.toml: es.sigma: .*greater than 0"),
    (MINIMAL + '[es]\npopulation = 0\n', r"es.population: .*greater than or equal to 1"),
    (MINIMAL + '[policy]\nbins = 1\n', r"policy.bins"),
    (MINIMAL + '[es]\npopulation = "ten"\n', r"es.population: .*integer"),
    ('name = "x"\n[es\n', r"job.toml: TOML syntax error: .*line 2, column"),
    ('[es]\n', r"missing required key 'name'"),
])
def test_bad_specs_name_file_and_key(tmp_path, text, expected):
    with pytest.raises(SpecError, match=expected) as e:
        load_spec(write(tmp_path, text))
    assert "\n" not in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="no such job file"):
        load_spec(tmp_path / "nope.toml")


def test_overrides_parse_toml_values_and_bare_words():
    raw = {"name": "x"}
    for item in ["es.sigma=0.05", "env.id=Swimmer-v5", "policy.hidden=[32, 32]",
                 "env.kwargs.reset_noise_scale=0.2", "seed=3"]:
        apply_override(raw, item)
    assert raw["es"]["sigma"] == 0.05 and raw["env"]["id"] == "Swimmer-v5"
    assert raw["policy"]["hidden"] == [32, 32] and raw["seed"] == 3
    assert raw["env"]["kwargs"] == {"reset_noise_scale": 0.2}


@pytest.mark.parametrize("item, expected", [
    ("es.sigmaa=1", r"unknown key 'es.sigmaa' \(did you mean 'es.sigma'\?\)"),
    ("es.sigma", "expected KEY=VALUE"),
    ("policy.hidden=[1,", "cannot parse value"),
])
def test_bad_overrides(item, expected):
    with pytest.raises(SpecError, match=expected):
        apply_override({"name": "x"}, item)


def test_override_value_is_validated_like_the_file(tmp_path):
    with pytest.raises(SpecError, match="es.sigma"):
        load_spec(write(tmp_path, MINIMAL), ["es.sigma=abc"])


@pytest.mark.parametrize("text, expected", [
    ('name = "x"\n[budget]\ntimesteps = 1\n', r"missing required key 'env' \(an \[env\] table"),
    ('name = "x"\n[env]\nkwargs = {}\n[budget]\ntimesteps = 1\n',
     r"missing required key 'env.id' \(a gymnasium id"),
    ('name = "x"\n[env]\nid = "Hopper-v5"\n', r"missing required key 'budget' \(a \[budget\]"),
    ('name = "x"\n[env]\nid = "Hopper-v5"\n[budget]\n', r"budget.timesteps: set at least one"),
])
def test_a_job_must_name_its_environment_and_budget(tmp_path, text, expected):
    """No silent defaults: a job without env.id used to train Hopper-v5 for 40 M steps."""
    with pytest.raises(SpecError, match=expected) as e:
        load_spec(write(tmp_path, text))
    assert str(e.value).startswith(str(tmp_path / "job.toml")) and "\n" not in str(e.value)


def test_episode_cap_modes_are_validated(tmp_path):
    for good in ('"env"', '"grow"', '"adaptive"', "500"):
        assert load_spec(write(tmp_path, MINIMAL + f"[es]\nepisode_cap = {good}\n"))
    with pytest.raises(SpecError, match=r"es.episode_cap: expected 'env', 'grow', 'adaptive'"):
        load_spec(write(tmp_path, MINIMAL + '[es]\nepisode_cap = "adaptive:1000,0.5,2"\n'))
    with pytest.raises(SpecError, match=r"es.cap_ratio"):
        load_spec(write(tmp_path, MINIMAL + '[es]\ncap_ratio = 1.0\n'))
    with pytest.raises(SpecError, match=r"es.pair_seeds"):
        load_spec(write(tmp_path, MINIMAL + '[es]\npair_seeds = "same"\n'))
