"""Stochastic similarity between symbol sequences (paper 000, section 2.2, Eqs. 6-7).

``P(O, T, lambda) = 10 ** (log10 P(O | lambda) / T)`` is the probability per symbol
(Eq. 6); pooled over several sequences, the logs and the lengths are summed. The seed's
similarity (Eq. 7) compares another process's sequences with the source's own under the
HMM trained on the source: ``sigma = P(O_V, T_V, lambda_U) / P(O_U, T_U, lambda_U)``. The
authors' later symmetric form uses an HMM trained on each side:
``sqrt(P_VU P_UV / (P_UU P_VV))``, where ``P_XY`` is X's sequences under Y's HMM.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy.stats import norm, t

from ._estimator import is_int
from .hmm import DiscreteHMM


def _log_per_symbol(hmm: DiscreteHMM, sequences: Sequence[np.ndarray], name: str) -> float:
    """Natural log of the per-symbol probability, pooled over the sequences; ``name``
    names the set in errors."""
    loglik = hmm.score_many(sequences, name=name)
    return float(loglik.sum() / sum(len(s) for s in sequences))


def normalized_probability(hmm: DiscreteHMM, sequences: Sequence[np.ndarray]) -> float:
    """Eq. 6 of paper 000, pooled: ``10 ** (sum log10 P(O|lambda) / sum T)``."""
    return float(np.exp(_log_per_symbol(hmm, sequences, "sequences")))


def stochastic_similarity(
    hmm_u: DiscreteHMM,
    source_sequences: Sequence[np.ndarray],
    other_sequences: Sequence[np.ndarray],
) -> float:
    """Eq. 7 of paper 000: sigma of ``other`` against the source that trained ``hmm_u``."""
    return float(np.exp(_log_per_symbol(hmm_u, other_sequences, "other_sequences")
                        - _log_per_symbol(hmm_u, source_sequences, "source_sequences")))


def symmetric_similarity(
    hmm_u: DiscreteHMM,
    hmm_v: DiscreteHMM,
    sequences_u: Sequence[np.ndarray],
    sequences_v: Sequence[np.ndarray],
) -> float:
    """``sqrt(P_VU P_UV / (P_UU P_VV))``: symmetric in U and V, 1 for identical processes."""
    log = (_log_per_symbol(hmm_u, sequences_v, "sequences_v")
           + _log_per_symbol(hmm_v, sequences_u, "sequences_u")
           - _log_per_symbol(hmm_u, sequences_u, "sequences_u")
           - _log_per_symbol(hmm_v, sequences_v, "sequences_v"))
    return float(np.exp(0.5 * log))


def similarity_matrix(
    hmms: Mapping[str, DiscreteHMM], sequences: Mapping[str, Sequence[np.ndarray]]
) -> pd.DataFrame:
    """Table 2 of paper 000: sigma of every named sequence set under every named HMM.

    Rows are the compared sequences, columns the HMMs; each HMM's name must also name
    the sequences it was trained on (its source), whose row then reads 1 in its column.
    """
    missing = [name for name in hmms if name not in sequences]
    if missing:
        raise ValueError(
            f"no source sequences for HMM(s) {missing}: each HMM's name must also be a key "
            f"of sequences (got {list(sequences)})"
        )
    table = pd.DataFrame(index=list(sequences), columns=list(hmms), dtype=float)
    for u, hmm in hmms.items():
        source = _log_per_symbol(hmm, sequences[u], f"sequences[{u!r}]")
        for v, seqs in sequences.items():
            table.loc[v, u] = np.exp(_log_per_symbol(hmm, seqs, f"sequences[{v!r}]") - source)
    table.index.name = "compared"
    table.columns.name = "hmm"
    return table


def default_block(n_units: int) -> int:
    """``round(n ** (1/3))``, at least 1: the order of the block length that makes the
    moving-block bootstrap's error in a variance smallest (Hall, Horowitz and Jing 1995)."""
    return max(1, round(n_units ** (1 / 3)))


def bootstrap_log_per_symbol(
    loglik: np.ndarray,
    lengths: np.ndarray,
    n_boot: int = 1000,
    block: int | None = None,
    groups: np.ndarray | None = None,
    random_state=None,
    name: str = "groups",
) -> np.ndarray:
    """Moving-block bootstrap replicates of the pooled log of Eq. 6 of paper 000,
    ``sum(loglik) / sum(lengths)`` (natural log), over pieces: shape ``(n_boot,)``.

    The units resampled are the pieces in the order given, or whole recordings when
    ``groups`` labels each piece's recording (a recording's log-likelihoods and lengths
    are summed first). A replicate joins ``ceil(n / block)`` blocks of ``block``
    consecutive units, each block's start drawn uniformly from the ``n - block + 1``
    possible, and keeps the first ``n`` units (Kuensch 1989): dependence shorter than a
    block survives the resampling, where independent draws would break it and give too
    narrow an interval. ``block=1`` is the independent bootstrap, drawing exactly
    ``rng.integers(0, n, (n_boot, n))``; a block of ``n`` units or more makes every
    replicate the whole set. ``None`` (the default): ``round(n ** (1/3))`` pieces, or 1
    recording when ``groups`` is given (recordings are taken as independent). ``name``
    names ``groups`` in errors.

    Why ``n ** (1/3)``: a block must grow with ``n`` for the interval to hold under
    dependence, and slower than ``n`` for there to be blocks to draw; ``n ** (1/3)`` is
    the order that minimizes the error of the block bootstrap's variance (Hall, Horowitz
    and Jing 1995), and a rule in ``n`` carries over between the studies' very different
    piece counts where a fixed number would not. It was chosen over fixed blocks and
    independent pieces on the development replications of ``study=toy``'s coverage rows
    only, not on its held-out ones.
    """
    if not is_int(n_boot) or n_boot < 1:
        raise ValueError(f"n_boot must be an int >= 1, got {n_boot!r}")
    if block is not None and (not is_int(block) or block < 1):
        raise ValueError(f"block must be an int >= 1 or None, got {block!r}")
    loglik, lengths = np.asarray(loglik, dtype=float), np.asarray(lengths, dtype=float)
    if loglik.ndim != 1 or len(loglik) == 0 or lengths.shape != loglik.shape:
        raise ValueError(f"loglik and lengths must be non-empty 1-d arrays of one shape, "
                         f"got {loglik.shape} and {lengths.shape}")
    if groups is not None:
        groups = np.asarray(groups)
        if groups.shape != loglik.shape:
            raise ValueError(f"{name} must label each of the {len(loglik)} pieces, got "
                             f"shape {groups.shape}")
        labels = np.unique(groups, return_inverse=True)[1].ravel()
        loglik, lengths = np.bincount(labels, loglik), np.bincount(labels, lengths)
    n = len(loglik)
    if block is None:
        block = 1 if groups is not None else default_block(n)
    block = min(block, n)
    rng = np.random.default_rng(random_state)
    starts = rng.integers(0, n - block + 1, size=(n_boot, -(-n // block)))
    idx = (starts[:, :, None] + np.arange(block)).reshape(n_boot, -1)[:, :n]
    return loglik[idx].sum(axis=1) / lengths[idx].sum(axis=1)


def bootstrap_similarity(
    hmm_u: DiscreteHMM,
    source_sequences: Sequence[np.ndarray],
    other_sequences: Sequence[np.ndarray],
    n_boot: int = 1000,
    confidence: float = 0.95,
    random_state=None,
    block: int | None = None,
    source_groups: np.ndarray | None = None,
    other_groups: np.ndarray | None = None,
) -> tuple[float, float, np.ndarray]:
    """Percentile bootstrap interval of sigma (Eq. 7 of paper 000), resampling blocks of
    consecutive subsequences, or whole recordings.

    Both sets are resampled (``bootstrap_log_per_symbol``); the HMM stays fixed (the
    interval covers the sampling of the compared data, not of training). Consecutive
    pieces of one recording are dependent, so they are drawn in blocks of ``block``
    (default ``round(n ** (1/3))`` of a set's ``n`` pieces; 1: the pieces as
    independent), or, when ``source_groups`` / ``other_groups`` label each piece's
    recording, as whole recordings (in blocks of ``block`` recordings, default 1). Each
    sequence is scored once, so a replicate costs only sums. Returns
    ``(low, high, replicates)``.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    rng = np.random.default_rng(random_state)

    def replicate_logs(seqs, name, groups):
        return bootstrap_log_per_symbol(hmm_u.score_many(seqs, name=name),
                                        [len(s) for s in seqs], n_boot, block, groups,
                                        rng, f"{name.removesuffix('sequences')}groups")

    source = replicate_logs(source_sequences, "source_sequences", source_groups)
    other = replicate_logs(other_sequences, "other_sequences", other_groups)
    replicates = np.exp(other - source)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(replicates, [alpha, 1 - alpha])
    return float(low), float(high), replicates


def bootstrap_symmetric_similarity(
    hmm_u: DiscreteHMM,
    hmm_v: DiscreteHMM,
    sequences_u: Sequence[np.ndarray],
    sequences_v: Sequence[np.ndarray],
    n_boot: int = 1000,
    confidence: float = 0.95,
    random_state=None,
    block: int | None = None,
    groups_u: np.ndarray | None = None,
    groups_v: np.ndarray | None = None,
) -> tuple[float, float, np.ndarray]:
    """Percentile bootstrap interval of ``symmetric_similarity``, resampled as
    ``bootstrap_similarity`` resamples (blocks of pieces, or whole recordings where
    ``groups_u`` / ``groups_v`` label them), both HMMs fixed. A replicate draws each set
    once and scores that same draw under both HMMs, so its four terms stay paired.
    Returns ``(low, high, replicates)``."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    seed_u, seed_v = np.random.SeedSequence(
        np.random.default_rng(random_state).integers(2**63)).spawn(2)

    def replicate_logs(hmm, seqs, seed, groups, name):
        return bootstrap_log_per_symbol(hmm.score_many(seqs, name=name),
                                        [len(s) for s in seqs], n_boot, block, groups,
                                        np.random.default_rng(seed),
                                        f"{name.removesuffix('sequences')}groups")

    log = (replicate_logs(hmm_u, sequences_v, seed_v, groups_v, "sequences_v")
           + replicate_logs(hmm_v, sequences_u, seed_u, groups_u, "sequences_u")
           - replicate_logs(hmm_u, sequences_u, seed_u, groups_u, "sequences_u")
           - replicate_logs(hmm_v, sequences_v, seed_v, groups_v, "sequences_v"))
    replicates = np.exp(0.5 * log)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(replicates, [alpha, 1 - alpha])
    return float(low), float(high), replicates


def expanded_interval(replicates: np.ndarray, confidence: float,
                      n_units: int) -> tuple[float, float]:
    """The expanded percentile interval of bootstrap ``replicates`` drawn from
    ``n_units`` resampled units (Hesterberg 2015): the quantiles at the level whose
    normal deviate is ``sqrt(n / (n - 1)) t_{n-1}`` rather than ``z``, so that the
    percentile interval's narrowness with few units (its variance is ``(n - 1) / n``
    of the sample's, and its tails are normal) is undone; with many units it is the
    percentile interval."""
    level = expanded_level(confidence, n_units)
    low, high = np.quantile(np.asarray(replicates, dtype=float), [level, 1 - level])
    return float(low), float(high)


def expanded_level(confidence: float, n_units: int) -> float:
    """The lower quantile level of ``expanded_interval`` (the upper is one less it)."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not is_int(n_units) or n_units < 2:
        raise ValueError(f"n_units must be an int >= 2, got {n_units!r}")
    tail = (1 - confidence) / 2
    return float(norm.sf(np.sqrt(n_units / (n_units - 1)) * t.ppf(1 - tail, n_units - 1)))


def split_subsequences(
    symbols: np.ndarray, length: int, min_length: int | None = None
) -> list[np.ndarray]:
    """Cut a long symbol sequence into consecutive pieces of ``length`` (section 4.1).

    A left-right HMM describes a process that runs through its states once, so a long
    recording is trained as many shorter sequences. A last piece shorter than
    ``min_length`` (default ``length // 2``) is dropped.
    """
    if not is_int(length) or length < 1:
        raise ValueError(f"subsequence length must be an int >= 1, got {length!r}")
    min_length = length // 2 if min_length is None else min_length
    if not is_int(min_length) or not 0 <= min_length <= length:
        raise ValueError(f"min_length must be an int in [0, length={length}], got {min_length!r}")
    symbols = np.asarray(symbols)
    pieces = [symbols[i:i + length] for i in range(0, len(symbols), length)]
    pieces = [p for p in pieces if len(p) >= max(1, min_length)]
    if not pieces:
        raise ValueError(
            f"a sequence of {len(symbols)} symbols gives no subsequence of at least "
            f"{max(1, min_length)} symbols"
        )
    return pieces
