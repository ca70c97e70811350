"""The activation functions a cascade network's hidden unit may take (paper 000,
section 3.1: a pool of them, the candidate that removes the most residual error joins):
each on arrays, as a value-and-derivative pair for training, and on Python floats for
the per-step fast path."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import special


def _sigmoid_scalar(a: float) -> float:
    # Branch on the sign so that math.exp never overflows.
    if a >= 0.0:
        return 1.0 / (1.0 + math.exp(-a))
    e = math.exp(a)
    return e / (1.0 + e)


def _gaussian_scalar(a: float) -> float:
    return math.exp(-a * a)


def _bessel_scalar(a: float) -> float:
    return float(special.j0(a))


def _sigmoid_pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = special.expit(a)
    return f, f * (1 - f)


def _tanh_pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.tanh(a)
    return f, 1 - f * f


def _gaussian_pair(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    f = np.exp(-a * a)
    return f, -2 * a * f


@dataclass(frozen=True)
class Activation:
    """An activation on arrays, its value-and-derivative pair, and a scalar version.

    ``pair`` serves candidate training (reusing ``f`` for ``f'`` where it can);
    ``scalar`` works on Python floats for predict_one.
    """

    f: Callable[[np.ndarray], np.ndarray]
    pair: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    scalar: Callable[[float], float]


ACTIVATIONS: dict[str, Activation] = {
    "sigmoid": Activation(special.expit, _sigmoid_pair, _sigmoid_scalar),
    "tanh": Activation(np.tanh, _tanh_pair, math.tanh),
    "gaussian": Activation(lambda a: np.exp(-a * a), _gaussian_pair, _gaussian_scalar),
    "sine": Activation(np.sin, lambda a: (np.sin(a), np.cos(a)), math.sin),
    "cosine": Activation(np.cos, lambda a: (np.cos(a), -np.sin(a)), math.cos),
    # Nechyba and Xu's pool also held Bessel functions; j0' = -j1.
    "bessel": Activation(special.j0, lambda a: (special.j0(a), -special.j1(a)),
                          _bessel_scalar),
}
"""Activation functions a hidden unit may take, by name."""
