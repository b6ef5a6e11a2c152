"""`Recorder`: the episodes of one evaluation rendered into one .mp4 or .gif file.

`Recorder` is handed to `escli.evaluation.evaluate`, which stays the one evaluation path: the
recorder asks for `render_mode="rgb_array"` when the environment is made, and wraps the
rollout environment in a `gymnasium.Wrapper` that renders one frame after each agent step,
draws the episode, step and return so far in a corner, and appends it to the file. Nothing is
added to `escli.rollouts.rollout`, and rendering only reads the simulator's state, so the
episodes (returns, lengths) are those of the same evaluation without a video.

The file is written to a temporary file beside the target and renamed at the end; on any
failure or Ctrl-C the temporary file is removed, so a half-written video is never left behind.

MuJoCo renders offscreen through MUJOCO_GL: if it is not set, EGL is tried, then OSMesa,
each probed in a short subprocess before MuJoCo is imported here. On a CPU renderer (OSMesa,
Mesa's llvmpipe) multisampling, shadows and reflections are turned off, about ten times faster.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from escli.errors import UsageError, VideoError
from escli.video.gl import render_kwargs, software_gl
from escli.video.options import (
    GIF_MAX_FPS,
    GIF_MAX_STEPS,
    VideoOptions,
    check_target,
    parse_size,
    temp_path,
)
from escli.video.progress import ProgressBar, progress_bar
from escli.video.writers import GifWriter, Mp4Writer, writer_for


def recorder_for(path: Path | None, size: str | None = None, fps: float | None = None,
                 max_steps: int | None = None) -> Recorder | None:
    """The recorder for `es evaluate --video PATH [--video-size WxH] [--fps F] [--max-steps N]`,
    or None without --video; every check that needs no environment is done here."""
    if path is None:
        given = [flag for flag, v in (("--video-size", size), ("--fps", fps),
                                      ("--max-steps", max_steps)) if v is not None]
        if given:
            raise UsageError(f"{', '.join(given)}: only with --video FILE")
        return None
    return Recorder(VideoOptions(Path(path), parse_size(size) if size else None, fps, max_steps))


class Recorder:
    """Renders the episodes of one evaluation into `options.path`."""

    def __init__(self, options: VideoOptions) -> None:
        check_target(options.path)
        self.gif = options.path.suffix.lower() == ".gif"
        if options.size and not self.gif and (options.size[0] % 2 or options.size[1] % 2):
            raise UsageError(f"--video-size {options.size[0]}x{options.size[1]}: an .mp4 needs "
                             "an even width and height")
        if options.fps is not None and not options.fps > 0:
            raise UsageError(f"--fps {options.fps}: expected a frame rate > 0")
        if options.max_steps is not None and options.max_steps < 1:
            raise UsageError(f"--max-steps {options.max_steps}: expected >= 1")
        self.options = options
        self.path = options.path
        self.size: tuple[int, int] | None = options.size
        self.fps = 0.0  # of the file: the step rate divided by `stride`
        self.stride = 1  # record every stride-th step (GIFs above GIF_MAX_FPS)
        self.max_steps = options.max_steps or (GIF_MAX_STEPS if self.gif else None)
        self.frames = 0
        self.seconds = 0.0  # spent rendering, labelling and encoding frames
        self.episode_limit: int | None = None  # set by recording()
        self.light = False  # set by env_spec(): no shadows, reflections or multisampling
        # one recording's state, set by recording()
        self._tmp = temp_path(self.path)
        self._writer: GifWriter | Mp4Writer | None = None
        self._episodes = 0
        self._atari = False  # the label goes bottom-left, off the scores
        self._bar = ProgressBar(None, None)

    def env_spec(self, env_spec):
        """`env_spec` with the render keyword arguments added; checks MuJoCo can render."""
        extra = render_kwargs(env_spec, self.options.size)
        self.light = "width" in extra and software_gl()  # MuJoCo on a CPU renderer
        return env_spec.model_copy(update={"kwargs": {**env_spec.kwargs, **extra}})

    @contextlib.contextmanager
    def recording(self, env: gym.Env, env_spec, episodes: int, episode_limit: int | None = None):
        """Yield `env` wrapped to record `episodes` episodes (of at most `episode_limit` steps,
        which rollout() enforces); the file appears only if the block succeeds."""
        probe = _probe_frame(env, env_spec.id, self.light)
        self.episode_limit = episode_limit
        step_fps = self.options.fps or _default_fps(env, env_spec)
        self.stride = math.ceil(step_fps / GIF_MAX_FPS) if self.gif else 1
        self.fps = step_fps / self.stride
        if self.size is None and probe is not None:
            self.size = _default_size(probe, self.gif)
        tmp = temp_path(self.path)
        self._tmp, self._writer, self._episodes = tmp, None, episodes
        self._atari = env_spec.is_atari
        try:
            with progress_bar(self.path, episodes, self.options.progress) as self._bar:
                yield _RecordingEnv(env, self)
                self._bar.advance(episodes)
            self._close_writer()
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(Exception):
                self._close_writer()
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise

    def summary(self) -> str:
        w, h = self.size or (0, 0)
        per_frame = f", {1000 * self.seconds / self.frames:.1f} ms per frame" if self.frames else ""
        return f"{self.path}: {self.frames} frames, {w}x{h} at {self.fps:g} fps{per_frame}"

    # called by _RecordingEnv
    def begin_episode(self, episode: int) -> None:
        self._bar.begin(episode)

    def capture(self, render, episode: int, t: int, ret: float) -> None:
        """Render, label and write one frame."""
        start = time.perf_counter()
        try:
            frame = render()
        except (OSError, RuntimeError, ValueError, gym.error.Error) as e:
            raise VideoError(f"--video: rendering step {t} of episode {episode} failed: {e}"
                             ) from e
        try:
            image = self._compose(frame, episode, t, ret)
            if self._writer is None:
                self._writer = writer_for(self._tmp, self.gif, self.fps, image.size)
            self._writer.add(image)
        except (OSError, RuntimeError, ValueError) as e:
            raise VideoError(f"--video {self.path}: writing frame {self.frames + 1} failed: "
                             f"{e}") from e
        self.frames += 1
        self.seconds += time.perf_counter() - start
        self._bar.frames(self.frames)

    def _compose(self, frame: np.ndarray, episode: int, t: int, ret: float) -> Image.Image:
        image = Image.fromarray(np.ascontiguousarray(frame[..., :3], dtype=np.uint8))
        if self.size is None:
            self.size = _default_size(frame, self.gif)
        if image.size != self.size:
            up = self.size[0] >= image.size[0] and self.size[1] >= image.size[1]
            image = image.resize(self.size, Image.Resampling.NEAREST if up
                                 else Image.Resampling.BILINEAR)
        _draw_label(image, f"ep {episode}/{self._episodes}  step {t}  return {ret:.1f}",
                    bottom=self._atari)
        return image

    def _close_writer(self) -> None:
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()
        elif not self._tmp.exists():  # no frame at all (zero-length episodes): an empty video
            raise VideoError(f"--video {self.path}: no frame was rendered")


class _RecordingEnv(gym.Wrapper):
    """Passes every call through; after each of the first `max_steps` steps of an episode
    (every `stride`-th, and the one that ends it, so the last frame shows the final return),
    renders the simulator's screen and hands it to the recorder."""

    def __init__(self, env: gym.Env, recorder: Recorder) -> None:
        super().__init__(env)
        self._recorder, self._render = recorder, _following(env.unwrapped)
        self._limit = recorder.max_steps if recorder.max_steps is not None else math.inf
        self._stride = recorder.stride
        self._end = recorder.episode_limit or math.inf  # rollout() ends the episode there
        self._episode, self._t, self._ret = 0, 0, 0.0

    def reset(self, **kwargs):
        self._episode, self._t, self._ret = self._episode + 1, 0, 0.0
        self._recorder.begin_episode(self._episode)
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1
        self._ret += reward
        if self._t <= self._limit and ((self._t - 1) % self._stride == 0
                                       or terminated or truncated or self._t == self._end):
            self._recorder.capture(self._render, self._episode, self._t, self._ret)
        return obs, reward, terminated, truncated, info


def _following(unwrapped: Any):
    """`unwrapped.render`, for gymnasium's MuJoCo models with a camera that follows the body:
    before each frame the camera looks at the tracked body's centre of mass (the model's
    `trackbodyid`, else body 1, its root), at the height the model's camera is set to.
    gymnasium sets a `trackbodyid` but renders with a free camera, which never moves, so a
    Hopper that hops walks out of the picture. Only the picture changes."""
    try:
        renderer, data = unwrapped.mujoco_renderer, unwrapped.data
    except AttributeError:  # not gymnasium's MujocoEnv: render it as it is
        return unwrapped.render
    body = int((renderer.default_cam_config or {}).get("trackbodyid", 1))
    if not 0 < body < len(data.subtree_com):
        return unwrapped.render

    def render():
        cam = renderer._get_viewer("rgb_array").cam
        cam.lookat[:2] = data.subtree_com[body][:2]
        return unwrapped.render()

    return render


def _probe_frame(env: gym.Env, env_id: str, light: bool) -> np.ndarray | None:
    """One frame before any episode, so an environment that cannot render fails now (exit 2).
    None from an environment that renders only after a reset."""
    try:
        if light:
            _light_scene(env)
        rendered = env.unwrapped.render()
    except Exception as e:  # whatever the environment raises, it cannot render
        raise UsageError(f"--video: {env_id} cannot render frames ({type(e).__name__}: {e})"
                         ) from None
    if rendered is None:
        return None
    frame = np.asarray(rendered)
    if frame.ndim != 3 or frame.shape[2] < 3:
        raise UsageError(f"--video: {env_id} renders arrays of shape {np.shape(frame)}, "
                         "not RGB frames")
    return frame


def _light_scene(env: gym.Env) -> None:
    """No multisampling, shadows or reflections: on a CPU renderer they make a frame up to ten
    times slower (Hopper at 480x360 on llvmpipe: 115 ms, 10 ms without). Only the look changes;
    the simulation is untouched."""
    import mujoco

    unwrapped: Any = env.unwrapped  # gymnasium's MujocoEnv, if it is one
    try:
        unwrapped.model.vis.quality.offsamples = 0  # read when the GL context is made, below
        scene = unwrapped.mujoco_renderer._get_viewer("rgb_array").scn
    except AttributeError:  # not gymnasium's MujocoEnv: render it as it is
        return
    for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
        scene.flags[flag] = 0


def _default_fps(env: gym.Env, env_spec) -> float:
    if env_spec.is_atari:
        return 60.0 / env_spec.frame_skip  # the emulator runs at 60 Hz; one frame per agent step
    return float(env.unwrapped.metadata.get("render_fps") or 30)


def _default_size(frame: np.ndarray, gif: bool) -> tuple[int, int]:
    h, w = np.shape(frame)[:2]
    return (w, h) if gif else (w - w % 2, h - h % 2)  # yuv420p needs even sizes


_fonts: dict[int, ImageFont.ImageFont | ImageFont.FreeTypeFont] = {}  # by size, loaded once


def _draw_label(image: Image.Image, text: str, bottom: bool = False) -> None:
    """`text` small in the top-left (or bottom-left) corner, white on a black box."""
    w, h = image.size
    size = max(8, min(h // 30, w // 20))
    if size not in _fonts:
        try:
            _fonts[size] = ImageFont.load_default(size=size)
        except (OSError, ValueError, TypeError):  # Pillow without FreeType
            _fonts[size] = ImageFont.load_default()
    draw = ImageDraw.Draw(image)
    pad = max(1, size // 4)
    box = draw.textbbox((0, 0), text, font=_fonts[size])
    x = 2 * pad - box[0]
    y = h - 2 * pad - box[3] if bottom else 2 * pad - box[1]
    draw.rectangle((x + box[0] - pad, y + box[1] - pad, x + box[2] + pad, y + box[3] + pad),
                   fill=(0, 0, 0))
    draw.text((x, y), text, font=_fonts[size], fill=(255, 255, 255))
