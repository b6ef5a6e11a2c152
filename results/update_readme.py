"""Write the README's "Results" block from results/report (made by `es report`).

    es report results --out results/report --complete && python results/update_readme.py

Replaces the text between `<!-- results:start -->` and `<!-- results:end -->` in README.md:
Table 1 (the paper's ratios beside ours, every row), how many seeds each row has, the time
per run, and the figure; the second Table 1 (es beyond the paper), where the report has one;
then Table 2's rows, their median human-normalised score and what separates them from
the paper's, and the Figure 2 reproduction, once the report has them. Nothing in it is
typed by hand: it is what the report says.
"""

from __future__ import annotations

import csv
import re
from collections import defaultdict
from pathlib import Path

from escli.reporting import curve_stem

ROOT = Path(__file__).resolve().parent.parent
REPORT = ROOT / "results" / "report"
REACHING = "seeds reaching TRPO's final score"  # a table1_layout.csv column
ORDER = ["HalfCheetah", "Hopper", "InvertedDoublePendulum", "InvertedPendulum", "Swimmer",
         "Walker2d"]  # the paper's Table 1 rows


def _rows(name: str) -> list[dict[str, str]]:
    path = REPORT / name
    if not path.is_file():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _table1_rows(stem: str, envs: list[str]) -> list[str]:
    """The README's rows of one Table 1 (`stem`: table1 or table1_beyond), one per env."""
    layout = {r["environment (job)"].split(" (")[0]: r for r in _rows(f"{stem}_layout.csv")}
    runs = defaultdict(list)
    for r in _rows(f"{stem}_runs.csv"):
        runs[r["env"].removesuffix("-v5")].append(r)
    lines = ["| environment | paper 25 % | 50 % | 75 % | 100 % | ours 25 % | 50 % | 75 % | "
             "100 % | seeds reaching TRPO's final score | seeds done | minutes per seed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for env in envs:
        row, done = layout.get(env), runs.get(env, [])
        finished = [r for r in done if int(r["timesteps"].replace(",", ""))
                    >= int(r["budget"].replace(",", ""))]
        minutes = (f"{sum(float(r['wall-clock (min)']) for r in finished) / len(finished):.1f}"
                   if finished else "—")
        if row is None:
            lines.append(f"| {env} | | | | | not finished yet | | | | | 0 of 6 | — |")
            continue
        cells = [row[f"paper {p}%"] for p in (25, 50, 75, 100)]
        ours = [row[f"ours {p}%"] for p in (25, 50, 75, 100)]
        lines.append(f"| {env} | " + " | ".join(cells) + " | " + " | ".join(ours)
                     + f" | {row[REACHING]} | {len(finished)} of 6 | {minutes} |")
    return lines


def block() -> str:
    return "\n".join([
        "Ratio of ES timesteps to TRPO timesteps at 25/50/75/100 % of TRPO's final score (lower "
        "is better; `—`: not reached within the budget, 1.25 × the paper's ES timesteps), our "
        "runs beside the paper's Table 1; in brackets the range of the seeds' own ratios "
        "(`n.r.`: a seed that never reached the level), and how many seeds reach TRPO's final "
        "score at all. From [results/report/table1.md](results/report/table1.md) "
        "(which also has the timesteps themselves, a note on every level where we are worse, "
        "and each run's cost). Seeds 0-5 per environment were fixed before any run; the report "
        "takes the runs that have used their whole budget (`es report --complete`), so a row "
        "with fewer seeds is the mean of those finished so far. Machine: 2 cores; made by "
        "`python results/table1.py run`, then `es report results --out results/report "
        "--complete`.",
        "",
        *_table1_rows("table1", ORDER),
        "",
        "![Table 1 learning curves](results/report/figures/table1-grid.png)",
        *beyond(),
        *atari(),
    ])


def beyond() -> list[str]:
    """The second Table 1 (es beyond the paper): its departed rows, where the report has any."""
    departed = [r["environment (job)"].split(" (")[0] for r in _rows("table1_beyond_layout.csv")
                if r["differs from the paper"] != "nothing (Table 1's row)"]
    if not departed:
        return []
    envs = [env for env in ORDER if env in departed]
    stems = dict.fromkeys(curve_stem(r["job"], r["env"]) for r in _rows("table1_beyond_runs.csv"))
    gifs = [s for s in stems if (REPORT / "figures" / f"{s}.gif").is_file()]
    return [
        "", "**Table 1, es beyond the paper.** The same jobs with `es.reward_shift = 1` (each "
        "training rollout ranked by its return less 1 per step, ARS's removal of the alive "
        "bonus; measured in [docs/ablations.md](docs/ablations.md)), 12.5 M timesteps for every "
        "seed: [jobs/beyond/](jobs/beyond/). Scores are the environment's own reward, as above. "
        "The other four rows are Table 1's. From "
        "[results/report/table1_beyond.md](results/report/table1_beyond.md); made by "
        "`python results/table1.py run --table beyond`, then the same `es report`; 2 cores.", "",
        *_table1_rows("table1_beyond", envs), "",
        "![Table 1, es beyond the paper: learning curves]"
        "(results/report/figures/table1-beyond-grid.png)",
        *([""] + [f"![{s}](results/report/figures/{s}.gif)" for s in gifs] if gifs else []),
    ]


T2 = ["game", "job", "seeds", "our score", "θ₀'s score", "eval episodes", "our training frames",
      "of the paper's frames", "ours, human-normalised", "ES (paper), human-normalised",
      "ES FF 1 hour (paper)", "A3C FF 1 day", "DQN"]


def atari() -> list[str]:
    """Table 2's rows (a selection of its columns) and the Figure 2 images, where there are any."""
    lines = []
    rows = _rows("table2.csv")
    if rows:
        lines += ["", "Table 2, Atari, from [results/report/table2.md](results/report/table2.md): "
                  "our score (`es evaluate`, 10 episodes, up to 30 no-ops) beside the paper's.", "",
                  "| " + " | ".join(T2) + " |", "|" + "---|" * len(T2),
                  *["| " + " | ".join(r[c] for c in T2) + " |" for r in rows]]
        notes = _table2_notes()
        lines += [line for note in notes for line in ("", note)]
        stems = dict.fromkeys(curve_stem(r["job"], r["env"]) for r in _rows("table2_runs.csv"))
        lines += ["", "Each game's curve (evaluations and the population's mean return per "
                  "update) and, where `es report --videos` made one, a GIF of its best.npz:", "",
                  *[f"![{s}](results/report/figures/{s}.png)" + _gif(s) for s in stems
                    if (REPORT / "figures" / f"{s}.png").is_file()]]
    figures = sorted((REPORT / "figures").glob("figure2-*.png"))
    if figures:
        lines += ["", "The paper's Figure 2 (frame skip 1-4 at equal weight updates; "
                  "`python results/figure2.py run`, drawn by `es report`):", "",
                  *[f"![{f.stem}](results/report/figures/{f.name})" for f in figures]]
    return lines


T2_NOTES = ("Median human-normalised score", "What separates ours")  # table2.md's notes


def _table2_notes() -> list[str]:
    """table2.md's notes on the median and on what separates ours from the paper's."""
    path = REPORT / "table2.md"
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    return [line for line in text.splitlines() if line.startswith(T2_NOTES)]


def _gif(stem: str) -> str:
    """The group's GIF beside its curve (same line), if the report has one."""
    gif = REPORT / "figures" / f"{stem}.gif"
    return f" ![{stem} video](results/report/figures/{gif.name})" if gif.is_file() else ""


def main() -> None:
    readme = ROOT / "README.md"
    text = readme.read_text(encoding="utf-8")
    new, n = re.subn(r"(<!-- results:start -->\n).*?(<!-- results:end -->)",
                     lambda m: m.group(1) + block() + "\n" + m.group(2), text, flags=re.S)
    if n != 1:
        raise SystemExit("README.md has no <!-- results:start --> … <!-- results:end --> block")
    readme.write_text(new, encoding="utf-8")
    print(f"updated {readme}")


if __name__ == "__main__":
    main()
