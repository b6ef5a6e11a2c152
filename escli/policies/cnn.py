"""The Atari policy: the convolutional networks of Mnih et al., with virtual batch norm.

Pure numpy, float32. Activations are kept channels-last (N, H, W, C), so a convolution is one
im2col copy (a strided window view, reshaped) and one matrix product, with no transposes.

Virtual batch normalisation (Salimans et al. 2016; section 2.2 of the ES paper): a reference
batch of observations is fixed at the start of training. Before each episode the statistics of
every normalised layer are computed on that batch under the current (perturbed) θ and then
held fixed for the episode. This makes a random network sensitive to small input changes, so
perturbed policies take varied actions instead of one action for every frame.

Layout of θ, per conv or hidden dense layer: weights (fan_in, out) then, with VBN, γ (out) and
β (out), or without VBN a bias (out); then the output layer's weights and bias. A conv weight
row is ordered (in_channel, kernel_row, kernel_col).
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from escli.policies.heads import ActionHead
from escli.policies.init import normc

# (conv layers as (channels, kernel, stride), dense units)
ARCHITECTURES = {
    "a3c": ([(16, 8, 4), (32, 4, 2)], 256),  # Mnih et al. 2016, A3C feed-forward
    "dqn": ([(32, 8, 4), (64, 4, 2), (64, 3, 1)], 512),  # Mnih et al. 2015, Nature DQN
}
VBN_EPS = 1e-5
_VBN_CHUNK = 32  # reference-batch rows per forward pass, to bound im2col memory


def im2col(x_nhwc: np.ndarray, k: int, s: int) -> np.ndarray:
    """Patches (N·OH·OW, C·k·k) of a channels-last batch, each row ordered (c, i, j)."""
    n, _, _, c = x_nhwc.shape
    win = sliding_window_view(x_nhwc, (k, k), axis=(1, 2))[:, ::s, ::s]  # (N, OH, OW, C, k, k)
    return win.reshape(-1, c * k * k)


def conv_out(size: int, k: int, s: int) -> int:
    return (size - k) // s + 1


class _Layer:
    """One affine layer over θ: a conv (k > 0) or dense (k == 0), optionally VBN-normalised."""

    def __init__(self, fan_in: int, out: int, k: int, s: int, vbn: bool, last: bool = False):
        self.fan_in, self.out, self.k, self.s, self.vbn, self.last = fan_in, out, k, s, vbn, last
        self.size = fan_in * out + (2 * out if vbn else out)
        self.mean = np.zeros(out, np.float32)
        self.inv_std = np.ones(out, np.float32)

    def bind(self, theta_d: np.ndarray, pos: int) -> int:
        self.w = theta_d[pos : pos + self.fan_in * self.out].reshape(self.fan_in, self.out)
        pos += self.fan_in * self.out
        if self.vbn:
            self.gamma = theta_d[pos : pos + self.out]
            self.beta = theta_d[pos + self.out : pos + 2 * self.out]
            return pos + 2 * self.out
        self.b = theta_d[pos : pos + self.out]
        return pos + self.out

    def affine(self, x: np.ndarray) -> np.ndarray:
        """Pre-activation: (N, H, W, C) → (N, OH, OW, out) for a conv, (N, F) → (N, out) dense."""
        if self.k:
            n = x.shape[0]
            oh, ow = conv_out(x.shape[1], self.k, self.s), conv_out(x.shape[2], self.k, self.s)
            return (im2col(x, self.k, self.s) @ self.w).reshape(n, oh, ow, self.out)
        return x.reshape(x.shape[0], -1) @ self.w

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.activate(self.affine(x))

    def activate(self, z: np.ndarray) -> np.ndarray:
        """Normalise (VBN) or add the bias, then ReLU; the output layer only adds its bias."""
        if self.last:
            return z + self.b
        if self.vbn:  # fused: (z − μ)·γ/σ + β
            z = (z - self.mean) * (self.inv_std * self.gamma) + self.beta
            return np.maximum(z, 0.0, out=z)
        return np.maximum(z + self.b, 0.0)

    def fit_stats(self, z: np.ndarray) -> None:
        """Statistics per output channel over every axis but the last."""
        axes = tuple(range(z.ndim - 1))
        mean = z.mean(axis=axes, dtype=np.float64)
        var = np.square(z - mean.astype(np.float32)).mean(axis=axes, dtype=np.float64)
        self.mean = mean.astype(np.float32)
        self.inv_std = (1.0 / np.sqrt(var + VBN_EPS)).astype(np.float32)


class CNNPolicy:
    """`obs` (4, 84, 84) in [0, 1] → argmax over one output per action (`d` = num_params)."""

    uses_obs_stats = False  # pixels are in [0, 1]; VBN normalises inside the network

    def __init__(self, obs_shape: tuple[int, ...], head: ActionHead, network: str, vbn: bool,
                 reference_batch: np.ndarray | None = None):
        convs, dense = ARCHITECTURES[network]
        c, h, w = obs_shape
        self.layers: list[_Layer] = []
        for channels, k, s in convs:
            self.layers.append(_Layer(c * k * k, channels, k, s, vbn))
            c, h, w = channels, conv_out(h, k, s), conv_out(w, k, s)
        self.layers.append(_Layer(c * h * w, dense, 0, 0, vbn))
        self.layers.append(_Layer(dense, head.out_dim, 0, 0, False, last=True))
        self.num_params = sum(layer.size for layer in self.layers)
        self.obs_dim = int(np.prod(obs_shape))
        self.head, self.vbn = head, vbn
        if vbn and (reference_batch is None or reference_batch.shape[1:] != tuple(obs_shape)):
            raise ValueError("virtual batch norm needs a reference batch of observations")
        self.reference_batch = reference_batch

    def init_theta(self, rng: np.random.Generator) -> np.ndarray:
        """Column-normalised Gaussian weights (norm 1.0; output layer 0.01), γ = 1, β = b = 0."""
        parts = []
        for layer in self.layers:
            std = 0.01 if layer.last else 1.0
            parts.append(normc(rng, (layer.fan_in, layer.out), std).ravel())
            if layer.vbn:
                parts.append(np.ones(layer.out, np.float32))
            parts.append(np.zeros(layer.out, np.float32))
        return np.concatenate(parts)

    def bind(self, theta_d: np.ndarray) -> None:
        assert theta_d.dtype == np.float32 and theta_d.shape == (self.num_params,)
        pos = 0
        for layer in self.layers:
            pos = layer.bind(theta_d, pos)

    def set_obs_norm(self, mean_o, std_o) -> None:
        """Pixels are already in [0, 1] and VBN normalises inside: running stats are unused."""

    def begin_episode(self) -> None:
        """Fix each normalised layer's statistics on the reference batch under the bound θ."""
        if not self.vbn:
            return
        x = np.ascontiguousarray(self.reference_batch.transpose(0, 2, 3, 1))
        for layer in self.layers[:-1]:
            z = np.concatenate([layer.affine(x[i : i + _VBN_CHUNK])
                                for i in range(0, len(x), _VBN_CHUNK)])
            layer.fit_stats(z)
            x = layer.activate(z)

    def logits(self, x_nhwc: np.ndarray) -> np.ndarray:
        for layer in self.layers:
            x_nhwc = layer(x_nhwc)
        return x_nhwc

    def act(self, obs) -> int:
        x = np.asarray(obs, np.float32).transpose(1, 2, 0)[None]
        return self.head(self.logits(x)[0])
