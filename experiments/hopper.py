"""The plateau queues of issue 41: which setting takes a second-Table-1 job past TRPO's final
score, on tuning seeds, each written up after the Humanoid section of docs/ablations.md. This
module is the queue (`Plateau`, `run_all`, `section`) and Hopper's instance of it;
experiments/walker2d.py is Walker2d's.

    python -m experiments.hopper run     # trains (or resumes, exactly) every missing run through
                                         # `es sweep`'s run loop: seed 100 of every variant, in
                                         # the queue's order, then seed 101, then 102 (a stopped
                                         # queue leaves matched sets), each then scored by `es
                                         # evaluate --episodes 10`
    python -m experiments.hopper write   # prints the section; `python -m
                                         # experiments.ablations write` puts it into
                                         # docs/ablations.md

Hopper's runs are jobs/beyond/hopper.toml (`es.reward_shift = 1`) with the binned head it began
with written out (`BINNED`), a variant's overrides and `checkpoint.keep=1`, seeds 100-102
(tuning seeds, never reported), 12.5 M timesteps, 2 workers, in
results/ablations/hopper/<variant>/hopper-beyond/seed-<N>/.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from escli import rundir
from escli.reporting import paper
from escli.spec import load_spec, override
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
    run_variant,
    shown,
    train_command,
)
from experiments.paths import ABLATIONS, JOBS


@dataclass(frozen=True)
class Plateau:
    """One plateau queue: `jobs/<job>.toml` with `head` written out on every run, each of
    `variants` (run directory → its `--set`s, in the queue's order) on each of `seeds` to
    `budget` timesteps, and a variant of `longer` then continued, as <variant>-long, to its
    longer budget. `levels`: TRPO's score at each % of its training (None: the paper's Table 3
    for the job's environment); success is a seed past the 100 % one."""

    script: str  # the module that trains and writes this queue: `python -m <script> run|write`
    job: str
    head: dict[str, str]
    head_note: str  # why `head` is written out, for the section's header
    variants: dict[str, dict[str, str]]
    longer: dict[str, int]
    out: Path  # runs: <out>/<variant>/<job name>/seed-<N>/
    title: str  # the section's heading, after the environment id
    purpose: str  # the section's opening sentences
    seeds: tuple[int, ...] = (100, 101, 102)
    budget: int = 12_500_000
    workers: int = 2
    levels: dict[int, float] | None = None

    @cached_property
    def base(self):
        """The job every run starts from: the job file with `head` written out."""
        return load_spec(JOBS / f"{self.job}.toml",
                         [f"{k}={v}" for k, v in self.head.items()])

    @cached_property
    def trpo(self) -> dict[int, float]:
        """TRPO's score at 25, 50, 75 and 100 % of its training (table3.csv unless `levels`)."""
        return self.levels or {lv.progress_pct: lv.trpo_score
                               for lv in paper.levels_for(self.base.env.id)}

    @property
    def env(self) -> str:
        """The environment's name in prose: Hopper-v5 → Hopper."""
        return self.base.env.id.split("-")[0]


# The queue measures the binned job it began with (the paper's 10 bins per joint), written out
# on every run so that it keeps measuring that job whatever head jobs/beyond/hopper.toml ships
BINNED = {"policy.action": "bins", "policy.bins": "10"}
HOPPER = Plateau(
    script="experiments.hopper", job="beyond/hopper", head=BINNED,
    head_note="the binned job the queue began with",
    variants={  # run directory → its overrides on jobs/beyond/hopper.toml; the queue's order
        "base": {},
        "continuous": {"policy.action": "continuous"},  # one output per joint, not 10 bins
        "population-80": {"es.population": "80"},
        "sigma-0.01": {"es.sigma": "0.01"},
        "sigma-0.05": {"es.sigma": "0.05"},
        "top-20": {"es.top_directions": "20"},  # ARS: the update uses the best 20 of the 40 pairs
        # a late learning-rate decay: the shipped seeds plateau from about update 150 of their
        # ~270 (12.5 M timesteps), so Adam's step halves every 40 updates from there (÷8 by 270)
        "lr-decay-150": {"es.lr_decay_start": "150", "es.lr_half_life": "40"},
    },
    # Continued past 12.5 M, seed by seed, in a run directory of its own (<variant>-long: a copy
    # of the finished run, resumed): continuous seed 100 passed TRPO's final score at 10.9 M and
    # seed 101 was still climbing at 12.5 M (issue 41's "a longer budget")
    longer={"continuous": 25_000_000},
    out=ABLATIONS / "hopper", title="what lifts the plateau",
    purpose="The queue of issue 41: settings that might take the hopping seeds of "
            "`jobs/beyond/hopper.toml` (with 10 action bins, as it was then) past TRPO's final "
            "score, Table 1's 100 % level, which no Hopper run had reached when the issue was "
            "filed.",
)


def run_dir(variant: str, seed: int, q: Plateau = HOPPER) -> Path:
    return rundir.run_dir_for(q.base.name, seed, q.out / variant)


def overrides(sets: dict, q: Plateau = HOPPER) -> dict:
    """A run's `--set`s: the queue's head, the variant's own, then `checkpoint.keep=1`."""
    return {**q.head, **sets, **KEEP}


def run_all(q: Plateau = HOPPER) -> None:
    """Bring each run to the queue's budget, seed by seed and, within a seed, variant by
    variant, one at a time, and score each finished run's final θ with `es evaluate
    --episodes 10` (evaluation.json); a variant in `longer` is then continued, as
    <variant>-long, to its longer budget before the next variant."""
    for seed in q.seeds:
        for variant, sets in q.variants.items():
            run_variant(q.job, seed, q.out, variant, overrides(sets, q), q.budget, q.workers,
                        q.longer.get(variant))


def runs(q: Plateau = HOPPER) -> list[tuple[str, str, int]]:
    """The queue's run kinds as (label, variant, budget): each variant at the queue's budget,
    then each -long continuation."""
    return ([(v, v, q.budget) for v in q.variants]
            + [(f"{v}-long", v, b) for v, b in q.longer.items() if v in q.variants])


def measures(path: Path, budget: int, q: Plateau = HOPPER) -> dict:
    """One run's figures so far (`pages.figures`), at TRPO's scores of the queue."""
    return figures(path, budget, q.trpo.values())


def _past(values: list[float | None], q: Plateau) -> int:
    """How many of the seeds' returns are past TRPO's final score."""
    return sum(v is not None and v >= q.trpo[100] for v in values)


def _settings(sets: dict[str, str]) -> str:
    return ", ".join(f"`{k}={v}`" for k, v in sets.items())


def _header(q: Plateau) -> list[str]:
    final = f"{q.trpo[100]:,.0f}"
    every = (f"`jobs/{q.job}.toml` with its head written out as {_settings(q.head)} "
             f"({q.head_note}: {job_summary(q.base)})" if q.head
             else f"`jobs/{q.job}.toml` ({job_summary(q.base)})")
    return [
        "", f"## {q.base.env.id}: {q.title}", "",
        f"{q.purpose} Generated from the runs that `python -m {q.script} run` trains into "
        f"`{shown(q.out)}/<variant>/{q.base.name}/seed-<N>/`: seed {q.seeds[0]} of every "
        "variant in the order below, then each later seed, so a stopped queue leaves matched "
        "sets; each run ends with `es evaluate --episodes 10` of its final θ (evaluation.json).",
        "",
        f"- Machine: {machine(q.workers)}.",
        f"- Budget: {q.budget:,} timesteps per run (evaluation steps included); tuning seeds "
        f"{', '.join(map(str, q.seeds))}, never reported.",
        f"- Every run: {every}, then the variant's overrides and `checkpoint.keep=1`. "
        "`es.population` counts antithetic pairs, 2 episodes each.",
        f"- Success is a seed past {final}, TRPO's final {q.env} score "
        "(`escli/reporting/data/table3.csv`), not a higher mean that still stops below it. "
        "TRPO's scores at each level of its training: "
        + ", ".join(f"{pct} %: {score:,.0f}" for pct, score in q.trpo.items()) + ".",
        f"- Returns, the environment's own reward: 'final' the final θ's `es evaluate` (10 "
        "episodes), 'best' the best training evaluation (progress.csv, "
        f"{q.base.eval.episodes} episodes); 'past {final}: best' and ': final' count the seeds "
        "whose best training evaluation, and whose final, reached it. Levels: the first "
        "training evaluation at or above each score, its timesteps and wall-clock minutes of "
        "training. `*`: unfinished, figures so far.", "",
    ]


def section(q: Plateau = HOPPER) -> list[str]:
    """docs/ablations.md's part for the queue, from its runs so far (unfinished ones marked,
    with what they reached; runs not started say so); a -long run's row is its variant's run
    continued to its longer budget."""
    final = f"{q.trpo[100]:,.0f}"
    lines = [*_header(q), "```sh"]
    for seed in q.seeds:
        for variant, sets in q.variants.items():
            lines += [f"# {variant}, seed {seed}", train_command(
                q.job, seed, q.budget, q.out / variant, overrides(sets, q), q.workers)]
            if variant in q.longer:
                lines += [f"# {variant}-long, seed {seed}: a copy of that finished run, continued",
                          *long_commands(run_dir(variant, seed, q),
                                         run_dir(f"{variant}-long", seed, q), q.longer[variant])]
    by_seed = " / ".join(map(str, q.seeds))
    lines += ["```", "",
              f"| variant | overrides | finished | past {final}: best | past {final}: final | "
              f"final, seeds {by_seed} | best, seeds {by_seed} |", "|---" * 7 + "|"]
    kinds = runs(q)
    table = {label: {s: measures(run_dir(label, s, q), b, q) for s in q.seeds}
             for label, _, b in kinds}
    for label, variant, b in kinds:
        sets = _settings(q.variants[variant]) or "—"
        if b != q.budget:
            sets += f"; to {b / 1e6:g} M timesteps"
        ms = list(table[label].values())
        done = sum(m["status"] == "finished" for m in ms)
        mark = "*" if any(marked("", m) for m in ms) else ""  # a seed unfinished, under way
        lines.append(
            f"| {label}{mark} | {sets} | {done} of {len(ms)} | "
            f"{_past([m.get('best') for m in ms], q)} of {len(ms)}{mark} | "
            f"{_past([m.get('evaluate') for m in ms], q)} of {len(ms)}{mark} | "
            + " / ".join(marked(cell(m.get("evaluate")), m) for m in ms) + " | "
            + " / ".join(marked(cell(m.get("best")), m) for m in ms) + " |")
    lines += ["", "| variant | seed | status | final | best | "
              + " | ".join(f"≥ {score:,.0f} ({pct} %)" for pct, score in q.trpo.items())
              + " | wall (min) |", "|---" * (len(q.trpo) + 6) + "|"]
    for label, ms in table.items():
        for seed, m in ms.items():
            lines.append(f"| {marked(label, m)} | {seed} | {m['status']} | "
                         f"{cell(m.get('evaluate'))} | {cell(m.get('best'))} | "
                         + " | ".join(reached(m.get(score)) for score in q.trpo.values())
                         + f" | {cell(m.get('wall_min'))} |")
    return lines + ["", "Levels and wall-clock minutes of a -long run count from its variant's "
                    "run's start at 0.", "", *_outcome(table, kinds, q)]


def _outcome(table: dict, kinds: list[tuple[str, str, int]], q: Plateau = HOPPER) -> list[str]:
    """Which run kinds have every seed's final θ past TRPO's final score, and which of them, if
    any, the shipped job is (its settings and budget)."""
    final = f"{q.trpo[100]:,.0f}"
    won = [label for label, _, _ in kinds
           if all(m["status"] == "finished" for m in table[label].values())
           and _past([m.get("evaluate") for m in table[label].values()], q) == len(table[label])]
    if not won:
        return [f"Outcome so far: no run kind has every seed's final θ past {final}."]
    shipped = load_spec(JOBS / f"{q.job}.toml")
    same = [(label, variant) for label, variant, b in kinds if label in won and override(
        q.base, {**q.variants[variant], "budget.timesteps": b}) == shipped]
    if not same:
        ships = ""
    else:
        label, variant = same[0]
        sets = [f"`{k} = {v}`" for k, v in q.variants[variant].items()]
        ships = (f" `jobs/{q.job}.toml`, the second Table 1's {q.env} job, ships {label}'s "
                 f"setting ({', '.join([*sets, f'{shipped.budget.timesteps:,} timesteps'])}).")
    return [f"Outcome so far: every seed's final θ past {final} for "
            + ", ".join(f"{label} ({len(table[label])} of {len(table[label])})" for label in won)
            + "." + ships]


if __name__ == "__main__":
    main(HOPPER.script, run_all, lambda: "\n".join(section()))
