"""Trajectories to symbols to subsequences to a validating HMM, every setting given: the
steps the toy study and the sigma studies share (the sensitivity study varies them)."""

from __future__ import annotations

import numpy as np

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.similarity import split_subsequences

from .config import EncoderConfig, HMMConfig


def encode(config: EncoderConfig, sets: dict[str, list[np.ndarray]],
           codebook_sets: tuple[str, ...], seed: int) -> tuple[SymbolEncoder, dict]:
    """The encoder fitted on ``codebook_sets``'s trajectories, and every set's symbols."""
    encoder = config.build(random_state=seed)
    encoder.fit([x for name in codebook_sets for x in sets[name]])
    return encoder, {name: encoder.transform(runs) for name, runs in sets.items()}


def pieces_of(sequences: list[np.ndarray], length: int) -> list[np.ndarray]:
    """Each sequence cut into subsequences of ``length`` (0: each sequence whole)."""
    if length == 0:
        return list(sequences)
    return [p for s in sequences for p in split_subsequences(s, length)]


def recording_of(sequences: list[np.ndarray], length: int) -> np.ndarray:
    """The index of the sequence that each piece of ``pieces_of(sequences, length)``
    came from: the recordings that a bootstrap resamples whole."""
    counts = [1 if length == 0 else len(split_subsequences(s, length)) for s in sequences]
    return np.repeat(np.arange(len(sequences)), counts)


def train_hmm(config: HMMConfig, n_symbols: int, pieces: list[np.ndarray], seed: int,
              what: str = "") -> DiscreteHMM:
    """A validating HMM of ``config`` trained on ``pieces`` from the seeded start."""
    return config.fit(config.build(n_symbols, seed), pieces, what=what)
