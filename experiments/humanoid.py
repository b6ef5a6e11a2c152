"""The Humanoid measurement queue (issue 40): short runs on a tuning seed that choose the
Humanoid-v5 job, written up as the Humanoid section of docs/ablations.md.

    python -m experiments.humanoid run     # trains (or resumes, exactly) every missing run, in
                                           # the order of VARIANTS, one at a time, through `es
                                           # sweep`'s run loop, then `es evaluate --episodes 10`
    python -m experiments.humanoid write   # prints the section; `python -m
                                           # experiments.ablations write` puts it into
                                           # docs/ablations.md

Each run is jobs/humanoid.toml with a variant's overrides and `checkpoint.keep=1`, seed 100 (a
tuning seed, never reported), 5 M timesteps, 2 workers, in
results/ablations/humanoid/<variant>/humanoid/seed-100/.

A variant in LONGER is then continued past 5 M, in a run directory of its own
(<variant>-long/): a copy of the finished 5 M run, resumed (exactly) to the longer budget, so
the 5 M table keeps its own figures and the long run is the one `es train` would give with the
longer budget from the start.
"""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks._common import RESULTS as BENCH_RESULTS
from benchmarks._common import shown_command
from escli import rundir
from escli.runlog import steppings
from escli.spec import load_spec
from experiments.pages import (
    KEEP,
    cell,
    figures,
    job_summary,
    long_commands,
    machine,
    main,
    marked,
    reached,
    rows,
    run_variant,
    shown,
    started,
    train_command,
)
from experiments.paths import ABLATIONS, DOCS, JOBS

JOB, SEED, BUDGET, WORKERS = "humanoid", 100, 5_000_000, 2
OUT = ABLATIONS / "humanoid"
STEP_BENCH = BENCH_RESULTS / "humanoid_step.json"  # its record
# ARS V2 (Mania et al. 2018, Humanoid: 230 directions, all used, step 0.02, noise 0.0075,
# states normalised with statistics of every state, the 5-per-step alive bonus removed):
# a linear policy, plain SGD, no weight decay, every rollout feeding the statistics, the
# environment's own horizon. ARS steps by α/(b·σ_R)·Σ(R⁺−R⁻)δ; with centred ranks in
# place of R/σ_R the same step size needs lr ≈ 7α (rank differences have std ≈ 0.41, ARS's
# normalised differences ≈ 1.41, and es divides by 2n, ARS by b = n), so 0.14.
ARS = {"policy.hidden": "[]", "es.population": "230", "es.reward_shift": "5",
       "es.sigma": "0.0075", "es.optimizer": "sgd", "es.momentum": "0",
       "es.learning_rate": "0.14", "es.l2_coeff": "0", "es.obs_norm_prob": "1.0",
       "es.episode_cap": "env"}
ARS_NORM = {"policy.obs_clip": "0", "policy.obs_std_floor": "1e-7"}  # ARS's MeanStdFilter
VARIANTS = {  # run directory → its overrides on jobs/humanoid.toml; the order is the queue's
    "mlp-240": {"es.population": "240", "es.reward_shift": "5"},
    "linear-ars-230": ARS,
    # ARS's update exactly: its returns divided by σ_R (`es.fitness_shaping = "std"`) in place
    # of centred ranks, and its observation normalisation (as linear-ars-230-norm). es's step
    # is lr/(2n)·Σ(F⁺−F⁻)ε and ARS's α/b·Σ(R⁺−R⁻)/σ_R·δ with b = n, so lr = 2α = 0.04.
    "linear-ars-230-std": {**ARS, **ARS_NORM, "es.learning_rate": "0.04",
                           "es.fitness_shaping": "std"},
    # linear-ars-230 with ARS's own observation normalisation: divided by the std itself (ARS's
    # MeanStdFilter; here 61 of Humanoid-v5's 348 coordinates have a std below the reference's
    # floor of 0.1, most of them cinert's) and never clipped (the reference clips at ±5)
    "linear-ars-230-norm": {**ARS, **ARS_NORM},
    # the chosen recipe's step size and noise: linear-ars-230-long climbs about 45 per M
    # timesteps from 15 M on; twice the step, or twice the noise, might climb faster
    "linear-ars-230-lr-0.28": {**ARS, "es.learning_rate": "0.28"},
    "linear-ars-230-sigma-0.015": {**ARS, "es.sigma": "0.015"},
    "mlp-1000": {"es.population": "1000", "es.reward_shift": "5"},
    "mlp256-240": {"policy.hidden": "[256, 256]", "es.population": "240",
                   "es.reward_shift": "5"},
    "mlp-240-noise": {"es.population": "240", "es.reward_shift": "5",
                      "policy.action_noise_std": "0.01"},
    "mlp-240-shift-0": {"es.population": "240", "es.reward_shift": "0"},
    "linear-240": {"policy.hidden": "[]", "es.population": "240", "es.reward_shift": "5"},
    "mlp-240-top-120": {"es.population": "240", "es.reward_shift": "5",
                        "es.top_directions": "120"},
}
# The variant jobs/beyond/humanoid.toml is (tests/test_jobs.py holds the job to it)
CHOSEN = "linear-ars-230"
# Continued past 5 M: ARS's own Humanoid-v1 log (modestyachts/ARS,
# trained_policies/Humanoid-v1/average_one/log.txt: the same 230 directions, step 0.02, noise
# 0.0075) averages 761 at iteration 100 (3.25 M timesteps), as flat as ours, then takes off
# near 13 M and passes 6,000 at 22.8 M timesteps. 5 M cannot show that; 30 M can.
LONGER = {"linear-ars-230": 30_000_000}
# Queued for 30 M too, and stopped at 5 M, where each was behind linear-ars-230 (issue 40's rule:
# a setting clearly behind at 5 M stops there)
PRUNED = ("linear-ars-230-norm", "linear-ars-230-std")
# Where a run's wall-clock figures are not the machine's (θ and returns are unaffected: a run's
# θ does not depend on its speed)
CAVEATS = {
    "linear-ars-230-norm": "its first 3.0 M timesteps (to iteration 91) and mlp-1000's first "
                           "3.0 M (to iteration 24) ran at the same time on the two cores, a "
                           "queue left running by mistake on 2026-12-22, so both runs' "
                           "timesteps/s and wall-clock minutes are slower than the machine's",
}
LEVELS = (1_000, 3_000, 5_000, 6_000)  # evaluation returns; 6,000 is the paper's "solved"


def run_dir(variant: str, out: Path = OUT) -> Path:
    return rundir.run_dir_for(JOB, SEED, out / variant)


def run_all(out: Path = OUT, budget: int = BUDGET, variants: dict = VARIANTS,
            longer: dict = LONGER) -> None:
    """Bring each variant's run to `budget` in order, one at a time, and score each finished
    run's final θ with `es evaluate --episodes 10` (evaluation.json); a variant in `longer`
    is then continued, as <variant>-long, to its longer budget before the next variant."""
    for variant, sets in variants.items():
        run_variant(JOB, SEED, out, variant, {**sets, **KEEP}, budget, WORKERS, longer.get(variant))


def runs(variants: dict = VARIANTS, longer: dict = LONGER, budget: int = BUDGET
         ) -> list[tuple[str, str, int]]:
    """Every run of the queue as (label, variant, budget): each variant's 5 M run, then each
    -long run."""
    return ([(v, v, budget) for v in variants]
            + [(f"{v}-long", v, b) for v, b in longer.items() if v in variants])


def measures(path: Path, budget: int) -> dict:
    """One run's figures so far (`pages.figures`), at the returns of LEVELS, and its
    training evaluations as "curve": (timesteps, mean return) each."""
    return {**figures(path, budget, LEVELS), "curve": evaluations(path)}


FIGURE = DOCS / "humanoid-tuning.png"
# ARS's published seed (modestyachts/ARS, trained_policies/Humanoid-v1/average_one/log.txt, the
# values of linear-ars-230-std on Humanoid-v1): its first 100-episode evaluation above 6,000
ARS_SEED_6000 = 22_755_239


def curves(out: Path = OUT, variants: dict = VARIANTS) -> dict[str, list[tuple[int, float]]]:
    """Each started variant's training evaluations, (timesteps, mean return), read from its
    -long run where it has one (a copy of the 5 M run, continued) and its 5 M run otherwise."""
    got = {}
    for variant in variants:
        long_run = run_dir(f"{variant}-long", out)
        run = long_run if started(long_run) else run_dir(variant, out)
        if started(run):
            got[variant] = evaluations(run)
    return got


def evaluations(run: Path) -> list[tuple[int, float]]:
    """A run's training evaluations so far: (timesteps, mean return) each."""
    return [(int(r["timesteps"]), float(r["eval_return_mean"])) for r in rows(run)
            if r["eval_return_mean"]]


def projection(points: list[tuple[int, float]], level: float = 6_000) -> tuple[float, float] | None:
    """A straight line through the second half of a run's evaluations (least squares):
    (its slope in return per million timesteps, the timesteps at which it reaches `level`);
    None for fewer than 4 evaluations or a line that does not climb."""
    half = points[len(points) // 2:]
    if len(half) < 2 or len(points) < 4:
        return None
    import numpy as np

    t = np.array([p[0] for p in half], float)
    r = np.array([p[1] for p in half], float)
    slope, icpt = np.polyfit(t, r, 1)
    if slope <= 0:
        return None
    return float(slope * 1e6), float((level - icpt) / slope)


def projected(points: list[tuple[int, float]]) -> str:
    """The projection as a clause for the page and the README ("" where there is none)."""
    if not (proj := projection(points)):
        return ""
    return (f"; a straight line through the second half of its evaluations climbs "
            f"{proj[0]:,.0f} per million timesteps and would reach 6,000 at about "
            f"{proj[1] / 1e6:,.0f} M timesteps")


def plot(out: Path = OUT, path: Path = FIGURE, variants: dict = VARIANTS) -> Path:
    """docs/humanoid-tuning.png: every variant's evaluation curve, the paper's 6,000, and where
    ARS's published seed first passed it. `python -m experiments.ablations write` draws it
    with the page."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    for variant, points in curves(out, variants).items():
        line, = ax.plot([t / 1e6 for t, _ in points], [r for _, r in points], lw=1.2,
                        label=variant)
        if variant in LONGER and (proj := projection(points)):
            start = points[len(points) // 2]
            ax.plot([start[0] / 1e6, proj[1] / 1e6],
                    [6_000 - proj[0] * (proj[1] - start[0]) / 1e6, 6_000], ls=":",
                    color=line.get_color(), label=f"{variant}: its second half's line, "
                    f"+{proj[0]:,.0f} per M timesteps")
    ax.axhline(6_000, color="black", ls="--", lw=0.8, label="6,000: the paper's 'solved'")
    ax.plot([ARS_SEED_6000 / 1e6], [6_000], marker="*", ms=12, color="tab:red", ls="none",
            label="ARS's published seed (Humanoid-v1) first above 6,000")
    ax.set(xlabel="timesteps (millions)", ylabel="evaluation return (environment's reward)",
           title=f"Humanoid-v5, tuning seed {SEED}: the variants of experiments/humanoid.py")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def stepping_note(labels: list[str], out: Path = OUT) -> str:
    """Which runs stepped Humanoid directly (history.jsonl's `stepping`): the same θ as
    gymnasium's step, faster, so timesteps/s and minutes compare only within one stepping."""
    how = {label: steppings(run_dir(label, out)) for label in labels
           if started(run_dir(label, out))}
    direct = [label for label, s in how.items() if "direct MuJoCo" in s]
    bench = json.loads(STEP_BENCH.read_text(encoding="utf-8"))
    text = ("Stepping: Humanoid-v5 is stepped directly since 2026-12-23 (`env.direct`, the same "
            f"episodes and θ as gymnasium's step, {bench['ratio']:.2f} times its timesteps/s "
            f"end to end on {bench['machine']['cpu']}, 2 workers: "
            f"`{shown_command(bench['command'])}`); runs "
            "whose history does not record it were stepped through gymnasium, so timesteps/s "
            "and minutes compare only between runs stepped alike. ")
    return text + (f"Stepped directly (in part or whole): {', '.join(direct)}." if direct
                   else "Every run here was stepped through gymnasium.")


def section(out: Path = OUT, budget: int = BUDGET, variants: dict = VARIANTS,
            longer: dict = LONGER) -> list[str]:
    """docs/ablations.md's Humanoid part, from the runs below `out` so far (unfinished ones
    marked, with what they reached)."""
    base = load_spec(JOBS / f"{JOB}.toml")
    lines = [
        "", "## Humanoid-v5: choosing the job", "",
        "The queue of issue 40: short runs, one at a time, that decide the Humanoid job. "
        "Generated from the runs that `python -m experiments.humanoid run` trains into "
        f"`{shown(out)}/<variant>/humanoid/seed-100/`, in the order below; "
        "each ends with `es evaluate --episodes 10` of its final θ (evaluation.json).", "",
        f"- Machine: {machine(WORKERS)}.",
        f"- Budget: {budget:,} timesteps per run (evaluation steps included); seed {SEED}, a "
        "tuning seed, never reported.",
        f"- Every run: `jobs/{JOB}.toml` ({job_summary(base)}) with the variant's overrides "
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
        if variant in longer:
            lines += [f"# {variant}-long: a copy of {variant}'s finished run, continued",
                      *long_commands(run_dir(variant, out), run_dir(f"{variant}-long", out),
                                     longer[variant])]
    lines += ["```", "",
              "| variant | overrides | status | last | best | 10 ep. | train length | "
              "eval length | timesteps/s | wall (min) |", "|---" * 10 + "|"]
    rows_ = runs(variants, longer, budget)
    table = {label: measures(run_dir(label, out), b) for label, _, b in rows_}
    name = {label: marked(label, m) for label, m in table.items()}
    for label, variant, b in rows_:
        m = table[label]
        sets = ", ".join(f"`{k}={v}`" for k, v in variants[variant].items())
        if b != budget:
            sets += f"; to {b / 1e6:g} M timesteps"
        lines.append(f"| {name[label]} | {sets} | {m['status']} | " + " | ".join(
            cell(m.get(k)) for k in ("last", "best", "evaluate", "train_len", "eval_len",
                                     "steps_per_s")) + f" | {cell(m.get('wall_min'))} |")
    lines += ["", "First evaluation at or above each return: timesteps, and wall-clock "
              "minutes of training (a -long run's count from its start at 0).", "",
              "| variant | " + " | ".join(f"≥ {lv:,}" for lv in LEVELS) + " |",
              "|---" * (len(LEVELS) + 1) + "|"]
    for label, m in table.items():
        lines.append(f"| {name[label]} | " + " | ".join(reached(m.get(lv)) for lv in LEVELS)
                     + " |")
    lines += ["", f"![Humanoid tuning curves]({FIGURE.name}) (`{FIGURE.name}`, from the "
              "same runs: each variant's training evaluations, its -long run where it has one)"]
    lines += ["", stepping_note([label for label, _, _ in rows_], out)]
    lines += [f"\n{label}: {text}." for label, text in CAVEATS.items() if label in variants]
    if pruned := [v for v in PRUNED if v in variants]:
        lines += ["", f"Queued for 30 M timesteps as well, and stopped at 5 M, where each was "
                  f"behind {', '.join(longer)} (a setting clearly behind at 5 M stops there): "
                  f"{', '.join(pruned)}."]
    return lines + verdict(table, variants, budget)


def verdict(table: dict[str, dict], variants: dict, budget: int) -> list[str]:
    """The generated reading: the finished 5 M runs ranked by their final 10-episode
    evaluation, and how far each longer run got."""
    done = sorted(((m["evaluate"], v) for v, m in table.items()
                   if v in variants and m["status"] == "finished" and m["evaluate"] is not None),
                  reverse=True)
    lines = []
    if done:
        ranked = ", ".join(f"{v} {score:,.0f}" for score, v in done)
        lines += ["", f"At {budget / 1e6:g} M timesteps, the finished runs by their final θ's "
                  f"10-episode evaluation: {ranked}."]
    for label, m in table.items():
        if label in variants or m["status"] == "not started":
            continue
        top = max((lv for lv in LEVELS if m.get(lv)), default=None)
        got = (f"first reached {top:,} at {m[top][0] / 1e6:.1f} M timesteps, "
               f"{m[top][1] / 60:.1f} hours of training" if top else
               "reached none of the levels")
        lines += ["", f"{label}: {m['status']}; best evaluation {cell(m['best'])}; {got}"
                  + (f"; its final θ scores {cell(m['evaluate'])} over 10 episodes"
                     if m["evaluate"] is not None else "") + projected(m.get("curve", []))
                  + "."]
    return lines


if __name__ == "__main__":
    main("experiments.humanoid", run_all, lambda: "\n".join(section()))
