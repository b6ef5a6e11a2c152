"""Videos of evaluation episodes: frames → one .mp4 or .gif file.

`Recorder` is handed to `escli.evaluate.evaluate`, which stays the one evaluation path: the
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
import importlib
import importlib.util
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from PIL import GifImagePlugin, Image, ImageDraw, ImageFont

from escli.errors import UsageError, VideoError

SUFFIXES = (".mp4", ".gif")
MUJOCO_SIZE = (480, 360)  # width, height
GIF_MAX_STEPS = 500  # default --max-steps for a .gif: steps recorded per episode
GIF_MAX_FPS = 50  # GIF delays are in 1/100 s and players slow down delays under 2/100 s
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


_gl_errors: dict[str, str | None] = {}  # backend → None if it works, else why not
_gl_renderers: dict[str, str] = {}  # backend → its GL_RENDERER, e.g. "llvmpipe (LLVM 15.0.6…)"


def _probe_gl(backend: str) -> str | None:
    """Make an 8×8 offscreen context with `backend` in a subprocess (mujoco picks its GL
    backend on import, so this process cannot try several)."""
    if backend not in _gl_errors:
        try:
            r = subprocess.run([sys.executable, "-c", _GL_PROBE], capture_output=True, text=True,
                               env={**os.environ, "MUJOCO_GL": backend}, timeout=120)
            lines = r.stderr.strip().splitlines()
            _gl_errors[backend] = (None if r.returncode == 0
                                   else lines[-1] if lines else f"exit status {r.returncode}")
            _gl_renderers[backend] = r.stdout.strip()
        except (OSError, subprocess.TimeoutExpired) as e:
            _gl_errors[backend] = str(e)
    return _gl_errors[backend]


def choose_mujoco_gl() -> str:
    """The MuJoCo GL backend: MUJOCO_GL if set (and working), else EGL, else OSMesa, which
    is then put into MUJOCO_GL for this process; a `UsageError` naming the fix if none works."""
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    if chosen:
        error = _probe_gl(chosen)
        if error is not None:
            raise UsageError(f"--video: MUJOCO_GL={chosen} cannot render offscreen ({error}); "
                             f"unset MUJOCO_GL to try EGL and OSMesa, or {GL_FIX}")
        return chosen
    for backend in ("egl", "osmesa"):
        if _probe_gl(backend) is None:
            os.environ["MUJOCO_GL"] = backend
            return backend
    raise UsageError(f"--video: MuJoCo cannot render offscreen: neither EGL "
                     f"({_gl_errors['egl']}) nor OSMesa works; {GL_FIX}")


def software_gl() -> bool:
    """Whether the chosen MuJoCo backend renders on the CPU (OSMesa, Mesa's llvmpipe EGL)."""
    backend = os.environ.get("MUJOCO_GL", "").strip()
    renderer = _gl_renderers.get(backend, "").lower()
    return backend == "osmesa" or any(word in renderer for word in SOFTWARE_GL)


def render_kwargs(env_spec, size: tuple[int, int] | None) -> dict:
    """What `gymnasium.make` needs to render: `render_mode`, and for MuJoCo the frame size
    (after choosing a GL backend). Neither changes observations, rewards or dynamics."""
    kwargs = {"render_mode": "rgb_array"}
    from escli.envs import is_mujoco

    if not env_spec.is_atari and is_mujoco(env_spec.id):
        choose_mujoco_gl()
        kwargs["width"], kwargs["height"] = size or MUJOCO_SIZE
    return kwargs


def check_rendering(env_spec) -> None:
    """Raise the `UsageError` that `Recorder.env_spec` would, before any work is done."""
    render_kwargs(env_spec, None)


@dataclass(frozen=True)
class VideoOptions:
    path: Path
    size: tuple[int, int] | None = None  # (width, height); None: the environment's default
    fps: float | None = None  # None: render_fps (MuJoCo), 60 / frame_skip (Atari)
    max_steps: int | None = None  # steps recorded per episode; None: all (GIF: GIF_MAX_STEPS)
    progress: bool = True  # a progress bar on stderr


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
        self._atari = env_spec.is_atari  # the label goes bottom-left, off the scores
        try:
            with _progress_bar(self.path, episodes, self.options.progress) as self._bar:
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
                self._writer = (_GifWriter if self.gif else _Mp4Writer)(self._tmp, self.fps,
                                                                      image.size)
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
        self._recorder, self._render = recorder, env.unwrapped.render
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


def _probe_frame(env: gym.Env, env_id: str, light: bool) -> np.ndarray | None:
    """One frame before any episode, so an environment that cannot render fails now (exit 2).
    None from an environment that renders only after a reset."""
    try:
        if light:
            _light_scene(env)
        frame = env.unwrapped.render()
    except Exception as e:  # whatever the environment raises, it cannot render
        raise UsageError(f"--video: {env_id} cannot render frames ({type(e).__name__}: {e})"
                         ) from None
    if frame is not None and (np.ndim(frame) != 3 or np.shape(frame)[2] < 3):
        raise UsageError(f"--video: {env_id} renders arrays of shape {np.shape(frame)}, "
                         "not RGB frames")
    return frame


def _light_scene(env: gym.Env) -> None:
    """No multisampling, shadows or reflections: on a CPU renderer they make a frame up to ten
    times slower (Hopper at 480x360 on llvmpipe: 115 ms, 10 ms without). Only the look changes;
    the simulation is untouched."""
    import mujoco

    unwrapped = env.unwrapped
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


_fonts: dict[int, ImageFont.ImageFont] = {}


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


class _Mp4Writer:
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


class _GifWriter:
    """An animated GIF written frame by frame, so memory stays bounded: each frame is
    quantised to its own 256-colour palette as it comes, only the rectangle that changed
    since the previous frame is stored, and delays add up to the exact frame rate."""

    def __init__(self, path: Path, fps: float, size: tuple[int, int]) -> None:
        self._file = open(path, "wb")  # noqa: SIM115 — closed by close()
        self._fps, self._size, self._n, self._prev = fps, size, 0, None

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


class _ProgressBar:
    """Episodes done and frames written, on stderr (rich.progress); silent if disabled."""

    def __init__(self, progress, task) -> None:
        self._progress, self._task = progress, task

    def begin(self, episode: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=episode - 1)

    def advance(self, episodes: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=episodes)

    def frames(self, n: int) -> None:
        if self._progress is not None:
            self._progress.update(self._task, frames=n)


@contextlib.contextmanager
def _progress_bar(path: Path, episodes: int, enabled: bool):
    from rich.console import Console

    console = Console(stderr=True)
    if not (enabled and console.is_terminal):  # nothing to redraw in a log file
        yield _ProgressBar(None, None)
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn("rendering {task.description}"), BarColumn(),
                        MofNCompleteColumn(), TextColumn("episodes, {task.fields[frames]} frames"),
                        TimeElapsedColumn(), console=console, transient=True)
    with progress:
        yield _ProgressBar(progress, progress.add_task(str(path), total=episodes, frames=0))
