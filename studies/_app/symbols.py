"""Trajectories to symbols, and symbols to a validating HMM, every setting given: the
steps the toy, driving and sigma studies share (the sensitivity study varies them);
the cut into subsequences between them is the library's (``hmmskill.pipeline.cut``)."""

from __future__ import annotations

import numpy as np

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM

from .config import EncoderConfig, HMMConfig


def encode(config: EncoderConfig, sets: dict[str, list[np.ndarray]],
           codebook_sets: tuple[str, ...], seed: int) -> tuple[SymbolEncoder, dict]:
    """The encoder fitted on ``codebook_sets``'s trajectories, and every set's symbols."""
    encoder = config.build(random_state=seed)
    encoder.fit([x for name in codebook_sets for x in sets[name]])
    return encoder, {name: encoder.transform(runs) for name, runs in sets.items()}


def train_hmm(config: HMMConfig, n_symbols: int, pieces: list[np.ndarray], seed: int,
              what: str = "") -> DiscreteHMM:
    """A validating HMM of ``config`` trained on ``pieces`` from the seeded start."""
    return config.fit(config.build(n_symbols, seed), pieces, what=what)
