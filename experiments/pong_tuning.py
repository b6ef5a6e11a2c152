"""Pong settings that learn on this machine, found with short runs on tuning seeds.

    python -m experiments.pong_tuning run     # trains every missing run (resumes unfinished
                                              # ones) through `es sweep`'s run loop
                                              # (escli.sweep.advance)
    python -m experiments.pong_tuning write   # docs/pong-tuning.md from the recorded runs

Issue 12 asks for settings under which `jobs/pong.toml` climbs clearly (an evaluation of −10
or better) within a few hours of this machine, before the long Pong run. Each variant changes
one thing of the shipped job (population, σ, learning rate, training cap, network); all run
`BUDGET` agent steps on tuning seed 100, never reported in Table 2. Runs go to
results/pong-tuning/<variant>/pong/seed-100/ (job.toml and progress.csv are committed).

Issue 24 then asks whether the chosen setting, shared by every jobs/atari/ job, also learns on
a second game: `jobs/atari/<CHECK_GAME>.toml` as generated, tuning seed 100, `CHECK_BUDGET`
agent steps, into results/pong-tuning/second-game/ (the page's last section).

The readings of both, READING and SECOND_GAME_READING below, were written by a person after the
runs; `write` puts each after its table.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

from escli import rundir
from experiments.pages import advance, finished, main, rows, write_page
from experiments.paths import PONG_TUNING

OUT = PONG_TUNING
SEED = 100
BUDGET = 1_000_000  # agent steps per run (4 M frames): about 15-20 minutes here
FIXED = {"eval.every": "5", "eval.episodes": "2", "checkpoint.every": "5", "checkpoint.keep": "1",
         "es.learning_rate": "0.01"}  # the baseline: jobs/pong.toml as it was (Adam 0.01) then
VARIANTS = {  # name → (what changes, overrides of jobs/pong.toml)
    "shipped": ("jobs/pong.toml as it was: 10 pairs, σ 0.005, Adam 0.01, cap 5,000, A3C", {}),
    "population-40": ("es.population = 40", {"es.population": "40"}),
    "sigma-0.02": ("es.sigma = 0.02", {"es.sigma": "0.02"}),
    "lr-0.03": ("es.learning_rate = 0.03", {"es.learning_rate": "0.03"}),
    "cap-2000": ("es.episode_cap = 2000", {"es.episode_cap": "2000"}),
    "dqn": ("policy.network = 'dqn'", {"policy.network": "dqn"}),
    # Added after the six above: with 10 pairs, Adam's steps are mostly noise (θ's norm grows
    # like a random walk), so these try more pairs for the same steps per update (short capped
    # rollouts) and smaller steps.
    "cap-250-pop-40": ("es.population = 40, es.episode_cap = 250 (the same agent steps per "
                       "update as the shipped job, four times the pairs)",
                       {"es.population": "40", "es.episode_cap": "250"}),
    "lr-0.003": ("es.learning_rate = 0.003", {"es.learning_rate": "0.003"}),
}


CHECK_GAME = "breakout"  # the second game: the first of Mnih et al.'s seven after Beam Rider
CHECK_BUDGET = 2_000_000  # agent steps (8 M frames), twice the variants': about 15 minutes here
CHECK_OUT = OUT / "second-game"


# The reading of the variants' table, written by a person after the eight runs
READING = """\
## Reading (written by hand after the eight runs)

At 1 M agent steps, 50-60 updates of 10 pairs, no variant climbs clearly: every evaluation
(2 episodes) stays between −21 and −16, far from the goal of −10. The population's mean return
(over 20 full episodes per update) rose in every variant but one, by small amounts. Averaged
over blocks of 10 updates, from the first block to the last:

- the shipped job: −20.5 → −19.2;
- σ = 0.02: −20.6 → −19.4;
- Adam 0.003: −20.7 → −19.0, rising in every block, the largest and steadiest rise of all;
- Adam 0.03: no rise (−20.9 → −21.0).

The θ-norm column explains the learning-rate rows. With 10 pairs the gradient estimate is
mostly noise, and Adam turns it into full-size steps anyway: at 0.01, θ's norm grows from 25 to
69 in 52 updates, close to the 64 of a random walk of 52 steps of 0.01 in each of θ's
677,990 coordinates (√(25² + 0.01² · 677,990 · 52)). At 0.03 it reaches 198, and nothing is learned. At 0.003 it
grows only to 31, and the climb is steadier. The reference code's Adam 0.01 went with 2,500
pairs per update (`episodes_per_batch` 5,000), 250 times ours, so its gradient was far less
noisy; a smaller step is the usual answer to a smaller batch.

The other rows:

- `cap-2000` is the shipped run again: no training episode reached 2,000 steps, so the cap
  never bound and θ is the same; only its capped evaluation episodes differ.
- `cap-250-pop-40` (40 pairs in rollouts of 250 steps, the same steps per update) raised its
  capped return from −5.4 to about −2.7: it loses fewer points in the first 250 steps. Its
  full-game evaluations did not improve (−21 to −19.5) and their length did not grow (818-1,025
  steps). What it learned, by our reading, belongs to the opening of a game, not to Pong.
- `population-40` made only 15 updates within the budget (+0.3); `dqn` rose by 0.3.

**Chosen for the long run: Adam 0.003**, everything else as the paper's Atari settings
(`jobs/pong.toml` now says so). It is the only change, and one seed of 1 M steps is slim
evidence for it. The alternatives were no better at this budget. What a multi-hour run gives
with it is the Table 2 result.

**What the long run gave** (`python -m experiments.table2 run`, seed 0, not one of these tuning
runs): with Adam 0.003, 3·10⁷ agent steps (986 updates, 202 minutes on 2 cores) took the
population's mean return from −20.8 to about −5, and `es evaluate` scores the final θ at −6.2
over 10 episodes (README, Results). Its first evaluation of −10 or better came at update 410,
about 67 minutes in: the goal of these runs (an evaluation of −10 or better within a few hours
of this machine) was met, after 9 M agent steps rather than within the 1 M tried here."""  # noqa: E501

# The reading of the second-game check, written by a person from its run
SECOND_GAME_READING = """\
**Reading** (written by hand from the run above). The population's mean return, in blocks of
10 updates, went 1.6, 2.3, 2.2, 2.4, 2.5, 2.6, 2.5, 2.5, 2.3, 2.1, 2.2, 2.0, 2.2: a rise in the
first 20 updates, from 0.65 at update 1, then no climb for the remaining 100. The evaluations
(2 episodes) read 0 for θ₀ and 1 to 3 afterwards; dqn_zoo's random score for Breakout is 1.7,
its human score 30.5, and the paper's ES reached 9.5 with 25 times these frames. The best
training episode scored 15. Some episodes stall: `es` presses FIRE once at reset (the 2017
wrapper stack's `FireReset`, escli/envs/atari.py), but after a lost life the ball waits for the
policy to press it, and a policy that does not waits until the 5,000-step training cap (the
population's mean length swings between about 250 and 1,700 steps); one evaluation ran to the
environment's own limit of 27,000 agent steps. We do not press FIRE after a lost life for the
agent (the paper says nothing of it, and it would be per-game help).

So at 2·10⁶ agent steps the shared setting neither fails on Breakout (it moved off θ₀ and
stays above random) nor shows a climb. Pong, with the same setting, did not climb within its
first 10⁶ agent steps either, and climbed clearly later in the long run (its first evaluation
of −10 or better after 9 M). This check gives no reason to change the setting for the seven
games, and no evidence that it will do well on them: the jobs keep it, one setting for every
game, and the 10⁷-step runs are the measurement."""


def run_dir(variant: str) -> Path:
    return rundir.run_dir_for("pong", SEED, OUT / variant)


def check_dir() -> Path:
    return rundir.run_dir_for(f"atari-{CHECK_GAME}", SEED, CHECK_OUT)


def run_all() -> None:
    for variant, (_, sets) in VARIANTS.items():
        advance("pong", SEED, OUT / variant, {**FIXED, **sets}, BUDGET)
    advance(f"atari/{CHECK_GAME}", SEED, CHECK_OUT, {"checkpoint.keep": "1"}, CHECK_BUDGET)


def _mean(values: list[float]) -> str:
    return f"{sum(values) / len(values):.1f}" if values else "—"


def _column(rows: list[dict[str, str]], key: str) -> list[float]:
    return [float(r[key]) for r in rows if r[key]]


def write() -> Path:
    lines = ["# Pong on this machine: which settings learn", "",
             "Generated by `python -m experiments.pong_tuning write` from the runs that `python "
             "-m experiments.pong_tuning run` trained into `results/pong-tuning/`.", "",
             f"- Machine: {os.cpu_count()} cores ({platform.machine()}); budget {BUDGET:,} agent "
             f"steps ({4 * BUDGET:,} frames) per run; tuning seed {SEED}, never reported.",
             "- Measures: the last and the best evaluation return (2 episodes, up to 30 no-ops, "
             "never capped), the population's mean return in the last iteration and averaged "
             "over the first and the last 10 updates (a steadier sign of a climb than two "
             "evaluation episodes; over capped rollouts where the variant caps them, so "
             "comparable only within a row), θ's norm at the start and the end, updates done, "
             "wall time.", "",
             "| variant | changes | updates | last eval | best eval | population mean | "
             "population mean, first / last 10 updates | θ norm | wall (min) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for variant, (what, _) in VARIANTS.items():
        path = run_dir(variant)
        if not rundir.progress_file(path).is_file():
            lines.append(f"| {variant} | {what} | — | — | — | — | — | — | — |")
            continue
        progress = rows(path)
        evals, means = _column(progress, "eval_return_mean"), _column(progress, "return_mean")
        norms = _column(progress, "theta_norm")
        done = "" if finished(path, BUDGET) else " (unfinished)"
        lines.append(f"| {variant}{done} | {what} | {progress[-1]['iteration']} | "
                     f"{f'{evals[-1]:.1f}' if evals else '—'} | "
                     f"{f'{max(evals):.1f}' if evals else '—'} | "
                     f"{f'{means[-1]:.1f}' if means else '—'} | "
                     f"{_mean(means[:10])} / {_mean(means[-10:])} | "
                     f"{norms[0]:.0f} → {norms[-1]:.0f} | "
                     f"{float(progress[-1]['time_s']) / 60:.0f} |")
    return write_page("pong-tuning", [*lines, "", READING], check_section())


def check_section() -> list[str]:
    """The second-game check: the shared jobs/atari/ setting on another game, measured alike."""
    path = check_dir()
    lines = ["", f"## The shared setting on a second game: {CHECK_GAME}, tuning seed {SEED}", "",
             f"`jobs/atari/{CHECK_GAME}.toml` exactly as `experiments/atari_jobs.py` generates it "
             "(the setting every jobs/atari/ job shares: 10 pairs, σ 0.005, Adam 0.003, cap "
             f"5,000, A3C with VBN), on tuning seed {SEED}, for {CHECK_BUDGET:,} agent steps "
             f"({4 * CHECK_BUDGET:,} frames); run by `python -m experiments.pong_tuning run` into "
             "`results/pong-tuning/second-game/`. Evaluations are 2 episodes every 10 updates, "
             "as in the job; θ₀'s is the untrained network's.", "",
             "| game | updates | θ₀'s evaluation | last eval | best eval | population mean, "
             "first / last 10 updates | θ norm | wall (min) |", "|---|---|---|---|---|---|---|---|"]
    if not rundir.progress_file(path).is_file():
        return [*lines, f"| {CHECK_GAME} | not run yet | | | | | | |"]
    progress = rows(path)
    evals, means = _column(progress, "eval_return_mean"), _column(progress, "return_mean")
    norms = _column(progress, "theta_norm")
    done = "" if finished(path, CHECK_BUDGET) else " (unfinished)"
    theta0 = progress[0]["eval_return_mean"] if progress[0]["iteration"] == "0" else ""
    lines.append(f"| {CHECK_GAME}{done} | {progress[-1]['iteration']} | "
                 f"{f'{float(theta0):.1f}' if theta0 else '—'} | "
                 f"{f'{evals[-1]:.1f}' if evals else '—'} | {f'{max(evals):.1f}' if evals else '—'} | "
                 f"{_mean(means[:10])} / {_mean(means[-10:])} | {norms[0]:.0f} → {norms[-1]:.0f} | "
                 f"{float(progress[-1]['time_s']) / 60:.0f} |")
    return [*lines, "", SECOND_GAME_READING]


if __name__ == "__main__":
    main("experiments.pong_tuning", run_all, write)
