"""The shared Gaussian noise table (common random numbers).

One float32 table of `size` standard normals, generated from `seed`. A perturbation is the
slice `table[idx : idx + dim]`, so a task only needs `idx`: workers never receive noise
vectors. For the local backend the table is paid once per machine, not once per worker:

- cached (the default): a file `noise-<seed>-<size>.f32` in the cache directory, generated
  once, verified by a CRC-32 recorded beside it, and memory-mapped read-only by the master and
  every worker, so all of them share the same page-cache pages. The paper's 250M-float table
  takes seconds to generate but well under a second to map again.
- not cached: a `multiprocessing.shared_memory` block that the master fills and workers map.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
import zlib
from multiprocessing import shared_memory
from pathlib import Path

import numpy as np


def fill_noise(out_k: np.ndarray, seed: int) -> None:
    """Write the table for `seed` into a float32 buffer of any length, in place."""
    np.random.default_rng(seed).standard_normal(out=out_k, dtype=np.float32)


def attach_shm(name: str) -> shared_memory.SharedMemory:
    """Map an existing block without taking ownership (the creator unlinks it)."""
    if sys.version_info >= (3, 13):
        return shared_memory.SharedMemory(name=name, track=False)
    return shared_memory.SharedMemory(name=name)  # shares the creator's resource tracker


def cache_dir() -> Path:
    """`$ESCLI_CACHE_DIR`, else `$XDG_CACHE_HOME/escli`, else `~/.cache/escli`."""
    if os.environ.get("ESCLI_CACHE_DIR"):
        return Path(os.environ["ESCLI_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "escli"


def _crc(table_k: np.ndarray) -> int:
    return zlib.crc32(table_k.data.cast("B"))  # the array's own buffer, no copy


class NoiseTable:
    """A read-only view of the table: local array, shared-memory block, or mapped file."""

    def __init__(self, table_k: np.ndarray, handle: tuple[str, str] | None = None, shm=None,
                 creator: bool = False):
        self.table_k = table_k
        self.handle = handle  # ("shm", name) or ("file", path): what workers attach to
        self._shm, self._creator = shm, creator

    @classmethod
    def local(cls, seed: int, size: int) -> NoiseTable:
        """A table in this process's memory (serial backend, tests)."""
        table_k = np.empty(size, dtype=np.float32)
        fill_noise(table_k, seed)
        return cls(table_k)

    @classmethod
    def create_shared(cls, seed: int, size: int) -> NoiseTable:
        """Generate the table into a new shared-memory block; the creator must `unlink()` it."""
        shm = shared_memory.SharedMemory(create=True, size=size * 4)
        table_k = np.ndarray((size,), dtype=np.float32, buffer=shm.buf)
        fill_noise(table_k, seed)
        return cls(table_k, ("shm", shm.name), shm, creator=True)

    @classmethod
    def cached(cls, seed: int, size: int, directory: Path | None = None) -> NoiseTable:
        """Map the cached table for (seed, size), generating and verifying it if needed."""
        directory = Path(directory) if directory is not None else cache_dir()
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"noise-{seed}-{size}.f32"
        # one process per machine generates; the others (workers, Ray actors) wait and map it
        with open(path.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            return cls._map_or_make(path, seed, size)

    @classmethod
    def _map_or_make(cls, path: Path, seed: int, size: int) -> NoiseTable:
        meta = path.with_suffix(".json")
        if path.is_file() and meta.is_file():
            table_k = np.memmap(path, dtype=np.float32, mode="r", shape=(size,))
            try:
                expected = json.loads(meta.read_text())["crc32"]
            except (ValueError, KeyError):
                expected = None
            if expected == _crc(table_k):
                return cls(table_k, ("file", str(path)))
            del table_k  # corrupt or foreign: make it again
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        table_k = np.memmap(tmp, dtype=np.float32, mode="w+", shape=(size,))
        fill_noise(table_k, seed)
        table_k.flush()
        crc = _crc(table_k)
        del table_k
        os.replace(tmp, path)
        meta.write_text(json.dumps({"seed": seed, "size": size, "crc32": crc}))
        return cls(np.memmap(path, dtype=np.float32, mode="r", shape=(size,)), ("file", str(path)))

    @classmethod
    def attach(cls, handle: tuple[str, str], size: int) -> NoiseTable:
        """Map a table another process made (no copy)."""
        kind, ref = handle
        if kind == "file":
            return cls(np.memmap(ref, dtype=np.float32, mode="r", shape=(size,)), handle)
        shm = attach_shm(ref)
        return cls(np.ndarray((size,), dtype=np.float32, buffer=shm.buf), handle, shm)

    def __len__(self) -> int:
        return self.table_k.shape[0]

    def get(self, idx: int, dim: int) -> np.ndarray:
        """The perturbation ε of length `dim` starting at `idx` (a view, not a copy)."""
        return self.table_k[idx : idx + dim]

    def sample_index(self, rng: np.random.Generator, dim: int, n: int) -> np.ndarray:
        """`n` indices drawn uniformly from [0, len - dim]."""
        return rng.integers(0, len(self) - dim + 1, size=n, dtype=np.int64)

    def close(self) -> None:
        """Release this process's mapping; a shared-memory block this process created is
        removed (cache files stay, for the next run)."""
        self.table_k = np.empty(0, dtype=np.float32)
        if self._shm is not None:
            self._shm.close()
            if self._creator:
                self._shm.unlink()
            self._shm = None
