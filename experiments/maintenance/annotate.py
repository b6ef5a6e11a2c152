"""Write the shipped runs' reconstructed CPUs into their history.jsonl.

    python -m experiments.maintenance.annotate            # from the repository root
    python -m experiments.maintenance.annotate --check    # only say which history.jsonl files would change

The shipped runs were trained natively (θ's float32 sums depend on the CPU's BLAS kernels)
before a run recorded its CPU. `results/provenance.json` reconstructs, per run directory
(relative to `results/`), which CPU trained which iteration range, each segment with its
evidence (the stops' notes, commit dates, resume lines, benchmark records) and a confidence:
"known", "likely" or "unknown".

For every run, each segment becomes one line of the run's history.jsonl:

    {"event": "recorded", "iteration": A, "to_iteration": B, "confidence": "known",
     "recorded": {"numerics": "native", "master": {"cpu": CPU}, "workers": []},
     "evidence": "..."}

`runlog.made_on` reads these lines as sessions (`recorded`, written in afterwards), and
`runlog.history` leaves them out (it returns resumes). They go before the file's other lines,
since they describe the history that came first. A "likely" or "unknown" segment's CPU is
written as "unrecorded" (a likely one's guess goes in `likely_cpu`), so the run reads as
unrecorded there.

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
import sys
from pathlib import Path

from escli import runlock
from escli.errors import UsageError
from escli.rundir import atomic_write, history_file, progress_file
from experiments.paths import RESULTS, shipped_runs

PROVENANCE = RESULTS / "provenance.json"
CONFIDENCES = ("known", "likely", "unknown")


def recorded_line(segment: dict) -> dict:
    """The history.jsonl line of one segment: its CPU if known, else "unrecorded" (a likely
    CPU is named in `likely_cpu`, never as the CPU)."""
    known = segment["confidence"] == "known"
    line = {"event": "recorded", "iteration": segment["from_iteration"],
            "to_iteration": segment["to_iteration"], "confidence": segment["confidence"],
            "recorded": {"numerics": "native",
                         "master": {"cpu": segment["cpu"] if known else "unrecorded"},
                         "workers": []},
            "evidence": segment["evidence"]}
    if segment["confidence"] == "likely":
        line["likely_cpu"] = segment["cpu"]
    return line


def _last_iteration(run: Path) -> int:
    with open(progress_file(run), newline="", encoding="utf-8") as f:
        return int(list(csv.DictReader(f))[-1]["iteration"])


def _checked(name: str, run: Path, segments: list[dict]) -> list[dict]:
    """The segments in order, after checking that they cover 0 to the last progress row."""
    segments = sorted(segments, key=lambda s: s["from_iteration"])
    expected = 0
    for s in segments:
        if s["from_iteration"] != expected or s["to_iteration"] < s["from_iteration"]:
            raise SystemExit(f"{PROVENANCE}: {name}: segments must run on from iteration "
                             f"{expected}, found {s['from_iteration']}-{s['to_iteration']}")
        if s["confidence"] not in CONFIDENCES:
            raise SystemExit(f"{PROVENANCE}: {name}: confidence {s['confidence']!r} is not one "
                             f"of {', '.join(CONFIDENCES)}")
        if s["confidence"] != "unknown" and s["cpu"] == "unknown":
            raise SystemExit(f"{PROVENANCE}: {name}: a {s['confidence']} segment names no CPU")
        expected = s["to_iteration"] + 1
    if expected - 1 != _last_iteration(run):
        raise SystemExit(f"{PROVENANCE}: {name}: segments end at {expected - 1}, progress.csv "
                         f"at {_last_iteration(run)}")
    return segments


def annotated(old: str, segments: list[dict]) -> str:
    """history.jsonl's text with the known segments' lines first: recorded lines for the ranges
    that `segments` list are dropped and written again; every other line is kept, in order."""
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
                lines += len(segments)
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
