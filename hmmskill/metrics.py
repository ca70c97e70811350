"""Measures the own-data studies report beside sigma and the forward score.

- ``roc_auc``: how well a score separates good trajectories from the rest (the
  Mann-Whitney U statistic, ties counted one half), for a ranking against labels.
- ``parameter_budget``: paper 000's rule that the HMM's non-zero parameters
  (``DiscreteHMM.free_parameters()``) should stay well below the number of training
  symbols.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import rankdata


def roc_auc(scores, positive) -> float:
    """Area under the ROC curve of ``scores`` for the ``positive`` (boolean) class.

    The probability that a random positive scores above a random negative, a tie
    counting one half: Mann-Whitney U / (n_pos * n_neg), from average ranks.
    """
    scores = np.asarray(scores, dtype=float)
    positive = np.asarray(positive)
    if scores.ndim != 1 or positive.shape != scores.shape:
        raise ValueError(
            f"scores and positive must be 1-D of one length, got shapes {scores.shape} "
            f"and {positive.shape}"
        )
    if positive.dtype != bool:
        raise ValueError(f"positive must be boolean, got dtype {positive.dtype}")
    if not np.isfinite(scores).all():
        raise ValueError("scores must be finite")
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        raise ValueError(
            f"roc_auc needs both classes, got {n_pos} positive and {n_neg} negative"
        )
    ranks = rankdata(scores, method="average")
    u = ranks[positive].sum() - n_pos * (n_pos + 1) / 2
    return float(u / (n_pos * n_neg))


def parameter_budget(n_parameters: int, n_symbols: int,
                     symbols_per_parameter: float) -> str | None:
    """A warning when ``n_parameters > n_symbols / symbols_per_parameter``, else None.

    Paper 000 (section 4.1) keeps the HMM's non-zero parameters well below the number
    of training symbols, or Baum-Welch fits the particular sequences, not the process.
    """
    if n_parameters * symbols_per_parameter <= n_symbols:
        return None
    return (f"{n_parameters} free HMM parameters for {n_symbols} symbols: fewer than "
            f"{symbols_per_parameter:g} symbols per parameter (need >= "
            f"{int(np.ceil(n_parameters * symbols_per_parameter))} symbols, or a smaller "
            f"codebook or HMM)")


def iterations_to_converge(curve: np.ndarray, fraction: float) -> int:
    """First k >= 1 with ``curve[-1] - curve[k] <= fraction * (curve[-1] - curve[0])``.

    ``curve`` is a training score per iteration, the initial model's first: the
    iteration after which less than ``fraction`` of the total gain is still to come.
    """
    curve = np.asarray(curve, dtype=float)
    rise = curve[-1] - curve[0]
    return int(np.flatnonzero(curve[-1] - curve[1:] <= fraction * abs(rise))[0] + 1)

