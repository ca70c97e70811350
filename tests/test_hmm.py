"""DiscreteHMM against brute force, hmmlearn, and its own invariants."""

import itertools
import stat
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill.hmm import DiscreteHMM

BACKENDS = ["numba", "numba_parallel", "numpy"]


def random_model(rng, n_states, sizes, topology="ergodic", backend="numba"):
    model = DiscreteHMM(n_states, sizes if len(sizes) > 1 else sizes[0], topology,
                        random_state=rng, backend=backend)
    model.initialize()
    if topology == "ergodic":
        model.startprob_ = rng.dirichlet(np.ones(n_states))
    model.emissionprob_ = [rng.dirichlet(np.ones(m), size=n_states) for m in sizes]
    return model


def brute_force(model, seq):
    """log P(O), state marginals, transition counts and best path by enumerating paths."""
    seq = np.asarray(seq).reshape(len(seq), -1)
    T, N = len(seq), model.n_states
    E = np.ones((T, N))
    for r, B in enumerate(model.emissionprob_):
        E *= B[:, seq[:, r]].T
    total, gamma, xi = 0.0, np.zeros((T, N)), np.zeros((N, N))
    best, best_path = -1.0, None
    for path in itertools.product(range(N), repeat=T):
        p = model.startprob_[path[0]] * E[0, path[0]]
        for t in range(1, T):
            p *= model.transmat_[path[t - 1], path[t]] * E[t, path[t]]
        total += p
        for t in range(T):
            gamma[t, path[t]] += p
        for t in range(1, T):
            xi[path[t - 1], path[t]] += p
        if p > best:
            best, best_path = p, path
    return np.log(total), gamma / total, xi / total, np.log(best), np.array(best_path)


model_cases = st.tuples(
    st.integers(0, 10_000),  # seed
    st.integers(1, 3),  # states
    st.lists(st.integers(1, 4), min_size=1, max_size=3),  # alphabet sizes
    st.integers(1, 6),  # length
    st.sampled_from(["ergodic", "bakis"]),
)


@pytest.mark.parametrize("backend", BACKENDS)
@settings(max_examples=40, deadline=None)
@given(case=model_cases)
def test_forward_backward_and_viterbi_match_brute_force(backend, case):
    seed, N, sizes, T, topology = case
    rng = np.random.default_rng(seed)
    model = random_model(rng, N, sizes, topology, backend)
    seq = np.stack([rng.integers(0, m, size=T) for m in sizes], axis=1)
    loglik, gamma, xi, best_logp, _ = brute_force(model, seq)

    assert model.score(seq) == pytest.approx(loglik, rel=1e-10, abs=1e-12)
    stats = model.expected_counts([seq])
    assert stats.start == pytest.approx(gamma[0], abs=1e-10)
    assert stats.trans == pytest.approx(xi, abs=1e-10)
    for r, m in enumerate(sizes):
        expected = np.stack([gamma[seq[:, r] == k].sum(axis=0) for k in range(m)], axis=1)
        assert stats.emit[r] == pytest.approx(expected, abs=1e-10)
    logp, path = model.viterbi(seq)
    assert logp == pytest.approx(best_logp, rel=1e-10, abs=1e-12)
    # Ties aside, the path must reach the same probability as the brute-force best.
    assert model_path_logp(model, seq, path) == pytest.approx(best_logp, rel=1e-10, abs=1e-12)


def model_path_logp(model, seq, path):
    logp = np.log(model.startprob_[path[0]])
    for t in range(len(path)):
        if t:
            logp += np.log(model.transmat_[path[t - 1], path[t]])
        for r, B in enumerate(model.emissionprob_):
            logp += np.log(B[path[t], seq[t, r]])
    return logp


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("topology", ["ergodic", "bakis"])
def test_loglik_and_one_em_step_equal_hmmlearn(backend, topology):
    hmmlearn = pytest.importorskip("hmmlearn.hmm")
    rng = np.random.default_rng(3)
    N, M = 4, 12
    model = random_model(rng, N, [M], topology, backend)
    seqs = [rng.integers(0, M, size=rng.integers(2, 80)) for _ in range(15)]
    ref = hmmlearn.CategoricalHMM(N, n_features=M, init_params="", params="ste",
                                  implementation="log", n_iter=1, tol=-np.inf)
    ref.startprob_, ref.transmat_ = model.startprob_.copy(), model.transmat_.copy()
    ref.emissionprob_ = model.emissionprob_[0].copy()
    X, lengths = np.concatenate(seqs)[:, None], [len(s) for s in seqs]
    ours = model.score_many(seqs)
    theirs = np.array([ref.score(s[:, None]) for s in seqs])
    np.testing.assert_allclose(ours, theirs, rtol=1e-8)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref.fit(X, lengths)
    model.fit(seqs, n_iter=1, floor=0.0, init=False)
    np.testing.assert_allclose(model.startprob_, ref.startprob_, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(model.transmat_, ref.transmat_, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(model.emissionprob_[0], ref.emissionprob_, rtol=1e-8,
                               atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_streams_equal_one_stream_over_product_alphabet(backend):
    rng = np.random.default_rng(5)
    N, sizes = 3, [3, 4]
    multi = random_model(rng, N, sizes, "bakis", backend)
    product = DiscreteHMM(N, sizes[0] * sizes[1], "bakis", backend=backend)
    product.startprob_, product.transmat_ = multi.startprob_, multi.transmat_
    B0, B1 = multi.emissionprob_
    product.emissionprob_ = [(B0[:, :, None] * B1[:, None, :]).reshape(N, -1)]
    seqs = [np.stack([rng.integers(0, 3, size=40), rng.integers(0, 4, size=40)], axis=1)
            for _ in range(5)]
    flat = [s[:, 0] * sizes[1] + s[:, 1] for s in seqs]
    np.testing.assert_allclose(multi.score_many(seqs), product.score_many(flat), rtol=1e-12)
    # The transitions are re-estimated from the same posteriors, so they agree too.
    multi.fit(seqs, n_iter=1, floor=0, init=False)
    product.fit(flat, n_iter=1, floor=0, init=False)
    np.testing.assert_allclose(multi.transmat_, product.transmat_, rtol=1e-10, atol=1e-14)


@pytest.mark.parametrize("backend", BACKENDS)
def test_bakis_zeros_stay_zero_and_history_never_decreases(backend):
    rng = np.random.default_rng(7)
    source = random_model(rng, 5, [16], "bakis", backend)
    seqs = [source.sample(120, random_state=i)[0] for i in range(8)]
    model = DiscreteHMM(5, 16, "bakis", random_state=0, backend=backend)
    model.fit(seqs, n_iter=20, floor=0.0)
    mask = model.transmat_mask
    assert np.all(model.transmat_[~mask] == 0.0)
    assert np.all(model.startprob_[1:] == 0.0)
    assert model.transmat_[-1, -1] == 1.0
    assert np.all(np.diff(model.history_) >= -1e-9 * np.abs(model.history_[1:]))
    assert model.history_[-1] > model.history_[0]


def test_fit_is_seeded_and_initializes_as_the_paper():
    seqs = [np.arange(30) % 8, (np.arange(25) * 3) % 8]
    a = DiscreteHMM(5, 8, random_state=42)
    a.initialize()
    np.testing.assert_array_equal(a.emissionprob_[0], np.full((5, 8), 1 / 8))
    np.testing.assert_array_equal(a.startprob_, [1, 0, 0, 0, 0])
    mask = a.transmat_mask
    assert np.all(a.transmat_[mask] > 0) and np.all(a.transmat_[~mask] == 0)
    b1 = DiscreteHMM(5, 8, random_state=42).fit(seqs)
    b2 = DiscreteHMM(5, 8, random_state=42).fit(seqs)
    np.testing.assert_array_equal(b1.transmat_, b2.transmat_)
    b3 = DiscreteHMM(5, 8, random_state=43).fit(seqs)
    assert not np.array_equal(b1.transmat_, b3.transmat_)


@pytest.mark.parametrize("backend", BACKENDS)
def test_long_and_unfinishable_sequences_stay_finite(backend):
    rng = np.random.default_rng(11)
    model = random_model(rng, 5, [64], "bakis", backend)
    long = rng.integers(0, 64, size=1_000_000)
    score = model.score(long)
    assert np.isfinite(score) and score < 0
    # Shorter than the number of states: the chain cannot reach its last state.
    for T in (1, 2, 3):
        assert np.isfinite(model.score(long[:T]))
    model.fit([long[:T] for T in (1, 2, 3, 4)], n_iter=3, init=False)
    assert np.all(np.isfinite(model.transmat_)) and np.all(np.isfinite(model.history_))


def test_numba_and_numpy_backends_agree_on_long_batches():
    rng = np.random.default_rng(2)
    a = random_model(rng, 5, [32, 8], "bakis", "numba")
    b = DiscreteHMM(5, [32, 8], "bakis", backend="numpy")
    b.startprob_, b.transmat_, b.emissionprob_ = a.startprob_, a.transmat_, a.emissionprob_
    seqs = [np.stack([rng.integers(0, 32, n), rng.integers(0, 8, n)], axis=1)
            for n in (1, 2, 50, 3001, 10_000)]
    np.testing.assert_allclose(a.score_many(seqs), b.score_many(seqs), rtol=1e-11)
    sa, sb = a.expected_counts(seqs), b.expected_counts(seqs)
    np.testing.assert_allclose(sa.trans, sb.trans, rtol=1e-9, atol=1e-9)
    for ea, eb in zip(sa.emit, sb.emit):
        np.testing.assert_allclose(ea, eb, rtol=1e-9, atol=1e-9)


def test_floor_keeps_unseen_symbols_finite():
    seqs = [np.array([0, 1, 2, 1, 0] * 10)]
    unseen = np.array([0, 1, 3, 1])
    floored = DiscreteHMM(3, 4, random_state=0).fit(seqs, floor=1e-4)
    assert np.all(floored.emissionprob_[0] >= 1e-4 * 0.99)
    assert np.isfinite(floored.score(unseen))
    bare = DiscreteHMM(3, 4, random_state=0).fit(seqs, floor=0.0)
    assert bare.score(unseen) == -np.inf
    with pytest.raises(ValueError, match="sequence 1 has probability zero"):
        bare.fit([seqs[0], unseen], n_iter=1, floor=0.0, init=False)


def test_partial_fit_in_one_step_equals_batch_fit():
    rng = np.random.default_rng(4)
    seqs = [rng.integers(0, 6, size=50) for _ in range(6)]
    batch = DiscreteHMM(4, 6, random_state=9).fit(seqs, n_iter=1, floor=1e-3)
    online = DiscreteHMM(4, 6, random_state=9).partial_fit(seqs, floor=1e-3)
    np.testing.assert_allclose(online.transmat_, batch.transmat_, rtol=1e-12)
    np.testing.assert_allclose(online.emissionprob_[0], batch.emissionprob_[0], rtol=1e-12)
    # Arriving one by one differs, but accumulates all counts.
    stepwise = DiscreteHMM(4, 6, random_state=9)
    for s in seqs:
        stepwise.partial_fit([s], floor=1e-3)
    assert stepwise.stats_.n_sequences == len(seqs)


def test_sample_shapes_and_fit_recovers_likelihood():
    rng = np.random.default_rng(8)
    truth = random_model(rng, 3, [5, 7], "bakis")
    symbols, states = truth.sample(500, random_state=1)
    assert symbols.shape == (500, 2) and states.shape == (500,)
    assert np.all(np.diff(states) >= 0)  # left-right
    seqs = [truth.sample(200, random_state=i)[0] for i in range(20)]
    fitted = DiscreteHMM(3, [5, 7], "bakis", random_state=0).fit(seqs, n_iter=30, floor=0)
    held_out = [truth.sample(200, random_state=100 + i)[0] for i in range(5)]
    gap = (fitted.score_many(held_out) - truth.score_many(held_out)).sum() / 1000
    assert abs(gap) < 0.1  # nats per symbol


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    model = random_model(rng, 4, [5, 3], "bakis")
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = DiscreteHMM.load(path)
    assert loaded.alphabet_sizes == (5, 3) and loaded.topology == "bakis"
    np.testing.assert_array_equal(loaded.transmat_, model.transmat_)
    for a, b in zip(loaded.emissionprob_, model.emissionprob_):
        np.testing.assert_array_equal(a, b)
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    # the mode a plain open() gives under the user's umask, not mkstemp's private 0600
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_corrupt_foreign_and_newer_files_are_rejected(tmp_path):
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(ValueError, match="not a readable hmmskill model"):
        DiscreteHMM.load(corrupt)
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, header=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="not an hmmskill DiscreteHMM"):
        DiscreteHMM.load(foreign)
    model = random_model(np.random.default_rng(0), 2, [3])
    model.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as data:
        arrays = dict(data)
    arrays["header"] = np.array(str(arrays["header"]).replace('"version": 1', '"version": 99'))
    np.savez(tmp_path / "newer.npz", **arrays)
    with pytest.raises(ValueError, match="format version 99"):
        DiscreteHMM.load(tmp_path / "newer.npz")


@pytest.mark.parametrize(
    "sequence, message",
    [
        (np.array([0, 1, 4]), r"symbol 4 at sample 2, stream 0 is out of range \[0, 4\)"),
        (np.array([0, -1]), "symbol -1 at sample 1"),
        (np.array([0.0, 1.5]), "sample 1, stream 0 is 1.5"),
        (np.array(["a", "b"]), "integer symbols"),
        (np.zeros((3, 2), dtype=int), r"1 stream\(s\)"),
        (np.array([], dtype=int), "is empty"),
    ],
)
def test_bad_symbols_are_named(sequence, message):
    model = DiscreteHMM(2, 4, random_state=0)
    with pytest.raises(ValueError, match=message):
        model.fit([np.array([0, 1, 2]), sequence])
    assert not hasattr(model, "transmat_")  # nothing was trained


def test_bad_settings_and_hand_set_parameters():
    with pytest.raises(ValueError, match="topology"):
        DiscreteHMM(3, 4, topology="circular")
    with pytest.raises(ValueError, match="n_states"):
        DiscreteHMM(0, 4)
    with pytest.raises(ValueError, match=r"X must be \(n,\) or \(n, n_streams\)"):
        DiscreteHMM(3, 4).fit(np.zeros((2, 2, 2), dtype=int))
    model = DiscreteHMM(2, 3)
    model.startprob_ = np.array([1.0, 0.0])
    model.transmat_ = np.array([[0.5, 0.6], [0.0, 1.0]])
    model.emissionprob_ = [np.full((2, 3), 1 / 3)]
    with pytest.raises(ValueError, match=r"transmat_ must sum to one \(row 0\); it sums to 1.1"):
        model.score(np.array([0, 1]))
    model.transmat_ = np.array([[0.5, 0.5], [0.0, 1.0]])
    model.emissionprob_ = [np.full((2, 4), 1 / 4)]
    with pytest.raises(ValueError, match=r"emissionprob_\[0\] has shape \(2, 4\)"):
        model.score(np.array([0, 1]))


def test_log_increments_sum_to_the_score_and_flag_an_unlikely_symbol():
    rng = np.random.default_rng(6)
    model = random_model(rng, 3, [6], "bakis")
    model.emissionprob_[0][:, 5] = 1e-6
    model.emissionprob_[0] /= model.emissionprob_[0].sum(axis=1, keepdims=True)
    seq = model.sample(60, random_state=2)[0]
    seq[30] = 5
    inc = model.log_increments(seq)
    assert inc.shape == (60,)
    assert inc.sum() == pytest.approx(model.score(seq), rel=1e-12)
    assert int(np.argmin(inc)) == 30
    # Each prefix's score is the running sum.
    assert inc[:10].sum() == pytest.approx(model.score(seq[:10]), rel=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_arbitrary_zero_patterns_match_brute_force(backend):
    """The compiled kernels skip transitions outside each row's and column's band."""
    rng = np.random.default_rng(12)
    model = random_model(rng, 3, [4], "ergodic", backend)
    model.transmat_ = np.array([[0.0, 0.0, 1.0], [0.6, 0.4, 0.0], [0.0, 0.7, 0.3]])
    model.startprob_ = np.array([0.2, 0.0, 0.8])
    for seed in range(5):
        seq = np.random.default_rng(seed).integers(0, 4, size=(5, 1))
        loglik, _, xi, _, _ = brute_force(model, seq)
        assert model.score(seq) == pytest.approx(loglik, rel=1e-10)
        stats = model.expected_counts([seq])
        assert stats.trans == pytest.approx(xi, abs=1e-10)


@pytest.mark.parametrize("backend", BACKENDS)
def test_batched_scores_equal_one_by_one_with_impossible_sequences(backend):
    """Sequences scored side by side (paired in the compiled kernel) keep their own
    results, an impossible one (-inf) included, whatever its partner's length."""
    rng = np.random.default_rng(1)
    model = random_model(rng, 3, [4], "ergodic", backend)
    model.emissionprob_[0][:, 3] = 0.0  # symbol 3 can never be emitted
    model.emissionprob_[0] /= model.emissionprob_[0].sum(axis=1, keepdims=True)
    seqs = [rng.integers(0, 3, n) for n in (7, 3, 40, 1, 12, 12, 5)]
    seqs[2][20] = 3
    seqs[4][0] = 3
    batched = model.score_many(seqs)
    alone = np.array([model.score(s) for s in seqs])
    np.testing.assert_allclose(batched, alone, rtol=1e-12)
    assert np.isneginf(batched[2]) and np.isneginf(batched[4])
    assert np.isfinite(batched[[0, 1, 3, 5, 6]]).all()
