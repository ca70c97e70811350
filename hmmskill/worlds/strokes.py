"""Synthetic 3-D handwriting-like movements: a generator of another kind, for confirmation.

:class:`StrokeGenerator` is the confirmation generator: its results are reported, and
nothing is tuned on it. Where :class:`~hmmskill.worlds.reaches.ReachGenerator` makes
2-D minimum-jerk reaches at 50 Hz, this one makes 3-D movements at 100 Hz after the
kinematic theory of rapid movements (Plamondon 1995): each movement from one target to
the next passes a via-point and is two overlapping strokes whose speed profiles are
lognormal (a sigma-lognormal model whose strokes are straight). The stroke from ``A``
to ``B`` moves ``(B - A) Phi((ln(t - t0) - mu) / sigma)``; here ``mu = ln(T) - 3
sigma``, so that a stroke of duration ``T`` is complete (to ``Phi(3)``, then rescaled
to 1) at ``t0 + T``. It shares every variant setting with the reach generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import ndtr

from .reaches import MovementGenerator, check_interval, linear, superpose

_STROKE_END = 3.0  # a stroke ends 3 sigma above the lognormal's mu
_COMPLETE = ndtr(_STROKE_END)


def lognormal(u: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Fraction of a lognormal stroke done at progress ``u`` in [0, 1] of its duration:
    ``Phi(ln(u) / sigma + 3) / Phi(3)``, ``sigma`` one per stroke (the last axis)."""
    with np.errstate(divide="ignore"):
        return ndtr(np.log(u) / sigma + _STROKE_END) / _COMPLETE


@dataclass(frozen=True)
class StrokeGenerator(MovementGenerator):
    """The confirmation generator: 3-D sigma-lognormal movements with via-points at 100 Hz.

    ``duration`` is each stroke's; a movement's second stroke starts ``overlap`` (low,
    high) of the first's duration after it; the via-point lies off the midpoint of the
    two targets by a normal of std ``via`` per dimension; each stroke's ``sigma`` is
    drawn uniform in (low, high). Report only: choose nothing on it.
    """

    NATURAL: ClassVar[str] = "sigma_lognormal"

    dims: int = 3
    rate: float = 100.0
    rows: tuple[int, int] = (800, 1600)
    duration: tuple[float, float] = (0.4, 0.8)
    noise: float = 0.005
    profile: str = "sigma_lognormal"
    via: float = 0.15
    overlap: tuple[float, float] = (0.4, 0.7)
    sigma: tuple[float, float] = (0.2, 0.35)

    def __post_init__(self):
        super().__post_init__()
        if not (isinstance(self.via, (int, float, np.integer, np.floating))
                and np.isfinite(self.via) and self.via >= 0):
            raise ValueError(f"via must be a finite number >= 0, got {self.via!r}")
        check_interval(self.overlap, "overlap", 0)
        if self.overlap[1] > 1:
            raise ValueError(f"overlap must lie in [0, 1], got {self.overlap!r}")
        check_interval(self.sigma, "sigma", 0)
        if self.sigma[0] <= 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma!r}")

    def _path(self, times, constant, rng):
        movements = int(np.ceil(times[-1] / self.duration[0])) + 1
        targets = rng.uniform(size=(movements + 1, self.dims))
        vias = (targets[:-1] + targets[1:]) / 2 + rng.normal(
            scale=self.via, size=(movements, self.dims))
        durations = rng.uniform(*self.duration, size=(movements, 2))
        lag = rng.uniform(*self.overlap, size=movements) * durations[:, 0]
        dwells = rng.uniform(*self.dwell, size=movements)
        span = np.maximum(durations[:, 0], lag + durations[:, 1])
        starts = np.cumsum(dwells + span) - span
        onsets = np.stack([starts, starts + lag], axis=1)
        # the strokes in time order: A -> via, via -> B, for every movement
        knots = np.stack([targets[:-1], vias, targets[1:]], axis=1)
        deltas = np.diff(knots, axis=1).reshape(-1, self.dims)
        sigmas = rng.uniform(*self.sigma, size=2 * movements)
        shape = linear if constant else (lambda u: lognormal(u, sigmas))
        return superpose(times, targets[0], onsets.ravel(), durations.ravel(), deltas,
                         shape)
