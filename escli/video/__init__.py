"""Videos of evaluation episodes (`es evaluate --video`, `es report --videos`).

    options   the file and the options, checked before any work (`VideoOptions`)
    gl        MuJoCo's offscreen GL backend, probed once per process (`choose_mujoco_gl`)
    recorder  `Recorder`, handed to `escli.evaluation.evaluate`; `recorder_for` from the CLI
    writers   the MP4 and GIF writers
    progress  the progress bar
"""

from escli.errors import VideoError
from escli.video.gl import check_rendering, choose_mujoco_gl, render_kwargs, software_gl
from escli.video.options import VideoOptions, check_target, parse_size
from escli.video.recorder import Recorder, recorder_for

__all__ = ["Recorder", "VideoError", "VideoOptions", "check_rendering", "check_target",
           "choose_mujoco_gl", "parse_size", "recorder_for", "render_kwargs", "software_gl"]
