"""What `es evaluate --video` is asked for, checked before any work: the file, its size, the
options (`VideoOptions`)."""

from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass
from pathlib import Path

from escli.errors import UsageError

SUFFIXES = (".mp4", ".gif")
MUJOCO_SIZE = (480, 360)  # width, height
GIF_MAX_STEPS = 500  # default --max-steps for a .gif: steps recorded per episode
GIF_MAX_FPS = 50  # GIF delays are in 1/100 s and players slow down delays under 2/100 s


def parse_size(text: str) -> tuple[int, int]:
    """'480x360' → (480, 360)."""
    w, sep, h = text.strip().lower().partition("x")
    try:
        size = (int(w), int(h)) if sep else None
    except ValueError:
        size = None
    if size is None or min(size) < 2 or max(size) > 8192:
        raise UsageError(f"--video-size {text!r}: expected WIDTHxHEIGHT, e.g. 480x360")
    return size


def temp_path(path: Path) -> Path:
    """The temporary file beside `path`; it keeps the suffix, from which ffmpeg picks the format."""
    path = Path(path)
    return path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")


def check_target(path: Path) -> None:
    """A usable video path: a known extension, in an existing directory we can write to."""
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"--video {path}: is a directory; give a file name ending in .mp4 or .gif")
    if path.suffix.lower() not in SUFFIXES:
        raise UsageError(f"--video {path}: unknown extension '{path.suffix or '(none)'}'; "
                         "name the file .mp4 or .gif")
    parent = path.parent
    if not parent.is_dir():
        raise UsageError(f"--video {path}: {parent} is not a directory" if parent.exists() else
                         f"--video {path}: directory {parent} does not exist; create it first")
    probe = temp_path(path)
    try:
        probe.open("wb").close()
        probe.unlink()
    except OSError as e:
        raise UsageError(f"--video {path}: cannot write in {parent} ({e.strerror}); "
                         "choose a writable directory") from None
    if path.suffix.lower() == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise UsageError(f"--video {path}: an .mp4 needs imageio-ffmpeg (pip install "
                         "imageio-ffmpeg); or write a .gif")


@dataclass(frozen=True)
class VideoOptions:
    path: Path
    size: tuple[int, int] | None = None  # (width, height); None: the environment's default
    fps: float | None = None  # None: render_fps (MuJoCo), 60 / frame_skip (Atari)
    max_steps: int | None = None  # steps recorded per episode; None: all (GIF: GIF_MAX_STEPS)
    progress: bool = True  # a progress bar on stderr
