"""hmmskill.pipeline: the cut into subsequences (one sentinel for a whole sequence) and
SymbolHMM, the encoder -> pieces -> HMM chain, against the steps done by hand."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill import DiscreteHMM, SymbolEncoder
from hmmskill.pipeline import WHOLE, SymbolHMM, cut, origins
from hmmskill.similarity import split_subsequences


def trajectories(seed, n=5, t=400):
    rng = np.random.default_rng(seed)
    time = np.arange(t) / 50
    return [np.sin(2 * np.pi * 0.5 * time + p)[:, None] + 0.1 * rng.standard_normal((t, 1))
            for p in rng.uniform(0, 2 * np.pi, n)]


@settings(max_examples=60, deadline=None)
@given(lengths=st.lists(st.integers(1, 60), min_size=1, max_size=6),
       length=st.integers(0, 25), min_length=st.one_of(st.none(), st.integers(1, 25)))
def test_cut_joins_back_to_the_sequences_and_origins_name_each_piece(lengths, length,
                                                                     min_length):
    sequences = [np.arange(n) + 100 * i for i, n in enumerate(lengths)]
    if length and min_length is not None and min_length > length:
        with pytest.raises(ValueError, match="min_length"):
            cut(sequences, length, min_length)
        return
    try:
        pieces = cut(sequences, length, min_length)
    except ValueError as exc:  # a sequence too short for any piece: said, not dropped
        assert "gives no subsequence" in str(exc)
        return
    where = origins(sequences, length, min_length)
    assert len(where) == len(pieces)
    for i, s in enumerate(sequences):
        mine = [p for p, k in zip(pieces, where) if k == i]
        if length == WHOLE:
            assert len(mine) == 1 and mine[0] is s
        else:
            joined = np.concatenate(mine)
            assert (joined == s[:len(joined)]).all()  # in order, only a short tail dropped
            assert all(len(p) == length for p in mine[:-1])
            kept = max(1, length // 2 if min_length is None else min_length)
            assert len(s) - len(joined) < kept  # only a tail shorter than a kept piece


def test_cut_is_split_subsequences_per_sequence_and_refuses_a_negative_length():
    rng = np.random.default_rng(0)
    sequences = [rng.integers(0, 5, n) for n in (37, 80, 12)]
    expected = [p for s in sequences for p in split_subsequences(s, 10, 1)]
    got = cut(sequences, 10, min_length=1)
    assert len(got) == len(expected) and all((a == b).all() for a, b in zip(got, expected))
    for bad in (-1, 2.5, "40"):
        with pytest.raises(ValueError, match="WHOLE"):
            cut(sequences, bad)


@pytest.mark.parametrize("subsequence", [WHOLE, 20])
def test_symbol_hmm_is_the_steps_by_hand(subsequence):
    X = trajectories(1)
    pipe = SymbolHMM(SymbolEncoder(n_levels=8, random_state=0),
                     DiscreteHMM(3, None, random_state=0, n_iter=5), subsequence).fit(X)
    encoder = SymbolEncoder(n_levels=8, random_state=0).fit(X)
    hmm = DiscreteHMM(3, encoder.n_symbols_, random_state=0, n_iter=5).fit(
        cut(encoder.transform(X), subsequence))
    np.testing.assert_array_equal(pipe.hmm_.transmat_, hmm.transmat_)
    np.testing.assert_array_equal(pipe.hmm_.emissionprob_[0], hmm.emissionprob_[0])
    assert pipe.hmm_.n_symbols == 8  # the encoder's alphabet, given to the HMM
    np.testing.assert_array_equal(pipe.score_many(X), hmm.score_many(encoder.transform(X)))
    assert len(pipe.pieces(X)) == (len(X) if subsequence == WHOLE else
                                   sum(len(split_subsequences(s, 20))
                                       for s in encoder.transform(X)))


def test_a_codebook_set_and_a_shared_encoder():
    """The codebook from other trajectories (paper 000: both subjects' drives), and a
    second HMM on the same fitted encoder."""
    X, Y = trajectories(1), trajectories(2)
    first = SymbolHMM(SymbolEncoder(n_levels=8, random_state=0),
                      DiscreteHMM(3, None, random_state=0, n_iter=3)).fit(X, codebook=X + Y)
    reference = SymbolEncoder(n_levels=8, random_state=0).fit(X + Y)
    assert all((a == b).all() for a, b in zip(first.transform(X), reference.transform(X)))
    second = SymbolHMM(first.encoder_, DiscreteHMM(3, None, random_state=1, n_iter=3),
                       fit_encoder=False)
    before = second.transform(Y)  # a shared encoder encodes before the HMM is fitted
    assert all((a == b).all() for a, b in zip(before, reference.transform(Y)))
    second.fit(Y)
    assert second.encoder_ is first.encoder_
    assert all((a == b).all() for a, b in zip(second.transform(Y), reference.transform(Y)))
    with pytest.raises(ValueError, match="already fitted"):
        SymbolHMM(first.encoder_, DiscreteHMM(3, None), fit_encoder=False).fit(Y, codebook=X)


@pytest.mark.parametrize("subsequence, min_length", [(WHOLE, None), (25, None), (25, 1)])
def test_fit_symbols_is_fit_without_encoding_again(subsequence, min_length):
    """The HMM alone on a shared encoder's symbols: the same model as ``fit`` on the
    trajectories, ``pieces_`` the cut of the symbols it was given."""
    X, Y = trajectories(4), trajectories(5)
    encoder = SymbolEncoder(n_levels=8, random_state=0).fit(X + Y)
    symbols = encoder.transform(Y)
    by_symbols = SymbolHMM(encoder, DiscreteHMM(3, None, random_state=2, n_iter=4),
                           subsequence, min_length, fit_encoder=False).fit_symbols(symbols)
    by_fit = SymbolHMM(encoder, DiscreteHMM(3, None, random_state=2, n_iter=4),
                       subsequence, min_length, fit_encoder=False).fit(Y)
    np.testing.assert_array_equal(by_symbols.hmm_.transmat_, by_fit.hmm_.transmat_)
    np.testing.assert_array_equal(by_symbols.hmm_.emissionprob_[0],
                                  by_fit.hmm_.emissionprob_[0])
    expected = cut(symbols, subsequence, min_length)
    assert len(by_symbols.pieces_) == len(expected)
    assert all((a == b).all() for a, b in zip(by_symbols.pieces_, expected))
    assert all((a == b).all() for a, b in zip(by_symbols.cut(symbols), expected))
    assert by_symbols.hmm_.n_symbols == encoder.n_symbols_


def test_fit_symbols_keeps_short_tails_by_min_length_and_passes_fit_params():
    """A last piece shorter than half the length is dropped unless ``min_length`` keeps
    it; ``fit_params`` reach the HMM's fit; a fitted pipeline retrains its HMM alone."""
    X = trajectories(6)
    encoder = SymbolEncoder(n_levels=8, random_state=0).fit(X)
    symbols = [s[:30] for s in encoder.transform(X)]  # 25 + a tail of 5 each
    dropped = SymbolHMM(encoder, DiscreteHMM(3, None, random_state=0), 25,
                        fit_encoder=False).fit_symbols(symbols, n_iter=2)
    kept = SymbolHMM(encoder, DiscreteHMM(3, None, random_state=0), 25, min_length=1,
                     fit_encoder=False).fit_symbols(symbols, n_iter=2)
    assert [len(p) for p in dropped.pieces_] == [25] * len(symbols)
    assert [len(p) for p in kept.pieces_] == [25, 5] * len(symbols)
    assert [len(p) for p in kept.cut(symbols[:1])] == [25, 5]
    assert dropped.hmm_.n_iter_ == kept.hmm_.n_iter_ == 2  # not the default 10

    pipe = SymbolHMM(SymbolEncoder(n_levels=8, random_state=0),
                     DiscreteHMM(3, None, random_state=0, n_iter=3)).fit(X)
    first = pipe.hmm_.transmat_.copy()
    pipe.fit_symbols(pipe.transform(trajectories(7)))  # the same codebook, new data
    assert pipe.encoder_ is pipe.encoder and not np.array_equal(first, pipe.hmm_.transmat_)


def test_fit_symbols_refuses_an_encoder_it_cannot_trust_as_fitted():
    symbols = [np.zeros(30, dtype=int)]
    with pytest.raises(ValueError, match="fit_symbols trains the HMM alone"):
        SymbolHMM(SymbolEncoder(n_levels=4), DiscreteHMM(2), fit_encoder=False).fit_symbols(
            symbols)
    fitted = SymbolEncoder(n_levels=4, random_state=0).fit(trajectories(0))
    with pytest.raises(ValueError, match="fit_encoder=False"):  # would it be refitted?
        SymbolHMM(fitted, DiscreteHMM(2)).fit_symbols(symbols)


def test_symbol_hmm_errors_name_what_is_missing():
    with pytest.raises(ValueError, match="needs an encoder and an hmm"):
        SymbolHMM(SymbolEncoder()).fit(trajectories(0))
    with pytest.raises(ValueError, match="not fitted"):
        SymbolHMM(SymbolEncoder(), DiscreteHMM()).transform(trajectories(0))
    with pytest.raises(ValueError, match="WHOLE"):
        SymbolHMM(SymbolEncoder(n_levels=4), DiscreteHMM(), subsequence=-5).fit(
            trajectories(0))


def test_the_library_docs_symbol_hmm_example_runs():
    """docs/library.md's SymbolHMM block as written: operations of one style ranked, each
    scored whole, the ranking a permutation."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "library.md").read_text()
    blocks = [b.split("```")[0] for b in text.split("```python\n")[1:]]
    (block,) = [b for b in blocks if "SymbolHMM(" in b]
    namespace = {"operations": trajectories(3, n=8)}
    exec(block, namespace)
    assert sorted(namespace["ranking"]) == list(range(8))
    assert namespace["model"].hmm_.n_symbols == 32
    assert len(namespace["model"].symbols_) == 8
