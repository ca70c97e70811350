"""Behaviour that a mutation run (mutmut, issue 14) showed no other test pinned down:
each test here fails on a specific deliberate bug that the rest of the suite let through."""

import os
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

from hmmskill import DiscreteHMM, SymbolEncoder, similarity, symmetric_similarity
from hmmskill.metrics import iterations_to_converge, roc_auc
from hmmskill.similarity import (
    bootstrap_similarity,
    normalized_probability,
    similarity_matrix,
    split_subsequences,
)
from hmmskill.spectra import n_coefficients


def model_and_sets(seed=0, M=5):
    rng = np.random.default_rng(seed)
    u = DiscreteHMM(3, M, "ergodic", random_state=rng, floor=1e-3, n_iter=5).fit(
        [rng.integers(0, M, 40) for _ in range(4)])
    source = [rng.integers(0, M, int(n)) for n in rng.integers(10, 40, 6)]
    other = [np.minimum(rng.integers(0, M, int(n)), 2) for n in rng.integers(10, 40, 5)]
    return u, source, other


# ---------------------------------------------------------------- estimator details
def test_repr_shows_what_differs_from_the_defaults():
    assert repr(DiscreteHMM(3, 5)) == "DiscreteHMM(n_states=3, n_symbols=5)"
    assert repr(DiscreteHMM(3, [4, 5], floor=0.0, tol=None, n_iter=15)) == (
        "DiscreteHMM(n_states=3, n_symbols=[4, 5], tol=None, floor=0.0)")


def test_partial_fit_continues_from_the_model_and_adds_the_counts():
    rng = np.random.default_rng(1)
    A = [rng.integers(0, 4, 30) for _ in range(3)]
    B = [rng.integers(0, 4, 25) for _ in range(2)]
    model = DiscreteHMM(3, 4, "ergodic", random_state=0, floor=0.0).partial_fit(A)
    first = model.stats_
    later = model.expected_counts(B)  # under the model after A, not a fresh one
    model.partial_fit(B)
    total = model.stats_
    assert total.n_sequences == 5 and total.loglik == pytest.approx(first.loglik + later.loglik)
    np.testing.assert_allclose(total.start, first.start + later.start)
    np.testing.assert_allclose(total.trans, first.trans + later.trans)
    np.testing.assert_allclose(total.emit[0], first.emit[0] + later.emit[0])
    np.testing.assert_allclose(model.transmat_, total.trans / total.trans.sum(1, keepdims=True))
    X, lengths = np.concatenate(A), [len(a) for a in A]
    joined = DiscreteHMM(3, 4, "ergodic", random_state=0, floor=0.0).partial_fit(X, lengths)
    np.testing.assert_allclose(joined.stats_.trans, first.trans)


def test_posteriors_and_bic_take_lengths():
    model, source, _ = model_and_sets()
    X, lengths = np.concatenate(source), [len(s) for s in source]
    np.testing.assert_allclose(model.predict_proba(X, lengths), model.predict_proba(source))
    assert not np.allclose(model.predict_proba(X), model.predict_proba(X, lengths))
    assert model.bic(X, lengths) == pytest.approx(model.bic(source))
    assert model.aic(X, lengths) == pytest.approx(model.aic(source))


def test_log_increments_start_from_the_first_symbol_and_stay_quiet():
    model = model_and_sets()[0]
    seq = np.array([0, 3, 3, 1])
    inc = model.log_increments(seq)
    for t in range(1, 5):
        assert inc[:t].sum() == pytest.approx(model.score(seq[:t]), rel=1e-12)
    assert model.log_increments(seq[:1])[0] == pytest.approx(model.score(seq[:1]))
    model.emissionprob_[0][:, 4] = 0.0
    model.emissionprob_[0] /= model.emissionprob_[0].sum(axis=1, keepdims=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an impossible symbol is -inf, not a warning
        inc = model.log_increments(np.array([0, 4, 1]))
    assert np.isneginf(inc[1:]).all()  # and nothing after it is possible either


# ---------------------------------------------------------------- save and load
def test_save_writes_a_hidden_temporary_beside_the_target(tmp_path, monkeypatch):
    model, _, _ = model_and_sets()
    moves = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda src, dst: (moves.append(src), real(src, dst)))
    model.save(tmp_path / "m.npz")
    (src,) = moves
    assert Path(src).parent == tmp_path  # same filesystem, so the rename is atomic
    assert Path(src).name.startswith(".m.npz.") and Path(src).name.endswith(".tmp")


def test_a_failed_save_leaves_nothing_behind(tmp_path, monkeypatch):
    model, _, _ = model_and_sets()

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OSError, match="disk full"):
        model.save(tmp_path / "m.npz")
    assert list(tmp_path.iterdir()) == []


def test_load_refuses_pickles_and_names_the_reason(tmp_path):
    with open(tmp_path / "evil.npz", "wb") as fh:
        pickle.dump({"header": "x"}, fh)
    with pytest.raises(ValueError, match="not a readable hmmskill model file: .*pickled"):
        DiscreteHMM.load(tmp_path / "evil.npz")
    (tmp_path / "cut.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(ValueError, match="not a readable hmmskill model file: .*zip"):
        DiscreteHMM.load(tmp_path / "cut.npz")


def test_load_gives_one_stream_an_int_and_reads_files_without_settings(tmp_path):
    model, _, _ = model_and_sets()
    model.save(tmp_path / "m.npz")
    loaded = DiscreteHMM.load(tmp_path / "m.npz")
    assert loaded.n_symbols == 5 and isinstance(loaded.n_symbols, int)
    assert loaded.get_params()["floor"] == 1e-3 and loaded.topology == "ergodic"
    with np.load(tmp_path / "m.npz") as data:
        arrays = dict(data)
    header = str(arrays["header"])
    arrays["header"] = np.array(header[:header.index(', "training"')] + "}")
    np.savez(tmp_path / "old.npz", **arrays)  # written before training settings were saved
    old = DiscreteHMM.load(tmp_path / "old.npz")
    assert old.floor == DiscreteHMM(3, 5).floor
    np.testing.assert_array_equal(old.transmat_, model.transmat_)


# ---------------------------------------------------------------- similarity
def test_similarity_functions_equal_their_equations():
    u, source, other = model_and_sets()
    v = DiscreteHMM(3, 5, "ergodic", random_state=1, floor=1e-3, n_iter=5).fit(other)

    def p(hmm, seqs):  # Eq. 6, pooled: 10 ** (sum log10 P / sum T)
        return 10 ** (sum(hmm.score(s) for s in seqs) / np.log(10) / sum(map(len, seqs)))

    assert normalized_probability(u, other) == pytest.approx(p(u, other), rel=1e-12)
    assert similarity(u, source, other) == pytest.approx(p(u, other) / p(u, source), rel=1e-12)
    expected = np.sqrt(p(u, other) * p(v, source) / (p(u, source) * p(v, other)))
    assert symmetric_similarity(u, v, source, other) == pytest.approx(expected, rel=1e-12)
    assert expected < 0.99  # far enough from 1 to tell a wrong exponent
    table = similarity_matrix({"u": u, "v": v}, {"u": source, "v": other, "w": source[:2]})
    assert list(table.index) == ["u", "v", "w"] and list(table.columns) == ["u", "v"]
    assert table.index.name == "compared" and table.columns.name == "hmm"
    assert table.dtypes.tolist() == [np.float64, np.float64]
    assert table.loc["w", "v"] == pytest.approx(similarity(v, other, source[:2]), rel=1e-12)


def test_every_empty_set_is_named():
    u, source, _ = model_and_sets()
    with pytest.raises(ValueError, match="^source_sequences is empty"):
        similarity(u, [], source)
    with pytest.raises(ValueError, match="^sequences is empty"):
        normalized_probability(u, [])
    with pytest.raises(ValueError, match="^sequences_u is empty"):
        symmetric_similarity(u, u, [], source)
    with pytest.raises(ValueError, match="^other_sequences is empty"):
        bootstrap_similarity(u, source, [])
    with pytest.raises(ValueError, match=r"^sequences\['u'\] is empty"):
        similarity_matrix({"u": u}, {"u": []})


def test_bootstrap_resamples_whole_sequences_as_documented():
    u, source, other = model_and_sets()
    low, high, reps = bootstrap_similarity(u, source, other, random_state=3)
    assert reps.shape == (1000,)  # the default n_boot
    rng = np.random.default_rng(3)
    expected = []
    for seqs in (source, other):
        loglik = u.score_many(seqs)
        lengths = np.array([len(s) for s in seqs])
        idx = rng.integers(0, len(seqs), size=(1000, len(seqs)))
        expected.append(loglik[idx].sum(axis=1) / lengths[idx].sum(axis=1))
    np.testing.assert_allclose(reps, np.exp(expected[1] - expected[0]), rtol=1e-12)
    assert (low, high) == tuple(np.quantile(reps, [0.025, 0.975]))
    for confidence in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=r"confidence must be in \(0, 1\)"):
            bootstrap_similarity(u, source, other, confidence=confidence)


def test_split_subsequences_errors_name_the_argument():
    with pytest.raises(ValueError, match="subsequence length must be an int >= 1, got 0"):
        split_subsequences(np.arange(5), 0)
    with pytest.raises(ValueError, match="min_length must be an int in"):
        split_subsequences(np.arange(5), 3, -1)
    assert [len(p) for p in split_subsequences(np.arange(10), 4)] == [4, 4, 2]
    assert [len(p) for p in split_subsequences(np.arange(9), 4)] == [4, 4]


# ---------------------------------------------------------------- metrics, spectra
def test_roc_auc_checks_its_arguments():
    with pytest.raises(ValueError, match="must be 1-D of one length, got shapes"):
        roc_auc([1.0, 2.0], np.array([True, False, True]))
    with pytest.raises(ValueError, match="positive must be boolean"):
        roc_auc([1.0, 2.0], np.array([1, 0]))
    with pytest.raises(ValueError, match="scores must be finite"):
        roc_auc([1.0, np.nan], np.array([True, False]))
    with pytest.raises(ValueError, match="needs both classes, got 2 positive and 0 negative"):
        roc_auc([1.0, 2.0], np.array([True, True]))
    assert roc_auc([3, 1, 2, 2], np.array([True, False, True, False])) == pytest.approx(0.875)


def test_iterations_to_converge_on_a_shifted_curve():
    curve = -1000.0 + np.array([0.0, 40.0, 48.0, 49.5, 49.8, 50.0])
    assert iterations_to_converge(curve, 0.005) == 4
    assert iterations_to_converge(curve, 0.05) == 2


def test_n_coefficients_names_a_bad_mode():
    assert n_coefficients(16, "twosided") == 16 and n_coefficients(16, "onesided") == 9
    with pytest.raises(ValueError, match="fft_mode must be one of"):
        n_coefficients(16, "half")


def test_encoder_not_fitted_is_a_runtime_error():
    with pytest.raises(RuntimeError, match=r"SymbolEncoder is not fitted: call fit"):
        SymbolEncoder().transform_many([np.zeros((20, 1))])
