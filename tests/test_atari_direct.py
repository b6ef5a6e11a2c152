"""The direct Atari preprocessing gives the wrapper stack's observations bit for bit.

`make_atari`'s stack (AtariPreprocessing + FireReset + FrameStackObservation) and `AtariDirect`
run side by side from the same seeded resets (random no-ops, FIRE presses) and the same
actions; the stacked frames, rewards, `terminated` and `truncated` must be equal at every step.
"""

import numpy as np
import pytest

from escli.envs import make_env, make_rollout_env, stepping
from escli.envs.atari import AtariDirect
from escli.spec import EnvSpec


def _same(spec: EnvSpec, seeds, steps: int):
    reference = make_env(spec)
    direct, _ = make_rollout_env(spec)
    assert isinstance(direct, AtariDirect)
    rng = np.random.default_rng(0)
    n = reference.action_space.n
    rewards, compared = 0.0, 0
    for seed in seeds:
        o1, _ = reference.reset(seed=seed)
        o2, _ = direct.reset(seed=seed)
        assert o1.dtype == o2.dtype and np.array_equal(o1, o2), seed
        for t in range(steps):
            a = int(rng.integers(n))
            o1, r1, term1, trunc1, _ = reference.step(a)
            o2, r2, term2, trunc2, _ = direct.step(a)
            assert np.array_equal(o1, o2), (seed, t)
            assert r1 == r2 and (term1, trunc1) == (term2, trunc2), (seed, t)
            rewards, compared = rewards + abs(r1), compared + 1
            if term1 or trunc1:
                break
    reference.close()
    direct.close()
    return rewards, compared


@pytest.mark.parametrize("game, steps, scored", [("ALE/Pong-v5", 900, 18.0),
                                                  ("ALE/Breakout-v5", 426, 1.0),
                                                  ("ALE/Freeway-v5", 900, 0.0)])
def test_the_same_frames_rewards_and_ends(game, steps, scored):
    """Pong and Breakout press FIRE at reset, Freeway has no FIRE. Every step is compared:
    3 × 300 random steps, fewer in Breakout, whose games end (and both paths end them at the
    same step); in Pong and Breakout non-zero rewards are among those compared (random play:
    18 points in Pong, 1 in Breakout)."""
    rewards, compared = _same(EnvSpec(id=game), seeds=range(3), steps=300)
    assert (compared, rewards) == (steps, scored)


@pytest.mark.parametrize("frame_skip, noop_max", [(1, 30), (2, 0), (3, 5)])
def test_other_frame_skips_and_no_op_counts(frame_skip, noop_max):
    _same(EnvSpec(id="ALE/Pong-v5", frame_skip=frame_skip, noop_max=noop_max), range(2), 200)


@pytest.mark.slow
def test_a_whole_pong_game_to_its_end():
    """Random play loses 21-0: every point's reward and the final `terminated` agree."""
    rewards, compared = _same(EnvSpec(id="ALE/Pong-v5"), seeds=[7], steps=10_000)
    assert rewards >= 21 and compared < 10_000  # the game ended, by its own rules


def test_the_wrapper_stack_where_not_conformance_tested():
    spec = EnvSpec(id="ALE/Pong-v5")
    assert stepping(make_env(spec), spec) == "direct ALE"
    for other in (EnvSpec(id="ALE/Pong-v5", direct=False),
                  EnvSpec(id="ALE/Pong-v5", kwargs={"obs_type": "grayscale"})):
        env, _ = make_rollout_env(other)
        assert not isinstance(env, AtariDirect) and stepping(make_env(other), other) == "gymnasium"
        env.close()
