"""The import layers of docs/architecture.md, checked on the code: every `escli` import (inside
functions and `TYPE_CHECKING` blocks too) goes to the importer's own layer or one below, and
the module graph has no circle."""

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "escli"


def modules(root: Path = PKG) -> dict[str, Path]:
    """Dotted names below the package ('envs.atari', 'backends', '__init__') → file."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(name: str, known: dict[str, Path]) -> str | None:
    """The longest known module that `name` (a module or a name inside one) lies in."""
    parts = name.split(".")
    while parts:
        if ".".join(parts) in known:
            return ".".join(parts)
        parts.pop()
    return None


def imports(known: dict[str, Path]) -> dict[str, set[str]]:
    """module → the escli modules it imports, anywhere in its file."""
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        if name == "__init__":
            package = []
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name[len("escli."):] for a in node.names if a.name.startswith("escli.")]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - node.level + 1]
                    module = ".".join([*base, *([node.module] if node.module else [])])
                elif node.module == "escli" or (node.module or "").startswith("escli."):
                    module = node.module[len("escli."):] if node.module != "escli" else ""
                else:
                    continue
                targets = [f"{module}.{a.name}".strip(".") for a in node.names] or [module]
                targets = [t if _resolve(t, known) == t else module or "__init__" for t in targets]
            deps |= {d for t in targets if (d := _resolve(t, known) or "__init__") != name}
        graph[name] = deps
    return graph


def layer_table() -> dict[str, int]:
    """docs/architecture.md's layer table: unit ('envs', 'policies.init') → layer number."""
    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    units = {}
    for number, cell in re.findall(r"^\| (\d+) [^|]*\| ([^|]*) \|", text, re.M):
        for unit in re.findall(r"`([^`]+)`", cell):
            units[unit.replace("/", ".")] = int(number)
    return units


def layer_of(module: str, units: dict[str, int]) -> int:
    found = _resolve(module, dict.fromkeys(units))
    if found is None:
        raise AssertionError(f"escli/{module.replace('.', '/')}: in no layer of "
                             "docs/architecture.md; add it to the table")
    return units[found]


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle found by a depth-first walk (each reported once, from its first module)."""
    found, state = [], {}

    def walk(node: str, path: list[str]) -> None:
        state[node] = "open"
        for dep in sorted(graph.get(node, ())):
            if state.get(dep) == "open":
                found.append(path[path.index(dep):] + [dep])
            elif dep not in state:
                walk(dep, [*path, dep])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            walk(node, [node])
    return found


def test_the_layer_table_is_read():
    units = layer_table()
    assert units["errors"] == 1 and units["es"] == 3 and units["cli"] == 9
    assert units["policies.init"] == 1 and units["policies"] == 4


def test_every_module_is_in_a_layer_and_imports_nothing_above_it():
    units, known = layer_table(), modules()
    graph = imports(known)
    upward = [f"{m} (layer {layer_of(m, units)}) imports {d} (layer {layer_of(d, units)})"
              for m, deps in graph.items() for d in sorted(deps)
              if layer_of(d, units) > layer_of(m, units)]
    assert not upward, upward


def test_escli_has_no_import_circle():
    assert circles(imports(modules())) == []


def test_the_checks_catch_a_circle_and_an_upward_import(tmp_path):
    """The checker itself, on a package made to break both rules."""
    pkg = tmp_path / "escli"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "errors.py").write_text("def f():\n    from escli import spec  # upward, lazily\n")
    (pkg / "spec.py").write_text("from escli.errors import f\n")
    (pkg / "sub" / "__init__.py").write_text("from .a import x\n")
    (pkg / "sub" / "a.py").write_text("from escli.sub import y\nx = 1\n")
    graph = imports(modules(pkg))
    assert graph["errors"] == {"spec"} and graph["spec"] == {"errors"}
    assert graph["sub"] == {"sub.a"} and graph["sub.a"] == {"sub"}
    assert sorted(map(tuple, circles(graph))) == [("errors", "spec", "errors"),
                                                  ("sub", "sub.a", "sub")]
    units = {"errors": 1, "spec": 2}
    assert layer_of("errors", units) < layer_of("spec", units)
    with pytest.raises(AssertionError, match="in no layer"):
        layer_of("sub", units)


def test_every_module_has_a_row_in_the_one_job_per_module_table():
    """docs/architecture.md matches the tree: each module (a package by its `__init__`) has a
    row, and no row names a module that is gone."""
    text = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = text[text.index("## One job per module"):text.index("## Where does X live?")]
    rows = {name.replace("/", ".").removesuffix(".__init__").rstrip("/.")
            for name in re.findall(r"^\| `([^`]+)` \|", table, re.M)}
    known = set(modules())
    assert sorted(known - rows) == [] and sorted(rows - known - {"reporting.data"}) == []


# ---- the repository around escli: experiments/ and benchmarks/ -------------------------------

PACKAGES = ("escli", "experiments", "benchmarks")  # the repository's packages, bottom up
MAY_IMPORT = {"escli": {"escli"}, "benchmarks": {"escli", "benchmarks"},
              "experiments": {"escli", "benchmarks", "experiments"}}
SKIP = {".venv", ".git", "__pycache__", "build", "dist", ".pytest_cache", ".ruff_cache"}


def package_modules(root: Path = REPO) -> dict[str, Path]:
    """Full dotted names of every module of PACKAGES ('experiments.maintenance.readme',
    'benchmarks', 'escli.envs') → file."""
    out = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def package_imports(known: dict[str, Path]) -> dict[str, set[str]]:
    """module → the modules of PACKAGES it imports, anywhere in its file (full dotted names)."""
    graph: dict[str, set[str]] = {}
    for name, path in known.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = (".".join([*package[: len(package) - node.level + 1],
                                  *([node.module] if node.module else [])])
                        if node.level else node.module or "")
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                           for a in node.names]
            deps |= {d for t in targets if (d := _resolve(t, known)) and d != name}
        graph[name] = deps
    return graph


def _top(module: str) -> str:
    return module.split(".")[0]


def test_escli_imports_neither_experiments_nor_benchmarks_and_they_import_only_below():
    """escli never imports experiments/ or benchmarks/; benchmarks use escli only; experiments
    use escli and benchmarks (docs/architecture.md, "Around the package")."""
    graph = package_imports(package_modules())
    wrong = [f"{m} imports {d}" for m, deps in graph.items() for d in sorted(deps)
             if _top(d) not in MAY_IMPORT[_top(m)]]
    assert not wrong, wrong
    assert {"experiments.pages", "experiments.maintenance.readme", "benchmarks._common"} <= set(graph)


def test_experiments_and_benchmarks_have_no_import_circle():
    graph = package_imports(package_modules())
    assert circles({m: deps for m, deps in graph.items() if _top(m) != "escli"}) == []


def test_the_repository_checks_catch_an_upward_import_and_a_circle(tmp_path):
    for package, files in {"escli": {"__init__.py": "", "a.py": "from experiments import b\n"},
                           "experiments": {"__init__.py": "", "b.py": "from experiments.c import x\n",
                                           "c.py": "from . import b\nx = 1\n"},
                           "benchmarks": {"__init__.py": ""}}.items():
        (tmp_path / package).mkdir()
        for name, text in files.items():
            (tmp_path / package / name).write_text(text)
    graph = package_imports(package_modules(tmp_path))
    assert graph["escli.a"] == {"experiments.b"}
    assert circles({m: d for m, d in graph.items() if _top(m) == "experiments"}) == [
        ["experiments.b", "experiments.c", "experiments.b"]]


def python_files(root: Path = REPO) -> list[Path]:
    """Every .py file of the repository, outside virtual environments and caches."""
    return sorted(p for p in root.rglob("*.py")
                  if not SKIP & set(p.relative_to(root).parts[:-1])
                  and not any(part.endswith(".egg-info") for part in p.relative_to(root).parts))


def edits_sys_path(path: Path) -> bool:
    """Whether the file's code touches `sys.path` (or pytest's `syspath_prepend`)."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if (isinstance(node, ast.Attribute) and node.attr == "path"
                and isinstance(node.value, ast.Name) and node.value.id == "sys"):
            return True
        if isinstance(node, ast.Attribute) and node.attr == "syspath_prepend":
            return True
        if isinstance(node, ast.ImportFrom) and node.module == "sys" and any(
                a.name == "path" for a in node.names):
            return True
    return False


def test_only_the_env_module_loader_edits_sys_path():
    """Modules reach each other as packages (`python -m experiments.NAME`, pytest's
    `pythonpath`): the one sys.path edit is escli/envs/build.py's loading of a user's
    `module:Id` environment module."""
    edits = [str(p.relative_to(REPO)) for p in python_files() if edits_sys_path(p)]
    assert edits == ["escli/envs/build.py"]


def test_the_sys_path_check_sees_each_form(tmp_path):
    for i, text in enumerate(["import sys\nsys.path.insert(0, 'x')\n", "from sys import path\n",
                              "def t(monkeypatch):\n    monkeypatch.syspath_prepend('x')\n"]):
        (tmp_path / f"m{i}.py").write_text(text)
        assert edits_sys_path(tmp_path / f"m{i}.py"), text
    (tmp_path / "ok.py").write_text("import os\nos.path.join('a')\n")
    assert not edits_sys_path(tmp_path / "ok.py")


@pytest.mark.parametrize("folder", ["results", "docs", "jobs"])
def test_data_folders_hold_no_python(folder):
    """results/ is run data, the report and provenance.json; docs/ pages and their images;
    jobs/ job files: the code that writes them lives in experiments/."""
    assert [str(p.relative_to(REPO)) for p in python_files(REPO / folder)] == []
