"""Every shipped job file validates, names a real environment, and the Atari jobs are what
the generator writes."""

import subprocess
import sys
from pathlib import Path

import pytest

from escli.envs import check_env_id, make_env
from escli.spec import load_spec

REPO = Path(__file__).resolve().parents[1]
JOBS = sorted((REPO / "jobs").rglob("*.toml"))


def test_there_are_jobs_for_table_1_and_all_51_atari_games():
    names = {p.stem for p in JOBS}
    assert {"hopper", "half_cheetah", "inverted_double_pendulum", "inverted_pendulum", "swimmer",
            "walker2d", "humanoid", "pong"} <= names
    assert len(list((REPO / "jobs" / "atari").glob("*.toml"))) == 51


@pytest.mark.parametrize("path", JOBS, ids=[str(p.relative_to(REPO / "jobs")) for p in JOBS])
def test_job_validates_and_env_exists(path):
    spec = load_spec(path)
    if spec.env.is_atari:
        make_env(spec.env).close()  # registers ALE ids, builds the preprocessing
    check_env_id(spec.env.id)


def test_atari_jobs_are_generated_from_the_template(tmp_path):
    shipped = {p.name: p.read_text() for p in (REPO / "jobs" / "atari").glob("*.toml")}
    subprocess.run([sys.executable, "-m", "experiments.atari_jobs", str(tmp_path)], cwd=REPO,
                   check=True, capture_output=True)
    assert {p.name: p.read_text() for p in tmp_path.glob("*.toml")} == shipped


TABLE1 = ["inverted_pendulum", "inverted_double_pendulum", "swimmer", "half_cheetah", "hopper",
          "walker2d"]


def test_table1_jobs_share_one_set_of_hyperparameters_and_the_budget_rule():
    """As the paper: one set for all six, only the action head differs (bins for hopping and
    swimming); each budget is 1.25 × the paper's ES timesteps to TRPO's final score."""
    from escli.reporting import paper

    specs = {name: load_spec(REPO / "jobs" / f"{name}.toml") for name in TABLE1}
    assert len({s.es for s in specs.values()}) == 1
    assert len({s.eval for s in specs.values()}) == 1
    assert {n for n, s in specs.items() if s.policy.action == "bins"} == {"swimmer", "hopper"}
    assert len({(s.policy.hidden[0], s.policy.activation, len(s.policy.hidden))
                for s in specs.values()}) == 1
    for name, s in specs.items():
        (full,) = [lv for lv in paper.levels_for(s.env.id) if lv.progress_pct == 100]
        assert s.budget.timesteps == int(1.25 * full.es_timesteps), name
        assert s.seed == 0 and s.name == name


# the second Table 1's keys past the faithful job's, each measured (the jobs' headers)
BEYOND = {"hopper": {"es.reward_shift": 1.0, "policy.action": "continuous",
                     "budget.timesteps": 25_000_000},
          "walker2d": {"es.reward_shift": 1.0, "budget.timesteps": 25_000_000}}


@pytest.mark.parametrize("name", BEYOND)
def test_the_beyond_jobs_are_table_1_jobs_but_for_their_measured_keys(name):
    """jobs/beyond/ (the second Table 1): the faithful job with es.reward_shift = 1 and the
    measured budget (Hopper: continuous actions too), nothing else, as their headers say."""
    from escli.spec import override

    faithful, beyond = load_spec(REPO / "jobs" / f"{name}.toml"), load_spec(
        REPO / "jobs" / "beyond" / f"{name}.toml")
    assert beyond.name == f"{name}-beyond"
    assert override(faithful, {"name": beyond.name, **BEYOND[name]}) == beyond


def test_the_humanoid_beyond_job_is_the_measured_ars_variant():
    """jobs/beyond/humanoid.toml is jobs/humanoid.toml with the overrides of
    experiments/humanoid.py's CHOSEN variant (measured there), plus its name, budget and
    evaluation."""
    from escli.spec import override
    from experiments import humanoid

    sets = humanoid.VARIANTS[humanoid.CHOSEN]
    measured = load_spec(REPO / "jobs" / "humanoid.toml", [f"{k}={v}" for k, v in sets.items()])
    beyond = load_spec(REPO / "jobs" / "beyond" / "humanoid.toml")
    assert beyond.budget.eval_return == 6000 and beyond.eval.episodes == 100
    assert override(beyond, {"name": "humanoid", "budget.eval_return": None,
                             "budget.timesteps": measured.budget.timesteps,
                             "eval.episodes": measured.eval.episodes,
                             "checkpoint.keep": measured.checkpoint.keep}) == measured
