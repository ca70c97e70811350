"""The signal side of Figure 3 of paper 000: normalize, then short-time spectra.

Arrays in, arrays out; validating a user's list of trajectories is the encoder's job
(`hmmskill.encoding`).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import ShortTimeFFT, get_window

from hmmskill._estimator import not_fitted

SPECTRA = ("amplitude", "power", "signed", "waveform", "relative_waveform")
#: The window features that keep the direction of motion: a window and its negative
#: have the same amplitude and power spectra, so those cannot tell a move up from the
#: same move down (a planted reversal, say).
SIGNED = ("signed", "waveform", "relative_waveform")
FFT_MODES = ("twosided", "onesided")

# Relative size under which a pooled std counts as zero: rounding alone leaves a
# constant signal's computed std near eps * |value|.
_ZERO_STD_RTOL = 1e-12


class Normalizer:
    """Per-dimension standardization fitted once on the source trajectories.

    `fit` pools every sample of every source trajectory and stores the mean and
    (population, ddof=0) std of each dimension; `transform` applies these same
    numbers to any trajectory, so that a model's trajectory is measured in the
    source's units (paper 000 normalizes "each dimension of the trajectory").

    Zero-variance rule: a dimension whose pooled std is at most 1e-12 times its
    largest absolute value is constant in the source (a relative rule, so the units
    do not matter); it is centred but not scaled (`scale_` = 1, `constant_` True),
    so the source maps to exact zeros and another trajectory keeps its deviations
    in raw units. A dimension whose mean or variance overflows is a ValueError.
    """

    def fit(self, trajectories: list[np.ndarray]) -> Normalizer:
        """Learn `mean_`, `scale_` and `constant_` from a list of (t, d) arrays."""
        if len(trajectories) == 0:
            raise ValueError("trajectories is empty: nothing to fit the normalizer on")
        pooled = np.concatenate([np.asarray(x, dtype=float) for x in trajectories], axis=0)
        if pooled.ndim != 2:
            raise ValueError(f"trajectories must be (t, d) arrays, got pooled shape {pooled.shape}")
        with np.errstate(over="ignore", invalid="ignore"):
            mean, std = pooled.mean(axis=0), pooled.std(axis=0)
        overflow = np.flatnonzero(~np.isfinite(mean) | ~np.isfinite(std))
        if len(overflow):
            d = int(overflow[0])
            sample = int(np.argmax(np.abs(pooled[:, d])))
            lengths = np.cumsum([len(x) for x in trajectories])
            i = int(np.searchsorted(lengths, sample, side="right"))
            raise ValueError(
                f"dimension {d}: its mean or variance overflows (trajectory {i}, sample "
                f"{sample - (lengths[i - 1] if i else 0)} is {pooled[sample, d]:.3g}); "
                "rescale it or remove the outlier"
            )
        self.mean_ = mean
        limit = _ZERO_STD_RTOL * np.abs(pooled).max(axis=0)
        self.constant_ = std <= limit
        self.scale_ = np.where(self.constant_, 1.0, std)
        self.n_dims_ = pooled.shape[1]
        return self

    def transform(self, x: np.ndarray) -> np.ndarray:
        """Return (x - mean_) / scale_ for one (t, d) trajectory."""
        if not hasattr(self, "mean_"):
            raise not_fitted("Normalizer is not fitted: call fit(trajectories) first")
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_dims_:
            raise ValueError(
                f"expected a (t, {self.n_dims_}) trajectory, got shape {x.shape}"
            )
        return (x - self.mean_) / self.scale_


def n_windows(t: int, window: int, hop: int) -> int:
    """Number of whole windows in t samples: T = floor((t - K) / hop) + 1, 0 if t < K.

    With hop = K/2 this is int(2t/K) - 1: paper 000 writes T = int(2t/k), counting
    one more window than fits without padding; we never pad.
    """
    if t < window:
        return 0
    return (t - window) // hop + 1


def n_coefficients(window: int, fft_mode: str) -> int:
    """Coefficients per window and dimension: K two-sided, K // 2 + 1 one-sided."""
    if fft_mode not in FFT_MODES:
        raise ValueError(f"fft_mode must be one of {FFT_MODES}, got {fft_mode!r}")
    return window if fft_mode == "twosided" else window // 2 + 1


def short_time_spectra(
    x: np.ndarray,
    window: int = 16,
    hop: int | None = None,
    spectrum: str = "amplitude",
    fft_mode: str = "twosided",
) -> np.ndarray:
    """Short-time spectra (or window features) of each dimension of a (t, d) signal:
    shape (T, d, F).

    Window p covers samples [p * hop, p * hop + K) (no padding, see `n_windows`),
    is multiplied by a periodic Hamming window w of K points and Fourier
    transformed without scaling: X_p[f] = sum_k w[k] x[p hop + k] exp(-2 pi i f k / K),
    which is `np.fft.fft(w * segment)`. `spectrum` "amplitude" keeps |X| (paper
    001), "power" keeps |X|^2 (paper 000). `fft_mode` "twosided" keeps all K
    values |X_0..X_{K-1}|: paper 001's "16 FFT amplitude values form a
    16-dimensional vector" for a 16-point window, redundant for a real signal
    since |X_f| = |X_{K-f}| (so a Euclidean codebook weights the mirrored bins
    twice); "onesided" keeps the K // 2 + 1 distinct ones.
    scipy.signal.stft would divide X by sum(w) (its "magnitude" scaling).

    The features of ``SIGNED`` keep the sign of the motion, which |X| loses (x and -x
    have one amplitude spectrum): "signed" keeps Re X and Im X of the bins that
    `fft_mode` names (2F values: X_f itself, so x and -x differ); "waveform" the K
    samples of the window as they are (no FFT, no Hamming window; `fft_mode` does
    not apply); "relative_waveform" those samples less the window's first, so that
    a window holds the shape and direction of the motion but not where it happened.
    """
    hop = window // 2 if hop is None else hop
    if window < 2:
        raise ValueError(f"window must be at least 2 samples, got {window}")
    if hop < 1:
        raise ValueError(f"hop must be at least 1 sample, got {hop}")
    if spectrum not in SPECTRA:
        raise ValueError(f"spectrum must be one of {SPECTRA}, got {spectrum!r}")
    if fft_mode not in FFT_MODES:
        raise ValueError(f"fft_mode must be one of {FFT_MODES}, got {fft_mode!r}")
    x = np.asarray(x, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"x must be a (t, d) array, got shape {x.shape}")
    n_win = n_windows(x.shape[0], window, hop)
    if n_win == 0:
        raise ValueError(f"signal of {x.shape[0]} samples is shorter than the window {window}")
    if spectrum in ("waveform", "relative_waveform"):
        starts = np.arange(n_win) * hop
        frames = x[starts[:, None] + np.arange(window)]  # (T, K, d), a gather, no copy loop
        if spectrum == "relative_waveform":
            frames = frames - frames[:, :1]
        return np.ascontiguousarray(frames.transpose(0, 2, 1))
    # phase_shift=None keeps the plain FFT phase; k_offset = m_num_mid makes slice p
    # start at sample p * hop instead of being centred there.
    stft = ShortTimeFFT(
        get_window("hamming", window), hop=hop, fs=1.0,
        fft_mode=fft_mode, scale_to=None, phase_shift=None,
    )
    z = stft.stft(x.T, p0=0, p1=n_win, k_offset=stft.m_num_mid)  # (d, F, T)
    if spectrum == "signed":
        return np.ascontiguousarray(np.concatenate([z.real, z.imag], axis=1).transpose(2, 0, 1))
    mag = np.abs(z)
    if spectrum == "power":
        mag = mag**2
    return np.ascontiguousarray(mag.transpose(2, 0, 1))
