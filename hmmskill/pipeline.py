"""Trajectories to symbols to subsequences to an HMM, as one estimator.

Both papers do the same three steps: a ``SymbolEncoder`` turns each trajectory into
symbols, each symbol sequence is cut into subsequences (paper 000, section 4.1: a
left-right HMM runs through its states once, so a long recording is trained as many
short sequences) or kept whole (paper 001: one operation, one sequence), and a
``DiscreteHMM`` is trained on the pieces. ``SymbolHMM`` is that chain, as
scikit-learn's ``Pipeline`` is for its steps: it fits the encoder and the HMM it is
given, in place, or (``fit_symbols``) the HMM alone on one shared encoder's symbols.
``cut`` and ``origins`` are the middle step alone: the pieces of the sequences an HMM
is compared on, and the recording each piece came from.
"""

from __future__ import annotations

import numpy as np

from ._estimator import Estimator, is_int, not_fitted
from .similarity import split_subsequences

#: The subsequence length that keeps every sequence whole (an int, so that it can sit
#: in a config's list of lengths beside the others).
WHOLE = 0


def _check_length(length) -> None:
    if not is_int(length) or length < 0:
        raise ValueError(f"subsequence length must be an int >= 1, or {WHOLE} (WHOLE) to "
                         f"keep each sequence whole, got {length!r}")


def cut(sequences, length: int = WHOLE, min_length: int | None = None) -> list[np.ndarray]:
    """Every symbol sequence cut into consecutive pieces of ``length`` (``WHOLE``: each
    sequence as it is); a last piece shorter than ``min_length`` (default half the
    length) is dropped (``similarity.split_subsequences``)."""
    _check_length(length)
    if length == WHOLE:
        return list(sequences)
    return [p for s in sequences for p in split_subsequences(s, length, min_length)]


def origins(sequences, length: int = WHOLE, min_length: int | None = None) -> np.ndarray:
    """The index of the sequence each piece of ``cut(sequences, length, min_length)``
    came from: the recordings a bootstrap resamples whole."""
    _check_length(length)
    counts = [1 if length == WHOLE else len(split_subsequences(s, length, min_length))
              for s in sequences]
    return np.repeat(np.arange(len(sequences)), counts)


class SymbolHMM(Estimator):
    """A ``SymbolEncoder`` and a ``DiscreteHMM`` trained on the encoder's symbols, cut
    into ``subsequence``-long pieces (``WHOLE``: each trajectory one sequence; a last
    piece shorter than ``min_length`` is dropped).

    ``fit`` fits the encoder (on ``codebook`` trajectories if given, else on the
    training trajectories) and then the HMM, both in place, as ``Pipeline`` fits its
    steps. With ``fit_encoder=False`` the encoder is already fitted, so that several
    HMMs share one codebook (paper 000 compares every process in the source's symbols);
    ``fit_symbols`` then trains on symbols that encoder already made, without encoding
    them again. An HMM whose ``n_symbols`` is None gets the encoder's alphabet
    (``n_symbols_``), not the largest symbol the training data happen to hold.
    ``encoder_`` and ``hmm_`` are the fitted steps, ``symbols_`` the training
    trajectories' symbols and ``pieces_`` the HMM's training sequences (both set before
    the HMM's fit, so that a ``callback`` can score them).
    """

    def __init__(self, encoder=None, hmm=None, subsequence: int = WHOLE,
                 min_length: int | None = None, fit_encoder: bool = True):
        self.encoder = encoder
        self.hmm = hmm
        self.subsequence = subsequence
        self.min_length = min_length
        self.fit_encoder = fit_encoder

    def fit(self, X, y=None, codebook=None, **fit_params) -> SymbolHMM:
        """Fit on trajectories ``X`` (a list of (t, d) arrays); ``fit_params`` go to the
        HMM's ``fit`` (``n_iter``, ``floor``, ``callback``, ...)."""
        self._check_steps()
        if not self.fit_encoder:
            if codebook is not None:
                raise ValueError("codebook given with fit_encoder=False: the encoder is "
                                 "already fitted")
            symbols = self.encoder.transform(X)
        elif codebook is None:
            symbols = self.encoder.fit_transform(X)
        else:
            symbols = self.encoder.fit(codebook).transform(X)
        self.encoder_ = self.encoder
        return self._fit_hmm(symbols, fit_params)

    def fit_symbols(self, symbols, **fit_params) -> SymbolHMM:
        """Fit the HMM alone on ``symbols``, sequences the fitted encoder made (its
        ``transform``); ``fit_params`` as in ``fit``."""
        self._check_steps()
        if (self.fit_encoder and getattr(self, "encoder_", None) is None
                or getattr(self.encoder, "n_symbols_", None) is None):
            raise not_fitted("fit_symbols trains the HMM alone, on a fitted encoder's "
                             "symbols: give one with fit_encoder=False, or call fit first")
        self.encoder_ = self.encoder
        return self._fit_hmm(list(symbols), fit_params)

    def transform(self, X) -> list[np.ndarray]:
        """Each trajectory's symbols."""
        return self._fitted_encoder().transform(X)

    def cut(self, symbols) -> list[np.ndarray]:
        """Symbol sequences cut as the HMM's training sequences are."""
        return cut(symbols, self.subsequence, self.min_length)

    def origins(self, symbols) -> np.ndarray:
        """The index of the sequence each piece of ``cut(symbols)`` came from."""
        return origins(symbols, self.subsequence, self.min_length)

    def pieces(self, X) -> list[np.ndarray]:
        """The HMM's training sequences of trajectories ``X``."""
        return self.cut(self.transform(X))

    def score_many(self, X) -> np.ndarray:
        """log P(symbols | HMM) of each trajectory, whole."""
        return self.hmm_.score_many(self.transform(X))

    def _fit_hmm(self, symbols, fit_params) -> SymbolHMM:
        if self.hmm.n_symbols is None:
            self.hmm.set_params(n_symbols=self.encoder_.n_symbols_)
        self.symbols_ = symbols
        self.pieces_ = self.cut(symbols)
        self.hmm_ = self.hmm.fit(self.pieces_, **fit_params)
        return self

    def _check_steps(self) -> None:
        if self.encoder is None or self.hmm is None:
            raise ValueError("SymbolHMM needs an encoder and an hmm, got "
                             f"encoder={self.encoder!r}, hmm={self.hmm!r}")
        _check_length(self.subsequence)

    def _fitted_encoder(self):
        encoder = getattr(self, "encoder_", None)
        if encoder is None and not self.fit_encoder:
            encoder = self.encoder  # fitted by its owner
        if encoder is None:
            raise not_fitted("this SymbolHMM is not fitted yet: call fit first")
        return encoder
