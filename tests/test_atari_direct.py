"""The direct Atari preprocessing gives the wrapper stack's observations bit for bit.

Its seeded resets after the first restore a state instead of reloading the ROM
(`atari.SeededReset`); every comparison below runs through several seeded resets, and one test
compares the ALE's whole state after each.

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


@pytest.mark.parametrize("game, frame_skip, noop_max", [
    ("ALE/Pong-v5", 1, 30), ("ALE/Pong-v5", 2, 0), ("ALE/Pong-v5", 3, 5),
    ("ALE/Freeway-v5", 4, 0)])  # no no-op and no FIRE: the first screen is the reset's own
def test_other_frame_skips_and_no_op_counts(game, frame_skip, noop_max):
    _same(EnvSpec(id=game, frame_skip=frame_skip, noop_max=noop_max), range(3), 200)


@pytest.mark.parametrize("game, kwargs", [("ALE/Pong-v5", {}), ("ALE/Breakout-v5", {}),
                                          ("ALE/Freeway-v5", {"mode": 1, "difficulty": 1}),
                                          ("ALE/Seaquest-v5", {"repeat_action_probability": 0.5})])
def test_a_restored_reset_leaves_the_state_a_real_one_does(game, kwargs):
    """After the first seeded reset, `AtariDirect` restores a state instead of reloading the
    ROM (`SeededReset`); the ALE's whole state, random generators included, and gymnasium's
    generator must be those of `AtariEnv.reset(seed=s)`, whatever the episode before left."""
    spec = EnvSpec(id=game, kwargs=kwargs)
    reference, (direct, _) = make_env(spec), make_rollout_env(spec)
    assert isinstance(direct, AtariDirect)
    rng = np.random.default_rng(1)
    direct.reset(seed=0)
    for seed in (1, 2, 2, 12345, 2**31 - 1):
        for _ in range(int(rng.integers(1, 200))):  # a dirty emulator, a used generator
            direct.step(int(rng.integers(direct.action_space.n)))
        reference.unwrapped.reset(seed=seed)
        direct._raw_reset(seed)
        assert direct._restored and direct._reseed is not None and direct._reseed.usable
        assert (direct.ale.cloneState(include_rng=True).serialize()
                == reference.unwrapped.ale.cloneState(include_rng=True).serialize()), seed
        assert (direct.raw.np_random.bit_generator.state
                == reference.unwrapped.np_random.bit_generator.state), seed
        assert np.array_equal(direct._reseed.screen, reference.unwrapped.ale.getScreenGrayscale())
    reference.close()
    direct.close()


def test_a_template_without_the_seeds_generator_falls_back_to_real_resets():
    from escli.envs.atari import SeededReset

    env, _ = make_rollout_env(EnvSpec(id="ALE/Pong-v5"))
    env.reset(seed=0)
    wrong = SeededReset.capture(env.ale, ale_seed=1)  # not the generator this state holds
    assert not wrong.usable
    env._reseed = wrong
    env._raw_reset(5)
    assert not env._restored
    env.close()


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
