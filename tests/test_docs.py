"""The documentation against the code and the runs: docs/spec.md is generated from
escli/spec.py by experiments/spec_page.py (current, every field described); benchmarks/README.md
is what benchmarks/make_readme.py writes; README.md is a front page whose generated blocks, like
those of docs/results.md, are what experiments/maintenance/readme.py writes from the report and
the run directories now; every relative link resolves; `escli.words` makes the plurals."""

import csv
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from pydantic import BaseModel

from escli import spec
from escli.words import listing, plural

REPO = Path(__file__).resolve().parents[1]
MODELS = [spec.EnvSpec, spec.PolicySpec, spec.ESSpec, spec.BudgetSpec, spec.WorkersSpec,
          spec.EvalSpec, spec.CheckpointSpec, spec.LogSpec, spec.JobSpec]


def _make_spec():
    from experiments import spec_page

    return spec_page


def test_spec_md_is_current():
    current = (REPO / "docs" / "spec.md").read_text(encoding="utf-8")
    assert current == _make_spec().generate(), \
        "docs/spec.md is out of date: run `python -m experiments.spec_page`"


def test_check_flag_reports_the_state(tmp_path, monkeypatch):
    make_spec = _make_spec()
    assert make_spec.main(["--check"]) == 0
    stale = tmp_path / "spec.md"
    stale.write_text("stale\n", encoding="utf-8")
    monkeypatch.setattr(make_spec, "OUTPUT", stale)
    monkeypatch.setattr(make_spec, "ROOT", tmp_path)
    assert make_spec.main(["--check"]) == 1
    assert stale.read_text(encoding="utf-8") == "stale\n"  # --check never writes


def test_check_runs_as_a_script():
    r = subprocess.run([sys.executable, "-m", "experiments.spec_page", "--check"], cwd=REPO,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_every_model_is_documented():
    tables = {info.annotation for info in spec.JobSpec.model_fields.values()
              if isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel)}
    assert tables | {spec.JobSpec} == set(MODELS)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.__name__)
def test_every_field_has_a_description(model):
    assert (model.__doc__ or "").strip(), f"{model.__name__} has no docstring"
    missing = [name for name, info in model.model_fields.items()
               if not (info.description or "").strip()]
    assert not missing, f"{model.__name__}: fields without a description: {missing}"


def test_benchmarks_readme_is_what_make_readme_writes():
    """benchmarks/README.md is generated from benchmarks/results/*.json, never edited."""
    from benchmarks import make_readme

    assert (REPO / "benchmarks" / "README.md").read_text() == make_readme.render()


# ---- README.md and docs/results.md -----------------------------------------------------------

README = REPO / "README.md"
REPORT = REPO / "results" / "report"


def _update_readme():
    from experiments.maintenance import readme

    return readme


def _csv(name: str) -> list[dict[str, str]]:
    with open(REPORT / name, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_readme_is_a_front_page_under_200_lines():
    assert len(README.read_text(encoding="utf-8").splitlines()) < 200


def test_the_quick_start_test_command_is_the_one_ci_runs():
    """.ci/run greps the README for this line and runs it: it must stay, once."""
    lines = [line for line in README.read_text(encoding="utf-8").splitlines()
             if re.match(r"^\.venv/bin/pip install .*pytest", line)]
    assert lines == [".venv/bin/pip install -e '.[test,ray,tensorboard]' -c constraints.txt "
                     "&& .venv/bin/python -m pytest -q"]


def _links(path: Path) -> list[str]:
    """The targets of the markdown links and images of `path`, outside code."""
    text = re.sub(r"^```.*?^```", "", path.read_text(encoding="utf-8"), flags=re.S | re.M)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.findall(r"\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)", text)


DOCS = [README, *sorted((REPO / "docs").glob("*.md"))]


@pytest.mark.parametrize("page", DOCS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_resolves(page):
    """Every relative link of the page names a file (or folder) of the repository."""
    broken = []
    for target in _links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a web address or a place on the same page
        if not (page.parent / target.split("#")[0]).exists():
            broken.append(target)
    assert not broken, f"{page.name}: links to nothing: {broken}"


def test_the_link_check_sees_links_and_skips_code(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("[a](a.md) ![b](img/b.png \"title\") [web](https://x.org) [here](#top)\n"
                    "`[not](code.md)`\n```\n[not](block.md)\n```\n[c](c.md#part)\n")
    assert _links(page) == ["a.md", "img/b.png", "https://x.org", "#top", "c.md#part"]


def test_generated_blocks_are_what_the_generator_writes_now():
    """README.md's results block and docs/results.md's blocks equal
    `python -m experiments.maintenance.readme`'s output for the report and runs as they are."""
    update = _update_readme()
    readme = README.read_text(encoding="utf-8")
    assert readme == update.render_readme(readme), \
        "README.md's results block is out of date: run `python -m experiments.maintenance.readme`"
    results = update.RESULTS_MD.read_text(encoding="utf-8")
    assert results == update.render_results(results), \
        "docs/results.md is out of date: run `python -m experiments.maintenance.readme`"
    assert update.main(["--check"]) == 0


def test_docs_results_has_every_block():
    text = (REPO / "docs" / "results.md").read_text(encoding="utf-8")
    for name in _update_readme().RESULTS_BLOCKS:
        assert text.count(f"<!-- results:{name}:start -->") == 1, name


def test_a_changed_report_changes_the_readme_with_no_hand_edit(tmp_path, monkeypatch):
    """A new run means a new report; the block follows it (here: one Table 1 cell)."""
    update = _update_readme()
    report = tmp_path / "report"
    report.mkdir()
    for f in REPORT.glob("*.*"):
        (report / f.name).write_bytes(f.read_bytes())
    rows = _csv("table1.csv")
    row = next(r for r in rows if r["environment (job)"].startswith("Swimmer") and r["level"] == "25%")
    row["our ratio"] = "0.01"
    with open(report / "table1.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
    monkeypatch.setattr(update, "REPORT", report)
    line = next(x for x in update.block().splitlines() if x.startswith("| Swimmer |"))
    assert f"| 0.01 · {row[MEDIAN].split(' ')[0]} |" in line


MEDIAN = "seeds' ratios: median (min–max)"


def _readme_rows(title: str) -> list[str]:
    """The README's table below the bold `title`: its rows' lines (header left out)."""
    text = README.read_text(encoding="utf-8")
    lines = text[text.index(f"**{title}**"):].splitlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("| ")) + 2
    end = next(i for i in range(first, len(lines)) if not lines[i].startswith("| "))
    return lines[first:end]


def _readme_table(title: str) -> dict[str, list[str]]:
    """The README's table below the bold `title`: environment or game → its cells."""
    rows = {}
    for line in _readme_rows(title):
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[f"{cells[0]} {cells[1]}" if title.startswith("Table 2") else cells[0]] = cells
    return rows


def _finished(stem: str) -> dict[str, int]:
    done: dict[str, int] = {}
    for r in _csv(f"{stem}_runs.csv"):
        if int(r["timesteps"].replace(",", "")) >= int(r["budget"].replace(",", "")):
            env = r["env"].removesuffix("-v5")
            done[env] = done.get(env, 0) + 1
    return done


@pytest.mark.parametrize("title,stem", [("Table 1", "table1"),
                                        ("Table 1, es beyond the paper", "table1_beyond")])
def test_readme_table1_cells_are_the_report_csvs(title, stem):
    """Each README Table 1 cell is the report's: the paper's ratios, then ours as 'mean curve ·
    median seed' (results/report/*.csv), seeds reaching, seeds done (*_runs.csv)."""
    readme = _readme_table(title)
    layout = {r["environment (job)"].split(" (")[0]: r for r in _csv(f"{stem}_layout.csv")}
    if stem == "table1_beyond":  # the README shows the rows that depart from the paper
        layout = {env: r for env, r in layout.items()
                  if r["differs from the paper"] != "nothing (Table 1's row)"}
    assert set(readme) == set(layout)
    levels = {(r["environment (job)"].split(" (")[0], r["level"]): r for r in _csv(f"{stem}.csv")}
    done = _finished(stem)
    for env, row in layout.items():
        ours = [levels[env, f"{p}%"] for p in (25, 50, 75, 100)]
        expected = [env, *[row[f"paper {p}%"] for p in (25, 50, 75, 100)],
                    *[f"{r['our ratio']} · {r[MEDIAN].split(' ')[0]}" for r in ours],
                    row["seeds reaching TRPO's final score"], f"{done.get(env, 0)} of 6"]
        assert readme[env][:len(expected)] == expected, env


@pytest.mark.parametrize("made,expected", [
    ("native on Intel Xeon", False), ("portable on AMD EPYC", False),
    ("native on unrecorded", False), ("native on Intel Xeon, unrecorded", False),
    ("native on Intel Xeon @ 2.00GHz, AMD EPYC", True), ("native+portable on AMD EPYC", True),
])
def test_a_run_crossed_cpus_or_modes_when_its_made_on_names_two(made, expected):
    assert _update_readme().crossed(made) is expected


def test_the_provenance_table_lists_the_runs_that_crossed_cpus_or_modes(tmp_path, monkeypatch):
    update = _update_readme()
    made = "made on (numerics · CPU)"
    with open(tmp_path / "table1_runs.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, ["job", "env", "seed", made])
        w.writeheader()
        w.writerows([{"job": "walker2d", "env": "Walker2d-v5", "seed": "3",
                      made: "native on Intel Xeon, AMD EPYC"},
                     {"job": "walker2d", "env": "Walker2d-v5", "seed": "4", made: "portable on AMD EPYC"},
                     {"job": "hopper", "env": "Hopper-v5", "seed": "0", made: "native on Intel Xeon"}])
    monkeypatch.setattr(update, "REPORT", tmp_path)
    assert update.provenance_block().splitlines()[2:] == [
        "| walker2d | 3 | native on Intel Xeon, AMD EPYC |"]
    (tmp_path / "table1_runs.csv").unlink()
    assert update.provenance_block().startswith("Every run of the tables was trained in one")


def test_readme_table2_cells_are_the_report_csv():
    readme = _readme_table("Table 2, Atari")
    section = README.read_text(encoding="utf-8").split("**Table 2, Atari**")[1].splitlines()
    header = next(line for line in section if line.startswith("| "))
    columns = [c.strip() for c in header.strip().strip("|").split("|")]
    report = _csv("table2.csv")
    assert len(readme) == len(report)
    for r in report:
        assert readme[f"{r['game']} {r['job']}"] == [r[c] for c in columns]


def test_the_readme_prose_has_no_long_sentence_and_no_figure_outside_the_block():
    """Outside the generated block and the code blocks, no sentence is longer than 60 words and
    no result figure is typed (years, versions and table names aside); under 200 lines."""
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) < 200
    prose = re.sub(r"<!-- results:start -->.*?<!-- results:end -->", "", text, flags=re.S)
    prose = re.sub(r"```.*?```", "", prose, flags=re.S)
    prose = re.sub(r"\]\([^)]*\)|`[^`]*`", "", prose)  # links' targets and code spans
    for paragraph in prose.split("\n\n"):
        for sentence in re.split(r"(?<=[.!?])\s+", " ".join(paragraph.split())):
            assert len(sentence.split()) <= 60, sentence
    allowed = re.compile(r"(Table [12]|Python 3\.11|\(2017\)|1703\.03864|clone --depth 1|"
                         r"about \d+ MB)")
    figures = re.findall(r"(?<![\w./-])\d[\d,.]*(?!\w)", allowed.sub("", prose))  # not in names
    assert figures == [], figures


SPEED = re.compile(r"×|\d\s*x\b|faster|slower|speed|quick|steps?/s|timesteps/s|frames/s|fps\b|"
                   r"per second|µs|\bms\b|seconds|minutes|hours", re.I)


def _opening_paragraph() -> str:
    text = README.read_text(encoding="utf-8")
    body = text.split("\n", 1)[1].lstrip("\n")  # below the title
    return body.split("\n\n", 1)[0]


def test_the_opening_paragraph_makes_no_speed_claim():
    """Speed figures belong on benchmarks/README.md, beside the machine they were measured on."""
    opening = _opening_paragraph()
    assert opening.startswith("`es` trains") and not SPEED.findall(opening), SPEED.findall(opening)
    assert SPEED.search("1.03-1.07× a plain gymnasium loop") and SPEED.search("20 steps/s")


# ---- escli.words ------------------------------------------------------------------------------

@pytest.mark.parametrize("args,expected", [
    ((0, "run"), "0 runs"), ((1, "run"), "1 run"), ((2, "run"), "2 runs"),
    ((1, "entry", "entries"), "1 entry"), ((3, "entry", "entries"), "3 entries"),
    ((1, "episode"), "1 episode"), ((1_000, "step"), "1,000 steps"), ((-1, "point"), "-1 points"),
])
def test_plural(args, expected):
    assert plural(*args) == expected


@pytest.mark.parametrize("items,expected", [
    ([], ""), (["a"], "a"), (["a", "b"], "a and b"), (["a", "b", "c"], "a, b and c"),
    ((x for x in (25, 75, 100)), "25, 75 and 100"),
])
def test_listing(items, expected):
    assert listing(items) == expected


def test_a_report_of_one_run_says_one_run(tmp_path):
    """`es report` on a single run: 'from 1 run below', not '1 runs'."""
    from escli import reporting
    from escli.runlog import ProgressLog
    from escli.spec import to_toml, validate

    run = tmp_path / "runs" / "ip" / "seed-0"
    run.mkdir(parents=True)
    job = validate({"name": "ip", "seed": 0, "env": {"id": "InvertedPendulum-v5"},
                    "budget": {"timesteps": 1}}, "synthetic")
    (run / "job.toml").write_text(to_toml(job))
    log = ProgressLog(run / "progress.csv")
    log.create()
    for i, (t, r) in enumerate([(100_000, 200.0), (200_000, 900.0)], start=1):
        log.append({"iteration": i, "timesteps": t, "eval_return_mean": r})
    reporting.build(tmp_path / "runs")
    index = (tmp_path / "runs" / "report" / "index.md").read_text(encoding="utf-8")
    assert " from 1 run below " in index and "1 runs" not in index


RESULTS = REPO / "results"


def _listed_in_results_readme() -> set[str]:
    """The top-level names of results/ that results/README.md's table lists in its second
    column (`name/`, `name/seed-<N>/`, `provenance.json`; patterns like `<job>/...` and paths
    outside results/ left out)."""
    names = set()
    for line in (RESULTS / "README.md").read_text(encoding="utf-8").splitlines():
        cells = line.split("|")
        if len(cells) < 4:
            continue
        for path in re.findall(r"`([^`]+)`", cells[2]):
            top = path.split("/")[0]
            if top and not top.startswith(("<", ".")):
                names.add(top)
    return names


def test_results_readme_lists_every_folder_of_results_and_no_other():
    """Both ways: every folder (and file) in results/ but the README itself is in the README's
    table, and everything the table lists exists."""
    present = {p.name for p in RESULTS.iterdir() if p.name != "README.md"}
    listed = _listed_in_results_readme()
    assert sorted(present - listed) == [], "in results/ but not in results/README.md"
    assert sorted(listed - present) == [], "in results/README.md but not in results/"


HOPS = 2_000  # a Hopper seed that hops ends far above it (3,263-3,648 over 10 episodes); one
#               that stands collects the alive bonus and ends near 1,000 (1,152-1,241)


def _seeds(words: str) -> set[int]:
    return {int(n) for n in re.findall(r"\d+", words)}


def test_the_hopper_seeds_that_docs_results_says_hop_are_the_ones_that_do():
    """docs/results.md's "Seeds ... hop; seeds ... do not" against each results/hopper seed's
    evaluation.json: a seed hops if its 10-episode mean is above HOPS."""
    text = " ".join((REPO / "docs" / "results.md").read_text(encoding="utf-8").split())
    said = re.search(r"\*\*Hopper\.\*\* Seeds ([\d, and]+?) hop; seeds ([\d, and]+?) do not",
                     text)
    assert said, "docs/results.md no longer says which Hopper seeds hop"
    mean = {int(run.name.split("-")[1]):
            json.loads((run / "evaluation.json").read_text(encoding="utf-8"))["return_mean"]
            for run in sorted((RESULTS / "hopper").glob("seed-*"))}
    assert _seeds(said[1]) == {s for s, m in mean.items() if m > HOPS}
    assert _seeds(said[2]) == {s for s, m in mean.items() if m <= HOPS}
