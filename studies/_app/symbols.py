"""Trajectories to symbols, and symbols to a validating HMM, every setting given: the
steps the toy, driving, sigma, own-data and SM^2 studies share (the sensitivity study
varies them). An HMM is a ``hmmskill.pipeline.SymbolHMM`` on an encoder fitted once,
so that every process is compared in the source's symbols (paper 000, section 4.1)."""

from __future__ import annotations

import numpy as np

from hmmskill.encoding import SymbolEncoder
from hmmskill.pipeline import WHOLE, SymbolHMM

from .config import EncoderConfig, HMMConfig


def encode(config: EncoderConfig, sets: dict[str, list[np.ndarray]],
           codebook_sets: tuple[str, ...], seed: int) -> tuple[SymbolEncoder, dict]:
    """The encoder fitted on ``codebook_sets``'s trajectories, and every set's symbols."""
    encoder = config.build(random_state=seed)
    encoder.fit([x for name in codebook_sets for x in sets[name]])
    return encoder, {name: encoder.transform(runs) for name, runs in sets.items()}


def train_hmm(config: HMMConfig, encoder: SymbolEncoder, symbols: list[np.ndarray],
              seed: int, subsequence: int = WHOLE, min_length: int | None = None,
              what: str = "", **fit_params) -> SymbolHMM:
    """An HMM of ``config`` from the seeded start, trained on ``encoder``'s ``symbols``
    cut into ``subsequence``-long pieces (``pieces_``; ``hmm_`` is the HMM)."""
    model = SymbolHMM(encoder, config.build(encoder.n_symbols_, seed), subsequence,
                      min_length, fit_encoder=False)
    return config.fit_symbols(model, symbols, what=what, **fit_params)
