"""Numerics modes: which float32 kernels compute θ, so that a run gives the same bits on every
x86-64 CPU (`portable`, the default for new runs) or the fastest kernels of this one (`native`).

Why this is needed: numpy's BLAS (OpenBLAS, built with DYNAMIC_ARCH) picks its float32 kernels
by CPU at load time, and an AVX-512 kernel sums a dot product in another order than an AVX2
one; numpy's own loops (tanh, exp, reductions) dispatch the same way. An Intel Xeon with
AVX-512 and an AMD EPYC without it therefore give different θ from the same job and seed.

`portable` pins both before numpy loads (`pin`, called by `import escli`):
- `OPENBLAS_CORETYPE=Haswell`: OpenBLAS's AVX2+FMA kernels, which every x86-64 CPU with AVX2
  runs, in the same order;
- `NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"`: numpy's loops capped at X86_V3
  (AVX2+FMA);
- `OPENBLAS_NUM_THREADS=1`: one BLAS thread, so no split of a sum depends on the core count.
A value the environment already sets is never overridden (some machines set
`OPENBLAS_CORETYPE` because older OpenBLAS builds misbehave on their processors). Whether the
pins took is read back from the loaded libraries (`host`), never assumed: `problems` names, one
line each, why portable cannot be honoured in this process.

`ES_NUMERICS=native` in the environment skips the pins. This module imports nothing from
`escli` and numpy only inside functions, since it runs before numpy is loaded.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os
import platform
import sys
from pathlib import Path
from typing import Any

MODES = ("portable", "native")
ENV_VAR = "ES_NUMERICS"
PORTABLE_BLAS, PORTABLE_SIMD = "Haswell", "X86_V3"
PINS = {"OPENBLAS_CORETYPE": PORTABLE_BLAS,
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
        "OPENBLAS_NUM_THREADS": "1"}
SIMD_LEVELS = ("X86_V4", "X86_V3", "X86_V2")  # numpy's x86-64 levels, highest first

_pinned: dict[str, str] = {}  # the variables `pin` set (not those it found set)
_numpy_first = False  # numpy was loaded before `pin` ran, so the pins could not reach it


def requested() -> str:
    """The mode this process was asked for: `$ES_NUMERICS`, else portable. A value naming no
    mode is returned as it is, for `check_requested` to refuse."""
    return os.environ.get(ENV_VAR, "portable").strip() or "portable"


def check_requested() -> str | None:
    """One line if `$ES_NUMERICS` names no mode, else None."""
    mode = requested()
    if mode in MODES:
        return None
    return f"{ENV_VAR}: expected one of {', '.join(MODES)}, got {mode!r}"


def pin() -> None:
    """Set the portable pins in this process's environment unless `$ES_NUMERICS` is native.
    Idempotent; spawned workers inherit the variables, so they pin themselves the same way."""
    global _numpy_first
    if requested() != "portable":
        return
    _numpy_first = _numpy_first or "numpy" in sys.modules
    for key, value in PINS.items():
        if key not in os.environ:
            os.environ[key] = _pinned[key] = value


def native_environ() -> dict[str, str]:
    """This process's environment for a native interpreter: `ES_NUMERICS=native`, without the
    pins that `pin` set (those the user set stay)."""
    env = {k: v for k, v in os.environ.items() if k not in _pinned}
    env[ENV_VAR] = "native"
    return env


def worker_env() -> dict[str, str]:
    """The variables a process that does not inherit this one's environment (a Ray actor, whose
    runtime environment is set before its Python starts) needs for the same numerics."""
    env = {ENV_VAR: "native" if requested() == "native" else "portable"}
    if env[ENV_VAR] == "portable":
        env.update({k: os.environ.get(k, v) for k, v in PINS.items()})
    return env


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def blas_core() -> str:
    """The kernel family the loaded OpenBLAS runs (`Haswell`, `SkylakeX`, `Zen`, ...), read
    from the library numpy loaded; "unknown" for another BLAS."""
    import numpy as np

    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    for path in sorted(glob.glob(str(libs / "lib*openblas*.so*"))):
        lib = ctypes.CDLL(path)  # the same handle as numpy's: it is loaded already
        for name in ("scipy_openblas_get_corename64_", "openblas_get_corename64_",
                     "openblas_get_corename"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return (fn() or b"unknown").decode()
    return "unknown"


def simd_level() -> str:
    """The highest x86-64 level numpy's own loops run at here (`X86_V3`, ...), or the machine's
    architecture where numpy has no such levels."""
    from numpy._core._multiarray_umath import __cpu_features__ as features

    return next((lvl for lvl in SIMD_LEVELS if features.get(lvl)), platform.machine())


@functools.cache
def host() -> dict[str, Any]:
    """What decides this process's float32 arithmetic: the CPU, its architecture, the BLAS
    kernels and numpy's SIMD level as loaded, and the mode they amount to."""
    record: dict[str, Any] = {"cpu": cpu_model(), "arch": platform.machine(),
                              "blas_core": blas_core(), "simd": simd_level()}
    record["numerics"] = "portable" if not _problems(record) else "native"
    return record


def problems() -> list[str]:
    """Why this process cannot give portable numerics, one line each; [] where it can."""
    return _problems(host())


def _problems(h: dict[str, Any]) -> list[str]:
    if requested() == "native":
        return [f"{ENV_VAR}=native is set"]
    if h["arch"] not in ("x86_64", "AMD64"):
        return [f"portable numerics needs an x86-64 CPU; this is {h['arch']}"]
    out = []
    if h["blas_core"] != PORTABLE_BLAS:
        preset = os.environ.get("OPENBLAS_CORETYPE")
        why = (f"OPENBLAS_CORETYPE={preset} was set before es started" if preset != PORTABLE_BLAS
               and "OPENBLAS_CORETYPE" not in _pinned
               else "numpy was imported before escli" if _numpy_first
               else "this CPU cannot run them (no AVX2?)")
        out.append(f"BLAS runs {h['blas_core']} kernels, not {PORTABLE_BLAS}: {why}")
    if h["simd"] != PORTABLE_SIMD:
        preset = os.environ.get("NPY_DISABLE_CPU_FEATURES")
        why = (f"NPY_DISABLE_CPU_FEATURES={preset!r} was set before es started"
               if "NPY_DISABLE_CPU_FEATURES" not in _pinned and preset is not None
               and preset != PINS["NPY_DISABLE_CPU_FEATURES"]
               else "numpy was imported before escli" if _numpy_first and h["simd"] == "X86_V4"
               else "this CPU has no AVX2 and FMA")
        out.append(f"numpy's loops run at {h['simd']}, not {PORTABLE_SIMD}: {why}")
    return out


def mode() -> str:
    """The mode this process computes in: portable where `problems` is empty."""
    return host()["numerics"]


def kernels(h: dict[str, Any] | None) -> str:
    """'AMD EPYC · Haswell · X86_V3' for a host record; 'unknown' for none."""
    if not h:
        return "unknown"
    return " · ".join(str(h.get(k, "?")) for k in ("cpu", "blas_core", "simd"))


def same_kernels(a: dict[str, Any] | None, b: dict[str, Any] | None) -> bool:
    """Whether two host records compute float32 the same way (same kernels and SIMD level;
    for native runs, also the same CPU model)."""
    if not a or not b:
        return False
    keys = ("arch", "blas_core", "simd") + (() if a.get("numerics") == b.get("numerics")
                                            == "portable" else ("cpu",))
    return all(a.get(k) == b.get(k) for k in keys)


def distinct(records) -> list[dict[str, Any]]:
    """The distinct host records among `records` (None skipped), in first-seen order."""
    out: list[dict[str, Any]] = []
    for r in records:
        if r and r not in out:
            out.append(dict(r))
    return out
