"""Standard changes of one recording, to ask whether a check would see them.

A check that a policy behaves like its demonstrations is only as useful as the changes
it detects. Each function here changes one held-out source recording, a ``(t, d)``
array sampled at ``rate`` Hz, in one well-defined way that means the same for any
multi-column signal: its timing (``tempo``, ``constant_speed``, ``jerky``), its noise
(``noise``) or its geometry (``offset``, ``amplitude``). Each returns a new array and,
where it draws, depends only on its ``rng``. ``PERTURBATIONS`` names the standard sizes
a power study applies, each with the words a report uses for what it changes.

The functions change the whole signal they are given. Applied to a raw recording, the
timing changes would move its measurement noise along the new clock too, and linear
interpolation between samples averages much of that noise away; ``constant_speed``
would spread the time evenly over the noise's arc length rather than the motion's, so
dwells would keep their time. A check could then "see" a tempo change by its noise
alone, or miss a bang-bang profile that was never made. The registry therefore changes
the motion only (:func:`keeping_noise`): a cubic Savitzky-Golay fit over
``MOTION_WINDOW`` samples is the motion, the rest is the recording's own noise, added
back unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

# the second difference of white noise of std s has std sqrt(6) s; the MAD of a
# normal variable is 0.6745 of its std
_DIFF2_GAIN = np.sqrt(6.0)
_MAD_TO_STD = 0.6745
# samples of the cubic fit that separates motion from noise: wide enough that little
# of the noise's upper band, which interpolation removes, stays in the motion; narrow
# enough to follow a quick stroke sampled at 100 Hz
MOTION_WINDOW = 11
_MOTION_ORDER = 3


def _recording(x, name: str = "x") -> np.ndarray:
    """``x`` as a float (t, d) array of finite values with t >= 3, or a ValueError."""
    array = np.asarray(x, dtype=float)
    if array.ndim != 2 or array.shape[1] < 1:
        raise ValueError(f"{name} must be a 2-D (t, d) array, got shape {array.shape}")
    if array.shape[0] < 3:
        raise ValueError(f"{name} must have at least 3 samples, got {array.shape[0]}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite; it holds NaN or inf")
    return array


def _positive(value, name: str) -> float:
    """``value`` as a finite float > 0, or a ValueError naming it."""
    number = float(value)
    if not (np.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return number


def _per_column(value, columns: int, name: str) -> np.ndarray:
    """A scalar or a (d,) array of finite values, as a (d,) array."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(columns, float(array))
    if array.shape != (columns,):
        raise ValueError(f"{name} must be a scalar or an array of {columns} values "
                         f"(one per column), got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def at_positions(x: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """``x`` read at fractional sample ``positions`` in [0, t-1], linearly interpolated."""
    positions = np.clip(np.asarray(positions, dtype=float), 0, len(x) - 1)
    below = np.minimum(np.floor(positions).astype(int), len(x) - 2)
    fraction = (positions - below)[:, None]
    return x[below] * (1 - fraction) + x[below + 1] * fraction


def tempo(x, factor: float) -> np.ndarray:
    """The same motion played ``factor`` times slower (1.3: 30% slower; 1/1.3 faster).

    ``round(t * factor)`` samples spanning the same path, first and last sample kept.
    """
    x = _recording(x)
    factor = _positive(factor, "factor")
    samples = round(len(x) * factor)
    if samples < 3:
        raise ValueError(f"factor {factor!r} leaves {samples} samples of {len(x)}; "
                         f"a recording needs at least 3")
    return at_positions(x, np.linspace(0, len(x) - 1, samples))


def spread(x: np.ndarray) -> np.ndarray:
    """Each column's standard deviation, 1 where a column is constant (so that dividing
    by it is always defined and a constant column adds nothing)."""
    std = x.std(axis=0)
    return np.where(std > 0, std, 1.0)


def constant_speed(x) -> np.ndarray:
    """The same path re-timed so that the speed along it is constant ("bang-bang velocity").

    Arc length is measured with each column divided by its standard deviation, so that
    columns in different units count alike; the t samples are then equally spaced in
    arc length between the same endpoints. A recording that never moves is returned
    unchanged.
    """
    x = _recording(x)
    steps = np.linalg.norm(np.diff(x / spread(x), axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    if arc[-1] == 0:
        return x.copy()
    targets = np.linspace(0, arc[-1], len(x))
    # the step that holds each target; side="right" skips steps of zero length
    step = np.clip(np.searchsorted(arc, targets, side="right") - 1, 0, len(steps) - 1)
    length = steps[step]
    within = np.divide(targets - arc[step], length, out=np.zeros_like(length),
                       where=length > 0)
    return at_positions(x, step + np.clip(within, 0, 1))


def jerky(x, rate: float, frequency: float = 4.0, depth: float = 0.5) -> np.ndarray:
    """The same path with its speed modulated in bursts and lulls.

    A time warp whose rate of advance is ``1 + depth * sign(sin(2 pi frequency t))``,
    scaled so that the last sample is the source's last: the speed alternates between
    ``1 + depth`` and ``1 - depth`` times its own every half period. Same length.
    """
    x = _recording(x)
    rate = _positive(rate, "rate")
    frequency = _positive(frequency, "frequency")
    if frequency > rate / 2:
        raise ValueError(f"frequency must be at most the Nyquist frequency rate / 2 = "
                         f"{rate / 2}, got {frequency!r}")
    depth = float(depth)
    if not 0 <= depth <= 1:
        raise ValueError(f"depth must be in [0, 1] (1: full stops in the lulls), "
                         f"got {depth!r}")
    times = np.arange(len(x)) / rate
    advance = 1 + depth * np.sign(np.sin(2 * np.pi * frequency * times))
    clock = np.concatenate([[0.0], np.cumsum(advance[:-1])])
    return at_positions(x, clock * (len(x) - 1) / clock[-1])


def noise_level(x) -> np.ndarray:
    """Each column's white-noise std, estimated robustly from the second difference.

    ``MAD(diff(x, 2)) / 0.6745 / sqrt(6)``: the second difference of a smooth signal is
    small, that of white noise of std s has std sqrt(6) s, and the median ignores the
    few large differences at a sharp turn.
    """
    x = _recording(x)
    second = np.diff(x, n=2, axis=0)
    mad = np.median(np.abs(second - np.median(second, axis=0)), axis=0)
    return mad / _MAD_TO_STD / _DIFF2_GAIN


def noise(x, factor: float, rng: np.random.Generator) -> np.ndarray:
    """White Gaussian noise added so that the noise level becomes ``factor`` times its own.

    Adds ``sqrt(factor**2 - 1) * noise_level(x)`` per column (``factor`` >= 1); a column
    without measurable noise stays without.
    """
    x = _recording(x)
    factor = float(factor)
    if not (np.isfinite(factor) and factor >= 1):
        raise ValueError(f"factor must be a finite number >= 1, got {factor!r}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    scale = np.sqrt(factor**2 - 1) * noise_level(x)
    return x + rng.normal(size=x.shape) * scale


def offset(x, shift) -> np.ndarray:
    """``x`` with ``shift`` (a scalar, or one value per column) added to every sample."""
    x = _recording(x)
    return x + _per_column(shift, x.shape[1], "shift")


def amplitude(x, factor: float, center) -> np.ndarray:
    """``x`` with its deviations from ``center`` (scalar or per column) scaled by ``factor``."""
    x = _recording(x)
    factor = _positive(factor, "factor")
    middle = _per_column(center, x.shape[1], "center")
    return middle + factor * (x - middle)


def motion_and_noise(x, window: int = MOTION_WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """``x`` split into its motion (a cubic Savitzky-Golay fit over ``window`` samples,
    fewer for a shorter recording) and the rest, its measurement noise."""
    x = _recording(x)
    if not (isinstance(window, (int, np.integer)) and window > _MOTION_ORDER
            and window % 2 == 1):
        raise ValueError(f"window must be an odd whole number > {_MOTION_ORDER}, "
                         f"got {window!r}")
    window = min(window, len(x) - 1 + len(x) % 2)  # the longest odd window that fits
    if window <= _MOTION_ORDER:
        return x.copy(), np.zeros_like(x)
    motion = savgol_filter(x, window, _MOTION_ORDER, axis=0)
    return motion, x - motion


def _extended(residual: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` rows of ``residual``, continued by its mirror image where it is short
    (the mirror of white noise is white noise of the same level)."""
    both_ways = np.concatenate([residual, residual[::-1]])
    repeats = -(-samples // len(both_ways))
    return np.tile(both_ways, (repeats, 1))[:samples]


def keeping_noise(change: Callable[[np.ndarray], np.ndarray], x) -> np.ndarray:
    """``change`` applied to the motion of ``x`` only, the noise of ``x`` added back as
    it was recorded (continued by its mirror image if ``change`` lengthens the motion)."""
    motion, residual = motion_and_noise(x)
    changed = change(motion)
    return changed + _extended(residual, len(changed))


def pooled(reference: Sequence[np.ndarray], columns: int) -> np.ndarray:
    """The reference recordings, each of ``columns`` columns, stacked into one array."""
    if isinstance(reference, np.ndarray) or len(reference) == 0:
        raise ValueError("reference must be a non-empty list of (t, d) recordings")
    recordings = [_recording(r, f"reference[{i}]") for i, r in enumerate(reference)]
    widths = sorted({r.shape[1] for r in recordings})
    if widths != [columns]:
        raise ValueError(f"reference recordings must have the recording's {columns} "
                         f"columns, got {widths}")
    return np.concatenate(recordings)


Apply = Callable[[np.ndarray, float, np.random.Generator, Sequence[np.ndarray]], np.ndarray]


@dataclass(frozen=True)
class Perturbation:
    """One standard change: ``apply(x, rate, rng, reference)`` and the words for it.

    ``describe`` completes "this check would miss ...". ``reference`` is the list of
    source recordings whose pooled spread and mean size the geometric changes.
    """

    name: str
    describe: str
    apply: Apply

    def __call__(self, x, rate: float, rng: np.random.Generator,
                 reference: Sequence[np.ndarray]) -> np.ndarray:
        return self.apply(x, rate, rng, reference)


# the standard sizes of the registry's changes
TEMPO = 1.3
JERK_FREQUENCY, JERK_DEPTH = 4.0, 0.5
NOISE_FACTOR = 5
OFFSET_SPREADS = 0.2
HALF = 0.5


def _offset_by_spread(x, rate, rng, reference) -> np.ndarray:
    """``x`` offset by ``OFFSET_SPREADS`` of each column's spread in ``reference``."""
    x = _recording(x)
    return offset(x, OFFSET_SPREADS * pooled(reference, x.shape[1]).std(axis=0))


def _half_amplitude(x, rate, rng, reference) -> np.ndarray:
    """The motion of ``x`` scaled by ``HALF`` about the reference's mean, noise kept."""
    x = _recording(x)
    center = pooled(reference, x.shape[1]).mean(axis=0)
    return keeping_noise(lambda motion: amplitude(motion, HALF, center), x)


PERTURBATIONS: dict[str, Perturbation] = {p.name: p for p in (
    Perturbation("tempo_slow", f"a tempo change of {TEMPO - 1:.0%} (slower)",
                 lambda x, rate, rng, reference: keeping_noise(
                     lambda m: tempo(m, TEMPO), x)),
    Perturbation("tempo_fast", f"a tempo change of {TEMPO - 1:.0%} (faster)",
                 lambda x, rate, rng, reference: keeping_noise(
                     lambda m: tempo(m, 1 / TEMPO), x)),
    Perturbation("bang_bang", "a bang-bang velocity profile (constant speed along the "
                 "same path)",
                 lambda x, rate, rng, reference: keeping_noise(constant_speed, x)),
    Perturbation("jerky", f"a jerky speed (bursts and lulls of +-{JERK_DEPTH:.0%} at "
                 f"{JERK_FREQUENCY:g} Hz)",
                 lambda x, rate, rng, reference: keeping_noise(
                     lambda m: jerky(m, rate, JERK_FREQUENCY, JERK_DEPTH), x)),
    Perturbation("noise_x5", f"measurement noise {NOISE_FACTOR:g} times as large",
                 lambda x, rate, rng, reference: noise(x, NOISE_FACTOR, rng)),
    Perturbation("offset", f"an offset of {OFFSET_SPREADS:g} of each column's spread",
                 _offset_by_spread),
    Perturbation("half_amplitude", f"the amplitude scaled by {HALF:g} about the mean",
                 _half_amplitude),
)}
