"""Synthetic human reaching: the kind of recording a user brings, with known variants.

:class:`ReachGenerator` is the development generator: 2-D minimum-jerk point-to-point
reaches (Flash and Hogan 1985) between random targets, with dwells between them and
white measurement noise. Settings of a check are chosen on it. Its variants change one
property of the movement at a time, so that the check's power against each is known
by construction: the speed profile (``profile``), the tempo, an offset, the amplitude.

The movements are built as a superposition of strokes, ``p(t) = p0 + sum_i D_i
s((t - t_i) / T_i)`` with ``s`` rising from 0 to 1 over each stroke: minimum jerk
``s(u) = 10 u^3 - 15 u^4 + 6 u^5``, or ``s(u) = u`` for a constant (rectangular) speed.
:class:`MovementGenerator` holds what every generator of this kind shares (the
variants, the noise, the sampling); a subclass says only how its strokes are drawn.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..perturbations import jerky

PROFILES_SHARED = ("constant_speed", "jerky")
CENTER = 0.5  # the middle of the unit square (cube) the targets are drawn in
_NUMBERS = (int, float, np.integer, np.floating)


def superpose(times: np.ndarray, origin: np.ndarray, onsets: np.ndarray,
              durations: np.ndarray, deltas: np.ndarray,
              shape: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """``origin + sum_i deltas[i] shape((times - onsets[i]) / durations[i])``: (t, dims).

    ``shape`` maps the (t, strokes) progress ``u`` in [0, 1] of every stroke to its
    fraction of the stroke's displacement, 0 before the stroke and 1 after.
    """
    progress = np.clip((times[:, None] - onsets[None, :]) / durations[None, :], 0, 1)
    return origin + shape(progress) @ deltas


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """The minimum-jerk position profile ``10 u^3 - 15 u^4 + 6 u^5`` (Flash and Hogan)."""
    return u**3 * (10 - 15 * u + 6 * u**2)


def linear(u: np.ndarray) -> np.ndarray:
    """The constant-speed (bang-bang velocity) profile: ``u`` itself."""
    return u


def check_interval(value, name: str, minimum: float, integer: bool = False) -> None:
    """A ValueError naming ``name`` unless ``value`` is a pair ``minimum <= low <= high``."""
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    kinds = (int, np.integer) if integer else _NUMBERS
    if not (isinstance(low, kinds) and isinstance(high, kinds)
            and np.isfinite(low) and np.isfinite(high) and minimum <= low <= high):
        kind = "whole numbers" if integer else "numbers"
        raise ValueError(f"{name} must be {kind} with {minimum} <= low <= high, "
                         f"got {value!r}")


def _positive(value, name: str) -> None:
    if not (isinstance(value, _NUMBERS) and np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class MovementGenerator(ABC):
    """Recordings of point-to-point movements, with the variants every generator shares.

    ``rows`` (low, high): each recording's number of samples, uniform; ``duration`` and
    ``dwell`` (low, high) s: each movement's duration and the rest before it, uniform;
    ``noise``: the std of white measurement noise; ``profile``: the subclass's own
    speed profile (``NATURAL``), ``"constant_speed"`` (the same strokes at a rectangular
    speed) or ``"jerky"`` (the own profile with the speed modulated, as
    :func:`hmmskill.perturbations.jerky` does, at ``jerk_frequency`` Hz and
    ``jerk_depth``); ``tempo``: every movement and dwell that many times slower;
    ``offset`` (a scalar or one per dimension): added to every sample; ``amplitude``:
    the targets scaled about the centre of the unit square (cube).
    """

    NATURAL: ClassVar[str]

    dims: int = 2
    rate: float = 50.0
    rows: tuple[int, int] = (400, 800)
    duration: tuple[float, float] = (0.6, 1.2)
    dwell: tuple[float, float] = (0.0, 0.3)
    noise: float = 0.01
    profile: str = "minimum_jerk"
    tempo: float = 1.0
    offset: float | tuple[float, ...] = 0.0
    amplitude: float = 1.0
    jerk_frequency: float = 4.0
    jerk_depth: float = 0.5

    def __post_init__(self):
        if not (isinstance(self.dims, (int, np.integer)) and self.dims >= 1):
            raise ValueError(f"dims must be a whole number >= 1, got {self.dims!r}")
        _positive(self.rate, "rate")
        check_interval(self.rows, "rows", 3, integer=True)
        check_interval(self.duration, "duration", 0)
        if self.duration[0] <= 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration!r}")
        check_interval(self.dwell, "dwell", 0)
        if not (isinstance(self.noise, _NUMBERS) and np.isfinite(self.noise)
                and self.noise >= 0):
            raise ValueError(f"noise must be a finite number >= 0, got {self.noise!r}")
        profiles = (self.NATURAL,) + PROFILES_SHARED
        if self.profile not in profiles:
            raise ValueError(f"profile must be one of {profiles}, got {self.profile!r}")
        _positive(self.tempo, "tempo")
        shift = np.asarray(self.offset, dtype=float)
        if shift.shape not in ((), (self.dims,)) or not np.all(np.isfinite(shift)):
            raise ValueError(f"offset must be a finite scalar or {self.dims} values "
                             f"(one per dimension), got {self.offset!r}")
        _positive(self.amplitude, "amplitude")
        _positive(self.jerk_frequency, "jerk_frequency")
        if self.jerk_frequency > self.rate / 2:
            raise ValueError(f"jerk_frequency must be at most rate / 2 = "
                             f"{self.rate / 2}, got {self.jerk_frequency!r}")
        if not (isinstance(self.jerk_depth, _NUMBERS) and 0 <= self.jerk_depth <= 1):
            raise ValueError(f"jerk_depth must be in [0, 1], got {self.jerk_depth!r}")

    @abstractmethod
    def _path(self, times: np.ndarray, constant: bool,
              rng: np.random.Generator) -> np.ndarray:
        """The noise-free (t, dims) path at ``times`` s of the own tempo, the targets in
        the unit square (cube); at a constant speed per stroke if ``constant``."""

    def sample(self, n: int, rng: np.random.Generator) -> list[np.ndarray]:
        """``n`` recordings, each a (rows, dims) array at ``rate`` Hz, drawn from ``rng``."""
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ValueError(f"n must be a whole number >= 1, got {n!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator "
                             f"(np.random.default_rng(seed)), got {type(rng).__name__}")
        return [self._recording(rng) for _ in range(n)]

    def _recording(self, rng: np.random.Generator) -> np.ndarray:
        rows = int(rng.integers(self.rows[0], self.rows[1] + 1))
        # a path played tempo times slower is the own path at time t / tempo
        times = np.arange(rows) / self.rate / self.tempo
        path = self._path(times, self.profile == "constant_speed", rng)
        if self.profile == "jerky":
            path = jerky(path, self.rate, self.jerk_frequency, self.jerk_depth)
        # the path is affine in the targets, so scaling it scales the targets
        path = CENTER + self.amplitude * (path - CENTER) + np.asarray(self.offset)
        return path + rng.normal(scale=self.noise, size=path.shape)


@dataclass(frozen=True)
class ReachGenerator(MovementGenerator):
    """The development generator: 2-D minimum-jerk reaches at 50 Hz, to choose settings on.

    Each recording starts at rest on a target drawn uniformly in the unit square, then
    alternates a dwell of ``dwell`` s and a straight reach of ``duration`` s to the
    next target.
    """

    NATURAL: ClassVar[str] = "minimum_jerk"

    def _path(self, times, constant, rng):
        reaches = int(np.ceil(times[-1] / self.duration[0])) + 1
        targets = rng.uniform(size=(reaches + 1, self.dims))
        durations = rng.uniform(*self.duration, size=reaches)
        dwells = rng.uniform(*self.dwell, size=reaches)
        onsets = np.cumsum(dwells + durations) - durations
        return superpose(times, targets[0], onsets, durations, np.diff(targets, axis=0),
                         linear if constant else minimum_jerk)
