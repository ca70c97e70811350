"""Property-based tests (hypothesis) of the library's invariants: what must hold for
every model, sequence set and signal, not just for the examples the other tests pick."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill import (
    DiscreteHMM,
    SymbolEncoder,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.metrics import iterations_to_converge, roc_auc
from hmmskill.similarity import similarity_matrix, split_subsequences
from hmmskill.spectra import Normalizer, n_windows, short_time_spectra
from hmmskill.topology import start_mask, transition_mask
from hmmskill.vq import LBG, stage_sizes

cases = st.tuples(
    st.integers(0, 2**32 - 1),  # seed
    st.integers(1, 4),  # states
    st.integers(2, 5),  # symbols
    st.sampled_from(["ergodic", "bakis"]),
    st.integers(1, 3),  # max_jump
)


def model_and_data(case, n_seqs=4):
    seed, N, M, topology, jump = case
    rng = np.random.default_rng(seed)
    model = DiscreteHMM(N, M, topology, jump, random_state=rng, floor=0.0).initialize()
    if topology == "ergodic":
        model.startprob_ = rng.dirichlet(np.ones(N))
    model.emissionprob_ = [rng.dirichlet(np.ones(M), size=N)]
    seqs = [rng.integers(0, M, size=int(rng.integers(1, 12))) for _ in range(n_seqs)]
    return model, seqs


@settings(max_examples=40, deadline=None)
@given(case=cases)
def test_posteriors_viterbi_and_scores_agree(case):
    model, seqs = model_and_data(case)
    X, lengths = np.concatenate(seqs), [len(s) for s in seqs]
    logp, gamma = model.score_samples(X, lengths)
    assert logp == pytest.approx(model.score_many(seqs).sum(), rel=1e-10)
    np.testing.assert_allclose(gamma.sum(axis=1), 1.0, rtol=1e-10)
    starts = np.cumsum(lengths) - lengths
    # A state the topology cannot start in has posterior zero at every first step.
    assert np.all(gamma[starts][:, ~start_mask(model.n_states, model.topology)] == 0)
    path = model.predict(X, lengths)
    mask = transition_mask(model.n_states, model.topology, model.max_jump)
    for seq, p in zip(seqs, np.split(path, np.cumsum(lengths)[:-1])):
        best, viterbi_path = model.viterbi(seq)
        np.testing.assert_array_equal(p, viterbi_path)
        assert np.all(mask[p[:-1], p[1:]])  # the path uses allowed transitions only
        assert best <= model.score(seq) + 1e-12  # one path cannot beat all paths


@settings(max_examples=30, deadline=None)
@given(case=cases, order=st.permutations(range(4)))
def test_fit_does_not_depend_on_the_order_of_the_sequences(case, order):
    a, seqs = model_and_data(case)
    b = DiscreteHMM(**a.get_params())
    b.startprob_, b.transmat_, b.emissionprob_ = a.startprob_, a.transmat_, a.emissionprob_
    for model, data in ((a, seqs), (b, [seqs[i] for i in order])):
        model.set_params(init_params="", n_iter=3, tol=None).fit(data)
    np.testing.assert_allclose(a.startprob_, b.startprob_, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.transmat_, b.transmat_, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.emissionprob_[0], b.emissionprob_[0], rtol=1e-9, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(case=cases)
def test_em_never_lowers_the_likelihood_without_a_floor(case):
    model, seqs = model_and_data(case)
    model.set_params(init_params="", n_iter=6, tol=None).fit(seqs)
    assert np.all(np.diff(model.history_) >= -1e-9 * np.abs(model.history_[1:]).max())
    mask = transition_mask(model.n_states, model.topology, model.max_jump)
    assert np.all(model.transmat_[~mask] == 0)
    np.testing.assert_allclose(model.transmat_.sum(axis=1), 1.0, rtol=1e-12)


@settings(max_examples=30, deadline=None)
@given(case=cases, floor=st.floats(1e-6, 0.19))
def test_the_floor_holds_after_renormalization(case, floor):
    model, seqs = model_and_data(case)
    M = model.alphabet_sizes[0]
    model.set_params(init_params="", n_iter=2, floor=floor).fit(seqs)
    B = model.emissionprob_[0]
    np.testing.assert_allclose(B.sum(axis=1), 1.0, rtol=1e-12)
    assert B.min() >= floor / (1 + M * floor) * (1 - 1e-12)


@settings(max_examples=30, deadline=None)
@given(case=cases)
def test_free_parameters_count_the_allowed_entries(case):
    model, _ = model_and_data(case)
    N, M = model.n_states, model.alphabet_sizes[0]
    mask = transition_mask(N, model.topology, model.max_jump)
    starts = start_mask(N, model.topology).sum()
    assert model.free_parameters() == (starts - 1) + (mask.sum() - N) + N * (M - 1)
    for params in ("", "s", "t", "e", "st", "te"):
        part = DiscreteHMM(N, M, model.topology, model.max_jump, params=params)
        expected = {"s": starts - 1, "t": mask.sum() - N, "e": N * (M - 1)}
        assert part.free_parameters() == sum(expected[c] for c in params)


@settings(max_examples=30, deadline=None)
@given(case=cases, case_v=cases)
def test_similarity_identities(case, case_v):
    u, seqs_u = model_and_data(case)
    v, seqs_v = model_and_data(case_v)
    if v.alphabet_sizes != u.alphabet_sizes:
        v, seqs_v = u, [np.flip(s) for s in seqs_u]
    assert stochastic_similarity(u, seqs_u, seqs_u) == pytest.approx(1.0, rel=1e-12)
    finite = np.isfinite(u.score_many(seqs_v)).all() and np.isfinite(v.score_many(seqs_u)).all()
    if not finite:
        return
    assert symmetric_similarity(u, v, seqs_u, seqs_v) == pytest.approx(
        symmetric_similarity(v, u, seqs_v, seqs_u), rel=1e-10)
    assert symmetric_similarity(u, u, seqs_u, seqs_u) == pytest.approx(1.0, rel=1e-12)
    table = similarity_matrix({"u": u, "v": v}, {"u": seqs_u, "v": seqs_v})
    assert table.loc["u", "u"] == pytest.approx(1.0) and table.loc["v", "v"] == pytest.approx(1.0)
    assert table.loc["v", "u"] == pytest.approx(stochastic_similarity(u, seqs_u, seqs_v), rel=1e-12)
    assert table.loc["u", "v"] == pytest.approx(stochastic_similarity(v, seqs_v, seqs_u), rel=1e-12)


@settings(max_examples=50, deadline=None)
@given(n=st.integers(0, 200), length=st.integers(1, 30), min_length=st.none() | st.integers(0, 30))
def test_split_subsequences_keeps_order_and_sizes(n, length, min_length):
    symbols = np.arange(n)
    if min_length is not None and min_length > length:
        with pytest.raises(ValueError, match="min_length must be an int in"):
            split_subsequences(symbols, length, min_length)
        return
    least = max(1, length // 2 if min_length is None else min_length)
    if n < least:
        with pytest.raises(ValueError, match="gives no subsequence"):
            split_subsequences(symbols, length, min_length)
        return
    pieces = split_subsequences(symbols, length, min_length)
    joined = np.concatenate(pieces)
    np.testing.assert_array_equal(joined, symbols[:len(joined)])  # a prefix, in order
    assert all(len(p) == length for p in pieces[:-1])
    assert least <= len(pieces[-1]) <= length
    assert n - len(joined) < least  # only a last short piece is dropped


@settings(max_examples=40, deadline=None)
@given(t=st.integers(2, 120), window=st.integers(2, 24), hop=st.integers(1, 24),
       spectrum=st.sampled_from(["amplitude", "power"]),
       fft_mode=st.sampled_from(["twosided", "onesided"]), seed=st.integers(0, 1000))
def test_spectra_are_the_hamming_windowed_fft(t, window, hop, spectrum, fft_mode, seed):
    x = np.random.default_rng(seed).standard_normal((t, 2))
    if t < window:
        with pytest.raises(ValueError, match="shorter than the window"):
            short_time_spectra(x, window, hop, spectrum, fft_mode)
        return
    S = short_time_spectra(x, window, hop, spectrum, fft_mode)
    T = n_windows(t, window, hop)
    F = window if fft_mode == "twosided" else window // 2 + 1
    assert S.shape == (T, 2, F) and T == (t - window) // hop + 1
    w = 0.54 - 0.46 * np.cos(2 * np.pi * np.arange(window) / window)  # periodic Hamming
    for p in {0, T - 1}:
        X = np.abs(np.fft.fft(w[:, None] * x[p * hop:p * hop + window], axis=0))[:F].T
        np.testing.assert_allclose(S[p], X**2 if spectrum == "power" else X, atol=1e-10)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 1000), d=st.integers(1, 3), t=st.integers(2, 60))
def test_normalizer_standardizes_the_source(seed, d, t):
    rng = np.random.default_rng(seed)
    xs = [rng.standard_normal((t, d)) * rng.uniform(0.1, 10, d) + rng.uniform(-5, 5, d)
          for _ in range(2)]
    xs[0][:, 0] = 2.5 if d > 1 else xs[0][:, 0]
    normalizer = Normalizer().fit(xs)
    z = np.concatenate([normalizer.transform(x) for x in xs])
    varying = ~normalizer.constant_
    np.testing.assert_allclose(z.mean(axis=0), 0.0, atol=1e-10)
    np.testing.assert_allclose(z[:, varying].std(axis=0), 1.0, rtol=1e-10)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 1000), n_levels=st.integers(1, 12), d=st.integers(1, 3))
def test_lbg_codebook_invariants(seed, n_levels, d):
    X = np.random.default_rng(seed).standard_normal((60, d))
    lbg = LBG(n_levels, random_state=seed).fit(X)
    assert lbg.codebook_.shape == (n_levels, d)
    assert lbg.stage_sizes_ == stage_sizes(n_levels) and lbg.stage_sizes_[-1] == n_levels
    assert np.all(np.diff(lbg.distortion_history_) <= 1e-12)  # splitting never hurts
    assert lbg.counts_.sum() == 60 and lbg.counts_.min() > 0
    np.testing.assert_array_equal(lbg.encode(lbg.codebook_), np.arange(n_levels))
    codes = lbg.encode(X)
    brute = np.argmin(((X[:, None, :] - lbg.codebook_[None]) ** 2).sum(axis=2), axis=1)
    np.testing.assert_array_equal(codes, brute)
    assert lbg.distortion_ == pytest.approx(
        ((X - lbg.codebook_[codes]) ** 2).sum(axis=1).mean(), rel=1e-10)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), layout=st.sampled_from(["joined", "streams"]),
       t=st.integers(16, 90))
def test_encoder_symbol_counts_and_ranges(seed, layout, t):
    rng = np.random.default_rng(seed)
    source = [np.cumsum(rng.standard_normal((100, 2)), axis=0) for _ in range(3)]
    encoder = SymbolEncoder(window=8, n_levels=4, layout=layout, random_state=seed).fit(source)
    symbols = encoder.encode(rng.standard_normal((t, 2)))
    assert len(symbols) == encoder.n_windows(t) == (t - 8) // 4 + 1
    assert symbols.shape == ((len(symbols),) if layout == "joined" else (len(symbols), 2))
    sizes = np.atleast_1d(encoder.n_symbols_)
    assert symbols.min() >= 0 and np.all(np.atleast_2d(symbols.T).T.max(axis=0) < sizes)
    np.testing.assert_array_equal(encoder.fit_transform(source)[1], encoder.encode(source[1]))


@settings(max_examples=50, deadline=None)
@given(scores=st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=30), seed=st.integers(0, 99))
def test_roc_auc_is_the_share_of_pairs_ordered(scores, seed):
    scores = np.array(scores)
    positive = np.random.default_rng(seed).random(len(scores)) < 0.5
    if positive.all() or not positive.any():
        positive[0] = not positive[0]
    pos, neg = scores[positive], scores[~positive]
    pairs = (pos[:, None] > neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    assert roc_auc(scores, positive) == pytest.approx(pairs / (len(pos) * len(neg)))


@settings(max_examples=50, deadline=None)
@given(gains=st.lists(st.floats(0, 100), min_size=1, max_size=20),
       fraction=st.floats(0.001, 0.999))
def test_iterations_to_converge_is_the_first_close_enough(gains, fraction):
    curve = np.concatenate([[0.0], np.cumsum(gains)])
    k = iterations_to_converge(curve, fraction)
    rise = curve[-1] - curve[0]
    assert 1 <= k < len(curve)
    assert curve[-1] - curve[k] <= fraction * rise
    assert all(curve[-1] - curve[j] > fraction * rise for j in range(1, k))
