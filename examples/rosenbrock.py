"""ES on a function that is not an environment: the 100-dimensional Rosenbrock function,
f(x) = Σᵢ 100 (xᵢ₊₁ − xᵢ²)² + (1 − xᵢ)², minimised (ES maximises, so it is told −f), from
x = 0 (f = 99) towards x = 1 (f = 0). About 5 seconds on one core.

    python examples/rosenbrock.py
"""

from __future__ import annotations

import numpy as np

import escli

D = 100
ITERATIONS = 15_000


def rosenbrock(x: np.ndarray) -> np.ndarray:
    """f over the last axis: (..., D) → (...)."""
    x = np.asarray(x, np.float64)
    return np.sum(100.0 * (x[..., 1:] - x[..., :-1] ** 2) ** 2 + (1.0 - x[..., :-1]) ** 2, axis=-1)


def solve(iterations: int = ITERATIONS, seed: int = 0) -> escli.ES:
    opt = escli.ES(np.zeros(D), seed=seed, population=50, sigma=0.02, learning_rate=0.01,
                   noise_table_size=1_000_000)
    for _ in range(iterations):
        candidates_n2d = opt.ask()  # θ ± σε for 50 pairs
        opt.tell(-rosenbrock(candidates_n2d))  # higher is better
    return opt


if __name__ == "__main__":
    opt = solve()
    x = opt.theta
    print(f"after {opt.iteration} iterations: f(θ) = {rosenbrock(x):.3f} (from 99 at θ = 0), "
          f"max |θ − 1| = {np.abs(x - 1).max():.3f}")
