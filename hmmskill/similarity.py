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


def similarity(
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


def bootstrap_similarity(
    hmm_u: DiscreteHMM,
    source_sequences: Sequence[np.ndarray],
    other_sequences: Sequence[np.ndarray],
    n_boot: int = 1000,
    confidence: float = 0.95,
    random_state=None,
) -> tuple[float, float, np.ndarray]:
    """Percentile bootstrap interval of sigma, resampling whole subsequences.

    Both sets are resampled with replacement; the HMM stays fixed (the interval covers
    the sampling of the compared data, not of training). Each sequence is scored once,
    so a replicate costs only sums. Returns ``(low, high, replicates)``.
    """
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not is_int(n_boot) or n_boot < 1:
        raise ValueError(f"n_boot must be an int >= 1, got {n_boot!r}")
    rng = np.random.default_rng(random_state)

    def replicate_logs(seqs, name):
        loglik = hmm_u.score_many(seqs, name=name)
        lengths = np.array([len(s) for s in seqs], dtype=float)
        idx = rng.integers(0, len(seqs), size=(n_boot, len(seqs)))
        return loglik[idx].sum(axis=1) / lengths[idx].sum(axis=1)

    source = replicate_logs(source_sequences, "source_sequences")
    other = replicate_logs(other_sequences, "other_sequences")
    replicates = np.exp(other - source)
    alpha = (1 - confidence) / 2
    low, high = np.quantile(replicates, [alpha, 1 - alpha])
    return float(low), float(high), replicates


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
