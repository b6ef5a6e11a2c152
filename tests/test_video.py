"""`es evaluate --video` and `es report --videos`: real environments, real files read back."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import imageio.v2 as imageio2
import imageio.v3 as iio
import pytest
from conftest import ES, TINY_PONG, tiny_job_text

from escli import video
from escli.errors import UsageError
from escli.evaluation import evaluate
from escli.video import gl, writers  # noqa: F401  (video.gl, video.writers below)

REPO = Path(__file__).resolve().parents[1]
TINY = tiny_job_text(extra="[eval]\nevery = 2\nepisodes = 2\n[checkpoint]\nevery = 2\n")


@pytest.fixture(autouse=True)
def _mujoco_gl_restored():
    """A recorder may set MUJOCO_GL in this process (the backend it chose); undo it."""
    before = os.environ.get("MUJOCO_GL")
    yield
    if before is None:
        os.environ.pop("MUJOCO_GL", None)
    else:
        os.environ["MUJOCO_GL"] = before


def es(*args, timeout=300, env=None):
    return subprocess.run([*ES, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=None if env is None else {**os.environ, **env})


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    """A seconds-long InvertedPendulum run (with checkpoints/best.npz), trained once."""
    root = tmp_path_factory.mktemp("pendulum")
    (root / "tiny.toml").write_text(TINY)
    r = es("train", root / "tiny.toml", "--out", root / "results", "--quiet")
    assert r.returncode == 0, r.stderr
    return root / "results" / "tiny" / "seed-0"


@pytest.fixture(scope="module")
def pong_run(tmp_path_factory):
    """A tiny Pong run, as tests/test_atari.py::test_a_few_pong_iterations_then_evaluate."""
    root = tmp_path_factory.mktemp("pong")
    r = es("train", REPO / "jobs" / "pong.toml", "--out", root, "--quiet", *TINY_PONG)
    assert r.returncode == 0, r.stderr
    return root / "pong" / "seed-0"


def evaluate_json(run, *args, env=None):
    r = es("evaluate", "--checkpoint", run, "--json", *args, env=env)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), r.stderr


def leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".tmp-" in p.name)


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
def test_pendulum_video_reads_back_with_the_same_returns(tmp_path, pendulum_run, suffix):
    plain, _ = evaluate_json(pendulum_run, "--episodes", "3", "--seed", "5")
    saved = (pendulum_run / "evaluation.json").read_text()
    target = tmp_path / f"pendulum{suffix}"
    out, err = evaluate_json(pendulum_run, "--episodes", "3", "--seed", "5", "--video", target,
                             "--video-size", "320x240")
    assert (out["returns"], out["lengths"]) == (plain["returns"], plain["lengths"])
    evaluate_json(pendulum_run, "--episodes", "1", "--seed", "9", "--video",
                  tmp_path / f"other{suffix}", "--max-steps", "3")
    assert (pendulum_run / "evaluation.json").read_text() == saved  # a video leaves it alone
    frames = iio.imread(target, index=None) if suffix == ".gif" else \
        list(imageio2.get_reader(target, format="FFMPEG").iter_data())
    assert len(frames) == sum(out["lengths"])  # one frame per agent step
    assert all(f.shape == (240, 320, 3) for f in frames)
    assert f"{len(frames)} frames, 320x240 at 25 fps" in err  # InvertedPendulum's render_fps
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_mp4_defaults_and_max_steps(tmp_path, pendulum_run):
    target = tmp_path / "clip.mp4"
    out, _ = evaluate_json(pendulum_run, "--episodes", "2", "--video", target, "--max-steps", "7")
    reader = imageio2.get_reader(target, format="FFMPEG")
    assert reader.get_meta_data()["size"] == (480, 360) and reader.get_meta_data()["fps"] == 25
    assert reader.count_frames() == sum(min(n, 7) for n in out["lengths"])
    assert out["lengths"] == evaluate_json(pendulum_run, "--episodes", "2")[0]["lengths"]


@pytest.mark.slow
def test_pong_gif_reads_back_with_the_same_returns(tmp_path, pong_run):
    plain, _ = evaluate_json(pong_run, "--episodes", "1")
    target = tmp_path / "pong.gif"
    out, err = evaluate_json(pong_run, "--episodes", "1", "--video", target, "--max-steps", "30")
    assert (out["returns"], out["lengths"]) == (plain["returns"], plain["lengths"])
    frames = iio.imread(target, index=None)
    assert frames.shape == (30, 210, 160, 3)  # the emulator's full-colour screen
    assert frames.std() > 0 and "at 15 fps" in err  # 60 Hz / frame_skip 4
    meta = iio.immeta(target, index=0)
    assert meta["duration"] in (60, 70)  # 1/15 s in whole hundredths, adding up to 15 fps


def test_same_episodes_with_and_without_a_recorder_in_process(tmp_path, pendulum_run):
    plain = evaluate(pendulum_run, 2, seed=3)
    recorder = video.Recorder(video.VideoOptions(tmp_path / "v.gif", size=(64, 48),
                                                 progress=False))
    recorded = evaluate(pendulum_run, 2, seed=3, recorder=recorder)
    assert (recorded.returns, recorded.lengths) == (plain.returns, plain.lengths)
    assert recorder.frames == sum(plain.lengths) == len(iio.imread(tmp_path / "v.gif", index=None))
    assert recorder.light == video.software_gl()  # a CPU renderer: no shadows, same episodes


BAD = [
    ("unknown extension", lambda d: d / "x.avi", [], "unknown extension '.avi'"),
    ("no extension", lambda d: d / "x", [], "unknown extension"),
    ("missing directory", lambda d: d / "nope" / "x.mp4", [], "does not exist"),
    ("a directory", lambda d: d, [], "is a directory"),
    ("odd mp4 size", lambda d: d / "x.mp4", ["--video-size", "321x240"], "even width"),
    ("bad size", lambda d: d / "x.gif", ["--video-size", "big"], "WIDTHxHEIGHT"),
]


@pytest.mark.slow
@pytest.mark.parametrize("label, target, extra, expected", BAD, ids=[b[0] for b in BAD])
def test_bad_video_input_is_one_line_exit_2_before_any_episode(tmp_path, pendulum_run, label,
                                                               target, extra, expected):
    run = shutil.copytree(pendulum_run, tmp_path / "run")
    (run / "evaluation.json").unlink(missing_ok=True)  # earlier tests' evaluations
    path = target(tmp_path)
    r = es("evaluate", "--checkpoint", run / "checkpoints" / "best.npz", "--save",
           "--video", path, *extra)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and expected in lines[0], r.stderr
    assert r.stdout == ""  # no evaluation ran
    assert not (run / "evaluation.json").exists()
    assert leftovers(tmp_path) == [] and not (path.is_file())


@pytest.mark.slow
def test_unwritable_directory_and_options_without_video(tmp_path, pendulum_run):
    if os.geteuid() == 0:
        blocker = tmp_path / "file"
        blocker.write_text("")
        target = blocker / "x.mp4"  # below a regular file: not writable, even by root
    else:
        (tmp_path / "ro").mkdir(mode=0o500)
        target = tmp_path / "ro" / "x.mp4"
    r = es("evaluate", "--checkpoint", pendulum_run, "--video", target)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert str(target) in r.stderr and r.stdout == ""
    r = es("evaluate", "--checkpoint", pendulum_run, "--fps", "10")
    assert r.returncode == 2 and "only with --video" in r.stderr


@pytest.mark.slow
def test_a_mujoco_gl_that_cannot_render_is_a_usage_error(tmp_path, pendulum_run):
    r = es("evaluate", "--checkpoint", pendulum_run, "--video", tmp_path / "x.mp4",
           env={"MUJOCO_GL": "bogus"})
    assert r.returncode == 2 and r.stdout == "", r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL=bogus" in lines[0] and "libegl1" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_gl_backend_falls_back_to_osmesa_then_names_the_fix(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "unset below, restored after the test")
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(video.gl.PROBES, "errors", {"egl": "no EGL display", "osmesa": None})
    assert video.choose_mujoco_gl() == "osmesa" and os.environ["MUJOCO_GL"] == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(video.gl.PROBES, "errors",
                        {"egl": "no EGL display", "osmesa": "no libOSMesa"})
    with pytest.raises(UsageError, match="libegl1 and libgl1-mesa-dri .* libosmesa6"):
        video.choose_mujoco_gl()
    assert "MUJOCO_GL" not in os.environ


@pytest.mark.parametrize("failure", [OSError("No space left on device"), KeyboardInterrupt()])
def test_a_failure_mid_render_leaves_no_file(tmp_path, pendulum_run, monkeypatch, failure):
    calls = []

    def add(self, image):
        calls.append(image)
        if len(calls) == 5:
            raise failure

    monkeypatch.setattr(video.writers.GifWriter, "add", add)
    recorder = video.Recorder(video.VideoOptions(tmp_path / "v.gif", progress=False))
    with pytest.raises(video.VideoError if isinstance(failure, OSError) else KeyboardInterrupt) as e:
        evaluate(pendulum_run, 3, recorder=recorder)
    if isinstance(failure, OSError):
        assert e.value.exit_code == 1 and "No space left" in str(e.value)
    assert len(calls) == 5 and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_report_videos_beside_the_curves(tmp_path, pendulum_run):
    from escli.reporting import videos

    results = tmp_path / "results"
    shutil.copytree(pendulum_run, results / "tiny" / "seed-0")
    r = es("report", results, "--videos")
    assert r.returncode == 0, r.stderr
    gif = results / "report" / "figures" / "tiny-InvertedPendulum-v5.gif"
    frames = iio.imread(gif, index=None)
    assert 1 <= len(frames) <= videos.VIDEO_STEPS and frames.shape[1:] == (360, 480, 3)
    index = (results / "report" / "index.md").read_text()
    line = next(x for x in index.splitlines() if "tiny-InvertedPendulum-v5.png" in x)
    assert "(figures/tiny-InvertedPendulum-v5.gif " in line and "seed 0" in line
    r = es("report", results)  # without --videos: no GIF rendered, none linked
    assert ".gif" not in (results / "report" / "index.md").read_text()


def test_a_gif_above_50_fps_keeps_every_kth_step_at_the_right_speed(tmp_path, pendulum_run):
    from PIL import Image, ImageSequence

    recorder = video.Recorder(video.VideoOptions(tmp_path / "v.gif", size=(64, 48), fps=120,
                                                 progress=False))
    result = evaluate(pendulum_run, 2, seed=1, recorder=recorder)
    assert recorder.stride == 3 and recorder.fps == 40  # ⌈120 / 50⌉ = 3 steps per frame
    kept = sum(len(set(range(1, n + 1, 3)) | {n}) for n in result.lengths)  # and the last step
    with Image.open(tmp_path / "v.gif") as gif:
        delays = [frame.info["duration"] for frame in ImageSequence.Iterator(gif)]
    assert recorder.frames == kept == len(delays)
    assert set(delays) <= {20, 30} and abs(sum(delays) - 25 * len(delays)) <= 10  # 1/40 s each


def test_the_camera_follows_a_hopper_that_has_moved_away():
    """gymnasium's free camera stays put; the recorder's looks at the tracked body, so a Hopper
    5 m down the track is still in the picture (its brown pixels), and without it is not."""
    import gymnasium as gym

    from escli.video.recorder import _following

    video.choose_mujoco_gl()
    env = gym.make("Hopper-v5", render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    u = env.unwrapped

    def brown(frame):  # the Hopper's pixels: red well above blue (floor grey, sky blue-grey)
        f = frame.astype(int)
        return int(((f[..., 0] > 80) & (f[..., 0] > 2 * f[..., 2])).sum())

    follow = _following(u)
    at_start = brown(follow())
    qpos = u.data.qpos.copy()
    qpos[0] += 5.0
    u.set_state(qpos, u.data.qvel.copy())
    moved = brown(follow())
    cam = u.mujoco_renderer._get_viewer("rgb_array").cam
    assert cam.lookat[0] == pytest.approx(u.data.subtree_com[2][0]) and cam.lookat[0] > 4.5
    cam.lookat[:] = [0.0, 0.0, 1.15]  # the camera gymnasium leaves in place
    still = brown(u.render())
    env.close()
    assert at_start > 50 and moved > 0.5 * at_start and still < 0.05 * at_start, (
        at_start, moved, still)
