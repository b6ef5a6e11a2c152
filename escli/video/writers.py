"""The video files: H.264 MP4 (imageio-ffmpeg) and GIF (Pillow, frame by frame). Both write to
the path they are given; the recorder gives them a temporary file and renames it at the end."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from PIL import GifImagePlugin, Image


class Mp4Writer:
    """H.264 in MP4 through imageio-ffmpeg (the ffmpeg binary ships in its wheel)."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        import imageio.v2 as imageio

        self._writer = imageio.get_writer(str(path), format="FFMPEG", mode="I", fps=fps,
                                          codec="libx264", pixelformat="yuv420p",
                                          macro_block_size=2, ffmpeg_log_level="error")

    def add(self, image: Image.Image) -> None:
        self._writer.append_data(np.asarray(image))

    def close(self) -> None:
        self._writer.close()


class GifWriter:
    """An animated GIF written frame by frame, so memory stays bounded: each frame is
    quantised to its own 256-colour palette as it comes, only the rectangle that changed
    since the previous frame is stored, and delays add up to the exact frame rate."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        self._file = open(path, "wb")  # noqa: SIM115 — closed by close()
        self._fps, self._size, self._n = fps, size, 0
        self._prev: np.ndarray | None = None

    def add(self, image: Image.Image) -> None:
        rgb = np.asarray(image)
        box = self._changed(rgb)
        part = image.crop(box).quantize(256, method=Image.Quantize.FASTOCTREE)
        if self._n == 0:
            header, _ = GifImagePlugin.getheader(part, info={"loop": 0})
            self._file.write(b"".join(header))
        delay = max(2, round(100 * (self._n + 1) / self._fps) - round(100 * self._n / self._fps))
        for chunk in GifImagePlugin.getdata(part, offset=box[:2], duration=10 * delay,
                                            disposal=1, include_color_table=True):
            self._file.write(chunk)
        self._n, self._prev = self._n + 1, rgb

    def _changed(self, rgb: np.ndarray) -> tuple[int, int, int, int]:
        """The bounding box of the pixels that differ from the previous frame (all of the
        first frame; one pixel if nothing changed)."""
        if self._prev is None:
            return (0, 0, *self._size)
        ys, xs = np.nonzero(np.any(rgb != self._prev, axis=2))
        if ys.size == 0:
            return (0, 0, 1, 1)
        return (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)

    def close(self) -> None:
        try:
            self._file.write(b";")  # trailer
            self._file.flush()
            os.fsync(self._file.fileno())
        finally:
            self._file.close()


def writer_for(path: Path, gif: bool, fps: float, size: tuple[int, int]) -> GifWriter | Mp4Writer:
    return (GifWriter if gif else Mp4Writer)(path, fps, size)
