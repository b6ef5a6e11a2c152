"""Every `es` command in the README runs as written, in a fresh copy of the clone.

Each `es …` line of the README's code blocks (a `.venv/bin/es` prefix too; a line of several
commands joined by `&&` is split) runs in order, in one copy of the checkout's files, so a
later line finds what an earlier one made. A long command is cut to a small budget by
appending `--timesteps` (train, resume, sweep) or `--episodes` (evaluate); every other part of
the line stays as the README prints it.
"""

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
BUDGET = {"train": ["--timesteps", "2000"], "resume": ["--timesteps", "4000"],
          "sweep": ["--timesteps", "2000"], "evaluate": ["--episodes", "1"]}

pytestmark = [pytest.mark.slow]


def readme_commands(text: str) -> list[list[str]]:
    """The `es` commands of the README's fenced code blocks, in order, as argument lists
    without the `es` (comments after `#` dropped, `&&` chains split)."""
    out = []
    for block in re.findall(r"^```(?:sh|bash|console)?\n(.*?)^```", text, re.M | re.S):
        for line in block.splitlines():
            command: list[str] = []
            for word in [*shlex.split(line, comments=True), "&&"]:
                if word != "&&":
                    command.append(word)
                    continue
                if command and command[0] in ("es", ".venv/bin/es"):
                    out.append(command[1:])
                command = []
    return out


def with_budget(args: list[str]) -> list[str]:
    return [*args, *BUDGET.get(args[0], [])] if args else args


def test_readme_commands_are_found_and_cut_to_a_budget():
    text = ("```sh\n.venv/bin/pip install -e . && .venv/bin/es train hopper  # first\n"
            "es evaluate --checkpoint runs/x --episodes 3\n```\n\n    es not-in-a-block\n"
            "```sh\nes report runs && es status runs\n```\n")
    got = readme_commands(text)
    assert got == [["train", "hopper"], ["evaluate", "--checkpoint", "runs/x", "--episodes", "3"],
                   ["report", "runs"], ["status", "runs"]]
    assert with_budget(got[1])[-2:] == ["--episodes", "1"] and with_budget(got[2]) == got[2]


def _copy_of_the_clone(dst: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                           cwd=REPO, capture_output=True, check=True).stdout.split(b"\0")
    for name in filter(None, files):
        src = REPO / name.decode()
        if src.is_file():
            (dst / name.decode()).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / name.decode())


def test_every_readme_command_runs_as_written(tmp_path):
    commands = readme_commands(README.read_text(encoding="utf-8"))
    assert len(commands) >= 8  # the quick start's, "then try" and "reproducing the paper"
    clone = tmp_path / "clone"
    _copy_of_the_clone(clone)
    failed = []
    for args in commands:
        cmd = [sys.executable, "-m", "escli.cli", *with_budget(args)]
        r = subprocess.run(cmd, cwd=clone, capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            failed.append(f"es {shlex.join(args)}: exit {r.returncode}: {r.stderr.strip()[-500:]}")
    assert not failed, "\n".join(failed)


def test_the_readme_docs_cli_md_and_es_help_name_the_same_commands():
    """`es --help`'s commands are docs/cli.md's synopsis, and each is in a README command."""
    from escli.cli import app

    commands = {c.name or c.callback.__name__ for c in app.registered_commands}
    commands |= {g.name for g in app.registered_groups}
    cli_md = (REPO / "docs" / "cli.md").read_text(encoding="utf-8")
    synopsis = re.search(r"## Commands\n\n```\n(.*?)```", cli_md, re.S).group(1)
    assert {line.split()[1] for line in synopsis.splitlines()} - {"--version"} == commands
    in_readme = {args[0] for args in readme_commands(README.read_text(encoding="utf-8")) if args}
    assert commands <= in_readme, sorted(commands - in_readme)
