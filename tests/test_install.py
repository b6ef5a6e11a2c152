"""es as a user gets it: the built wheel, installed into a fresh virtual environment outside
the clone, used from an empty folder.

The wheel is built from this checkout (`pip wheel --no-deps`) and installed with `--no-deps`
into a new venv; that venv reaches es's dependencies through one `.pth` line naming this
interpreter's site-packages (a path entry: the editable install's finder there is not run),
so the test needs no download beyond the build backend and runs only the wheel's own `escli`.
"""

import os
import site
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.slow]


def _run(cmd, cwd, env, timeout=300):
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(map(str, cmd))}: {r.stdout[-2000:]}\n{r.stderr[-2000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(the fresh venv's bin folder, an empty working folder, the environment to run in)."""
    tmp = tmp_path_factory.mktemp("install")
    wheels = tmp / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(REPO)],
         tmp, None, timeout=600)
    (wheel,) = wheels.glob("escli-*.whl")
    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "-q",
          str(wheel)], tmp, None)
    purelib = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                        tmp, None).strip())
    deps = [sysconfig.get_paths()["purelib"], *site.getsitepackages()]
    (purelib / "escli-test-deps.pth").write_text("\n".join(dict.fromkeys(deps)) + "\n")
    empty = tmp / "work"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(PATH=f"{env_dir / 'bin'}{os.pathsep}{env.get('PATH', '')}", COLUMNS="300")
    return env_dir / "bin", empty, env


def test_the_wheel_runs_from_an_empty_folder(installed):
    bin_dir, work, env = installed
    es = str(bin_dir / "es")
    where = _run([str(bin_dir / "python"), "-c", "import escli; print(escli.__file__)"], work, env)
    assert Path(where.strip()).is_relative_to(bin_dir.parent), where  # the wheel's, not the clone's
    listing = _run([es, "jobs"], work, env)
    for name in ("hopper", "beyond/humanoid", "atari/pong", "cartpole", "walker2d"):
        assert name in listing
    assert "63 packaged jobs" in listing
    assert _run([es, "jobs", "show", "hopper"], work, env) == (REPO / "jobs" / "hopper.toml").read_text(
        encoding="utf-8")
    _run([es, "train", "cartpole", "--timesteps", "20000", "--quiet"], work, env)
    run = work / "runs" / "cartpole" / "seed-0"
    assert (run / "progress.csv").is_file() and (run / "checkpoints" / "best.npz").is_file()
    assert "episodes" in _run([es, "evaluate", "--checkpoint", str(run), "--episodes", "2"], work, env)
    _run([es, "resume", str(run), "--timesteps", "30000", "--quiet"], work, env)
    _run([es, "report", "runs"], work, env)
    assert (work / "runs" / "report" / "index.md").is_file()
    _run([es, "train", "hopper", "--timesteps", "2000", "--quiet"], work, env)
    assert (work / "runs" / "hopper" / "seed-0" / "job.toml").is_file()
    assert sorted(p.name for p in work.iterdir()) == ["runs"]  # nothing written beside it
