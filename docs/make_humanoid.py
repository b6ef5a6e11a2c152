"""The Humanoid measurement queue (issue 40): short runs on a tuning seed that choose the
Humanoid-v5 job, written up as the last section of docs/ablations.md.

    python docs/make_humanoid.py run     # trains (or resumes, exactly) every missing run, in
                                         # the order of VARIANTS, one at a time, through `es
                                         # sweep`'s run loop, then `es evaluate --episodes 10`
    python docs/make_humanoid.py write   # prints the section; `python docs/make_ablations.py
                                         # write` puts it into docs/ablations.md

Each run is jobs/humanoid.toml with a variant's overrides and `checkpoint.keep=1`, seed 100 (a
tuning seed, never reported), 5 M timesteps, 2 workers, in
docs/ablation-runs/humanoid/<variant>/humanoid/seed-100/.
"""

from __future__ import annotations

import os
from pathlib import Path

from _generated import (
    DOCS,
    advance,
    evaluate_final,
    final_evaluation,
    finished,
    main,
    rows,
    started,
    train_command,
)

from escli import rundir
from escli.numerics import cpu_model
from escli.spec import load_spec

JOB, SEED, BUDGET, WORKERS = "humanoid", 100, 5_000_000, 2
OUT = DOCS / "ablation-runs" / "humanoid"
KEEP = {"checkpoint.keep": "1"}  # on every run: the final checkpoint is all `es evaluate` needs
VARIANTS = {  # run directory → its overrides on jobs/humanoid.toml; the order is the queue's
    "mlp-240": {"es.population": "240", "es.reward_shift": "5"},
    "mlp-1000": {"es.population": "1000", "es.reward_shift": "5"},
    "mlp-240-noise": {"es.population": "240", "es.reward_shift": "5",
                      "policy.action_noise_std": "0.01"},
    "mlp256-240": {"policy.hidden": "[256, 256]", "es.population": "240",
                   "es.reward_shift": "5"},
    "mlp-240-shift-0": {"es.population": "240", "es.reward_shift": "0"},
    "linear-240": {"policy.hidden": "[]", "es.population": "240", "es.reward_shift": "5"},
    "mlp-240-top-120": {"es.population": "240", "es.reward_shift": "5",
                        "es.top_directions": "120"},
}
LEVELS = (1_000, 3_000, 5_000, 6_000)  # evaluation returns; 6,000 is the paper's "solved"


def run_dir(variant: str, out: Path = OUT) -> Path:
    return rundir.run_dir_for(JOB, SEED, out / variant)


def run_all(out: Path = OUT, budget: int = BUDGET, variants: dict = VARIANTS) -> None:
    """Bring each variant's run to `budget` in order, one at a time, and score each finished
    run's final θ with `es evaluate --episodes 10` (evaluation.json)."""
    for variant, sets in variants.items():
        evaluate_final(advance(JOB, SEED, out / variant, {**sets, **KEEP}, budget, WORKERS),
                       budget)


def measures(path: Path, budget: int) -> dict:
    """One run's figures so far, from its progress.csv and evaluation.json (if it scores the
    newest θ); None where there is nothing yet."""
    progress = rows(path)
    if not progress:
        return {"status": "started, no iteration yet" if started(path) else "not started"}
    last = progress[-1]
    timesteps, time_s = int(last["timesteps"]), float(last["time_s"])
    ev = [r for r in progress if r["eval_return_mean"]]
    returns = [float(r["eval_return_mean"]) for r in ev]
    lengths = [float(r["episode_len_mean"]) for r in progress[-5:] if r["episode_len_mean"]]
    evaluation = final_evaluation(path)
    out = {
        "status": "finished" if finished(path, budget) else f"at {timesteps:,} timesteps",
        "last": returns[-1] if ev else None, "best": max(returns, default=None),
        "evaluate": evaluation and evaluation["return_mean"],
        "train_len": sum(lengths) / len(lengths) if lengths else None,
        "eval_len": float(ev[-1]["eval_len_mean"]) if ev else None,
        "steps_per_s": timesteps / time_s if time_s else None, "wall_min": time_s / 60,
    }
    for level in LEVELS:  # the first evaluation at or above it: (timesteps, minutes)
        first = next((r for r, ret in zip(ev, returns, strict=True) if ret >= level), None)
        out[level] = first and (int(first["timesteps"]), float(first["time_s"]) / 60)
    return out


def _cell(value: float | None) -> str:
    return "—" if value is None else f"{value:,.0f}"


def section(out: Path = OUT, budget: int = BUDGET, variants: dict = VARIANTS) -> list[str]:
    """docs/ablations.md's Humanoid part, from the runs below `out` so far (unfinished ones
    marked, with what they reached)."""
    base = load_spec(DOCS.parent / "jobs" / f"{JOB}.toml")
    p, es = base.policy, base.es
    lines = [
        "", "## Humanoid-v5: choosing the job", "",
        "The queue of issue 40: short runs, one at a time, that decide the Humanoid job. "
        "Generated from the runs that `python docs/make_humanoid.py run` trains into "
        "`docs/ablation-runs/humanoid/<variant>/humanoid/seed-100/`, in the order below; "
        "each ends with `es evaluate --episodes 10` of its final θ (evaluation.json).", "",
        f"- Machine: {os.cpu_count()} cores ({cpu_model()}), {WORKERS} rollout workers, one "
        "run at a time.",
        f"- Budget: {budget:,} timesteps per run (evaluation steps included); seed {SEED}, a "
        "tuning seed, never reported.",
        f"- Every run: `jobs/{JOB}.toml` ({base.env.id}, MLP "
        f"{'-'.join(map(str, p.hidden)) or 'linear'} {p.activation}, {p.action} actions, "
        f"{es.population} pairs, σ {es.sigma:g}, {es.optimizer} {es.learning_rate:g}, L2 "
        f"{es.l2_coeff:g}, episode cap {es.episode_cap}, evaluation every {base.eval.every} "
        f"iterations, {base.eval.episodes} episodes, no noise) with the variant's overrides "
        "and `checkpoint.keep=1`. `es.population` counts antithetic pairs, 2 episodes each.",
        "- For comparison, the paper's reference configuration (`configurations/humanoid.json` "
        "of openai/evolution-strategies-starter, for Humanoid-v1): each update waits for at "
        "least 10,000 episodes and 100,000 timesteps, a 256-256 tanh network, action noise "
        "0.01, σ 0.02, Adam 0.01, L2 0.005, observation statistics from 1 % of rollouts, the "
        "environment's own episode limit.",
        "- Humanoid-v5 pays 5 per step for staying up (its `healthy_reward`), so standing for "
        "1,000 steps scores about 5,000: 6,000, the paper's score for a solved Humanoid, "
        "needs walking. `es.reward_shift = 5` subtracts it from training rewards before "
        "ranking (ARS); every return below is the environment's own reward.",
        "- Returns: 'last' and 'best' of the training evaluations (progress.csv), '10 ep.' the "
        "final θ's `es evaluate`; lengths: training episodes over the last 5 iterations, and "
        "the last evaluation's. `*`: unfinished, figures so far.", "",
        "```sh",
    ]
    for variant, sets in variants.items():
        lines += [f"# {variant}",
                  train_command(JOB, SEED, budget, out / variant, {**sets, **KEEP}, WORKERS)]
    lines += ["```", "",
              "| variant | overrides | status | last | best | 10 ep. | train length | "
              "eval length | timesteps/s | wall (min) |", "|---" * 10 + "|"]
    table = {v: measures(run_dir(v, out), budget) for v in variants}
    name = {v: v if m["status"] in ("finished", "not started") else f"{v}*"
            for v, m in table.items()}
    for variant, m in table.items():
        sets = ", ".join(f"`{k}={v}`" for k, v in variants[variant].items())
        lines.append(f"| {name[variant]} | {sets} | {m['status']} | " + " | ".join(
            _cell(m.get(k)) for k in ("last", "best", "evaluate", "train_len", "eval_len",
                                      "steps_per_s")) + f" | {_cell(m.get('wall_min'))} |")
    lines += ["", "First evaluation at or above each return: timesteps, and wall-clock "
              "minutes of training.", "",
              "| variant | " + " | ".join(f"≥ {lv:,}" for lv in LEVELS) + " |",
              "|---" * (len(LEVELS) + 1) + "|"]
    for variant, m in table.items():
        cells = ["—" if not m.get(lv) else f"{m[lv][0] / 1e6:.2f} M, {m[lv][1]:.0f} min"
                 for lv in LEVELS]
        lines.append(f"| {name[variant]} | " + " | ".join(cells) + " |")
    return lines


if __name__ == "__main__":
    main("make_humanoid.py", run_all, lambda: "\n".join(section()))
