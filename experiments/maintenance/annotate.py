"""Write the shipped runs' reconstructed CPUs into their history.jsonl.

    python -m experiments.maintenance.annotate            # from the repository root
    python -m experiments.maintenance.annotate --check    # only say which history.jsonl files would change

The shipped runs trained natively (θ's float32 sums depend on the CPU's BLAS kernels) began
before a run recorded its CPU. `results/provenance.json` lists, per run directory
(relative to `results/`), which CPU trained which iteration range, from iteration 0 to the
last progress row, each segment as:

    {"from_iteration": A, "to_iteration": B, "cpu": CPU, "confidence": "known",
     "commit": HASH, "date": "YYYY-MM-DD HH:MM", "how": "..."}

`commit` is the commit that holds the checkpoint of iteration B, `date` that commit's date
(UTC); `confidence` is "known", "likely" or "unknown"; `how` says how the CPU is known:
"recorded" where the run's own history.jsonl records it (a start or resume line with its
`provenance`), otherwise how it was inferred (from the commit's date and the records
committed around it: benchmark records, commit messages, progress.csv's speed). A run whose
history records every CPU is not listed.

For every run, each segment that is not "recorded" becomes one line of the run's history.jsonl:

    {"event": "recorded", "iteration": A, "to_iteration": B, "confidence": "known",
     "recorded": {"numerics": "native", "master": {"cpu": CPU}, "workers": []},
     "commit": HASH, "date": "...", "how": "..."}

`runlog.made_on` reads these lines like start and resume lines (`recorded`: written in
afterwards), and `runlog.history` leaves them out (it returns resumes). They go before the file's other lines,
since they describe the history that came first. A "likely" or "unknown" segment's CPU is
written as "unrecorded" (a likely one's guess goes in `likely_cpu`), so the run reads as
unrecorded there. A "recorded" segment is checked against the line that records it and
written nowhere.

Idempotent: an existing "recorded" line for a range that provenance.json lists is replaced,
other lines are kept as they are, and a file whose content would not change is not written.
Each file is written atomically (`rundir.atomic_write`) while holding the run's lock, so a
running `es resume` is never raced (such a run is skipped and named; the exit status is 1).
`--check` takes no lock. The tuning runs below results/ (experiments.paths.TUNING) are not
shipped runs and are left alone.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import re
import sys
from pathlib import Path

from escli import runlock
from escli.errors import UsageError
from escli.rundir import atomic_write, history_file, progress_file
from experiments.paths import RESULTS, shipped_runs

PROVENANCE = RESULTS / "provenance.json"
CONFIDENCES = ("known", "likely", "unknown")
KEYS = ("from_iteration", "to_iteration", "cpu", "confidence", "commit", "date", "how")
RECORDED = "recorded"  # `how` where the run's own history.jsonl records the CPU
COMMIT = re.compile(r"[0-9a-f]{7,40}")
DATE = re.compile(r"\d{4}-\d\d-\d\d \d\d:\d\d")


def recorded_line(segment: dict) -> dict:
    """The history.jsonl line of one segment: its CPU if known, else "unrecorded" (a likely
    CPU is named in `likely_cpu`, never as the CPU)."""
    known = segment["confidence"] == "known"
    line = {"event": "recorded", "iteration": segment["from_iteration"],
            "to_iteration": segment["to_iteration"], "confidence": segment["confidence"],
            "recorded": {"numerics": "native",
                         "master": {"cpu": segment["cpu"] if known else "unrecorded"},
                         "workers": []},
            "commit": segment["commit"], "date": segment["date"], "how": segment["how"]}
    if segment["confidence"] == "likely":
        line["likely_cpu"] = segment["cpu"]
    return line


def _last_iteration(run: Path) -> int:
    with open(progress_file(run), newline="", encoding="utf-8") as f:
        return int(list(csv.DictReader(f))[-1]["iteration"])


def _history(run: Path) -> list[dict]:
    path = history_file(run)
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def _recorded_by_history(name: str, s: dict, history: list[dict]) -> None:
    """A "recorded" segment: the start or resume line it begins with records its CPU, and so
    does every resume line within it (a resume at iteration i trains from i + 1)."""
    a, b = s["from_iteration"], s["to_iteration"]
    trains = [h for h in history if h.get("event") != "recorded"
              and max(a - 1, 0) <= h.get("iteration", 0) <= b - 1]
    begins = [h for h in trains if h.get("iteration", 0) == max(a - 1, 0) and h.get("provenance")]
    cpus = {(h.get("provenance") or {}).get("master", {}).get("cpu") for h in trains}
    if not begins or cpus != {s["cpu"]}:
        raise SystemExit(f"{PROVENANCE}: {name}: segment {a}-{b} is {RECORDED!r}, but history.jsonl "
                         f"does not record {s['cpu']!r} for it")


def _fields(name: str, s: dict) -> None:
    """One segment's fields: the keys in order, a confidence, a CPU where one is claimed, a
    commit hash and its date, and how the CPU is known."""
    where = f"{PROVENANCE}: {name}: segment {s.get('from_iteration')}-{s.get('to_iteration')}"
    if tuple(s) != KEYS:
        raise SystemExit(f"{where}: its fields must be {', '.join(KEYS)}, found {', '.join(s)}")
    if s["confidence"] not in CONFIDENCES:
        raise SystemExit(f"{PROVENANCE}: {name}: confidence {s['confidence']!r} is not one "
                         f"of {', '.join(CONFIDENCES)}")
    if s["confidence"] != "unknown" and s["cpu"] == "unknown":
        raise SystemExit(f"{PROVENANCE}: {name}: a {s['confidence']} segment names no CPU")
    if not COMMIT.fullmatch(str(s["commit"])) or not DATE.fullmatch(str(s["date"])):
        raise SystemExit(f"{where}: commit {s['commit']!r} must be a hash, date "
                         f"{s['date']!r} YYYY-MM-DD HH:MM")
    if not isinstance(s["how"], str) or not s["how"].strip():
        raise SystemExit(f"{where}: `how` must say how the CPU is known")
    if s["how"] == RECORDED and s["confidence"] != "known":
        raise SystemExit(f"{where}: a {RECORDED!r} segment must be \"known\"")


def _checked(name: str, run: Path, segments: list[dict]) -> list[dict]:
    """The segments in order, after checking their fields, that they cover 0 to the last
    progress row, and that a "recorded" one is what the run's history.jsonl records."""
    segments = sorted(segments, key=lambda s: s["from_iteration"])
    history = _history(run)
    expected = 0
    for s in segments:
        _fields(name, s)
        if s["from_iteration"] != expected or s["to_iteration"] < s["from_iteration"]:
            raise SystemExit(f"{PROVENANCE}: {name}: segments must run on from iteration "
                             f"{expected}, found {s['from_iteration']}-{s['to_iteration']}")
        if s["how"] == RECORDED:
            _recorded_by_history(name, s, history)
        expected = s["to_iteration"] + 1
    if expected - 1 != _last_iteration(run):
        raise SystemExit(f"{PROVENANCE}: {name}: segments end at {expected - 1}, progress.csv "
                         f"at {_last_iteration(run)}")
    return segments


def annotated(old: str, segments: list[dict]) -> str:
    """history.jsonl's text with the segments' lines first (not the "recorded" ones': the
    history has those): recorded lines for the ranges that `segments` list are dropped and
    written again; every other line is kept, in order."""
    segments = [s for s in segments if s["how"] != RECORDED]
    ranges = {(s["from_iteration"], s["to_iteration"]) for s in segments}
    lines = [json.loads(line) for line in old.splitlines() if line.strip()]
    kept = [h for h in lines if not (h.get("event") == "recorded"
                                     and (h.get("iteration"), h.get("to_iteration")) in ranges)]
    new = [recorded_line(s) for s in segments]
    others = [h for h in kept if h.get("event") != "recorded"]
    recorded = sorted(new + [h for h in kept if h.get("event") == "recorded"],
                      key=lambda h: h["iteration"])
    return "".join(json.dumps(h, ensure_ascii=False) + "\n" for h in recorded + others)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; list the history.jsonl files that would change")
    args = parser.parse_args(argv)
    provenance = json.loads(PROVENANCE.read_text(encoding="utf-8"))
    runs = {str(r.relative_to(RESULTS)): r for r in shipped_runs(RESULTS)}
    missing = sorted(set(runs) - set(provenance))
    unknown = sorted(set(provenance) - set(runs))
    if unknown:
        raise SystemExit(f"{PROVENANCE}: not run directories under {RESULTS}: {', '.join(unknown)}")
    changed, skipped, lines = [], [], 0
    for name, run in runs.items():
        if name not in provenance:
            continue
        segments = _checked(name, run, provenance[name])
        path = history_file(run)
        try:
            lock = (contextlib.nullcontext() if args.check else
                    runlock.holding(run, warn=lambda m: print(f"warning: {m}", file=sys.stderr)))
            with lock:
                old = path.read_text(encoding="utf-8") if path.is_file() else ""
                new = annotated(old, segments)
                lines += sum(s["how"] != RECORDED for s in segments)
                if new != old:
                    changed.append(name)
                    if not args.check:
                        atomic_write(path, new.encode())
        except UsageError as e:  # a live writer holds the run
            skipped.append(name)
            print(f"skipped: {e}", file=sys.stderr)
    verb = "would change" if args.check else "changed"
    print(f"{len(runs) - len(missing) - len(skipped)} runs, {lines} recorded lines; "
          f"{len(changed)} history.jsonl files {verb}" + (f": {', '.join(changed)}" if changed else ""))
    if missing:
        print(f"not in {PROVENANCE.name}, left alone: {', '.join(missing)}")
    return 1 if skipped else 0


if __name__ == "__main__":
    sys.exit(main())
