"""Online monitoring of a live symbol stream by a skill HMM (paper 001, "correction").

A monitor turns each window's symbol into an anomaly score that uses only the past
(causal), normalizes it, and raises an alarm when a statistic of the normalized scores
crosses a threshold. `MistakeMonitor` holds the choices side by side:

- ``increment``: ``-log P(o_t | o_1 .. o_{t-1}, lambda)``, the forward score's fall;
- ``likelihood_ratio``: the same against a background model of all motion, an ergodic
  HMM on the same sequences (one state: the symbols' frequencies), as in speaker
  verification: a window that is rare everywhere is not a mistake of this task;
- ``state``: how unlikely the window is for the state the operation is in now:
  ``-sum_j P(q_t = j | o_1 .. o_{t-1}) z_j(o_t)``, with ``z_j`` the log output
  probability standardized by its mean and spread over the windows state j explains;
- ``state_duration``: ``state`` under the HMM with a duration model of each state
  (`with_durations`: a chain of sub-states sharing the state's outputs).

Scores are standardized by their training median and MAD; the alarm statistic is the
score itself (``alarm="window"``) or a one-sided CUSUM ``g_t = max(0, g_{t-1} + z_t -
drift)`` (``alarm="cusum"``). The threshold comes without labels: the least that raises
at most ``alarms_per_minute`` alarms on the training sequences: sequences of normal
operation, so that every alarm counted there is a false one.

`MahalanobisMonitor` is the baseline that needs no HMM: each window's distance from the
normal windows, with the same standardization, alarm and threshold.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from hmmskill._estimator import not_fitted
from hmmskill.hmm import DiscreteHMM
from hmmskill.similarity import split_subsequences

DETECTORS = ("increment", "likelihood_ratio", "state", "state_duration")
ALARMS = ("window", "cusum")


def alarm_starts(flags: np.ndarray) -> np.ndarray:
    """First window of each run of consecutive flagged windows (one alarm per run)."""
    flags = np.asarray(flags, dtype=bool)
    return np.flatnonzero(flags & ~np.concatenate([[False], flags[:-1]]))


def window_end_samples(n_windows: int, window: int, hop: int) -> np.ndarray:
    """The last sample of each window: when a live monitor first knows its symbol."""
    return np.arange(n_windows) * hop + window - 1


def subsequence_scores(hmm, symbols: np.ndarray, length: int, hop: int, window: int):
    """log P per symbol of consecutive ``length``-symbol pieces of one run (a score over
    time), and the sample at the centre of each, so that it sits beside the signal."""
    pieces = split_subsequences(symbols, length)
    sizes = np.array([len(p) for p in pieces])
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])  # pieces follow each other
    centres = ((first + (sizes - 1) / 2) * hop + window / 2).round().astype(int)
    return hmm.score_many(pieces) / sizes, centres


def score_alarms(alarm_ends, onsets, tolerance_samples: int):
    """(detected per onset, delay per detected onset in samples, false alarm count).

    An onset is detected by an alarm whose window ends within ``tolerance_samples``
    after it; an alarm that detects no onset is a false alarm.
    """
    alarm_ends, onsets = np.asarray(alarm_ends), np.asarray(onsets)
    gap = alarm_ends[None, :] - onsets[:, None]  # (onsets, alarms)
    hits = (gap >= 0) & (gap <= tolerance_samples)
    delays = [int(gap[i, hits[i]].min()) for i in range(len(onsets)) if hits[i].any()]
    return hits.any(axis=1), delays, int((~hits.any(axis=0)).sum())


def with_durations(hmm: DiscreteHMM, sequences, max_substates: int = 8) -> DiscreteHMM:
    """The HMM with a duration model of its states (an expanded-state HMM).

    Each state's dwell times on the training sequences' Viterbi paths give a negative
    binomial by moments (mean m, variance v: k = m^2 / (m + v) sub-states in a chain,
    each staying with p = 1 - k / m); the sub-states share the state's outputs and the
    last one leaves as the state did (its transitions, renormalized without the
    self-loop). An absorbing state stays one absorbing sub-state. The geometric dwell
    of a plain HMM state is the case k = 1.
    """
    runs = [[] for _ in range(hmm.n_states)]
    for seq in sequences:
        path = hmm.viterbi(seq)[1]
        cuts = np.flatnonzero(np.diff(path)) + 1
        for piece in np.split(path, cuts):
            runs[piece[0]].append(len(piece))
    A = hmm.transmat_
    sizes, stays = [], []
    for j in range(hmm.n_states):
        d = np.asarray(runs[j], float)
        if A[j, j] >= 1.0 or len(d) < 2:  # absorbing, or too few visits to estimate
            sizes.append(1)
            stays.append(A[j, j])
            continue
        m, v = d.mean(), d.var()
        k = int(np.clip(np.round(m * m / (m + v)), 1, max_substates))
        sizes.append(k)
        stays.append(max(0.0, 1.0 - k / m))
    first = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    n = int(np.sum(sizes))
    trans, start = np.zeros((n, n)), np.zeros(n)
    for j, (k, p) in enumerate(zip(sizes, stays)):
        start[first[j]] = hmm.startprob_[j]
        for i in range(first[j], first[j] + k):
            trans[i, i] = p
            if i < first[j] + k - 1:
                trans[i, i + 1] = 1.0 - p
        last = first[j] + k - 1
        leave = A[j].copy()
        leave[j] = 0.0
        if leave.sum() > 0:
            trans[last, first] += (1.0 - p) * leave / leave.sum()
        else:
            trans[last, last] = 1.0
    parent = np.repeat(np.arange(hmm.n_states), sizes)
    # numpy kernels: the compiled ones are generated per state count, and the count
    # changes with every fit, so each would be compiled anew (seconds, for one use).
    expanded = DiscreteHMM(n, list(hmm.alphabet_sizes), "ergodic", backend="numpy")
    expanded.startprob_, expanded.transmat_ = start, trans
    expanded.emissionprob_ = [np.asarray(B)[parent] for B in hmm.emissionprob_]
    expanded.parent_ = parent
    return expanded


def _robust_scale(x: np.ndarray) -> tuple[float, float]:
    """Median and MAD (scaled to a normal's s.d.) of x; the s.d. if the MAD is zero."""
    centre = float(np.median(x))
    scale = 1.4826 * float(np.median(np.abs(x - centre)))
    if not scale > 0:
        scale = float(np.std(x))
    return centre, scale if scale > 0 else 1.0


def budget_threshold(statistics, minutes: float, alarms_per_minute: float) -> float:
    """The least threshold h at which ``statistic > h`` starts at most
    ``alarms_per_minute`` alarms a minute over these sequences (exact: an alarm starts at
    t for every h in [s_{t-1}, s_t)). The largest value starts none, so some h is always
    within a budget >= 0."""
    if not (minutes > 0 and alarms_per_minute >= 0):
        raise ValueError(f"minutes must be > 0 and alarms_per_minute >= 0, got {minutes!r} "
                         f"and {alarms_per_minute!r}")
    if not any(len(s) for s in statistics):
        raise ValueError("budget_threshold needs at least one statistic")
    prev = np.concatenate([np.concatenate([[-np.inf], s[:-1]]) for s in statistics])
    cur = np.concatenate(statistics)
    rising = prev < cur
    prev, cur = np.sort(prev[rising]), np.sort(cur[rising])
    candidates = np.unique(np.concatenate([cur, prev[np.isfinite(prev)]]))
    starts = (np.searchsorted(prev, candidates, side="right")
              - np.searchsorted(cur, candidates, side="right"))
    ok = starts <= alarms_per_minute * minutes
    return float(candidates[np.argmax(ok)])


def _check_alarm(alarm: str, drift: float, alarms_per_minute: float) -> None:
    """The alarm settings both monitors share, checked with the offending value named."""
    if alarm not in ALARMS:
        raise ValueError(f"alarm must be one of {ALARMS}, got {alarm!r}")
    if not drift >= 0:
        raise ValueError(f"drift must be >= 0, got {drift!r}")
    if not alarms_per_minute > 0:
        raise ValueError(f"alarms_per_minute must be > 0, got {alarms_per_minute!r}")


def _calibrate(monitor, raw, minutes: float):
    """A monitor's normalization (``centre_``, ``scale_``) and budget threshold from its
    raw scores of normal sequences lasting ``minutes``; returns the monitor."""
    monitor.centre_, monitor.scale_ = _robust_scale(np.concatenate(raw))
    monitor.threshold_ = budget_threshold([monitor._statistic(r) for r in raw], minutes,
                                          monitor.alarms_per_minute)
    return monitor


def cusum(z: np.ndarray, drift: float) -> np.ndarray:
    """One-sided CUSUM ``g_t = max(0, g_{t-1} + z_t - drift)``, g_{-1} = 0."""
    out, g = np.empty(len(z)), 0.0
    for t, value in enumerate(z):
        g = max(0.0, g + value - drift)
        out[t] = g
    return out


class MistakeMonitor:
    """Flags the windows of a live symbol stream that the skill HMM finds unlikely.

    Parameters
    ----------
    detector : one of ``DETECTORS`` (see the module's docstring).
    alarm : ``"window"`` (the standardized score itself) or ``"cusum"``.
    drift : the CUSUM's allowance per window, in standardized units.
    alarms_per_minute : the label-free budget that sets the threshold on the training
        sequences (alarms, true or false, per minute of operation).
    background_states : states of the ergodic background model (``likelihood_ratio``).
    max_substates : most sub-states of a state's duration chain (``state_duration``).
    random_state : seed of the background model's initial transitions.

    Learned by ``fit``: ``model_`` (the HMM scored: the skill HMM, or its duration
    expansion), ``background_``, ``state_mean_`` / ``state_sd_`` (of log b_j),
    ``centre_`` / ``scale_`` (of the raw score), ``threshold_``.
    """

    def __init__(self, detector: str = "increment", alarm: str = "cusum", drift: float = 1.0,
                 alarms_per_minute: float = 1.0, background_states: int = 1,
                 max_substates: int = 8, random_state: int | None = 0):
        if detector not in DETECTORS:
            raise ValueError(f"detector must be one of {DETECTORS}, got {detector!r}")
        _check_alarm(alarm, drift, alarms_per_minute)
        if background_states < 1 or max_substates < 1:
            raise ValueError("background_states and max_substates must be >= 1, got "
                             f"{background_states!r} and {max_substates!r}")
        self.detector = detector
        self.alarm = alarm
        self.drift = drift
        self.alarms_per_minute = alarms_per_minute
        self.background_states = background_states
        self.max_substates = max_substates
        self.random_state = random_state

    def fit(self, hmm: DiscreteHMM, sequences, minutes: float) -> MistakeMonitor:
        """Learn the background, the state statistics, the normalization and the
        threshold from training ``sequences`` (no labels) lasting ``minutes`` in all."""
        if not minutes > 0:
            raise ValueError(f"minutes must be > 0, got {minutes!r}")
        sequences = list(sequences)
        self.model_ = (with_durations(hmm, sequences, self.max_substates)
                       if self.detector == "state_duration" else hmm)
        if self.detector == "likelihood_ratio":
            self.background_ = DiscreteHMM(
                self.background_states, list(hmm.alphabet_sizes), "ergodic",
                random_state=self.random_state, backend=hmm.backend)
            self.background_.fit(sequences, n_iter=20, floor=1e-4)
        if self.detector.startswith("state"):
            filtered = [self.model_.forward_filter(s) for s in sequences]
            gamma = self.model_.predict_proba(sequences)
            logb = np.log(np.maximum(np.concatenate([f[2] for f in filtered]), 1e-300))
            weight = gamma.sum(axis=0)
            self.state_mean_ = (gamma * logb).sum(axis=0) / np.maximum(weight, 1e-12)
            spread = (gamma * (logb - self.state_mean_) ** 2).sum(axis=0)
            self.state_sd_ = np.sqrt(spread / np.maximum(weight, 1e-12))
            self.state_sd_[~(self.state_sd_ > 0)] = 1.0
        return _calibrate(self, [self._raw(s) for s in sequences], minutes)

    def _raw(self, sequence) -> np.ndarray:
        predicted, increments, E = self.model_.forward_filter(sequence)
        if self.detector == "increment":
            return -increments
        if self.detector == "likelihood_ratio":
            return self.background_.log_increments(sequence) - increments
        z = (np.log(np.maximum(E, 1e-300)) - self.state_mean_) / self.state_sd_
        return -(predicted * z).sum(axis=1)

    def _statistic(self, raw: np.ndarray) -> np.ndarray:
        z = (raw - self.centre_) / self.scale_
        return cusum(z, self.drift) if self.alarm == "cusum" else z

    def statistics(self, sequence) -> np.ndarray:
        """The alarm statistic of every window of one sequence (each from its past)."""
        if not hasattr(self, "threshold_"):
            raise not_fitted("MistakeMonitor is not fitted: call fit(hmm, sequences, "
                               "minutes) first")
        return self._statistic(self._raw(sequence))

    def flags(self, sequence, threshold: float | None = None) -> np.ndarray:
        """Whether each window of one sequence is in alarm (statistic above threshold)."""
        return self.statistics(sequence) > (self.threshold_ if threshold is None
                                            else threshold)

    def is_alarm(self, sequence) -> bool:
        """Online: is the last window of this stream (all windows so far) in alarm?"""
        return bool(self.flags(sequence)[-1])


class MahalanobisMonitor:
    """A one-class model of window features, the baseline beside the HMM's monitors.

    The score of a window is the squared Mahalanobis distance of its feature vector
    (`SymbolEncoder.features`: what the codebook quantizes) from the mean of the normal
    windows, under their covariance plus ``ridge`` times its mean variance on the
    diagonal (a shrinkage that keeps it invertible when features are collinear, as
    overlapping windows make them). No memory of the past and no task stage: what it
    misses and the HMM's monitors see is what the HMM adds. Standardization, alarm and
    threshold are `MistakeMonitor`'s.

    Learned by ``fit``: ``mean_``, ``cholesky_`` (of the shrunk covariance),
    ``centre_`` / ``scale_``, ``threshold_``.
    """

    def __init__(self, alarm: str = "cusum", drift: float = 1.0,
                 alarms_per_minute: float = 1.0, ridge: float = 1e-3):
        _check_alarm(alarm, drift, alarms_per_minute)
        if not ridge > 0:
            raise ValueError(f"ridge must be > 0, got {ridge!r}")
        self.alarm, self.drift = alarm, drift
        self.alarms_per_minute, self.ridge = alarms_per_minute, ridge

    def fit(self, features, minutes: float) -> MahalanobisMonitor:
        """Learn the normal windows' mean and covariance, the normalization and the
        threshold from a list of (T, F) feature arrays lasting ``minutes`` in all."""
        if not minutes > 0:
            raise ValueError(f"minutes must be > 0, got {minutes!r}")
        features = [np.asarray(f, dtype=float) for f in features]
        pooled = np.concatenate(features)
        if pooled.ndim != 2 or len(pooled) < 2:
            raise ValueError(f"features must be (T, F) arrays with 2 or more windows in "
                             f"all, got pooled shape {pooled.shape}")
        self.mean_ = pooled.mean(axis=0)
        cov = np.atleast_2d(np.cov(pooled, rowvar=False))
        shrink = self.ridge * max(float(np.trace(cov)) / len(cov), 1e-12)
        self.cholesky_ = cho_factor(cov + shrink * np.eye(len(cov)))
        return _calibrate(self, [self._raw(f) for f in features], minutes)

    def _raw(self, features) -> np.ndarray:
        gap = np.asarray(features, dtype=float) - self.mean_
        return np.einsum("tf,tf->t", gap, cho_solve(self.cholesky_, gap.T).T)

    _statistic = MistakeMonitor._statistic

    def statistics(self, features) -> np.ndarray:
        """The alarm statistic of every window of one (T, F) feature array."""
        if not hasattr(self, "threshold_"):
            raise not_fitted("MahalanobisMonitor is not fitted: call fit(features, "
                               "minutes) first")
        return self._statistic(self._raw(features))
