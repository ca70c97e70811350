"""Trajectories to several symbol streams, one per kind of window feature.

Paper 000 encodes a window by its short-time power spectrum alone. That spectrum is
blind to much of what tells two ways of moving apart: it loses the sign of the motion
(an offset), and a reach slower than the window's first bin (under 1 Hz for a 0.3 s
window) lands in one bin whatever its tempo. ``StreamEncoder`` keeps the paper's
spectrum as one stream and adds a stream per feature that sees what it misses, each
quantized by its own LBG codebook, so that a multi-stream ``DiscreteHMM`` (emissions
multiplied, as paper 001 does for its joints) models them together:

- ``spectrum``: the paper's one-sided power spectrum of the Hamming-windowed,
  normalized window, every column joined (paper 000, Figure 3);
- ``level``: the window's Hamming-weighted mean, per column: where the motion is
  (an offset, a smaller amplitude);
- ``velocity``: the window's least-squares slope, per column, signed: which way;
- ``speed``: the log of the slopes' norm over the columns: how fast (a tempo change,
  a constant-speed profile);
- ``roughness``: the log mean square second difference over the columns: how smooth
  (measurement noise, which the second difference is made of);
- ``wobble``: the log RMS residual of a quadratic fitted to the window: speed that
  comes in bursts (a jerky motion) where a smooth one accelerates evenly.

``level`` and ``velocity`` make one stream per column (``PER_COLUMN``), the others
one stream each.

Every feature is computed on the trajectory normalized by the source's own mean and
spread (``spectra.Normalizer``), so a compared set is measured in the source's units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from scipy.signal import get_window

from ._estimator import Estimator, is_int, not_fitted
from .encoding import check_trajectories
from .spectra import Normalizer, n_windows, short_time_spectra
from .vq import LBG

FEATURES = ("spectrum", "level", "velocity", "speed", "roughness", "wobble")
#: the features quantized one column at a time (a stream per column): a codebook of a
#: few levels over a joined d-vector cuts it mostly by direction, too coarsely for a
#: small shift; one over a single column resolves it
PER_COLUMN = ("level", "velocity")
#: the streams and codebook sizes ``study=calibration`` chose on the development
#: generator (``hmmskill.worlds.reaches``): the four that see the standard changes
#: (``hmmskill.perturbations``); the spectrum added nothing they miss, and the signed
#: velocity only direction. A level needs the finer codebook: a shift of a fifth of
#: the spread moves little mass between 16 cells of a column's range.
DEFAULT_FEATURES = ("level", "speed", "roughness", "wobble")
DEFAULT_WINDOWS = {"speed": 32, "wobble": 32}
DEFAULT_LEVELS = {"spectrum": 16, "level": 32, "velocity": 16, "speed": 16,
                  "roughness": 16, "wobble": 16}
#: added to a mean square before its log, in squared normalized units: a window that
#: never moves (a flat line) gets a finite roughness
_ROUGHNESS_FLOOR = 1e-12


def window_features(z: np.ndarray, window: int, hop: int, feature: str) -> np.ndarray:
    """One feature of every window of a normalized (t, d) signal ``z``: shape (T, F)."""
    if feature == "spectrum":
        spectra = short_time_spectra(z, window, hop, "power", "onesided")
        return spectra.reshape(len(spectra), -1)
    frames = sliding_window_view(z, window, axis=0)[::hop]  # (T, d, K), a view
    if feature == "level":
        w = get_window("hamming", window)
        return frames @ (w / w.sum())
    if feature in ("velocity", "speed"):
        ramp = np.arange(window) - (window - 1) / 2
        slope = frames @ (ramp / (ramp @ ramp))  # least-squares slope, per column
        if feature == "velocity":
            return slope
        return 0.5 * np.log(np.sum(slope**2, axis=1) + _ROUGHNESS_FLOOR)[:, None]
    if feature == "roughness":
        second = np.diff(frames, n=2, axis=-1)
        return np.log(np.mean(second**2, axis=(1, 2)) + _ROUGHNESS_FLOOR)[:, None]
    if feature == "wobble":
        ramp = np.linspace(-1.0, 1.0, window)
        basis = np.stack([np.ones(window), ramp, ramp**2], axis=1)  # (K, 3)
        residual = frames - frames @ (basis @ np.linalg.pinv(basis))  # hat matrix, symmetric
        return 0.5 * np.log(np.mean(residual**2, axis=(1, 2)) + _ROUGHNESS_FLOOR)[:, None]
    raise ValueError(f"feature must be one of {FEATURES}, got {feature!r}")


@dataclass(repr=False)
class StreamEncoder(Estimator):
    """Encode (t, d) trajectories as (T, R) symbols: one stream per feature of
    ``features`` (a scikit-learn estimator, as ``SymbolEncoder`` is).

    Settings: ``window`` and ``hop`` (default window // 2, 50% overlap) in samples;
    ``windows``: a longer window for some features (feature -> samples, at least
    ``window``), several resolutions in one encoding: every stream's window starts
    every ``hop`` samples, a shorter one centred in the longest, so that the streams
    stay aligned, one symbol each per hop (T = the windows the longest fits);
    ``features`` (a tuple from ``FEATURES``); ``n_levels`` codewords per stream (an int, or a
    mapping from feature to int that names every feature); the
    LBG settings ``tol`` and ``max_iter``; ``max_windows``: at most this many windows,
    drawn at random, train each codebook (the codebook of a large set costs time
    in proportion to its windows, and a few tens of thousands describe it);
    ``random_state`` seeds the codebooks and that draw.

    ``fit(X)`` learns ``normalizer_``, ``codebooks_`` (one ``LBG`` per stream),
    ``stream_names_`` (``"speed"``, ``"level/0"`` for column 0's level, ...),
    ``n_dims_``, ``n_streams_`` and ``n_symbols_`` (the list of alphabet sizes);
    ``transform(X)`` gives each trajectory's (T, R) int symbols, T = ``n_windows(t)``.
    """

    window: int = 16
    hop: int | None = None
    windows: dict = field(default_factory=lambda: dict(DEFAULT_WINDOWS))
    features: tuple = field(default_factory=lambda: DEFAULT_FEATURES)
    n_levels: int | dict = field(default_factory=lambda: dict(DEFAULT_LEVELS))
    tol: float = 1e-3
    max_iter: int = 100
    max_windows: int = 50_000
    random_state: int | np.random.Generator | None = None

    _transformer = True

    def __post_init__(self) -> None:
        self._check_settings()

    def _check_settings(self) -> None:
        if not is_int(self.window) or self.window < 4:
            raise ValueError(f"window must be an integer >= 4 (a second difference "
                             f"needs 3 samples), got {self.window!r}")
        if self.hop is not None and (not is_int(self.hop) or self.hop < 1):
            raise ValueError(f"hop must be None or an integer >= 1, got {self.hop!r}")
        windows = dict(self.windows)
        bad = {f: w for f, w in windows.items()
               if f not in FEATURES or not is_int(w) or w < self.window}
        if bad:
            raise ValueError(f"windows must map features of {FEATURES} to integers >= "
                             f"window={self.window}, got {bad!r}")
        features = tuple(self.features)
        unknown = [f for f in features if f not in FEATURES]
        if not features or unknown or len(set(features)) != len(features):
            raise ValueError(f"features must be distinct names from {FEATURES}, got "
                             f"{self.features!r}")
        levels = self._levels()
        bad = {f: n for f, n in levels.items() if not is_int(n) or n < 2}
        if bad or not set(features) <= set(levels):
            raise ValueError(f"n_levels must be an integer >= 2, or a mapping of every "
                             f"feature of {features} to one, got {self.n_levels!r}")
        if not is_int(self.max_windows) or self.max_windows < max(levels.values()):
            raise ValueError(f"max_windows must be an integer >= n_levels "
                             f"({max(levels.values())}), got {self.max_windows!r}")

    @property
    def effective_hop(self) -> int:
        """The hop in use: ``hop``, or half the window."""
        return self.window // 2 if self.hop is None else self.hop

    @property
    def longest_window(self) -> int:
        """The longest window of the features in use: the span of one symbol."""
        return max(self._window(f) for f in self.features)

    def n_windows(self, t: int) -> int:
        """Symbols from t samples (``spectra.n_windows`` of the longest window)."""
        return n_windows(t, self.longest_window, self.effective_hop)

    def _window(self, feature: str) -> int:
        return dict(self.windows).get(feature, self.window)

    def fit(self, X: list[np.ndarray], y=None) -> StreamEncoder:
        """Fit the normalizer and one codebook per stream on trajectories ``X``."""
        self._check_settings()
        checked = check_trajectories(X, self.longest_window)
        self.__dict__.pop("codebooks_", None)  # a failed refit leaves it unfitted
        self.n_dims_ = checked[0].shape[1]
        self.normalizer_ = Normalizer().fit(checked)
        rng = np.random.default_rng(self.random_state)
        streams = self._streams()
        codebooks = []
        for (name, feature, column), seed in zip(streams, rng.spawn(len(streams))):
            pooled = np.concatenate(self._features(checked, feature, column))
            if len(pooled) > self.max_windows:
                pooled = pooled[seed.choice(len(pooled), self.max_windows, replace=False)]
            try:
                codebooks.append(LBG(self._levels()[feature], self.tol, self.max_iter,
                                     random_state=seed).fit(pooled))
            except ValueError as err:
                raise ValueError(f"codebook of the {name} stream: {err}; lower "
                                 "n_levels or fit on more (or more varied) "
                                 "trajectories") from err
        self.codebooks_ = codebooks
        self.stream_names_ = [name for name, _, _ in streams]
        self.n_streams_ = len(codebooks)
        self.n_symbols_ = [len(cb.codebook_) for cb in codebooks]
        return self

    def transform(self, X: list[np.ndarray]) -> list[np.ndarray]:
        """Each trajectory's (T, R) symbols; all are checked before any is encoded."""
        if not hasattr(self, "codebooks_"):
            raise not_fitted("StreamEncoder is not fitted: call fit(trajectories) first")
        checked = check_trajectories(X, self.longest_window, self.n_dims_)
        streams = [self._features(checked, f, c) for _, f, c in self._streams()]
        return [np.stack([cb.encode(per[i]) for cb, per in zip(self.codebooks_, streams)],
                         axis=1) for i in range(len(checked))]

    def fit_transform(self, X: list[np.ndarray], y=None) -> list[np.ndarray]:
        return self.fit(X).transform(X)

    def _levels(self) -> dict:
        """Codewords per feature."""
        if hasattr(self.n_levels, "keys"):
            return {f: self.n_levels[f] for f in self.features if f in self.n_levels}
        return {f: self.n_levels for f in self.features}

    def _streams(self) -> list[tuple[str, str, int | None]]:
        """(name, feature, column or None) of every stream, in order."""
        return [item for f in self.features for item in (
            [(f"{f}/{c}", f, c) for c in range(self.n_dims_)] if f in PER_COLUMN
            else [(f, f, None)])]

    def _features(self, trajectories: list[np.ndarray], feature: str,
                  column: int | None) -> list[np.ndarray]:
        hop, window, longest = self.effective_hop, self._window(feature), self.longest_window
        start = (longest - window) // 2  # centred in the longest window
        out = [window_features(self.normalizer_.transform(x)[start:], window, hop,
                               feature)[:self.n_windows(len(x))] for x in trajectories]
        return out if column is None else [f[:, column:column + 1] for f in out]
