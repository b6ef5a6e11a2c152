"""What a user sees: the live display (the default, which every CLI test skips with --quiet)
and the plain lines."""

import io

from conftest import small_spec
from rich.console import Console

from escli.progress import LiveReporter, PlainReporter
from escli.training import start_run


def _console(buf):
    return Console(file=buf, force_terminal=True, width=120, color_system=None)


def test_the_live_display_shows_the_budget_returns_and_evaluations(tmp_path):
    out, err = io.StringIO(), io.StringIO()
    spec = small_spec(budget={"iterations": 3}, eval={"every": 1, "episodes": 1})
    with LiveReporter(console=_console(out), err=_console(err)) as reporter:
        summary = start_run(spec, tmp_path, reporter)
    text = out.getvalue()
    assert "es train tiny · Hopper-v5" in text and "new run" in text
    for label in ("iteration", "return mean", "last eval", "best eval", "steps/s", "ETA"):
        assert label in text, label
    assert f"{summary.counters.best_eval:.1f} @ " in text
    assert "done: stopped by iterations budget (3) after 3 iterations" in text
    assert not err.getvalue()


def test_plain_lines_one_per_row(tmp_path):
    out = io.StringIO()
    spec = small_spec(budget={"iterations": 2}, eval={"every": 1, "episodes": 1})
    start_run(spec, tmp_path, PlainReporter(console=_console(out), err=_console(io.StringIO())))
    lines = [line for line in out.getvalue().splitlines() if line.startswith("iter ")]
    assert [line.split()[1] for line in lines] == ["0", "1", "2"]
