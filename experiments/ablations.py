"""The ablation behind the defaults: each choice of "Faithful by default" against its
alternative, made by `es` itself, written up into docs/ablations.md.

    python -m experiments.ablations run      # trains every missing run (resumes unfinished
                                             # ones) through `es sweep`'s run loop
                                             # (escli.sweep.advance)
    python -m experiments.ablations write    # docs/ablations.md from the recorded runs, with
                                             # experiments/humanoid.py's section, then
                                             # experiments/hopper.py's and
                                             # experiments/walker2d.py's, at its end

The base configuration is the reference code's behaviour (openai/evolution-strategies-starter):
independent reset seeds for the two members of a pair, the environment's own episode limit,
each rollout recording observation statistics with probability 0.01. Each variant changes one
choice and keeps the rest. Seeds 100 and 101 are tuning seeds, never reported in Table 1
(which uses seeds 0-5). Runs go to results/ablations/<variant>/<job>/seed-<N>/, tuning runs
beside the shipped ones (experiments.paths.TUNING), in none of the report's tables. The reading
of the tables, the decision rule written down before the last runs finished and its outcome,
is CONCLUSIONS below, written by a person; `write` puts it after the tables.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import numpy as np

from escli import rundir
from escli.reporting import paper
from experiments.hopper import section as hopper_section
from experiments.humanoid import plot as humanoid_plot
from experiments.humanoid import section as humanoid_section
from experiments.humanoid_judging import section as judging_section
from experiments.pages import advance, evaluate_final, finished, main, rows, train_command, write_page
from experiments.paths import ABLATIONS
from experiments.walker2d import WALKER2D

OUT = ABLATIONS
SEEDS = (100, 101)
BUDGET = 2_000_000  # timesteps per run (evaluation steps included, as everywhere in es)
ENVS = {  # job file → gymnasium id (the TRPO scores of escli/reporting/data/table3.csv are per id)
    "hopper": "Hopper-v5",
    "walker2d": "Walker2d-v5",
    "half_cheetah": "HalfCheetah-v5",
    "swimmer": "Swimmer-v5",
}
BASE = {
    "es.population": "40", "es.pair_seeds": "independent", "es.episode_cap": "env",
    "es.obs_norm_prob": "0.01", "es.obs_norm_min": "0",
    "eval.every": "2", "eval.early": "0", "eval.initial": "true", "eval.episodes": "5",
    "checkpoint.every": "20", "checkpoint.keep": "1",
}
VARIANTS = {  # name → (what changes, the overrides on top of BASE, the jobs it applies to)
    "reference": ("the reference code's behaviour (the base)", {}, tuple(ENVS)),
    "shared-seeds": ("es.pair_seeds = 'shared' (common random numbers)",
                     {"es.pair_seeds": "shared"}, tuple(ENVS)),
    "adaptive-cap": ("es.episode_cap = 'adaptive' (2 × last mean length)",
                     {"es.episode_cap": "adaptive"}, tuple(ENVS)),
    "obs-prob-0.1": ("es.obs_norm_prob = 0.1 (8 recorded rollouts per iteration, not 0.8)",
                     {"es.obs_norm_prob": "0.1"}, tuple(ENVS)),
    "action-noise": ("policy.action_noise_std = 0.01 (the reference's humanoid config; "
                     "continuous actions only, so not Hopper and Swimmer, which use bins)",
                     {"policy.action_noise_std": "0.01"}, ("walker2d", "half_cheetah")),
}
FIXED_BUDGETS = (500_000, 1_000_000, 2_000_000)

# The longer experiments on Hopper and Walker2d, 10 M timesteps each. The alive-bonus trap
# (issue 23): the shipped jobs as they are, against the same jobs with es.reward_shift = 1
# (ARS's removal of the survival bonus), longer than the one-choice ablation above because the
# trap shows late (a policy that stands for 1,000 steps). Then the population: the shipped jobs
# (shift-0 is exactly that) against 80 pairs per update at the same timesteps.
SHIFT_SEEDS = (100, 101, 102)
SHIFT_BUDGET = 10_000_000
SHIFT_JOBS = {"hopper": "Hopper-v5", "walker2d": "Walker2d-v5"}
LONG_VARIANTS = {"shift-0": {"es.reward_shift": "0"},  # run directory → its overrides
                 "shift-1": {"es.reward_shift": "1"},
                 "population-80": {"es.population": "80"}}
SHIFTS = ("shift-0", "shift-1")
POPULATIONS = ("shift-0", "population-80")  # shift-0: the shipped job, 40 pairs
SHIFT_LEVELS = (75, 100)  # TRPO's score at these % of its training (table3.csv)


# The reading of the one-choice tables above, written by a person (in the page after them)
CONCLUSIONS = """\
## Decision rule (written down before the last runs finished)

For each choice, the variant replaces the reference's behaviour as the default only if its
mean evaluation return at 2 M timesteps (over the seeds) is higher than the reference's on at
least 3 of the environments it was run on (2 of 2 for action noise), and it does not reach
TRPO's 50 % score later on any environment where both reach it. A tie (HalfCheetah and Swimmer
never end early, so the adaptive cap cannot bind there and both variants are identical) counts
for the reference. Otherwise the reference's behaviour stays the default, which is also the
rule the issue set: faithful unless measured better.

Two seeds at 2 M timesteps is a small, noisy sample (seed-to-seed differences within a variant
are as large as the differences between variants); the table is evidence for the defaults, not
a ranking of the variants.

## Outcome

Mean evaluation return at 2 M timesteps, variant against the reference (from the tables above):

| choice | Hopper | Walker2d | HalfCheetah | Swimmer | better on | default |
|---|---|---|---|---|---|---|
| `pair_seeds = "shared"` | 1,778 vs 1,569 | 954 vs 1,084 | 2,563 vs 2,779 | 244 vs 131 | 2 of 4 | `"independent"` (the reference) |
| `episode_cap = "adaptive"` | 1,701 vs 1,569 | 1,055 vs 1,084 | identical | identical | 1 of 4 | `"env"` (the reference) |
| `obs_norm_prob = 0.1` | 1,068 vs 1,569 | 1,008 vs 1,084 | 2,932 vs 2,779 | 291 vs 131 | 2 of 4 | `0.01` (the reference) |
| `action_noise_std = 0.01` | — (bins) | 995 vs 1,084 | 2,342 vs 2,779 | — (bins) | 0 of 2 | `0.0` (differs from the reference's config) |

So the defaults and the six Table 1 jobs are the reference code's behaviour, with one
exception: the reference's humanoid configuration adds action noise of standard deviation 0.01
to training rollouts, and here that was worse on both continuous-action environments (by 8 %
on Walker2d and 16 % on HalfCheetah at 2 M timesteps), so `es` uses none
(`policy.action_noise_std = 0.0`; set it to 0.01 for the reference's behaviour). Common random
numbers (`shared`) and a higher recording rate helped on Swimmer and hurt on two of the other
three; we have not measured why. With two seeds these differences are within the seed-to-seed
spread (see the per-run table), which is why the rule falls back to the reference."""  # noqa: E501


def shift_command(variant: str, job: str, seed: int) -> str:
    return train_command(job, seed, SHIFT_BUDGET, OUT / variant,
                         {**LONG_VARIANTS[variant], "checkpoint.keep": "1"})


def command(variant: str, job: str, seed: int) -> str:
    return train_command(job, seed, BUDGET, OUT / variant, {**BASE, **VARIANTS[variant][1]})


def run_dir(variant: str, job: str, seed: int) -> Path:
    return rundir.run_dir_for(job, seed, OUT / variant)


def run_all() -> None:
    run_long()
    for seed in SEEDS:  # interleaved, so a slower stretch of the machine hits every variant
        for job in ENVS:
            for variant in VARIANTS:
                if job not in VARIANTS[variant][2]:
                    continue
                advance(job, seed, OUT / variant, {**BASE, **VARIANTS[variant][1]}, BUDGET,
                        workers=2)


def run_long() -> None:
    """Train (or resume) each run of the longer experiments, then score its final θ with `es
    evaluate` (10 episodes, evaluation.json): seed by seed, so a stopped queue leaves matched
    sets."""
    for seed in SHIFT_SEEDS:
        for job in SHIFT_JOBS:
            for variant, sets in LONG_VARIANTS.items():
                path = advance(job, seed, OUT / variant, {**sets, "checkpoint.keep": "1"},
                               SHIFT_BUDGET, workers=2)
                evaluate_final(path, SHIFT_BUDGET)


def trpo_score(env_id: str, pct: int) -> float:
    """TRPO's score at `pct` % of its training (the paper's Table 3, escli/reporting/data)."""
    return next(lv.trpo_score for lv in paper.levels_for(env_id) if lv.progress_pct == pct)


def measures(path: Path, env_id: str) -> dict[str, float | None]:
    """Eval return at the fixed budgets (the last evaluation at or before each), the first
    evaluated timestep at or above TRPO's 50 % score, and the wall time."""
    progress = rows(path)
    ev = [(int(r["timesteps"]), float(r["eval_return_mean"])) for r in progress if r["eval_return_mean"]]
    out: dict[str, float | None] = {}
    for b in FIXED_BUDGETS:
        before = [ret for t, ret in ev if t <= b]
        out[f"eval@{b}"] = before[-1] if before else None
    level = trpo_score(env_id, 50)
    out["t50"] = next((t for t, ret in ev if ret >= level), None)
    out["wall_s"] = float(progress[-1]["time_s"])
    return out


def _mean(values: list[float | None]) -> str:
    done = [v for v in values if v is not None]
    if not done:
        return "—"
    return f"{np.mean(done):,.0f}" if len(done) == len(values) else f"{np.mean(done):,.0f}*"


def _t50(values: list[float | None]) -> str:
    reached = [v for v in values if v is not None]
    if len(reached) < len(values):
        return f"{len(reached)}/{len(values)} reached" + (
            f" ({np.mean(reached) / 1e6:.2f}M)" if reached else "")
    return f"{np.mean(reached) / 1e6:.2f}M"


def write() -> Path:
    lines = [
        "# Ablation: the reference's behaviour against ours, one choice at a time",
        "",
        "Generated by `python -m experiments.ablations write` from the runs that "
        "`python -m experiments.ablations run` trained into `results/ablations/` (their "
        "`job.toml` and `progress.csv` are committed). Do not edit by hand.",
        "",
        f"- Machine: {os.cpu_count()} cores ({platform.machine()}, {platform.system()}), "
        "2 rollout workers; the machine was also used for development while these ran, "
        "so wall times are indicative only.",
        f"- Budget: {BUDGET:,} timesteps per run (evaluation steps included); tuning seeds "
        f"{', '.join(map(str, SEEDS))}, never reported in Table 1.",
        "- Every run: the shipped job file (`jobs/<job>.toml`: population 40, σ 0.02, Adam "
        "0.01, L2 0.005, MLP 64-64 tanh, 10 bins for Hopper and Swimmer) with these overrides: "
        + ", ".join(f"`{k}={v}`" for k, v in BASE.items()) + ". Each variant changes one of them.",
        "- Measures, each the mean over the seeds: the evaluation return (5 episodes, no "
        "noise) last recorded at or before 0.5 M, 1 M and 2 M timesteps; the first evaluated "
        "timestep with a return at or above TRPO's 50 % score (`escli/reporting/data/table3.csv`); the "
        "wall time of the run. `*`: not every seed has a value.",
        "",
        "Command of one run, e.g. the reference variant on Hopper, seed 100:",
        "",
        "```sh",
        command("reference", "hopper", 100),
        "```",
        "",
        "| variant | changes |",
        "|---|---|",
    ]
    lines += [f"| {name} | {what} |" for name, (what, _, _) in VARIANTS.items()]
    for job, env_id in ENVS.items():
        level = trpo_score(env_id, 50)
        lines += ["", f"## {env_id}", "", f"TRPO's 50 % score: {level:g}.", "",
                  "| variant | seeds | eval @ 0.5 M | eval @ 1 M | eval @ 2 M | "
                  "timesteps to 50 % | wall time (s) |",
                  "|---|---|---|---|---|---|---|"]
        for variant in VARIANTS:
            if job not in VARIANTS[variant][2]:
                continue
            ms = [measures(run_dir(variant, job, s), env_id) for s in SEEDS
                  if finished(run_dir(variant, job, s), BUDGET)]
            if not ms:
                lines.append(f"| {variant} | 0 | — | — | — | — | — |")
                continue
            cells = [_mean([m[f"eval@{b}"] for m in ms]) for b in FIXED_BUDGETS]
            lines.append(f"| {variant} | {len(ms)} | " + " | ".join(cells) + " | "
                         + _t50([m["t50"] for m in ms]) + f" | {_mean([m['wall_s'] for m in ms])} |")
    lines += ["", "## Per run", "", "| variant | env | seed | " + " | ".join(
        f"eval @ {b / 1e6:g} M" for b in FIXED_BUDGETS) + " | to 50 % | wall (s) |",
        "|---|---|---|" + "---|" * (len(FIXED_BUDGETS) + 2)]
    for variant in VARIANTS:
        for job, env_id in ENVS.items():
            for s in SEEDS:
                if not finished(run_dir(variant, job, s), BUDGET):
                    continue
                m = measures(run_dir(variant, job, s), env_id)
                cells = ["—" if m[f"eval@{b}"] is None else f"{m[f'eval@{b}']:,.0f}"
                         for b in FIXED_BUDGETS]
                t50 = "not reached" if m["t50"] is None else f"{m['t50']:,}"
                lines.append(f"| {variant} | {env_id} | {s} | " + " | ".join(cells)
                             + f" | {t50} | {m['wall_s']:,.0f} |")
    humanoid_plot()
    return write_page("ablations", [*lines, "", CONCLUSIONS],
                      shift_section() + population_section() + humanoid_section()
                      + judging_section() + hopper_section() + hopper_section(WALKER2D))


def shift_measures(path: Path, env_id: str) -> dict:
    """One reward-shift run: its final evaluation (evaluation.json: 10 episodes of the final θ,
    the environment's own reward), best training evaluation, first evaluated timestep at or
    above TRPO's 75 % and 100 % scores, wall time."""
    progress = rows(path)
    ev = [(int(r["timesteps"]), float(r["eval_return_mean"])) for r in progress if r["eval_return_mean"]]
    record = json.loads(rundir.evaluation_file(path).read_text(encoding="utf-8"))
    out = {"final": record["return_mean"], "length": float(np.mean(record["lengths"])),
           "best": max(r for _, r in ev), "wall_s": float(progress[-1]["time_s"])}
    for pct in SHIFT_LEVELS:
        level = trpo_score(env_id, pct)
        out[f"t{pct}"] = next((t for t, r in ev if r >= level), None)
    return out


def _reach(values: list[int | None]) -> str:
    reached = [v for v in values if v is not None]
    cell = f"{len(reached)} of {len(values)}"
    return cell + (f" ({np.mean(reached) / 1e6:.2f} M)" if reached else "")


def shift_section() -> list[str]:
    """docs/ablations.md's reward-shift part, from the runs finished so far."""
    return long_section(
        "The alive-bonus trap: `es.reward_shift` 0 against 1",
        "Hopper and Walker2d pay 1 per step for staying healthy, so a policy that stands "
        "still for 1,000 steps earns about 1,000 whatever it does; two of the four Table 1 "
        "Hopper seeds end there. ARS (Mania et al. 2018) ranks training rollouts by the "
        "return less the bonus. Here: the shipped jobs as they are (`shift-0`), against "
        "the same jobs with `es.reward_shift = 1` (`shift-1`)", SHIFTS, "Hopper, shift 1")


def population_section() -> list[str]:
    """docs/ablations.md's population part (40 against 80 pairs), from the runs finished so far;
    nothing until a population-80 run has finished."""
    if not any(finished(run_dir("population-80", job, s), SHIFT_BUDGET)
               for job in SHIFT_JOBS for s in SHIFT_SEEDS):
        return []
    return long_section(
        "Population: 40 against 80 pairs at the same timesteps",
        "The paper's ES used about 5,000 pairs per update, ours 40, and the README named the "
        "population as the likely main reason our sample counts differ from the paper's. "
        "Here: the shipped jobs (`shift-0` above, 40 pairs), against the same jobs with "
        "`es.population = 80` (`population-80`: each update takes twice the episodes, so "
        "there are half as many updates in the same timesteps)", POPULATIONS, "Hopper, 80 pairs")


def long_section(title: str, intro: str, variants: tuple[str, ...], example: str) -> list[str]:
    """One longer experiment's part of docs/ablations.md: per environment, each variant's seeds
    summarised, then each run."""
    lines = ["", f"## {title}", "",
             f"{intro}, on tuning seeds "
             f"{', '.join(map(str, SHIFT_SEEDS))}, {SHIFT_BUDGET:,} timesteps each, 2 workers; "
             "every number below is the environment's own reward. Each run ends with `es "
             "evaluate --episodes 10` of its final θ ('final', and its mean episode length: "
             "1,000 means it never fell). 'reach 75 % / 100 %': seeds whose evaluations "
             "reached TRPO's score at that level of its training (table3.csv), and the mean "
             "timesteps to it over those that did.", "",
             f"Command of one run, e.g. {example}, seed 100:", "", "```sh",
             shift_command(variants[-1], "hopper", 100), "```"]
    for job, env_id in SHIFT_JOBS.items():
        levels = ", ".join(f"{p} %: {trpo_score(env_id, p):g}" for p in SHIFT_LEVELS)
        lines += ["", f"### {env_id}", "", f"TRPO's scores: {levels}.", "",
                  "| variant | seeds | final: mean (min–max) | mean length | best evaluation | "
                  "reach 75 % | reach 100 % | wall (min) |",
                  "|---|---|---|---|---|---|---|---|"]
        for variant in variants:
            done = [run_dir(variant, job, s) for s in SHIFT_SEEDS
                    if finished(run_dir(variant, job, s), SHIFT_BUDGET)
                    and rundir.evaluation_file(run_dir(variant, job, s)).is_file()]
            ms = [shift_measures(p, env_id) for p in done]
            if not ms:
                lines.append(f"| {variant} | 0 of {len(SHIFT_SEEDS)} | — | — | — | — | — | — |")
                continue
            finals = [m["final"] for m in ms]
            lines.append(
                f"| {variant} | {len(ms)} of {len(SHIFT_SEEDS)} | {np.mean(finals):,.0f} "
                f"({min(finals):,.0f}–{max(finals):,.0f}) | "
                f"{np.mean([m['length'] for m in ms]):,.0f} | "
                f"{np.mean([m['best'] for m in ms]):,.0f} | {_reach([m['t75'] for m in ms])} | "
                f"{_reach([m['t100'] for m in ms])} | {np.mean([m['wall_s'] for m in ms]) / 60:.1f} |")
        lines += ["", "| variant | seed | final | mean length | best | to 75 % | to 100 % |",
                  "|---|---|---|---|---|---|---|"]
        for variant in variants:
            for seed in SHIFT_SEEDS:
                path = run_dir(variant, job, seed)
                if not (finished(path, SHIFT_BUDGET) and rundir.evaluation_file(path).is_file()):
                    continue
                m = shift_measures(path, env_id)
                cells = ["not reached" if m[f"t{p}"] is None else f"{m[f't{p}']:,}"
                         for p in SHIFT_LEVELS]
                lines.append(f"| {variant} | {seed} | {m['final']:,.1f} | {m['length']:,.0f} | "
                             f"{m['best']:,.1f} | " + " | ".join(cells) + " |")
    return lines


if __name__ == "__main__":
    main("experiments.ablations", run_all, write)
