"""`es report --videos`: a short GIF of each Table 1 / Table 2 / Humanoid group's best checkpoint,
rendered through `es evaluate`'s own path (imported only here: it loads gymnasium)."""

from __future__ import annotations

from pathlib import Path

from escli import rundir
from escli.reporting import paper
from escli.reporting.figures import curve_stem
from escli.reporting.runs import Groups, Run
from escli.spec import from_toml
from escli.words import plural

VIDEO_STEPS = 300  # `es report --videos`: steps recorded of one episode per group
EPISODE_SEED = 0  # the episode's seed: fixed, so the GIF is never a chosen episode


def video_runs(groups: Groups, warnings: list[str]) -> dict[tuple[str, str], tuple[Run, Path]]:
    """Per Table 1 / Table 2 / Humanoid group: the run of seed 0 (else the lowest seed) and
    its best checkpoint, the θ `es report --videos` renders."""
    from escli.checkpoint import BEST

    chosen = {}
    for (name, env_id), runs in groups.items():
        if not (paper.levels_for(env_id) or paper.atari_for(env_id)
                or env_id == paper.HUMANOID_ID):
            continue
        run = min(runs, key=lambda r: r.seed)
        best = rundir.checkpoint_dir(run.run_dir) / BEST
        if best.is_file():
            chosen[name, env_id] = (run, best)
        else:
            warnings.append(f"{run.run_dir}: no checkpoints/{BEST}, so no video")
    return chosen


def render_videos(chosen, out_dir: Path, warnings: list[str]) -> dict[str, tuple[Path, str]]:
    """A GIF of the first VIDEO_STEPS steps of one episode of each chosen checkpoint, into
    `out_dir/figures/<job>-<env>.gif`; {figure stem: (gif, caption)}. Imports gymnasium (the
    rendering code is loaded only here), and checks every environment can render first."""
    from escli import video
    from escli.errors import CheckpointError
    from escli.evaluation import evaluate

    for run, _ in chosen.values():  # a machine that cannot render: exit 2 before any episode
        job = rundir.job_file(run.run_dir)
        video.check_rendering(from_toml(job.read_text(encoding="utf-8"), job).env)
    videos = {}
    for (name, env_id), (run, best) in chosen.items():
        stem = curve_stem(name, env_id)
        path = out_dir / "figures" / f"{stem}.gif"
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            result = evaluate(best, 1, seed=EPISODE_SEED, recorder=video.Recorder(
                video.VideoOptions(path, max_steps=VIDEO_STEPS)))
        except CheckpointError as e:
            warnings.append(f"{best}: no video ({e})")
            continue
        length = result.lengths[0]
        videos[stem] = (path, f"seed {run.seed}, checkpoints/{best.name} (iteration "
                              f"{result.iteration}): steps 1-{min(length, VIDEO_STEPS)} of an "
                              f"episode of {plural(length, 'step')} and return "
                              f"{result.returns[0]:.1f}")
    return videos
