"""MuJoCo's offscreen GL backend: MUJOCO_GL if set, else EGL, then OSMesa, each probed in a
short subprocess before MuJoCo is imported here (mujoco picks its backend on import, so this
process cannot try several). What each probe found is kept in `PROBES` for the process."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from typing import Any

from escli.errors import UsageError
from escli.video.options import MUJOCO_SIZE

GL_FIX = ("install libegl1 and libgl1-mesa-dri (EGL) or libosmesa6 (OSMesa), "
          "or set MUJOCO_GL to a backend that works here")
_GL_PROBE = """import mujoco
context = mujoco.GLContext(8, 8)
context.make_current()
try:
    from OpenGL import GL
    print(GL.glGetString(GL.GL_RENDERER).decode())
except Exception:
    pass
"""
SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "software")  # GL_RENDERER words: no GPU


@dataclass
class Probes:
    """What probing each GL backend found, once per process."""

    errors: dict[str, str | None] = field(default_factory=dict)  # None: it works; else why not
    renderers: dict[str, str] = field(default_factory=dict)  # its GL_RENDERER ("llvmpipe …")

    def probe(self, backend: str) -> str | None:
        """Make an 8×8 offscreen context with `backend` in a subprocess."""
        if backend not in self.errors:
            try:
                r = subprocess.run([sys.executable, "-c", _GL_PROBE], capture_output=True,
                                   text=True, env={**os.environ, "MUJOCO_GL": backend},
                                   timeout=120)
                lines = r.stderr.strip().splitlines()
                self.errors[backend] = (None if r.returncode == 0
                                        else lines[-1] if lines else f"exit status {r.returncode}")
                self.renderers[backend] = r.stdout.strip()
            except (OSError, subprocess.TimeoutExpired) as e:
                self.errors[backend] = str(e)
        return self.errors[backend]


PROBES = Probes()


def choose_mujoco_gl() -> str:
    """The MuJoCo GL backend: MUJOCO_GL if set (and working), else EGL, else OSMesa, which
    is then put into MUJOCO_GL for this process; a `UsageError` naming the fix if none works."""
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    if chosen:
        error = PROBES.probe(chosen)
        if error is not None:
            raise UsageError(f"--video: MUJOCO_GL={chosen} cannot render offscreen ({error}); "
                             f"unset MUJOCO_GL to try EGL and OSMesa, or {GL_FIX}")
        return chosen
    for backend in ("egl", "osmesa"):
        if PROBES.probe(backend) is None:
            os.environ["MUJOCO_GL"] = backend
            return backend
    raise UsageError(f"--video: MuJoCo cannot render offscreen: neither EGL "
                     f"({PROBES.errors['egl']}) nor OSMesa works; {GL_FIX}")


def software_gl() -> bool:
    """Whether the chosen MuJoCo backend renders on the CPU (OSMesa, Mesa's llvmpipe EGL)."""
    backend = os.environ.get("MUJOCO_GL", "").strip()
    renderer = PROBES.renderers.get(backend, "").lower()
    return backend == "osmesa" or any(word in renderer for word in SOFTWARE_GL)


def render_kwargs(env_spec, size: tuple[int, int] | None) -> dict[str, Any]:
    """What `gymnasium.make` needs to render: `render_mode`, and for MuJoCo the frame size
    (after choosing a GL backend). Neither changes observations, rewards or dynamics."""
    from escli.envs import is_mujoco

    kwargs: dict[str, Any] = {"render_mode": "rgb_array"}
    if not env_spec.is_atari and is_mujoco(env_spec.id, env_spec.module_dir):
        choose_mujoco_gl()
        kwargs["width"], kwargs["height"] = size or MUJOCO_SIZE
    return kwargs


def check_rendering(env_spec) -> None:
    """Raise the `UsageError` that `Recorder.env_spec` would, before any work is done."""
    render_kwargs(env_spec, None)
