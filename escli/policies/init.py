"""Weight initialisation shared by the MLP and the CNN."""

from __future__ import annotations

import numpy as np


def normc(rng: np.random.Generator, shape: tuple[int, int], std: float) -> np.ndarray:
    """Gaussian weights (in, out), each output unit's column rescaled to norm `std`."""
    w = rng.standard_normal(shape)
    w *= std / np.sqrt(np.square(w).sum(axis=0, keepdims=True))
    return w.astype(np.float32)
