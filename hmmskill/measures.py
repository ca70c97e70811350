"""Measures to set beside sigma (paper 000, Eq. 7) when judging how alike two processes are.

Sigma and its symmetric form live in ``hmmskill.similarity``; this module adds what a
user could compute instead, so that a study can ask which one follows a known, graded
difference best:

- ``log_likelihood_per_symbol``: the mean natural log probability per symbol under one
  HMM (Eq. 6's log; sigma without the source's own term in the denominator);
- ``juang_rabiner_distance``: the distance between two HMMs of Juang and Rabiner (1985),
  ``D(l1, l2) = (log P(O2 | l2) - log P(O2 | l1)) / T`` with ``O2`` sampled from ``l2``,
  symmetrized as ``(D(l1, l2) + D(l2, l1)) / 2``;
- ``histogram_distance``: the Jensen-Shannon distance between the symbol frequencies of
  two sequence sets; it ignores temporal order, so it shows what the HMM adds;
- ``paired_rms``: the RMS difference between two trajectories run on the same input,
  each column over the reference's spread (the static error paper 000 argues against);
- ``agreement_with_level`` and ``nearest_source_accuracy``: how a measure tracks a
  graded degradation, and how well it names the source of a held-out recording.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.distance import jensenshannon
from scipy.stats import spearmanr

from ._estimator import is_int
from .hmm import DiscreteHMM
from .similarity import normalized_probability


def log_likelihood_per_symbol(hmm: DiscreteHMM, sequences: Sequence[np.ndarray]) -> float:
    """Natural log of Eq. 6's per-symbol probability, pooled over ``sequences``."""
    return float(np.log(normalized_probability(hmm, sequences)))


def sample_sequences(hmm: DiscreteHMM, n_sequences: int, length: int,
                     random_state=None) -> list[np.ndarray]:
    """``n_sequences`` symbol sequences of ``length`` drawn from ``hmm``.

    A left-right HMM runs through its states once, so it is sampled as many sequences
    of the length it was trained on, not as one long one (which would sit in the last
    state).
    """
    for name, value in (("n_sequences", n_sequences), ("length", length)):
        if not is_int(value) or value < 1:
            raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    rng = np.random.default_rng(random_state)
    return [hmm.sample(length, rng)[0] for _ in range(n_sequences)]


def juang_rabiner_distance(hmm_a: DiscreteHMM, hmm_b: DiscreteHMM,
                           samples_a: Sequence[np.ndarray],
                           samples_b: Sequence[np.ndarray]) -> float:
    """Symmetrized Juang-Rabiner distance, from sequences sampled from each HMM.

    ``samples_a`` must come from ``hmm_a`` and ``samples_b`` from ``hmm_b`` (see
    ``sample_sequences``); each direction is ``(log P(O_b | b) - log P(O_b | a)) / T``
    pooled over the samples. 0 for the same HMM; not bounded above.
    """
    d_ab = (log_likelihood_per_symbol(hmm_b, samples_b)
            - log_likelihood_per_symbol(hmm_a, samples_b))
    d_ba = (log_likelihood_per_symbol(hmm_a, samples_a)
            - log_likelihood_per_symbol(hmm_b, samples_a))
    return float(0.5 * (d_ab + d_ba))


def symbol_histogram(sequences: Sequence[np.ndarray], n_symbols: int) -> np.ndarray:
    """Relative frequency of each of ``n_symbols`` symbols over all the sequences."""
    if not is_int(n_symbols) or n_symbols < 1:
        raise ValueError(f"n_symbols must be an int >= 1, got {n_symbols!r}")
    pooled = np.concatenate([np.asarray(s).ravel() for s in sequences])
    if pooled.size == 0:
        raise ValueError("sequences hold no symbols")
    if pooled.min() < 0 or pooled.max() >= n_symbols:
        raise ValueError(f"symbols must lie in [0, {n_symbols}), got "
                         f"[{pooled.min()}, {pooled.max()}]")
    counts = np.bincount(pooled.astype(np.int64), minlength=n_symbols)
    return counts / counts.sum()


def histogram_distance(sequences_a: Sequence[np.ndarray], sequences_b: Sequence[np.ndarray],
                       n_symbols: int) -> float:
    """Jensen-Shannon distance (base 2, in [0, 1]) between the two sets' symbol frequencies."""
    return float(jensenshannon(symbol_histogram(sequences_a, n_symbols),
                               symbol_histogram(sequences_b, n_symbols), base=2))


def paired_rms(trajectory: np.ndarray, reference: np.ndarray) -> float:
    """RMS of ``trajectory - reference`` per column over the reference's std, averaged.

    Both (t, d) (or (t,)) and run on the same input; the shorter length is used.
    """
    x, r = (np.asarray(a, dtype=float) for a in (trajectory, reference))
    x, r = (a[:, None] if a.ndim == 1 else a for a in (x, r))
    if x.shape[1] != r.shape[1]:
        raise ValueError(f"trajectory has {x.shape[1]} columns, reference {r.shape[1]}")
    n = min(len(x), len(r))
    spread = r[:n].std(axis=0)
    if n < 2 or not (spread > 0).all():
        raise ValueError("the reference needs >= 2 samples and a spread in every column")
    return float(np.mean(np.sqrt(np.mean((x[:n] - r[:n]) ** 2, axis=0)) / spread))


def agreement_with_level(levels: Sequence[float], distances: Sequence[float]
                         ) -> tuple[float, bool]:
    """Spearman of a distance-like measure with the degradation level, and whether it
    rises strictly with every step of the level (levels sorted ascending first).

    Similarity-like measures (sigma) should be negated before they come here.
    """
    levels = np.asarray(levels, dtype=float)
    distances = np.asarray(distances, dtype=float)
    if levels.shape != distances.shape or levels.ndim != 1 or len(levels) < 3:
        raise ValueError("levels and distances must be 1-D of one length >= 3, got "
                         f"{levels.shape} and {distances.shape}")
    order = np.argsort(levels, kind="stable")
    rho = spearmanr(levels, distances).statistic
    return float(rho), bool(np.all(np.diff(distances[order]) > 0))


def nearest_source_accuracy(scores: np.ndarray, truth: Sequence[int],
                            larger_is_closer: bool) -> float:
    """Accuracy of naming each recording's source as the one it scores closest to.

    ``scores[i, s]`` compares held-out recording i with source s; ``truth[i]`` is the
    index of the source that produced recording i.
    """
    scores = np.asarray(scores, dtype=float)
    truth = np.asarray(truth)
    if scores.ndim != 2 or truth.shape != (len(scores),):
        raise ValueError(f"scores must be (recordings, sources) and truth one index per "
                         f"recording, got {scores.shape} and {truth.shape}")
    if not np.isfinite(scores).all():
        raise ValueError("scores must be finite")
    return float(np.mean(nearest_sources(scores, larger_is_closer) == truth))


def nearest_sources(scores: np.ndarray, larger_is_closer: bool) -> np.ndarray:
    """The source each recording scores closest to (``scores[i, s]``, recordings x sources)."""
    scores = np.asarray(scores, dtype=float)
    return scores.argmax(axis=1) if larger_is_closer else scores.argmin(axis=1)
