"""Write benchmarks/README.md from the result files the benchmark scripts recorded.

    python -m benchmarks.make_readme
"""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks._common import shown_command

HERE = Path(__file__).resolve().parent
ORDER = ("throughput", "scaling", "update", "memory", "atari_forward", "atari_preprocessing",
         "atari_throughput", "atari_step_costs", "cluster_costs", "numerics", "humanoid_step")
TARGETS = {
    "throughput": "issue 15's targets at W = 2 with 40 pairs: es/ceiling >= 1.15 on each env, "
                  "es/raw >= 0.90 (its column)",
    "scaling": "target speed-up >= 1.9; outside-rollout share < 3 %",
    "update": "target >= 50 % of the copy bandwidth",
    "memory": "target: total < 1.3 GB with the 1 GB table; warm start < 1 s",
    "atari_forward": "no target: our im2col CNN against a position-by-position numpy reference",
    "atari_preprocessing": "the environment side alone; the end-to-end target is atari_throughput's",
    "atari_throughput": "issue 15's target: es >= 2x the path it replaced, end to end",
    "atari_step_costs": "issue 24: a cut is taken only where a piece is above 10 % (and θ "
                        "stays, or changes once before the Table 2 runs)",
    "cluster_costs": "a model, not a measurement of a cluster: see docs/scaling.md",
    "numerics": "issue 39: what portable numerics costs against native; on a CPU whose own "
                "kernels are Haswell's and X86_V3 both run the same code, so 1 up to noise",
    "humanoid_step": "issue 40: Humanoid stepped directly only if measured faster (its episodes, "
                     "and so θ, are gymnasium's bit for bit)",
}


def _groups(rows: list[dict]) -> list[list[dict]]:
    """Consecutive rows with the same columns form one table."""
    out: list[list[dict]] = []
    for r in rows:
        if out and list(out[-1][0]) == list(r):
            out[-1].append(r)
        else:
            out.append([r])
    return out


def render() -> str:
    """The README's text from the recorded results."""
    lines = ["# Benchmarks", "",
             "Every figure below was printed by the script named above it and recorded in",
             "`benchmarks/results/<name>.json`; this file is generated from those records by",
             "`python -m benchmarks.make_readme`. CI runs each script only as a smoke test",
             "(`--smoke`, tiny sizes, nothing recorded).", ""]
    for name in ORDER:
        path = HERE / "results" / f"{name}.json"
        if not path.is_file():
            lines += [f"## {name}", "", f"Not measured yet: run `python -m benchmarks.{name}`.", ""]
            continue
        rec = json.loads(path.read_text())
        m = rec["machine"]
        paras = (HERE / f"{name}.py").read_text().split('"""')[1].strip().split("\n\n")
        doc = "\n\n".join(p for p in paras if not p.strip().startswith("python "))  # no usage
        lines += [f"## {name}", "", doc, "",
                  f"`{shown_command(rec['command'])}` on {m['date']}: {m['cores']} cores, {m['cpu']}, "
                  f"Python {m['python']}.", ""]
        for rows in _groups(rec["rows"]):
            cols = list(rows[0])
            lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
            lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
            lines.append("")
        lines += [f"**Ratio, {rec['ratio_label']}: {rec['ratio']:.3f}** "
                  f"({TARGETS[name]}).", ""]
    return "\n".join(lines)


def main() -> None:
    (HERE / "README.md").write_text(render())
    print(f"wrote {HERE / 'README.md'}")


if __name__ == "__main__":
    main()
