"""Judging a Humanoid gait on 100 fresh episodes: which stop rule ships a θ that stays up.

    python -m experiments.humanoid_judging run     # re-evaluate each rule's θ on 100 new episodes
    python -m experiments.humanoid_judging write   # prints the section; `python -m
                                                   # experiments.ablations write` puts it into
                                                   # docs/ablations.md

The runs are tuning seeds (100 and up) of jobs/beyond/humanoid.toml's recipe, trained past
6,000 with an evaluation of 100 episodes every 10 iterations (each evaluation draws fresh
reset seeds; progress.csv's `eval_full_share` is the share that reach the environment's 1,000
steps). For each stop rule, "the first k evaluations in a row at or above 6,000"
(`budget.eval_streak = k`), or one that also asks for 90 % of the episodes at 1,000 steps
(the Humanoid goal's share), the θ it would ship is evaluated again with `es evaluate
--episodes 100 --seed 1`, on reset seeds no training evaluation drew; the record goes to
`judging.json` beside the run. A rule that ships a θ which falls on new episodes is not
enough.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from escli import rundir
from escli.checkpoint import CheckpointStore
from experiments.pages import rows, shown
from experiments.paths import ABLATIONS

RUNS = {100: ABLATIONS / "humanoid" / "linear-ars-230-e100" / "humanoid" / "seed-100"}
LEVEL, FULL = 6_000.0, 1_000  # the paper's score; Humanoid-v5's episode limit
RULES = ((1, 0.0), (2, 0.0), (3, 0.0), (1, 0.9))  # (evaluations in a row, share at 1,000 steps)
RECORD = "judging.json"
JUDGE_SEED, JUDGE_EPISODES = 1, 100  # `es evaluate --seed 1`: reset seeds of their own


def evaluations(run: Path) -> list[dict[str, float]]:
    """The run's 100-episode evaluations: iteration, timesteps, hours, mean, std, share."""
    out = []
    for r in rows(run):
        if r.get("eval_full_share"):
            out.append({"iteration": int(r["iteration"]), "timesteps": int(r["timesteps"]),
                        "hours": float(r["time_s"]) / 3600, "mean": float(r["eval_return_mean"]),
                        "std": float(r["eval_return_std"]), "share": float(r["eval_full_share"])})
    return out


def stop_at(evals: list[dict[str, float]], streak: int, share: float = 0.0,
            level: float = LEVEL) -> int | None:
    """The index into `evals` where `streak` evaluations in a row first reach `level`, each
    with at least `share` of its episodes at the time limit (the evaluation the run would stop
    after); None if they never do."""
    run = 0
    for i, e in enumerate(evals):
        run = run + 1 if e["mean"] >= level and e.get("share", 1.0) >= share else 0
        if run >= streak:
            return i
    return None


def judged(run: Path) -> dict[str, dict]:
    """judging.json: iteration → `es evaluate`'s record of that θ ({} before `run`)."""
    path = run / RECORD
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def judge(run: Path) -> None:
    """Evaluate, on 100 fresh episodes, the θ each stop rule would ship, where its periodic
    checkpoint is still on disk and it has not been judged yet."""
    import escli

    record = judged(run)
    evals = evaluations(run)
    store = CheckpointStore(rundir.checkpoint_dir(run), keep=1)
    on_disk = {int(p.stem.split("-")[1]): p for p in store.periodic()}
    for k, share in RULES:
        i = stop_at(evals, k, share)
        if i is None or str(evals[i]["iteration"]) in record:
            continue
        it = int(evals[i]["iteration"])
        if it not in on_disk:
            print(f"{shown(run)}: no checkpoint of iteration {it} on disk; not judged")
            continue
        d = escli.evaluate(on_disk[it], episodes=JUDGE_EPISODES, seed=JUDGE_SEED).as_dict()
        record[str(it)] = {"return_mean": d["return_mean"], "return_std": d["return_std"],
                           "full_share": sum(n >= FULL for n in d["lengths"]) / len(d["lengths"]),
                           "episodes": len(d["lengths"]), "seed": JUDGE_SEED}
        rundir.atomic_write(run / RECORD, (json.dumps(record, indent=1) + "\n").encode())
        print(f"{shown(run)}: iteration {it}: {d['return_mean']:,.0f} on {JUDGE_EPISODES} new episodes")


def section(runs: dict[int, Path] = RUNS) -> list[str]:
    """docs/ablations.md's part on judging Humanoid on 100 fresh episodes."""
    lines = ["", "## Humanoid-v5: judged on 100 fresh episodes", "",
             "A 10-episode evaluation cannot tell a gait that stays up from one that falls on a "
             "third of its episodes. These tuning runs of `jobs/beyond/humanoid.toml`'s recipe "
             "evaluate on 100 episodes every 10 iterations, with fresh reset seeds each time, "
             "and train on past 6,000. `python -m experiments.humanoid_judging run` evaluates the "
             "θ each stop rule would ship on 100 further episodes (`es evaluate --episodes 100 "
             "--seed 1`).", ""]
    for seed, run in runs.items():
        evals = evaluations(run)
        if not evals:
            continue
        lines += [f"Seed {seed}, `{shown(run)}`: its 100-episode evaluations from 3,000 on. "
                  "Hours are progress.csv's `time_s` on 2 cores; on a shared machine they are "
                  "upper bounds.", "",
                  "| iteration | timesteps | hours | mean ± std | episodes at 1,000 steps |",
                  "|---|---|---|---|---|"]
        lines += [f"| {e['iteration']:.0f} | {e['timesteps']:,.0f} | {e['hours']:.2f} | "
                  f"{e['mean']:,.0f} ± {e['std']:,.0f} | {e['share']:.0%} |"
                  for e in evals if e["mean"] >= 3_000]
        record = judged(run)
        lines += ["", "| stop rule | stops after iteration | timesteps | hours | its evaluation "
                  "| on 100 new episodes | at 1,000 steps |", "|---|---|---|---|---|---|---|"]
        for k, share in RULES:
            i = stop_at(evals, k, share)
            rule = f"{k} evaluation{'s' * (k > 1)} in a row at 6,000" + (
                f", each with {share:.0%} at 1,000 steps" if share else "")
            if i is None:
                lines.append(f"| {rule} | not yet | | | | | |")
                continue
            e, r = evals[i], record.get(str(int(evals[i]["iteration"])))
            again = ("not judged yet", "") if r is None else (
                f"{r['return_mean']:,.0f} ± {r['return_std']:,.0f}", f"{r['full_share']:.0%}")
            lines.append(f"| {rule} | {e['iteration']:.0f} | {e['timesteps']:,.0f} | "
                         f"{e['hours']:.2f} | {e['mean']:,.0f} ({e['share']:.0%}) | {again[0]} | "
                         f"{again[1]} |")
        lines.append("")
    return lines


if __name__ == "__main__":
    if sys.argv[1:2] == ["run"]:
        for path in RUNS.values():
            judge(path)
    elif sys.argv[1:2] == ["write"]:
        print("\n".join(section()))
    else:
        raise SystemExit(__doc__)
