"""Behaviour that a mutation run (mutmut, issue 14) showed no other test pinned down:
each test here fails on a specific deliberate bug that the rest of the suite let through."""

import os
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.cluster.vq import vq

from hmmskill import (
    DiscreteHMM,
    SymbolEncoder,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.metrics import iterations_to_converge, roc_auc
from hmmskill.similarity import (
    bootstrap_similarity,
    normalized_probability,
    similarity_matrix,
    split_subsequences,
)
from hmmskill.spectra import Normalizer, n_coefficients, short_time_spectra
from hmmskill.vq import LBG, _centroids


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
    # Equal to the default but another object: still the default.
    assert repr(DiscreteHMM(3, 5, tol=float("0.01"), floor=float("1e-4"))) == (
        "DiscreteHMM(n_states=3, n_symbols=5)")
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
    assert Path(src).name.startswith(".m.npz.") and Path(src).name.endswith(".part")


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
    assert stochastic_similarity(u, source, other) == pytest.approx(p(u, other) / p(u, source), rel=1e-12)
    expected = np.sqrt(p(u, other) * p(v, source) / (p(u, source) * p(v, other)))
    assert symmetric_similarity(u, v, source, other) == pytest.approx(expected, rel=1e-12)
    assert expected < 0.99  # far enough from 1 to tell a wrong exponent
    table = similarity_matrix({"u": u, "v": v}, {"u": source, "v": other, "w": source[:2]})
    assert list(table.index) == ["u", "v", "w"] and list(table.columns) == ["u", "v"]
    assert table.index.name == "compared" and table.columns.name == "hmm"
    assert table.dtypes.tolist() == [np.float64, np.float64]
    assert table.loc["w", "v"] == pytest.approx(stochastic_similarity(v, other, source[:2]), rel=1e-12)


def test_every_empty_set_is_named():
    u, source, _ = model_and_sets()
    with pytest.raises(ValueError, match="^source_sequences is empty"):
        stochastic_similarity(u, [], source)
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
    low, high, reps = bootstrap_similarity(u, source, other, random_state=3, block=1)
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
        SymbolEncoder().transform([np.zeros((20, 1))])


# ---------------------------------------------------------------- sampling
def test_sample_follows_a_deterministic_chain_to_its_last_state():
    model = DiscreteHMM(4, 4, "bakis", max_jump=1).initialize()
    model.transmat_ = np.eye(4, k=1) + np.diag([0, 0, 0, 1.0])  # 0 -> 1 -> 2 -> 3 -> 3
    model.emissionprob_ = [np.eye(4)]  # state i emits symbol i
    symbols, states = model.sample(6, random_state=0)
    np.testing.assert_array_equal(states, [0, 1, 2, 3, 3, 3])
    np.testing.assert_array_equal(symbols, states)
    one, first = model.sample(1, random_state=0)
    assert one.shape == (1,) and first.tolist() == [0]
    for bad in (0, 2.0, True):
        with pytest.raises(ValueError, match="n_steps must be an int >= 1"):
            model.sample(bad)


def test_sample_draws_the_start_state_from_startprob_and_is_seeded():
    model = DiscreteHMM(2, 2, "ergodic").initialize()
    model.startprob_ = np.array([0.2, 0.8])
    model.transmat_ = np.eye(2)
    model.emissionprob_ = [np.eye(2)]
    starts = np.array([model.sample(1, random_state=k)[1][0] for k in range(2000)])
    assert abs(starts.mean() - 0.8) < 0.03
    a, b = model.sample(50, random_state=7), model.sample(50, random_state=7)
    np.testing.assert_array_equal(a[0], b[0])


# ---------------------------------------------------------------- LBG
def test_lbg_counts_its_iterations_and_stops_each_stage_by_the_rule():
    X = np.random.default_rng(0).standard_normal((300, 2))
    lbg = LBG(8, tol=1e-3, random_state=0).fit(X)
    assert lbg.n_iter_ == sum(len(h) - 1 for h in lbg.lloyd_history_)
    for h in lbg.lloyd_history_:
        drops = -np.diff(h)
        assert drops[-1] <= 1e-3 * h[-1] or len(h) - 1 == lbg.max_iter
        assert np.all(drops[:-1] > 1e-3 * h[2:]) or h[-1] == 0  # no earlier stop was due
    assert lbg.distortion_history_ == [h[-1] for h in lbg.lloyd_history_]


def test_lbg_first_split_moves_one_copy_of_the_mean_by_split_eps_rms():
    X = np.random.default_rng(1).standard_normal((200, 3)) * [1.0, 2.0, 3.0]
    lbg = LBG(2, split_eps=0.5, random_state=4).fit(X)
    mean = X.mean(axis=0)
    rms = np.sqrt(((X - mean) ** 2).sum(axis=1).mean() / 3)
    delta = 0.5 * rms * np.random.default_rng(4).standard_normal((1, 3))
    codebook = np.vstack([mean, mean + delta])
    after_split = ((X[:, None] - codebook[None]) ** 2).sum(axis=2).min(axis=1).mean()
    assert lbg.lloyd_history_[1][0] == pytest.approx(after_split, rel=1e-12)


def test_lbg_splits_the_most_distorted_cell_not_the_most_populated():
    rng = np.random.default_rng(2)
    tight = rng.normal(0.0, 0.01, size=(100, 1))
    wide = rng.normal(10.0, 3.0, size=(6, 1))
    codebook = LBG(3, random_state=0).fit(np.vstack([tight, wide])).codebook_[:, 0]
    assert (codebook > 3).sum() == 2 and (np.abs(codebook) < 0.1).sum() == 1


def test_empty_cells_are_reseeded_at_the_worst_served_vectors():
    # Cell 1 serves 0.0 worst (error 9 about its centroid 3), then each 3.5 (0.25): a
    # vector chosen once is not chosen again.
    X = np.array([[-10.0], [-10.1], [0.0]] + [[3.5]] * 6)
    codes = np.array([0, 0] + [1] * 7)
    new = _centroids(X, codes, np.zeros((4, 1)))
    np.testing.assert_allclose(new[:, 0], [-10.05, 3.0, 0.0, 3.5])
    # Cell 0 (errors 9, 1, 4) gives up its worst vector; what is left of its distortion
    # (5) is then below cell 1's (6), so the next empty cell comes from cell 1.
    r = np.sqrt(3.0)
    X = np.array([[5.0], [9.0], [10.0], [20 - r], [20 + r]])
    new = _centroids(X, np.array([0, 0, 0, 1, 1]), np.zeros((4, 1)))
    np.testing.assert_allclose(new[:, 0], [8.0, 20.0, 5.0, 20 - r])


def test_far_rows_get_their_nearest_codeword_where_the_full_distance_rounds():
    lbg = LBG(2, random_state=0).fit(np.array([[0.0, 0.0], [0.0, 1.0]] * 3))
    c0, c1 = (np.flatnonzero((lbg.codebook_ == c).all(axis=1))[0] for c in ([0, 0], [0, 1]))
    # ||x - c0||^2 = 1e28 + 1 and ||x - c1||^2 = 1e28 round to one value: vq says c0
    x = np.array([[1e14, 1.0]])
    assert vq(x, lbg.codebook_)[0][0] == min(c0, c1)
    assert lbg.encode(x)[0] == c1
    assert lbg.encode(np.array([[1e14, -1.0], [0.0, 0.9]])).tolist() == [c0, c1]
    with pytest.raises(ValueError, match="row 1 of X .* overflows its distance"):
        lbg.encode(np.array([[0.0, 0.0], [1e308, 1e308]]))
    with pytest.raises(ValueError, match="X has a non-finite value at row 0"):
        lbg.encode(np.array([[np.nan, 0.0]]))
    with pytest.raises(RuntimeError, match=r"LBG is not fitted: call fit\(X\) first"):
        LBG(2).encode(np.zeros((1, 1)))


# ---------------------------------------------------------------- spectra and normalizer
def test_normalizer_names_where_the_overflow_is_and_does_not_warn():
    xs = [np.ones((5, 1)) * np.arange(5)[:, None], np.arange(4.0)[:, None]]
    for i, sample in ((0, 2), (1, 0)):
        bad = [x.copy() for x in xs]
        bad[i][sample, 0] = 1e300
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with pytest.raises(ValueError, match=rf"\(trajectory {i}, sample {sample} is"):
                Normalizer().fit(bad)
    with pytest.raises(ValueError, match="trajectories is empty"):
        Normalizer().fit([])
    with pytest.raises(RuntimeError, match="Normalizer is not fitted"):
        Normalizer().transform(np.zeros((3, 1)))


def test_normalizer_constant_rule_is_per_dimension_and_handles_zeros():
    rng = np.random.default_rng(0)
    x = np.c_[rng.standard_normal(50), rng.standard_normal(50) * 1e13, np.zeros(50)]
    normalizer = Normalizer().fit([x])
    assert normalizer.constant_.tolist() == [False, False, True]
    z = normalizer.transform(x)
    assert np.isfinite(z).all() and np.all(z[:, 2] == 0)
    for bad in (np.zeros(3), np.zeros((3, 2))):
        with pytest.raises(ValueError, match=r"expected a \(t, 3\) trajectory"):
            normalizer.transform(bad)


def test_short_time_spectra_defaults_and_errors():
    x = np.random.default_rng(0).standard_normal((64, 1))
    assert short_time_spectra(x).shape == (7, 1, 16)  # K = 16, hop 8, two-sided amplitude
    with pytest.raises(ValueError, match="window must be at least 2 samples, got 1"):
        short_time_spectra(x, 1)
    with pytest.raises(ValueError, match="hop must be at least 1 sample, got 0"):
        short_time_spectra(x, 4, 0)
    with pytest.raises(ValueError, match="signal of 3 samples is shorter than the window 4"):
        short_time_spectra(x[:3], 4)
    with pytest.raises(ValueError, match=r"x must be a \(t, d\) array, got shape \(64,\)"):
        short_time_spectra(x[:, 0], 4)


# ---------------------------------------------------------------- encoder
def test_encoder_edge_settings_and_messages():
    x = [np.random.default_rng(i).standard_normal((40, 1)) for i in range(3)]
    SymbolEncoder(window=2, hop=1, n_levels=2, random_state=0).fit(x)  # the least allowed
    for field in ("spectrum", "fft_mode", "layout"):
        with pytest.raises(ValueError, match=f"^{field} must be one of"):
            SymbolEncoder(**{field: "nope"})
    encoder = SymbolEncoder(window=8, n_levels=2, random_state=0).fit(x)
    assert encoder.encode(np.zeros((8, 1))).shape == (1,)  # exactly one window
    with pytest.raises(ValueError, match="trajectory 0 has 7 samples, fewer than the window"):
        encoder.encode(np.zeros((7, 1)))
    with pytest.raises(ValueError, match=r"must be a \(t, d\) array with d >= 1"):
        encoder.fit([np.zeros((20, 0))])
    with pytest.raises(TypeError, match="trajectories must be a list of .* got list_iterator"):
        encoder.fit(iter(x))
    with pytest.raises(ValueError, match="trajectories is an empty list"):
        encoder.fit([])
    with pytest.raises(TypeError, match="trajectory 0 is not a numeric array"):
        encoder.fit([[["a", "b"]] * 20])


def test_a_failed_refit_leaves_the_encoder_unfitted():
    x = [np.random.default_rng(i).standard_normal((40, 1)) for i in range(3)]
    encoder = SymbolEncoder(window=8, n_levels=2, random_state=0).fit(x)
    with pytest.raises(ValueError, match="fewer than n_levels"):
        encoder.set_params(n_levels=4096).fit(x)
    with pytest.raises(RuntimeError, match="not fitted"):
        encoder.encode(x[0])


def test_an_overflowing_comparison_is_an_error_not_a_warning():
    x = [np.random.default_rng(i).standard_normal((40, 1)) for i in range(3)]
    encoder = SymbolEncoder(window=8, n_levels=2, spectrum="power", random_state=0).fit(x)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="trajectory 0: its power spectra overflow"):
            encoder.encode(x[0] * 1e200)


# ---------------------------------------------------------------- fit and parameters
def small_sets(seed=0, M=4):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, M, int(n)) for n in rng.integers(5, 30, 5)]


def test_fit_calls_back_with_the_iteration_and_the_model():
    seen = []
    model = DiscreteHMM(3, 4, random_state=0, n_iter=4, tol=None)
    model.fit(small_sets(), callback=lambda k, m: seen.append((k, m, m.transmat_.copy())))
    assert [k for k, _, _ in seen] == [0, 1, 2, 3] and all(m is model for _, m, _ in seen)
    np.testing.assert_array_equal(seen[-1][2], model.transmat_)
    assert model.monitor_.n_iter == 4 and model.monitor_.tol is None


def test_init_true_starts_again_and_two_restarts_are_checked_and_reported(capsys):
    seqs = small_sets()
    fresh = DiscreteHMM(3, 4, random_state=0).fit(seqs)
    again = DiscreteHMM(3, 4, random_state=0).fit(seqs).fit(seqs, init=True)
    np.testing.assert_array_equal(again.transmat_, fresh.transmat_)
    with pytest.raises(ValueError, match="n_init=2 restarts need 't' in init_params"):
        DiscreteHMM(3, 4, n_init=2, init_params="se").fit(seqs)
    DiscreteHMM(3, 4, random_state=0, n_init=2, n_iter=2, verbose=True).fit(seqs)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == "restart 0" and lines[3] == "restart 1" and len(lines) == 6


def test_messages_of_the_fit_contract_are_exact():
    seqs = small_sets()
    with pytest.raises(TypeError, match=r"^fit\(\) takes init or init_params, not both$"):
        DiscreteHMM(3, 4).fit(seqs, init=True, init_params="ste")
    model = DiscreteHMM(2, 3, "ergodic", floor=0.0).initialize()
    model.emissionprob_ = [np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.0]])]
    with pytest.raises(ValueError, match=r"^sequence 0 has probability zero under the current "
                                         r"model \(a symbol or transition it needs has "
                                         r"probability 0\); use floor > 0$"):
        model.predict_proba([np.array([2])])


def test_hand_set_parameters_are_checked_with_exact_messages():
    model = DiscreteHMM(2, 3, "ergodic").initialize()
    model.startprob_ = np.array([0.7, 0.7])
    with pytest.raises(ValueError, match=r"^startprob_ must sum to one; it sums to 1.4$"):
        model.score(np.array([0]))
    model.startprob_ = np.array([1.5, -0.5])
    with pytest.raises(ValueError, match=r"^startprob_ must be finite and non-negative$"):
        model.score(np.array([0]))
    model.startprob_ = np.array([0.5, 0.5])
    model.emissionprob_ = model.emissionprob_ * 2
    with pytest.raises(ValueError, match=r"^emissionprob_ has 2 arrays; the model has 1 "
                                         r"stream\(s\)$"):
        model.score(np.array([0]))
    del model.transmat_
    with pytest.raises(RuntimeError, match=r"^transmat_ is not set: call fit\(\) \(with 't' in "
                                           r"init_params\) or set it first$"):
        model.score(np.array([0]))


def test_unvisited_states_keep_their_rows_and_one_sequence_updates_the_start():
    model = DiscreteHMM(3, 4, "bakis", random_state=0, floor=0.0).initialize()
    before = model.transmat_.copy(), model.emissionprob_[0].copy()
    model.fit([np.array([1]), np.array([2])], n_iter=1, init=False)  # no transition at all
    np.testing.assert_array_equal(model.transmat_, before[0])
    np.testing.assert_array_equal(model.emissionprob_[0][1:], before[1][1:])  # never visited
    np.testing.assert_allclose(model.emissionprob_[0][0], [0, 0.5, 0.5, 0])
    hmmlearn = pytest.importorskip("hmmlearn.hmm")
    one = DiscreteHMM(3, 4, "ergodic", random_state=1, floor=0.0).initialize()
    one.startprob_ = np.array([0.2, 0.3, 0.5])
    one.emissionprob_ = [np.random.default_rng(2).dirichlet(np.ones(4), size=3)]
    ref = hmmlearn.CategoricalHMM(3, n_features=4, init_params="", n_iter=1, tol=-np.inf)
    ref.startprob_, ref.transmat_ = one.startprob_.copy(), one.transmat_.copy()
    ref.emissionprob_ = one.emissionprob_[0].copy()
    seq = np.array([0, 3, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref.fit(seq[:, None])
    one.fit([seq], n_iter=1, init=False)
    np.testing.assert_allclose(one.startprob_, ref.startprob_, atol=1e-12)
    np.testing.assert_allclose(one.emissionprob_[0], ref.emissionprob_, atol=1e-12)


def test_sequence_shapes_lengths_and_masks_are_named_exactly():
    one, two = DiscreteHMM(2, 3).initialize(), DiscreteHMM(2, [3, 3]).initialize()
    with pytest.raises(ValueError, match=r"must be \(T,\) or \(T, 1\)$"):
        one.score(np.zeros((4, 2), dtype=int))
    with pytest.raises(ValueError, match=r"must be \(T, 2\)$"):
        two.score(np.zeros(4, dtype=int))
    model = DiscreteHMM(2, 3, random_state=0).fit([np.array([0.0, 1.0, 2.0])])  # whole floats
    X = np.array([0, 1, 2, 1])
    assert model.fit(X, [4]).n_iter_ >= 1  # one length is fine
    with pytest.raises(ValueError, match="lengths must be a non-empty list of ints >= 1"):
        model.fit(X, [[4]])
    masked = np.ma.masked_array([0, 1], mask=[0, 1])
    for call, name in ((lambda: model.fit([masked]), r"X\[0\]"),
                       (lambda: model.score(masked), "sequences"),
                       (lambda: model.viterbi(masked), "sequence")):
        with pytest.raises(TypeError, match=rf"^{name} is a masked array; DiscreteHMM does not "
                                            "model missing samples: drop them"):
            call()


@pytest.mark.parametrize("backend", ["numpy", "numba", "numba_parallel"])
def test_each_backend_runs_its_own_kernels(monkeypatch, backend):
    from hmmskill import _kernels, _kernels_numba

    calls = []

    def spy(module, name):
        real = getattr(module, name)

        def wrapped(*args, **kwargs):
            calls.append((module.__name__.rsplit(".", 1)[-1], name, kwargs.get("parallel")))
            return real(*args, **kwargs)

        monkeypatch.setattr(module, name, wrapped)

    for module in (_kernels, _kernels_numba):
        for name in ("forward_loglik", "posteriors"):
            spy(module, name)
    seqs = small_sets()
    model = DiscreteHMM(3, 4, random_state=0, n_iter=1, backend=backend).fit(seqs)
    model.score_many(seqs)
    kernel = "_kernels" if backend == "numpy" else "_kernels_numba"
    parallel = None if backend == "numpy" else backend == "numba_parallel"
    assert calls == [(kernel, "posteriors", parallel), (kernel, "forward_loglik", parallel)]
