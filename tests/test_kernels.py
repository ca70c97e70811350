"""The forward-backward kernels on arrays: brute force, hmmlearn, and each other.

Every kernel (numpy's chunked scans, numba's generated loops serial and parallel, and
the generic compiled loops that run past the generated kernels' size) must give the same log-likelihoods, posteriors and expected counts; brute-force enumeration
of state paths is the truth on tiny models, hmmlearn on long ones.
"""

import itertools
import tracemalloc
import warnings

import numpy as np
import pytest

from hmmskill import _kernels, _kernels_generic, _kernels_numba
from hmmskill.hmm import DiscreteHMM
from hmmskill.topology import random_stochastic, start_mask, transition_mask


def numba_serial(*args, **kwargs):
    return _kernels_numba.posteriors(*args, **kwargs)


def numba_parallel(*args, **kwargs):
    return _kernels_numba.posteriors(*args, parallel=True, **kwargs)


def generic(fn):
    """``fn`` with the generic compiled kernels in place of the generated ones."""
    def call(*args, **kwargs):
        chosen = _kernels_numba.kernels
        _kernels_numba.kernels = lambda N, band: _kernels_generic
        try:
            return fn(*args, **kwargs)
        finally:
            _kernels_numba.kernels = chosen
    return call


POSTERIORS = {"numpy": _kernels.posteriors, "numba": numba_serial,
              "numba_parallel": numba_parallel, "generic": generic(numba_serial),
              "generic_parallel": generic(numba_parallel)}
LOGLIK = {"numpy": _kernels.forward_loglik,
          "numba": _kernels_numba.forward_loglik,
          "numba_parallel": lambda *a: _kernels_numba.forward_loglik(*a, parallel=True),
          "generic": generic(_kernels_numba.forward_loglik),
          "generic_parallel": generic(
              lambda *a: _kernels_numba.forward_loglik(*a, parallel=True))}


def random_params(rng, N, sizes, topology, max_jump=2):
    start = start_mask(N, topology)
    pi = start / start.sum() if topology == "bakis" else rng.dirichlet(np.ones(N))
    A = random_stochastic(transition_mask(N, topology, max_jump), rng)
    return pi, A, [rng.dirichlet(np.ones(m), size=N) for m in sizes]


def brute_force(pi, A, emissions, seq):
    """log P(O), gamma (T, N), xi summed (N, N) and the symbol counts, by enumeration."""
    T, N = len(seq), len(pi)
    E = np.ones((T, N))
    for r, B in enumerate(emissions):
        E *= B[:, seq[:, r]].T
    total, gamma, xi = 0.0, np.zeros((T, N)), np.zeros((N, N))
    for path in itertools.product(range(N), repeat=T):
        p = pi[path[0]] * E[0, path[0]]
        for t in range(1, T):
            p *= A[path[t - 1], path[t]] * E[t, path[t]]
        total += p
        gamma[np.arange(T), list(path)] += p
        for t in range(1, T):
            xi[path[t - 1], path[t]] += p
    gamma, xi = gamma / total, xi / total
    emit = [np.stack([np.bincount(seq[:, r], weights=gamma[:, i], minlength=B.shape[1])
                      for i in range(N)]) for r, B in enumerate(emissions)]
    return np.log(total), gamma, xi, emit


@pytest.mark.parametrize("kernel", sorted(POSTERIORS))
@pytest.mark.parametrize("N, sizes, topology", [(3, [4], "ergodic"), (4, [3], "bakis"),
                                                (3, [2, 3], "ergodic"), (1, [3], "bakis"),
                                                (4, [5, 2], "bakis")])
def test_every_kernel_equals_brute_force(kernel, N, sizes, topology):
    rng = np.random.default_rng(N * 10 + len(sizes))
    pi, A, emissions = random_params(rng, N, sizes, topology)
    lengths = np.array([5, 1, 2, 6, 3])
    symbols = np.stack([rng.integers(0, m, lengths.sum()) for m in sizes], axis=1)
    loglik, gamma, xi, start, emit = POSTERIORS[kernel](emissions, symbols, pi, A, lengths)
    scores = LOGLIK[kernel](emissions, symbols, pi, A, lengths)
    truth_xi, truth_start = np.zeros((N, N)), np.zeros(N)
    truth_emit = [np.zeros_like(B) for B in emissions]
    for s, seq in enumerate(np.split(symbols, np.cumsum(lengths)[:-1])):
        ll, g, x, e = brute_force(pi, A, emissions, seq)
        assert loglik[s] == pytest.approx(ll, rel=1e-12)
        assert scores[s] == pytest.approx(ll, rel=1e-12)
        rows = slice(lengths[:s].sum(), lengths[:s + 1].sum())
        np.testing.assert_allclose(gamma[rows], g, atol=1e-12)
        truth_xi += x
        truth_start += g[0]
        for total, counts in zip(truth_emit, e):
            total += counts
    np.testing.assert_allclose(xi, truth_xi, atol=1e-12)
    np.testing.assert_allclose(start, truth_start, atol=1e-12)
    for ours, truth in zip(emit, truth_emit):
        np.testing.assert_allclose(ours, truth, atol=1e-12)


@pytest.mark.parametrize("topology", ["ergodic", "bakis"])
def test_long_and_batched_sequences_equal_hmmlearn(topology):
    """1e-12 relative on the log-likelihood of 30,000 symbols, one EM step to 1e-10."""
    hmmlearn = pytest.importorskip("hmmlearn.hmm")
    rng = np.random.default_rng(11)
    N, M = 5, 64
    pi, A, (B,) = random_params(rng, N, [M], topology)
    for lengths in ([30_000], [400] * 12 + [37, 1, 2]):
        symbols = rng.integers(0, M, (sum(lengths), 1))
        ref = hmmlearn.CategoricalHMM(N, n_features=M, init_params="", params="ste",
                                      implementation="scaling", n_iter=1, tol=-np.inf)
        ref.startprob_, ref.transmat_, ref.emissionprob_ = pi.copy(), A.copy(), B.copy()
        theirs = ref.score(symbols, lengths)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref.fit(symbols, lengths)
        for kernel in POSTERIORS:
            ours = LOGLIK[kernel]([B], symbols, pi, A, np.array(lengths))
            assert ours.sum() == pytest.approx(theirs, rel=1e-12), kernel
            model = DiscreteHMM(N, M, topology, backend=kernel.replace("generic", "numba"),
                                init_params="")
            model.startprob_, model.transmat_, model.emissionprob_ = pi, A, [B]
            fit = generic(model.fit) if kernel.startswith("generic") else model.fit
            fit(symbols, lengths, n_iter=1, floor=0.0)
            assert model.history_[0] == pytest.approx(theirs, rel=1e-12), kernel
            for mine, their in ((model.startprob_, ref.startprob_),
                                (model.transmat_, ref.transmat_),
                                (model.emissionprob_[0], ref.emissionprob_)):
                np.testing.assert_allclose(mine, their, rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize("kernel", ["numba", "generic"])
def test_left_right_states_decay_to_zero_not_to_subnormals(kernel):
    """A Bakis start (all mass in state 0) on a long sequence: the states the mass has
    left are exactly zero in the forward vectors (no subnormal number, which costs
    ~100x), and every result still equals the numpy kernel's (no flush there)."""
    rng = np.random.default_rng(5)
    N, M = 5, 16
    pi, A, emissions = random_params(rng, N, [M], "bakis")
    emissions = [np.full((N, M), 1.0 / M)]  # fit's uniform start: nothing holds the mass
    lengths = np.array([20_000])
    symbols = rng.integers(0, M, (20_000, 1))
    work = np.empty((20_000, N))
    ours = POSTERIORS[kernel](emissions, symbols, pi, A, lengths, work=work)
    tiny = np.finfo(float).tiny
    assert not ((work > 0) & (work < tiny)).any()
    assert (work[-1, :-1] == 0).all() and work[-1, -1] > 0
    ref = _kernels.posteriors(emissions, symbols, pi, A, lengths)
    assert ours[0][0] == pytest.approx(ref[0][0], rel=1e-12)
    for mine, theirs in zip(ours[1:4], ref[1:4]):
        np.testing.assert_allclose(mine, theirs, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ours[4][0], ref[4][0], rtol=1e-10, atol=1e-12)
    # the kernels put the caller's floating-point mode back: subnormals still exist here
    assert np.multiply(np.float64(1e-300), 1e-10) > 0


def test_parallel_is_reproducible_and_equals_serial():
    rng = np.random.default_rng(8)
    pi, A, emissions = random_params(rng, 4, [7, 3], "ergodic")
    lengths = rng.integers(1, 300, 37)
    symbols = np.stack([rng.integers(0, 7, lengths.sum()), rng.integers(0, 3, lengths.sum())],
                       axis=1)
    first = numba_parallel(emissions, symbols, pi, A, lengths)
    again = numba_parallel(emissions, symbols, pi, A, lengths)
    serial = numba_serial(emissions, symbols, pi, A, lengths)
    for a, b, c in zip(first[:4], again[:4], serial[:4]):
        np.testing.assert_array_equal(a, b)  # the same parts summed in the same order
        np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-12)
    for a, b, c in zip(first[4], again[4], serial[4]):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-12)


def test_impossible_sequences_get_minus_infinity_and_no_counts():
    """A symbol no state emits: -inf for that sequence, the others' counts unchanged."""
    rng = np.random.default_rng(2)
    pi, A, (B,) = random_params(rng, 3, [4], "ergodic")
    B[:, 3] = 0.0
    B /= B.sum(axis=1, keepdims=True)
    good = rng.integers(0, 3, (50, 1))
    bad = np.vstack([good[:10], [[3]], good[:5]])
    for kernel in ("numba", "numba_parallel", "generic", "generic_parallel"):
        both = POSTERIORS[kernel]([B], np.vstack([good, bad]), pi, A, np.array([50, 16]))
        alone = POSTERIORS[kernel]([B], good, pi, A, np.array([50]))
        assert np.isfinite(both[0][0]) and both[0][1] == -np.inf
        np.testing.assert_allclose(both[2], alone[2], rtol=1e-12)
        np.testing.assert_allclose(both[4][0], alone[4][0], rtol=1e-12)
        scores = LOGLIK[kernel]([B], np.vstack([bad, good, bad]), pi, A, np.array([16, 50, 16]))
        assert scores[0] == scores[2] == -np.inf and scores[1] == pytest.approx(both[0][0])


def test_scoring_holds_no_array_as_long_as_the_input():
    """The compiled forward pass looks emissions up as it goes: scoring 200,000 symbols
    allocates far less than the 8 MB a (T, N) array of emission likelihoods would take."""
    rng = np.random.default_rng(4)
    T, N = 200_000, 5
    pi, A, emissions = random_params(rng, N, [32], "ergodic")
    symbols = rng.integers(0, 32, (T, 1))
    _kernels_numba.forward_loglik(emissions, symbols, pi, A, [T])  # compile or load first
    tracemalloc.start()
    _kernels_numba.forward_loglik(emissions, symbols, pi, A, [T])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < T * N * 8 / 20


def test_the_band_leaves_out_only_zeros():
    bakis = transition_mask(5, "bakis", 2).astype(float)
    assert _kernels_numba._band(bakis) == 2
    assert _kernels_numba._band(np.triu(np.ones((4, 4)))) == 3
    backwards = np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 1.0], [0.2, 0.0, 0.8]])
    assert _kernels_numba._band(backwards) is None
    source = _kernels_numba._source(5, 2)
    assert "A0_3 " not in source and "A3_0 " not in source and "A2_4 " in source
    assert "A3_0 " in _kernels_numba._source(5, None)


def test_fit_validates_its_input_once_whatever_the_number_of_iterations(monkeypatch):
    calls = []
    for name in ("_validated", "_check_params"):
        real = getattr(DiscreteHMM, name)
        monkeypatch.setattr(DiscreteHMM, name,
                            lambda self, *a, _real=real, _name=name, **k:
                            calls.append(_name) or _real(self, *a, **k))
    seqs = [np.random.default_rng(0).integers(0, 6, 200) for _ in range(3)]
    DiscreteHMM(3, 6, random_state=0, n_iter=8, tol=None).fit(seqs)
    assert calls == ["_validated", "_check_params"]


def test_compiled_posteriors_fall_back_where_lazy_scaling_loses_the_overlap():
    """A 7-stream, 64-level Bakis model on floors (met fitting a fold of the SM^2 joint
    study, seed 5): the forward pass scores the sequence, but with vectors scaled only
    when their sum leaves 1e-50 .. 1e50 the backward step normalizer fell under GMIN
    and the fit stopped with 'probability zero'. The compiled backend must give the
    numpy kernels' posteriors."""
    from pathlib import Path

    from hmmskill.hmm import DiscreteHMM

    case = np.load(Path(__file__).parent / "data" / "lazy_scaling_underflow.npz")
    models = {}
    for backend in ("numba", "numpy"):
        hmm = DiscreteHMM(5, [64] * 7, "bakis", 2, backend=backend)
        hmm.startprob_, hmm.transmat_ = case["start"], case["trans"]
        hmm.emissionprob_ = [case[f"arr_{r}"] for r in range(7)]
        models[backend] = hmm
    seq = case["seq"]
    numba, numpy = (models[b].predict_proba([seq]) for b in ("numba", "numpy"))
    np.testing.assert_allclose(numba, numpy, rtol=1e-9, atol=1e-12)
    fitted = {b: m.fit([seq], n_iter=1, floor=1e-4, init=False) for b, m in models.items()}
    np.testing.assert_allclose(fitted["numba"].transmat_, fitted["numpy"].transmat_,
                               rtol=1e-9)


def test_a_first_compilation_is_announced_and_a_cached_one_is_not(tmp_path, monkeypatch,
                                                                  caplog):
    from hmmskill import _kernels_numba

    monkeypatch.setattr(_kernels_numba, "_kernel_dir", lambda: tmp_path)
    with caplog.at_level("INFO", logger="hmmskill._kernels_numba"):
        module = _kernels_numba.kernels.__wrapped__(3, 2)  # past the in-process cache
    assert "compiling the forward-backward kernels for 3 states (band 2" in caplog.text
    caplog.clear()
    (tmp_path / "__pycache__").mkdir(exist_ok=True)
    (tmp_path / "__pycache__" / f"{module.__name__}.forward-1.py311.nbi").touch()
    with caplog.at_level("INFO", logger="hmmskill._kernels_numba"):
        _kernels_numba.kernels.__wrapped__(3, 2)
    assert "compiling" not in caplog.text


def test_past_the_term_budget_the_generic_kernels_run_and_say_so(caplog):
    """Generated kernels stop paying past GENERATED_MAX_TERMS (compile time grows faster
    than the terms, and the written-out step falls behind the loops): an ergodic 40-state
    model and a Bakis 200-state one take the generic kernels, a Bakis 40-state one (117
    terms) and an ergodic 16-state one (256) are generated."""
    assert _kernels_numba.n_terms(16, None) == 256 == _kernels_numba.GENERATED_MAX_TERMS
    assert _kernels_numba.n_terms(4, 2) == 1 + 2 + 3 + 3
    with caplog.at_level("INFO", logger="hmmskill._kernels_numba"):
        assert _kernels_numba.kernels.__wrapped__(40, None) is _kernels_generic
        assert _kernels_numba.kernels.__wrapped__(200, 2) is _kernels_generic
    assert "40 states with 1600 possible transitions: the generic" in caplog.text
    assert "200 states with 597 possible transitions" in caplog.text
    for N, band in ((40, 2), (16, None)):
        assert _kernels_numba.kernels(N, band) is not _kernels_generic


def test_models_past_the_budget_fit_with_the_generic_kernels_as_with_numpy():
    """Past the budget, a fit on the compiled backend (generic kernels) gives the numpy
    backend's model, ergodic (40 states, 1600 terms) and Bakis (100 states, 297 terms:
    a 40-state Bakis model, 117 terms, is generated, and compiling it would cost this
    test most of a minute); the Bakis zeros stay exact zeros."""
    rng = np.random.default_rng(40)
    seqs = [rng.integers(0, 6, 300) for _ in range(3)]
    for topology, N in (("ergodic", 40), ("bakis", 100)):
        assert _kernels_numba.kernels(N, None if topology == "ergodic" else 2) \
            is _kernels_generic
        models = {b: DiscreteHMM(N, 6, topology, backend=b, random_state=1).fit(
            seqs, n_iter=3, floor=1e-4) for b in ("numba", "numpy")}
        np.testing.assert_allclose(models["numba"].transmat_, models["numpy"].transmat_,
                                   rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(models["numba"].score(seqs), models["numpy"].score(seqs),
                                   rtol=1e-10)
        outside = transition_mask(N, topology, 2) == 0
        assert (models["numba"].transmat_[outside] == 0).all()
