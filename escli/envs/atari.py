"""Atari: the 2017 wrapper stack (`make_atari`, `FireReset`) and `AtariDirect`, the same
preprocessing driven on the ALE directly, with the same observations bit for bit.

`make_atari` builds ALE → AtariPreprocessing → FireReset → FrameStackObservation(4). Per
emulator frame that stack runs `AtariEnv.step` in Python, which copies the full colour screen
(100 KB) and builds an info dict that the preprocessing throws away; per agent step it deep-copies
the stacked frames. `AtariDirect` drives the same `ALEInterface` itself: `act` per frame, the
grey screen read only for the two frames that are max-pooled, the same `cv2.resize`
(INTER_AREA) and scaling, a frame stack in one preallocated array. Resets go through the raw
`AtariEnv.reset` (its seeding of the emulator and of the no-op draw is gymnasium's own).

`AtariDirect` is used only where conformance-tested (tests/test_atari_direct.py compares it with
the wrapper stack frame by frame, no-op and FIRE resets included): the ale-py and gymnasium
versions in `TESTED`, `env.kwargs` limited to `KWARGS`; `env.direct = false` turns it off.
It reads only public attributes of the raw `AtariEnv`: `ale`, `np_random`, `continuous`, its
`reset` and `seed_game`. Its seeded resets after the first restore a state instead of reloading
the ROM (`SeededReset`), the same ALE state byte for byte.
"""

from __future__ import annotations

import importlib.metadata

import gymnasium as gym
import numpy as np

from escli.errors import SpecError
from escli.spec import EnvSpec

ATARI_MAX_FRAMES = 108_000  # 30 minutes of play at 60 Hz, the evaluation protocol's limit
TESTED = {"gymnasium": ("1.4.0",), "ale-py": ("0.12.1",)}
# env.kwargs AtariDirect reproduces; `frameskip` is not among them, so the raw environment is
# always make_atari's frameskip = 1 and AtariDirect need not read AtariEnv's private _frameskip
KWARGS = frozenset({"repeat_action_probability", "max_num_frames_per_episode", "mode",
                    "difficulty", "full_action_space"})
SCREEN = 84  # make_atari's screen_size
STACK = 4  # make_atari's FrameStackObservation size


def register_atari() -> None:
    """Register the ALE's environments with gymnasium (a `SpecError` without ale-py)."""
    try:
        import ale_py
    except ImportError:
        raise SpecError("env.id: Atari ids need ale-py (pip install ale-py)") from None
    gym.register_envs(ale_py)


class FireReset(gym.Wrapper):
    """Press FIRE (then RIGHT/UP, action 2) after reset, for games that wait for it."""

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        for action in (1, 2):
            obs, _, terminated, truncated, info = self.env.step(action)
            if terminated or truncated:
                obs, info = self.env.reset(**kwargs)
        return obs, info


def make_atari(spec: EnvSpec) -> gym.Env:
    """The 2017 setup, not the v5 defaults: no sticky actions, frame skip done by the
    Mnih et al. preprocessing (max over the last two frames, grayscale, 84×84, [0, 1]),
    up to `noop_max` no-ops and FIRE at reset, 4 stacked frames, no reward clipping."""
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    kwargs = {"frameskip": 1, "repeat_action_probability": 0.0, "full_action_space": False,
              "max_num_frames_per_episode": ATARI_MAX_FRAMES, **spec.kwargs}
    env = gym.make(spec.id, **kwargs)
    env = AtariPreprocessing(env, noop_max=spec.noop_max, frame_skip=spec.frame_skip,
                             screen_size=84, terminal_on_life_loss=False, grayscale_obs=True,
                             scale_obs=True)
    meanings = env.unwrapped.get_action_meanings()  # type: ignore[attr-defined]  # AtariEnv
    if "FIRE" in meanings:
        assert meanings[1] == "FIRE" and len(meanings) >= 3, meanings  # ALE's minimal sets
        env = FireReset(env)
    return FrameStackObservation(env, 4)


class AtariDirect:
    """`reset`/`step` of `make_atari(spec)`'s stack (`stack`, whose pieces it reads). `step`
    reuses one stacked-frames buffer: the caller must not keep it across steps."""

    def __init__(self, stack, frame_skip: int, noop_max: int, fire: bool,
                 full_action_space: bool = False):
        import cv2  # here, not at the top: opencv is loaded for the direct path alone

        self._resize, self._area = cv2.resize, cv2.INTER_AREA
        self.stack_env, self.raw = stack, stack.unwrapped
        self.ale = self.raw.ale
        # the ALE's own list, from which AtariEnv builds its private _action_set
        self.action_set = (self.ale.getLegalActionSet() if full_action_space
                           else self.ale.getMinimalActionSet())
        self.frame_skip, self.noop_max, self.fire = frame_skip, noop_max, fire
        self.observation_space, self.action_space = stack.observation_space, stack.action_space
        self.spec, self.unwrapped = stack.spec, self.raw
        height, width = self.ale.getScreenDims()
        self._screens = np.zeros((2, height, width), np.uint8)  # AtariPreprocessing.obs_buffer
        self.frames = np.zeros((STACK, SCREEN, SCREEN), np.float32)
        self._info: dict = {}
        self._reseed: SeededReset | None = None  # made by the first seeded reset
        self._restored = False  # the last reset restored a state (its screen is not drawn)

    # AtariEnv.step with frameskip 1, without the screen copy and the info dict
    def _frame(self, action: int) -> tuple[float, bool, bool]:
        reward = 0.0
        reward += self.ale.act(self.action_set[action], 1.0)
        return reward, self.ale.game_over(with_truncation=False), self.ale.game_truncated()

    def _pooled(self) -> np.ndarray:  # AtariPreprocessing._get_obs
        if self.frame_skip > 1:
            np.maximum(self._screens[0], self._screens[1], out=self._screens[0])
        obs = self._resize(self._screens[0], (SCREEN, SCREEN), interpolation=self._area)
        return np.asarray(obs, dtype=np.float32) / 255.0

    def _raw_reset(self, seed) -> None:
        """`self.raw.reset(seed=seed)`, the ROM's reload replaced by a restored state where
        `SeededReset` can (every seeded reset after the first)."""
        self._restored = False
        if seed is None:
            self.raw.reset(seed=seed)
        elif self._reseed is None:
            _, info = self.raw.reset(seed=seed)
            seeds = info.get("seeds")  # AtariEnv.seed_game's (np_seed, ale_seed)
            self._reseed = (SeededReset.capture(self.ale, int(seeds[1])) if seeds is not None
                            else SeededReset.off())
        elif self._reseed.usable:
            self._reseed.reset(self.raw, seed)
            self._restored = True
        else:
            self.raw.reset(seed=seed)

    def _preprocessed_reset(self, seed):  # AtariPreprocessing.reset: no-ops, first screen
        self._raw_reset(seed)
        noops = self.raw.np_random.integers(1, self.noop_max + 1) if self.noop_max > 0 else 0
        for _ in range(noops):
            _, terminated, truncated = self._frame(0)
            self._restored = False  # a frame was drawn since
            if terminated or truncated:
                self._raw_reset(seed)
        if self._restored and self._reseed is not None:  # no frame drawn since: the reset's
            self._screens[0][...] = self._reseed.screen  # screen, which a restore leaves out
        else:
            self.ale.getScreenGrayscale(self._screens[0])
        self._screens[1].fill(0)
        return self._pooled()

    def _preprocessed_step(self, action: int):  # AtariPreprocessing.step
        total, terminated, truncated = 0.0, False, False
        for t in range(self.frame_skip):
            reward, terminated, truncated = self._frame(action)
            total += reward
            if terminated or truncated:
                break
            if t == self.frame_skip - 2:
                self.ale.getScreenGrayscale(self._screens[1])
            elif t == self.frame_skip - 1:
                self.ale.getScreenGrayscale(self._screens[0])
        return self._pooled(), total, terminated, truncated

    def reset(self, *, seed=None, options=None):
        obs = self._preprocessed_reset(seed)
        if self.fire:  # FireReset
            for action in (1, 2):
                obs, _, terminated, truncated = self._preprocessed_step(action)
                if terminated or truncated:
                    obs = self._preprocessed_reset(seed)
        self.frames[:] = obs  # FrameStackObservation pads with the reset observation
        return self.frames.copy(), {}

    def step(self, action):
        obs, reward, terminated, truncated = self._preprocessed_step(int(action))
        self.frames[:-1] = self.frames[1:]
        self.frames[-1] = obs
        return self.frames, reward, terminated, truncated, self._info

    def close(self) -> None:
        self.stack_env.close()


class SeededReset:
    """`AtariEnv.reset(seed=s)` without reloading the ROM, the same ALE state byte for byte.

    A seeded reset seeds gymnasium's generator, sets the ALE's `random_seed` and reloads the
    ROM, which seeds the ALE's own std::mt19937 with it, then calls `reset_game`. The reload is
    most of a reset's cost (about 100 ms against 3 ms, benchmarks/atari_step_costs.py). The
    state it leaves (`cloneState(include_rng=True)`) is the same for every seed but for that
    generator's state, serialised as text (its 624 words, then its position, 624 when freshly
    seeded) after a 4-byte length, inside length-prefixed fields that enclose it. So the first
    reset is a real one and keeps its state as a template; later resets do gymnasium's seeding
    and `seed_game` as `AtariEnv.reset` does, and restore the template with the new seed's
    generator written in and the enclosing lengths moved by the change in its length (a restore
    takes 0.05 ms). A restore does not redraw the screen: `screen` is the reset's own, for a
    first observation read before any frame is drawn. Where the template is not as expected
    (another ALE), every reset is a real one (`usable` False). tests/test_atari_direct.py
    compares the states, and whole episodes, with real resets.
    """

    def __init__(self, head: bytes, tail: bytes, lengths: dict[int, int], screen: np.ndarray):
        self.head, self.tail, self.screen = head, tail, screen
        self.lengths = lengths  # offset in head → the template's value of a length enclosing it
        self.text_len = 0
        self.usable = bool(head)

    @classmethod
    def off(cls) -> SeededReset:
        """One that is never used: every reset is a real one."""
        return cls(b"", b"", {}, np.zeros(0, np.uint8))

    @classmethod
    def capture(cls, ale, ale_seed: int) -> SeededReset:
        """The template of the state `ale` is in, just after a real reset with `ale_seed`."""
        import struct

        state = bytes(ale.cloneState(include_rng=True).serialize())
        text = mt19937_text(ale_seed)
        field = struct.pack("<I", len(text)) + text
        at = state.find(field)
        screen = ale.getScreenGrayscale().copy()
        if at < 0 or state.find(field, at + 1) >= 0:  # not there, or not once
            return cls.off()
        end = at + len(field)
        lengths = {p: v for p in range(at - 3)  # 4-byte lengths of spans that hold the field
                   if end <= p + 4 + (v := struct.unpack_from("<I", state, p)[0]) <= len(state)}
        reset = cls(state[:at], state[end:], lengths, screen)
        reset.text_len = len(text)
        return reset

    def state(self, ale_seed: int):
        import struct

        from ale_py import ALEState

        text = mt19937_text(ale_seed)
        head = bytearray(self.head)
        for p, v in self.lengths.items():
            struct.pack_into("<I", head, p, v + len(text) - self.text_len)
        return ALEState(bytes(head) + struct.pack("<I", len(text)) + text + self.tail)

    def reset(self, raw, seed: int) -> None:
        """What `raw.reset(seed=seed)` does to `raw` and its ALE, by a restore."""
        gym.Env.reset(raw, seed=seed)  # AtariEnv.reset's super().reset: np_random
        _, ale_seed = raw.seed_game(seed)  # np_random again, and the ALE's random_seed
        raw.ale.restoreState(self.state(int(ale_seed)))


def mt19937_text(seed: int) -> bytes:
    """std::mt19937(seed) as its `operator<<` writes it: 624 words, then the position."""
    x = [seed & 0xFFFFFFFF]
    for i in range(1, 624):
        x.append((1812433253 * (x[-1] ^ (x[-1] >> 30)) + i) & 0xFFFFFFFF)
    return (" ".join(map(str, x)) + " 624").encode()


def _versions_tested() -> bool:
    return all(importlib.metadata.version(p) in ok for p, ok in TESTED.items())


def direct_atari(stack, spec: EnvSpec) -> AtariDirect | None:
    """The direct path for `make_atari(spec)`'s `stack`, or None where not conformance-tested."""
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    if not set(spec.kwargs) <= KWARGS or not _versions_tested():
        return None
    chain, env = [], stack
    while hasattr(env, "env"):
        chain.append(type(env))
        env = env.env
    if chain[0] is not FrameStackObservation or AtariPreprocessing not in chain:
        return None
    if getattr(stack.unwrapped, "continuous", False):
        return None
    return AtariDirect(stack, spec.frame_skip, spec.noop_max, fire=FireReset in chain,
                       full_action_space=bool(spec.kwargs.get("full_action_space", False)))
