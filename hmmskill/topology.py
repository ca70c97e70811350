"""Which transitions a model may use: Bakis (left-right) and ergodic masks."""

from __future__ import annotations

import numpy as np

TOPOLOGIES = ("bakis", "ergodic")


def transition_mask(n_states: int, topology: str, max_jump: int = 2) -> np.ndarray:
    """Boolean (N, N) mask of the allowed transitions.

    Bakis (paper 001, Eqs. 5-7): state i moves to itself or to one of the next
    ``max_jump`` states; the last state is absorbing (``a_NN = 1``).
    """
    if topology == "ergodic":
        return np.ones((n_states, n_states), dtype=bool)
    if topology == "bakis":
        i, j = np.indices((n_states, n_states))
        return (j >= i) & (j <= i + max_jump)
    raise ValueError(f"topology must be one of {TOPOLOGIES}, got {topology!r}")


def start_mask(n_states: int, topology: str) -> np.ndarray:
    """Boolean (N,) mask of the allowed initial states: only state 0 for Bakis."""
    mask = np.ones(n_states, dtype=bool)
    if topology == "bakis":
        mask[1:] = False
    return mask


def random_stochastic(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Rows of uniform random numbers on the allowed entries, normalized to sum one."""
    values = rng.uniform(size=mask.shape) * mask
    return values / values.sum(axis=-1, keepdims=True)
