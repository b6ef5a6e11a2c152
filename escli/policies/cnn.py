"""The Atari policy: the convolutional networks of Mnih et al., with virtual batch norm.

Pure numpy, float32. A convolution is one im2col copy and one matrix product. Its input is
channels-first (N, C, H, W), as the frames come, so each k-float row of a patch is contiguous
in memory and im2col copies whole rows (see `im2col`); its output is channels-last
(N, OH, OW, out), as the product gives it, turned channels-first (a small copy) only where another
convolution reads it. The dense layer reads the last convolution's output channels-last.

Virtual batch normalisation (Salimans et al. 2016; section 2.2 of the ES paper): a reference
batch of observations is fixed at the start of training. Before each episode the statistics of
every normalised layer are computed on that batch under the current (perturbed) θ and then
held fixed for the episode. This makes a random network sensitive to small input changes, so
perturbed policies take varied actions instead of one action for every frame. The batch is
fixed, so the first convolution's patches of it are built once per policy and kept (128 Pong
frames: 52 MB); each episode multiplies them by its θ, the same product as the plain loop, so
the statistics are the same bytes, at half a `begin_episode`'s cost.

Layout of θ, per conv or hidden dense layer: weights (fan_in, out) then, with VBN, γ (out) and
β (out), or without VBN a bias (out); then the output layer's weights and bias. A conv weight
row is ordered (in_channel, kernel_row, kernel_col).
"""

from __future__ import annotations

import numpy as np

from escli.policies.heads import ActionHead
from escli.policies.init import normc

# (conv layers as (channels, kernel, stride), dense units)
ARCHITECTURES = {
    "a3c": ([(16, 8, 4), (32, 4, 2)], 256),  # Mnih et al. 2016, A3C feed-forward
    "dqn": ([(32, 8, 4), (64, 4, 2), (64, 3, 1)], 512),  # Mnih et al. 2015, Nature DQN
}
VBN_EPS = 1e-5
_VBN_CHUNK = 32  # reference-batch rows per forward pass, to bound im2col memory


def im2col(x_nchw: np.ndarray, k: int, s: int) -> np.ndarray:
    """Patches (N·OH·OW, C·k·k) of a channels-first float32 batch, each row ordered (c, i, j).

    A patch is C·k rows of k floats, each contiguous in `x`. Copying float by float costs numpy
    one inner loop per k-float row (that, not the bytes, was most of a Pong step's im2col), so
    `x` is viewed as items of k floats (a void dtype, copied as raw bytes: the values are
    exactly `x`'s) at overlapping window offsets, and the copy moves whole rows.
    """
    x = np.ascontiguousarray(x_nchw, dtype=np.float32)
    n, c, h, w = x.shape
    oh, ow, f = conv_out(h, k, s), conv_out(w, k, s), x.itemsize
    rows = np.ndarray((n, oh, ow, c, k), np.dtype(f"V{k * f}"), buffer=x,
                      strides=(c * h * w * f, s * w * f, s * f, h * w * f, w * f))
    cols = np.empty((n * oh * ow, c * k * k), np.float32)
    cols.view(rows.dtype).reshape(rows.shape)[...] = rows
    return cols


def conv_out(size: int, k: int, s: int) -> int:
    return (size - k) // s + 1


class _Layer:
    """One affine layer over θ: a conv (k > 0) or dense (k == 0), optionally VBN-normalised."""

    def __init__(self, fan_in: int, out: int, k: int, s: int, vbn: bool, last: bool = False,
                 chw_out: bool = False):
        self.fan_in, self.out, self.k, self.s, self.vbn, self.last = fan_in, out, k, s, vbn, last
        self.chw_out = chw_out  # another convolution reads the output: hand it channels-first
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

    def affine(self, x: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
        """Pre-activation: (N, C, H, W) → (N, OH, OW, out) for a conv, (N, …) → (N, out) dense;
        `cols`: a conv's `im2col(x)` where the caller already has it."""
        if self.k:
            n = x.shape[0]
            oh, ow = conv_out(x.shape[2], self.k, self.s), conv_out(x.shape[3], self.k, self.s)
            cols = im2col(x, self.k, self.s) if cols is None else cols
            return (cols @ self.w).reshape(n, oh, ow, self.out)
        return x.reshape(x.shape[0], -1) @ self.w

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.output(self.affine(x))

    def output(self, z: np.ndarray) -> np.ndarray:
        """The activation, laid out as the next layer reads it."""
        a = self.activate(z)
        return np.ascontiguousarray(a.transpose(0, 3, 1, 2)) if self.chw_out else a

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
        for i, (channels, k, s) in enumerate(convs):
            self.layers.append(_Layer(c * k * k, channels, k, s, vbn, chw_out=i + 1 < len(convs)))
            c, h, w = channels, conv_out(h, k, s), conv_out(w, k, s)
        self.layers.append(_Layer(c * h * w, dense, 0, 0, vbn))
        self.layers.append(_Layer(dense, head.out_dim, 0, 0, False, last=True))
        self.num_params = sum(layer.size for layer in self.layers)
        self.obs_dim = int(np.prod(obs_shape))
        self.head, self.vbn = head, vbn
        if vbn and (reference_batch is None or reference_batch.shape[1:] != tuple(obs_shape)):
            raise ValueError("virtual batch norm needs a reference batch of observations")
        self.reference_batch = reference_batch
        self._ref_cols: list[np.ndarray] | None = None  # the first conv's im2col of it, per chunk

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
        assert self.reference_batch is not None  # make_policy requires one with vbn
        x, starts = self.reference_batch, range(0, len(self.reference_batch), _VBN_CHUNK)
        first = self.layers[0]
        if self._ref_cols is None:  # the batch is fixed for the run: its patches are too
            self._ref_cols = [im2col(x[i : i + _VBN_CHUNK], first.k, first.s) for i in starts]
        cols: list[np.ndarray | None] = list(self._ref_cols)
        for layer in self.layers[:-1]:
            z = np.concatenate([layer.affine(x[i : i + _VBN_CHUNK], c)
                                for i, c in zip(starts, cols, strict=True)])
            layer.fit_stats(z)
            x, cols = layer.output(z), [None] * len(starts)  # later layers: patches of x

    def logits(self, x_nchw: np.ndarray) -> np.ndarray:
        """(N, n_out) outputs for a batch of stacked frames (N, C, H, W)."""
        for layer in self.layers:
            x_nchw = layer(x_nchw)
        return x_nchw

    def act(self, obs) -> int:
        return self.head(self.logits(np.asarray(obs, np.float32)[None])[0])
