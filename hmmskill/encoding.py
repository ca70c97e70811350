"""Trajectories to discrete symbols: normalize, short-time spectra, LBG codebooks.

Figure 3 of paper 000 (one codebook over the joined spectra of all dimensions) and
section 5 of paper 001 (one codebook per joint, an R-stream symbol sequence).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hmmskill._estimator import Estimator, is_int, not_fitted
from hmmskill.spectra import (
    FFT_MODES,
    SPECTRA,
    Normalizer,
    n_windows,
    short_time_spectra,
)
from hmmskill.vq import LBG

LAYOUTS = ("joined", "streams")


@dataclass(repr=False)  # Estimator's repr: the settings that differ from the defaults
class SymbolEncoder(Estimator):
    """Encode (t, d) trajectories as symbol sequences (a scikit-learn estimator).

    Settings: `window` K and `hop` (default K // 2, 50% overlap) of the Hamming
    windows; `spectrum` "amplitude" (paper 001) or "power" (paper 000), or a window
    feature that keeps the direction of motion, which both spectra lose ("signed",
    "waveform", "relative_waveform": `hmmskill.spectra.short_time_spectra`); `fft_mode`
    "twosided" (K values per dimension, paper 001's 16 for K = 16) or "onesided"
    (K // 2 + 1); `layout` "joined" (one vector of d * F values per window, one
    codebook: paper 000) or "streams" (one codebook per dimension: paper 001's
    joint space); `n_levels` (>= 2) codewords per codebook and the LBG settings `tol`,
    `max_iter`, `split_eps`, and its refinements `shift_rounds` and `final_tol` (off by
    default: the papers' plain LBG); `random_state` seeds the codebooks' splits.

    `fit(X)` on a list of (t, d) trajectories learns `normalizer_` (on the source,
    applied unchanged to every trajectory transformed later), `codebooks_` (list of
    LBG), `n_dims_` d, `n_streams_` (1 joined, d streams) and `n_symbols_` (int joined,
    list of ints streams: the HMM's alphabet sizes). `transform(X)` gives each one's
    int symbols, of shape (T,) joined or (T, d) streams, with T = `n_windows(t)`;
    `encode(x)` those of one trajectory.
    """

    window: int = 16
    hop: int | None = None
    spectrum: str = "amplitude"
    fft_mode: str = "twosided"
    layout: str = "joined"
    n_levels: int = 256
    tol: float = 1e-3
    max_iter: int = 100
    split_eps: float = 1e-2
    shift_rounds: int = 0
    final_tol: float | None = None
    random_state: int | np.random.Generator | None = None

    _transformer = True  # for scikit-learn's tags: symbols out, not scores

    def __post_init__(self) -> None:
        self._check_settings()

    def _check_settings(self) -> None:
        """Checked at construction and again by `fit` (`set_params` does not check)."""
        if not is_int(self.window) or self.window < 2:
            raise ValueError(f"window must be an integer >= 2, got {self.window!r}")
        if self.hop is not None and (not is_int(self.hop) or self.hop < 1):
            raise ValueError(f"hop must be None or an integer >= 1, got {self.hop!r}")
        for field, value, allowed in (
            ("spectrum", self.spectrum, SPECTRA),
            ("fft_mode", self.fft_mode, FFT_MODES),
            ("layout", self.layout, LAYOUTS),
        ):
            if value not in allowed:
                raise ValueError(f"{field} must be one of {allowed}, got {value!r}")
        # Fails now, not at fit, on a bad LBG setting.
        self._lbg(None)

    @property
    def effective_hop(self) -> int:
        """The hop in use: `hop`, or half the window."""
        return self.window // 2 if self.hop is None else self.hop

    def n_windows(self, t: int) -> int:
        """Symbols (windows) from t samples: floor((t - window) / hop) + 1, 0 if t < window."""
        return n_windows(t, self.window, self.effective_hop)

    def fit(self, X: list[np.ndarray], y=None) -> SymbolEncoder:
        """Fit the normalizer and the codebook(s) on the source trajectories X, a list
        of (t, d) arrays (``y`` is ignored: there for scikit-learn's pipelines)."""
        self._fit(X)
        return self

    def transform(self, X: list[np.ndarray]) -> list[np.ndarray]:
        """Symbols of each trajectory of X (a list, as a scikit-learn transformer takes a
        batch): (T,) joined or (T, d) streams each. All are checked before any is
        encoded. One trajectory: ``encode``."""
        self._check_fitted()
        checked = check_trajectories(X, self.window, self.n_dims_)
        spectra = [self._spectra(x, i) for i, x in enumerate(checked)]
        return [self._encode(s, i) for i, s in enumerate(spectra)]

    def encode(self, trajectory: np.ndarray) -> np.ndarray:
        """Symbols of one (t, d) trajectory: shape (T,) joined, (T, d) streams."""
        return self.transform([trajectory])[0]

    def features(self, trajectories: list[np.ndarray]) -> list[np.ndarray]:
        """Each trajectory's window vectors before quantization, (T, d * F): what the
        codebooks see, for a model of windows that needs no symbols (a baseline)."""
        self._check_fitted()
        checked = check_trajectories(trajectories, self.window,
                                     self.n_dims_)
        spectra = [self._spectra(x, i) for i, x in enumerate(checked)]
        return [s.reshape(len(s), -1) for s in spectra]

    def fit_transform(self, X: list[np.ndarray], y=None) -> list[np.ndarray]:
        """Fit on the trajectories and return their symbols (as ``fit(X).transform(X)``)."""
        return [self._encode(s, i) for i, s in enumerate(self._fit(X))]

    def _fit(self, trajectories):
        self._check_settings()
        # Checked here, not at construction: LBG itself allows one level (a config
        # layer may check it earlier, with its own key).
        if not is_int(self.n_levels) or self.n_levels < 2:
            raise ValueError(f"n_levels must be an integer >= 2 (one codeword gives every "
                             f"window the same symbol), got {self.n_levels!r}")
        checked = check_trajectories(trajectories, self.window)
        self.__dict__.pop("codebooks_", None)  # a failed refit leaves the encoder unfitted
        self.n_dims_ = checked[0].shape[1]
        self.normalizer_ = Normalizer().fit(checked)
        spectra = [self._spectra(x, i) for i, x in enumerate(checked)]
        pooled = np.concatenate(spectra, axis=0)  # (sum T, d, F)
        if self.layout == "joined":
            groups = [pooled.reshape(len(pooled), -1)]
        else:
            groups = [pooled[:, r, :] for r in range(self.n_dims_)]
        rngs = np.random.default_rng(self.random_state).spawn(len(groups))
        codebooks = []
        for r, (rng, X) in enumerate(zip(rngs, groups)):
            try:
                codebooks.append(self._lbg(rng).fit(X))
            except ValueError as err:
                name = "the joined spectra" if self.layout == "joined" else f"stream {r}"
                raise ValueError(f"codebook of {name}: {err}; lower n_levels or fit on "
                                 "more (or more varied) trajectories") from err
        self.codebooks_ = codebooks
        self.n_streams_ = len(groups)
        sizes = [len(cb.codebook_) for cb in self.codebooks_]
        self.n_symbols_ = sizes[0] if self.layout == "joined" else sizes
        return spectra

    def _lbg(self, rng) -> LBG:
        return LBG(self.n_levels, self.tol, self.max_iter, self.split_eps, rng,
                   final_tol=self.final_tol, shift_rounds=self.shift_rounds)

    def _spectra(self, x, i: int):
        """Spectra of trajectory i, whose power or amplitude must not overflow."""
        with np.errstate(over="ignore"):  # an overflow is the error below
            spectra = short_time_spectra(self.normalizer_.transform(x), self.window,
                                         self.effective_hop, self.spectrum, self.fft_mode)
        if not np.isfinite(spectra).all():
            raise ValueError(
                f"trajectory {i}: its {self.spectrum} spectra overflow (largest normalized "
                f"value {np.abs(self.normalizer_.transform(x)).max():.3g}); its values are "
                "far outside the source's range (other units?)"
            )
        return spectra

    def _encode(self, spectra, i: int):
        try:
            if self.layout == "joined":
                return self.codebooks_[0].encode(spectra.reshape(len(spectra), -1))
            return np.stack([cb.encode(spectra[:, r, :])
                             for r, cb in enumerate(self.codebooks_)], 1)
        except ValueError as err:
            raise ValueError(f"trajectory {i} (rows are its windows): {err}") from err

    def _check_fitted(self) -> None:
        if not hasattr(self, "codebooks_"):
            raise not_fitted("SymbolEncoder is not fitted: call fit(trajectories) first")


def check_trajectories(
    trajectories, window: int, n_dims: int | None = None
) -> list[np.ndarray]:
    """Validate a list of (t, d) trajectories and return them as float arrays.

    Raises TypeError for a non-list, or a non-numeric, complex or masked trajectory;
    ValueError for an empty list, a trajectory that is not 2-D or has no column, a
    dimension that differs from `n_dims` (or from the first trajectory's), fewer
    samples than `window`, or a NaN / infinite sample; each message names the
    trajectory index.
    """
    if isinstance(trajectories, np.ndarray) or not isinstance(trajectories, (list, tuple)):
        raise TypeError(
            "trajectories must be a list of (t, d) arrays, got "
            f"{type(trajectories).__name__}; wrap a single trajectory in a list (an "
            "array is not read as a batch of its rows: that would make t trajectories "
            "of d samples; SymbolEncoder.encode(x) takes one trajectory)"
        )
    if len(trajectories) == 0:
        raise ValueError("trajectories is an empty list")
    checked = []
    for i, x in enumerate(trajectories):
        if isinstance(x, np.ma.MaskedArray):
            raise TypeError(f"trajectory {i} is a masked array; the encoder does not model "
                            "missing samples: fill them or cut the trajectory there")
        if np.iscomplexobj(x):
            raise TypeError(f"trajectory {i} is complex; the encoder takes real signals "
                            "(pass the real part, or the magnitude, as you intend)")
        try:
            x = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as err:
            raise TypeError(f"trajectory {i} is not a numeric array: {err}") from err
        if x.ndim != 2 or x.shape[1] == 0:
            raise ValueError(f"trajectory {i} must be a (t, d) array with d >= 1, got shape {x.shape}")
        expected = checked[0].shape[1] if n_dims is None and checked else n_dims
        if expected is not None and x.shape[1] != expected:
            raise ValueError(f"trajectory {i} has {x.shape[1]} dimensions, expected {expected}")
        if x.shape[0] < window:
            raise ValueError(
                f"trajectory {i} has {x.shape[0]} samples, fewer than the window of {window}"
            )
        bad = np.argwhere(~np.isfinite(x))
        if len(bad):
            sample, dim = bad[0]
            raise ValueError(
                f"trajectory {i} has a non-finite value {x[sample, dim]} at sample {sample}, "
                f"dimension {dim}"
            )
        checked.append(x)
    return checked
