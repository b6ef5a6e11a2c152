"""Atari: real ALE games, the CNN against a slow reference, VBN's effect, a tiny Pong run."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import ES, TINY_PONG

from escli.envs import ATARI_MAX_FRAMES, collect_reference_batch, make_env, make_rollout_env
from escli.policies import make_head
from escli.policies.cnn import CNNPolicy, _Layer, im2col
from escli.spec import EnvSpec, PolicySpec

REPO = Path(__file__).resolve().parents[1]


def test_preprocessing_shape_range_and_frame_count():
    env = make_env(EnvSpec(id="ALE/Pong-v5", noop_max=0))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.float32
    assert obs.min() >= 0.0 and obs.max() <= 1.0 and obs.max() > obs.min()
    ale = env.unwrapped.ale
    start = ale.getEpisodeFrameNumber()  # FIRE and one more action at reset: 2 agent steps
    assert start == 2 * 4
    for _ in range(10):
        env.step(0)
    assert ale.getEpisodeFrameNumber() - start == 10 * 4  # frame skip 4
    assert env.unwrapped._frameskip == 1  # the skip is the preprocessing's, with max-pooling
    assert env.unwrapped.ale.getFloat("repeat_action_probability") == 0.0


def test_noop_starts_vary_the_initial_state():
    def starts(noop_max):
        env = make_env(EnvSpec(id="ALE/Breakout-v5", noop_max=noop_max))
        states = set()
        for seed in range(8):
            env.reset(seed=seed)
            states.add(env.unwrapped.ale.getRAM().tobytes())
        return len(states)

    assert starts(0) == 1  # no sticky actions: without no-ops every start is the same
    assert starts(30) >= 4


def _slow_conv(x_hwc, w_fo, k, s):
    """Direct nested-loop convolution; w rows ordered (c, i, j)."""
    h, w, c = x_hwc.shape
    oh, ow = (h - k) // s + 1, (w - k) // s + 1
    out = np.zeros((oh, ow, w_fo.shape[1]))
    for y in range(oh):
        for x in range(ow):
            for o in range(w_fo.shape[1]):
                acc = 0.0
                for ci in range(c):
                    for i in range(k):
                        for j in range(k):
                            acc += x_hwc[y * s + i, x * s + j, ci] * w_fo[ci * k * k + i * k + j, o]
                out[y, x, o] = acc
    return out


def test_convolution_matches_nested_loops():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, 11, 11, 3)).astype(np.float32)
    layer = _Layer(3 * 4 * 4, 5, k=4, s=2, vbn=False)
    theta = rng.normal(size=layer.size).astype(np.float32)
    layer.bind(theta, 0)
    fast = layer.affine(np.ascontiguousarray(x.transpose(0, 3, 1, 2)))  # reads (N, C, H, W)
    for n in range(2):
        np.testing.assert_allclose(fast[n], _slow_conv(x[n], layer.w, 4, 2), rtol=1e-5, atol=1e-5)


def test_im2col_rows_are_the_patches_in_c_i_j_order():
    x = np.random.default_rng(0).normal(size=(3, 2, 9, 10)).astype(np.float32)
    cols = im2col(x[1:], 3, 2)  # a view that starts inside the array
    oh, ow = 4, 4
    assert cols.shape == (2 * oh * ow, 2 * 3 * 3) and cols.flags.c_contiguous
    for n in range(2):
        for y in range(oh):
            for w in range(ow):
                patch = x[1 + n, :, 2 * y : 2 * y + 3, 2 * w : 2 * w + 3]
                assert np.array_equal(cols[(n * oh + y) * ow + w], patch.reshape(-1))


def _slow_policy_logits(policy, obs_chw):
    """The whole network by loops and plain numpy, from the same θ views."""
    x = obs_chw.transpose(1, 2, 0).astype(np.float64)
    for layer in policy.layers:
        z = _slow_conv(x, layer.w, layer.k, layer.s) if layer.k else x.reshape(-1) @ layer.w
        if layer.last:
            return z + layer.b
        z = (z - layer.mean) * layer.inv_std * layer.gamma + layer.beta if layer.vbn else z + layer.b
        x = np.maximum(z, 0.0)


@pytest.mark.parametrize(("network", "vbn"), [("a3c", False), ("a3c", True), ("dqn", True)])
def test_cnn_policy_matches_a_slow_reference(network, vbn):
    import gymnasium as gym

    rng = np.random.default_rng(1)
    shape = (4, 36, 36)
    ref = rng.random((8, *shape)).astype(np.float32)
    head = make_head(gym.spaces.Discrete(6), PolicySpec(action="categorical"))
    policy = CNNPolicy(shape, head, network, vbn, ref if vbn else None)
    theta = policy.init_theta(rng)
    theta += 0.1 * rng.normal(size=theta.size).astype(np.float32)  # γ, β, biases not trivial
    policy.bind(theta)
    policy.begin_episode()
    obs = rng.random(shape).astype(np.float32)
    fast = policy.logits(obs[None])[0]
    np.testing.assert_allclose(fast, _slow_policy_logits(policy, obs), rtol=1e-4, atol=1e-5)
    if vbn:  # statistics come from the reference batch: its first layer is standardised
        z = policy.layers[0].affine(ref)
        normed = (z - policy.layers[0].mean) * policy.layers[0].inv_std
        np.testing.assert_allclose(normed.mean(axis=(0, 1, 2)), 0.0, atol=1e-4)
        np.testing.assert_allclose(normed.std(axis=(0, 1, 2)), 1.0, atol=1e-3)


def test_vbn_statistics_from_cached_reference_patches_are_the_uncached_bytes():
    """begin_episode keeps the first conv's im2col of the (fixed) reference batch across
    episodes; each θ's statistics must be exactly those of the plain per-chunk loop."""
    import gymnasium as gym

    from escli.policies import cnn

    rng = np.random.default_rng(2)
    shape = (4, 36, 36)
    ref = rng.random((40, *shape)).astype(np.float32)  # more than one VBN chunk
    head = make_head(gym.spaces.Discrete(6), PolicySpec(action="categorical"))
    policy = CNNPolicy(shape, head, "a3c", True, ref)
    theta0 = policy.init_theta(rng)
    for _ in range(3):  # the cache is built in the first, reused after
        theta = theta0 + 0.1 * rng.normal(size=policy.num_params).astype(np.float32)
        policy.bind(theta)
        policy.begin_episode()
        x = ref
        for layer in policy.layers[:-1]:
            z = np.concatenate([layer.affine(x[i : i + cnn._VBN_CHUNK])
                                for i in range(0, len(x), cnn._VBN_CHUNK)])
            mean, inv_std = layer.mean.copy(), layer.inv_std.copy()
            layer.fit_stats(z)
            assert np.array_equal(mean, layer.mean) and np.array_equal(inv_std, layer.inv_std)
            x = layer.output(z)


def test_vbn_makes_a_random_network_take_more_distinct_actions():
    """The paper's reason for VBN. Observed on Pong, 200 steps, a3c: 5-6 distinct actions with
    VBN, 1 without; the assertion leaves a margin."""
    env = make_env(EnvSpec(id="ALE/Pong-v5"))
    ref, _ = collect_reference_batch(env, 32, 0.2, np.random.default_rng(0))
    counts = {}
    for vbn in (True, False):
        distinct = []
        for seed in range(3):
            policy = CNNPolicy(env.observation_space.shape,
                               make_head(env.action_space, PolicySpec(action="categorical")),
                               "a3c", vbn, ref)
            policy.bind(policy.init_theta(np.random.default_rng(seed)))
            policy.begin_episode()
            obs, _ = env.reset(seed=seed)
            actions = set()
            for _ in range(200):
                a = policy.act(obs)
                actions.add(a)
                obs, *_ = env.step(a)
            distinct.append(len(actions))
        counts[vbn] = np.mean(distinct)
    assert counts[True] >= 3 and counts[True] >= counts[False] + 2, counts


@pytest.mark.slow
def test_a_few_pong_iterations_then_evaluate(tmp_path):
    r = subprocess.run([*ES, "train", REPO / "jobs" / "pong.toml", "--out", tmp_path, "--quiet",
                        *TINY_PONG], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    run = tmp_path / "pong" / "seed-0"
    rows = (run / "progress.csv").read_text().splitlines()
    header, last = rows[0].split(","), dict(zip(rows[0].split(","), rows[-1].split(","), strict=True))
    assert "frames" in header and int(last["frames"]) == 4 * int(last["timesteps"])
    r = subprocess.run([*ES, "evaluate", "--checkpoint", run, "--episodes", "1", "--json"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["episodes"] == 1
    # the same θ and reset seed, replayed through gymnasium's own wrapper stack (not the
    # direct ALE path es evaluate takes), scores the same points over the same steps
    from escli.evaluation import find_checkpoint
    from escli.policies import make_policy
    from escli.rollouts import rollout
    from escli.spec import from_toml

    ckpt = find_checkpoint(run)
    env_spec = from_toml(ckpt.spec_toml, "checkpoint").env.model_copy(update={"direct": False})
    env, limit = make_rollout_env(env_spec)
    policy = make_policy(from_toml(ckpt.spec_toml, "checkpoint").policy, env.observation_space,
                         env.action_space, ckpt.reference_batch)
    policy.bind(np.array(ckpt.state.theta_d, np.float32))
    seed = int(np.random.default_rng(0).integers(0, 2**31 - 1, 1)[0])  # es evaluate --seed 0
    episode = rollout(env, policy, seed=seed, max_steps=limit)
    assert (episode.ret, episode.length) == (out["return_mean"], out["lengths"][0])
    # the game ended by its own rules (before the 108,000-frame limit), with a whole score
    assert out["lengths"][0] < ATARI_MAX_FRAMES // 4 and out["return_mean"] == int(out["return_mean"])
    assert out["frames"] == [4 * n for n in out["lengths"]]
    assert set(out) >= {"return_min", "return_max", "return_std"}
    assert json.loads((run / "evaluation.json").read_text())["returns"] == out["returns"]
