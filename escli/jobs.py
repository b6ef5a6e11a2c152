"""The job files that ship with es: `es train hopper` from any folder, `es jobs` to list them.

The repository's `jobs/` folder is their source; the built package carries it as `escli._jobs`
(pyproject.toml), so an installed `es` finds the same files an editable one does. A job is
named by its path below that folder without `.toml`: `hopper`, `beyond/humanoid`,
`atari/pong`.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from pathlib import Path

from escli.errors import SpecError
from escli.spec import JobSpec, load_spec

SUFFIX = ".toml"


def root() -> Path:
    """The folder of the packaged job files: `escli/_jobs/` in an installed wheel, else the
    checkout's `jobs/` beside the package (an editable install, or the clone itself)."""
    package = Path(__file__).resolve().parent
    installed = package / "_jobs"
    return installed if installed.is_dir() else package.parent / "jobs"


def names() -> list[str]:
    """Every packaged job's name, sorted: top-level jobs first, then each subfolder's."""
    base = root()
    found = [p.relative_to(base).with_suffix("").as_posix() for p in base.rglob(f"*{SUFFIX}")]
    return sorted(found, key=lambda n: (n.count("/"), n))


def resolve(job: Path | str) -> Path:
    """The job file `job` names: a path that exists wins; otherwise a packaged job's name, with
    or without `.toml` and a leading `jobs/` (so the README's `jobs/hopper.toml` works from any
    folder). An unknown name is a `SpecError` that offers the close matches."""
    path = Path(job)
    if path.is_file():
        return path
    name = path.as_posix().removesuffix(SUFFIX)
    name = name.removeprefix("./").removeprefix("jobs/")
    packaged = root() / f"{name}{SUFFIX}"
    if name and ".." not in Path(name).parts and packaged.is_file():
        return packaged
    close = difflib.get_close_matches(name, names(), n=3, cutoff=0.6)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise SpecError(f"{job}: no such job file, and no packaged job of that name{hint} "
                    "(`es jobs` lists them)")


@dataclass(frozen=True)
class JobEntry:
    """One line of `es jobs`."""

    name: str
    env: str
    policy: str
    population: int
    budget: str
    about: str  # the first sentence of the job file's header

    @classmethod
    def of(cls, name: str) -> JobEntry:
        path = root() / f"{name}{SUFFIX}"
        spec = load_spec(path)
        return cls(name, spec.env.id, describe_policy(spec), spec.es.population,
                   describe_budget(spec), header_line(path.read_text(encoding="utf-8")))


def catalogue() -> list[JobEntry]:
    """Every packaged job, as `es jobs` lists them."""
    return [JobEntry.of(name) for name in names()]


def describe_policy(spec: JobSpec) -> str:
    """`mlp 64-64 tanh, 10 bins`, `linear, continuous`, `cnn a3c + vbn, categorical`."""
    p = spec.policy
    if p.kind == "cnn":
        body = f"cnn {p.network}" + (" + vbn" if p.vbn else "")
    elif p.hidden:
        body = "mlp " + "-".join(map(str, p.hidden)) + f" {p.activation}"
    else:
        body = "linear"
    return f"{body}, {p.bins} bins" if p.action == "bins" else f"{body}, {p.action}"


def describe_budget(spec: JobSpec) -> str:
    """The job's limits in short words: `25 M timesteps`, `2,000 iterations`, `6,000 return`."""
    b, out = spec.budget, []
    if b.timesteps:
        out.append(f"{b.timesteps / 1e6:.3g} M timesteps" if b.timesteps >= 1_000_000
                   else f"{b.timesteps:,} timesteps")
    if b.iterations:
        out.append(f"{b.iterations:,} iterations")
    if b.wall_seconds:
        out.append(f"{b.wall_seconds / 3600:g} h")
    if b.eval_return is not None:
        out.append(f"or evaluation ≥ {b.eval_return:,g}")
    return ", ".join(out)


def header_line(text: str, width: int = 100) -> str:
    """The first sentence of a job file's leading comment block, at most `width` characters
    ("" where the file has no header)."""
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    sentence = " ".join(lines).partition(". ")[0].rstrip(".")
    if len(sentence) > width:
        sentence = sentence[:width - 1].rstrip() + "…"
    return sentence
