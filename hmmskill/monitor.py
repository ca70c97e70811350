"""Online monitoring of a live trajectory by its forward score (paper 001, "correction").

A monitor watches ``log P(o_t | o_1 .. o_{t-1})`` window by window
(``DiscreteHMM.log_increments``) and raises an alarm when it falls below a threshold;
these functions turn flags into alarms and score alarms against known event onsets.
"""

from __future__ import annotations

import numpy as np

from hmmskill.similarity import split_subsequences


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
