"""Action heads: the network's output vector → an environment action."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from escli.errors import SpecError
from escli.spec import PolicySpec


@dataclass(frozen=True)
class ActionHead:
    """Maps the network's output vector to an environment action.

    kind: "continuous" (one output per dimension, clipped to bounds), "bins" (`bins` outputs
    per dimension; argmax picks one of `bins` evenly spaced values), "categorical" (one output
    per discrete action; argmax).
    """

    kind: str
    low_a: np.ndarray
    high_a: np.ndarray
    bins: int
    n_actions: int = 0

    @property
    def out_dim(self) -> int:
        if self.kind == "categorical":
            return self.n_actions
        return self.low_a.size * (self.bins if self.kind == "bins" else 1)

    def __call__(self, y: np.ndarray):
        if self.kind == "continuous":  # two ufuncs: half the cost of np.clip on tiny arrays
            return np.minimum(np.maximum(y, self.low_a, out=y), self.high_a, out=y)
        if self.kind == "bins":
            k_a = y.reshape(self.low_a.size, self.bins).argmax(axis=1)
            return self.low_a + k_a * ((self.high_a - self.low_a) / (self.bins - 1))
        return int(y.argmax())


def make_head(space: gym.Space, spec: PolicySpec) -> ActionHead:
    """The action head for `space`; a mismatch is a spec error naming `policy.action`."""
    if spec.action == "categorical":
        if not isinstance(space, gym.spaces.Discrete):
            raise SpecError(f"policy.action: 'categorical' needs a Discrete action space, not {space}")
        empty = np.zeros(0, np.float32)
        return ActionHead("categorical", empty, empty, 0, int(space.n))
    if not isinstance(space, gym.spaces.Box):
        hint = ("; use 'categorical'" if isinstance(space, gym.spaces.Discrete) else
                "; es supports Box (continuous, bins) and Discrete (categorical) actions: wrap "
                "the environment to expose one of them")
        raise SpecError(f"policy.action: '{spec.action}' needs a Box action space, not "
                        f"{space}{hint}")
    low_a, high_a = space.low.astype(np.float32).ravel(), space.high.astype(np.float32).ravel()
    if spec.action == "bins" and not (np.isfinite(low_a).all() and np.isfinite(high_a).all()):
        raise SpecError("policy.action: 'bins' needs finite action bounds")
    return ActionHead(spec.action, low_a, high_a, spec.bins)
