"""Processes whose distance from a source is known by construction, in graded steps.

A measure of similarity is only as good as its agreement with a truth; these variants
give one. Level 0 is the source itself; each step moves one setting further away.

- The toy system of paper 000 (``hmmskill.worlds.difference``): ``a1`` lowered in steps
  (a drifting parameter; lowered, not raised, so every level stays stable), white noise
  added to the output, and a delay inside the loop,
  ``y(k+1) = a1 y(k-d) + a2 y(k-1-d) + x(k)`` (still stable for every ``d``: with
  ``a1 + a2 < 1`` and both positive no root leaves the unit circle). A delay of the
  output alone would not change the output's statistics, so no measure could see it.
- The synthetic drivers (``hmmskill.worlds.driving.drivers``): a longer reaction delay,
  a steering gain (the far- and near-point terms of the steering law scaled together:
  the driver's wheelbase, understeer and near gain), and a preview distance (the far
  point's time and minimum distance scaled together).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .difference import COEFFICIENTS
from .driving.drivers import DriverParams

TOY_FAMILIES = ("a1_drift", "output_noise", "loop_delay")
DRIVER_FAMILIES = ("reaction_delay", "steering_gain", "preview")


def simulate_delayed(coefficients: tuple[float, float], x: np.ndarray,
                     delay: int = 0) -> np.ndarray:
    """``y(k+1) = a1 y(k-d) + a2 y(k-1-d) + x(k)`` from rest; ``x`` (..., n) -> y (..., n).

    With ``delay`` 0 it is ``difference.simulate``.
    """
    if int(delay) != delay or delay < 0:
        raise ValueError(f"delay must be an int >= 0, got {delay!r}")
    a1, a2 = coefficients
    x = np.asarray(x, dtype=float)
    pad = delay + 2
    y = np.zeros(x.shape[:-1] + (x.shape[-1] + pad,))
    for k in range(x.shape[-1]):  # a recursion: each step needs earlier ones
        y[..., k + pad] = (a1 * y[..., k + pad - 1 - delay] + a2 * y[..., k + pad - 2 - delay]
                           + x[..., k])
    return y[..., pad:]


def toy_variant(family: str, level: float, x: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
    """The true system's output on inputs ``x``, changed by ``level`` of ``family``.

    ``a1_drift``: a1 lowered by ``level``; ``output_noise``: Gaussian noise of standard
    deviation ``level`` added to y; ``loop_delay``: ``level`` steps of delay in the loop.
    """
    a1, a2 = COEFFICIENTS["system"]
    if family == "a1_drift":
        return simulate_delayed((a1 - level, a2), x)
    if family == "output_noise":
        if level < 0:
            raise ValueError(f"output_noise level must be >= 0, got {level!r}")
        y = simulate_delayed((a1, a2), x)
        return y + rng.normal(scale=level, size=y.shape) if level > 0 else y
    if family == "loop_delay":
        if not (level >= 0 and level == int(level)):
            raise ValueError(f"loop_delay level must be a whole number of steps >= 0, "
                             f"got {level!r}")
        return simulate_delayed((a1, a2), x, int(level))
    raise ValueError(f"unknown toy family {family!r}; choose from {TOY_FAMILIES}")


def driver_variant(params: DriverParams, family: str, level: float) -> DriverParams:
    """``params`` changed by ``level`` of ``family``.

    ``reaction_delay``: ``level`` s added; ``steering_gain``: the steering law scaled by
    ``level`` (1: unchanged); ``preview``: the far point's distance scaled by ``level``.
    """
    if family == "reaction_delay":
        return replace(params, reaction_delay=params.reaction_delay + level)
    if family == "steering_gain":
        return replace(params, wheelbase=params.wheelbase * level,
                       understeer=params.understeer * level,
                       near_gain=params.near_gain * level)
    if family == "preview":
        return replace(params, far_time=params.far_time * level,
                       far_min=params.far_min * level)
    raise ValueError(f"unknown driver family {family!r}; choose from {DRIVER_FAMILIES}")
