"""Stochastic similarity (paper 000, Eqs. 6-7) and its helpers."""

import numpy as np
import pytest

from hmmskill.hmm import DiscreteHMM
from hmmskill.similarity import (
    bootstrap_similarity,
    normalized_probability,
    similarity_matrix,
    split_subsequences,
    stochastic_similarity,
    symmetric_similarity,
)


def make_hmm(seed, n_symbols=8):
    rng = np.random.default_rng(seed)
    model = DiscreteHMM(3, n_symbols, "ergodic", random_state=rng)
    model.initialize()
    model.emissionprob_ = [rng.dirichlet(np.full(n_symbols, 0.3), size=3)]
    return model


@pytest.fixture(scope="module")
def two_processes():
    u, v = make_hmm(1), make_hmm(2)
    seqs_u = [u.sample(150, random_state=i)[0] for i in range(12)]
    seqs_v = [v.sample(150, random_state=100 + i)[0] for i in range(12)]
    fit_u = DiscreteHMM(3, 8, "ergodic", random_state=0).fit(seqs_u, n_iter=25)
    fit_v = DiscreteHMM(3, 8, "ergodic", random_state=0).fit(seqs_v, n_iter=25)
    return u, fit_u, fit_v, seqs_u, seqs_v


def test_normalized_probability_is_eq6():
    model = make_hmm(3)
    seqs = [model.sample(40, random_state=i)[0] for i in range(3)]
    log10 = sum(model.score(s) for s in seqs) / np.log(10)
    expected = 10 ** (log10 / 120)
    assert normalized_probability(model, seqs) == pytest.approx(expected, rel=1e-12)
    assert 0 < expected < 1


def test_sigma_is_one_for_the_source_and_lower_for_another_process(two_processes):
    truth_u, fit_u, _, seqs_u, seqs_v = two_processes
    assert stochastic_similarity(fit_u, seqs_u, seqs_u) == pytest.approx(1.0)
    more_u = [truth_u.sample(150, random_state=500 + i)[0] for i in range(12)]
    same = stochastic_similarity(fit_u, seqs_u, more_u)
    other = stochastic_similarity(fit_u, seqs_u, seqs_v)
    assert 0.8 < same < 1.2
    assert other < 0.8 * same


def test_symmetric_form_is_symmetric_and_one_on_itself(two_processes):
    _, fit_u, fit_v, seqs_u, seqs_v = two_processes
    uv = symmetric_similarity(fit_u, fit_v, seqs_u, seqs_v)
    vu = symmetric_similarity(fit_v, fit_u, seqs_v, seqs_u)
    assert uv == pytest.approx(vu, rel=1e-12)
    assert symmetric_similarity(fit_u, fit_u, seqs_u, seqs_u) == pytest.approx(1.0)
    assert uv < 0.9


def test_similarity_matrix_has_unit_diagonal_and_named_axes(two_processes):
    _, fit_u, fit_v, seqs_u, seqs_v = two_processes
    table = similarity_matrix({"u": fit_u, "v": fit_v},
                              {"u": seqs_u, "v": seqs_v, "w": seqs_v[:3]})
    assert list(table.index) == ["u", "v", "w"] and list(table.columns) == ["u", "v"]
    assert table.loc["u", "u"] == pytest.approx(1.0)
    assert table.loc["v", "v"] == pytest.approx(1.0)
    assert table.loc["v", "u"] == pytest.approx(stochastic_similarity(fit_u, seqs_u, seqs_v))
    with pytest.raises(ValueError, match=r"no source sequences for HMM\(s\) \['x'\]"):
        similarity_matrix({"x": fit_u}, {"u": seqs_u})


def test_bootstrap_interval_brackets_the_estimate(two_processes):
    _, fit_u, _, seqs_u, seqs_v = two_processes
    sigma = stochastic_similarity(fit_u, seqs_u, seqs_v)
    low, high, reps = bootstrap_similarity(fit_u, seqs_u, seqs_v, n_boot=400,
                                           random_state=0)
    assert low < sigma < high and reps.shape == (400,)
    again = bootstrap_similarity(fit_u, seqs_u, seqs_v, n_boot=400, random_state=0)
    assert (again[0], again[1]) == (low, high)


def test_split_subsequences():
    pieces = split_subsequences(np.arange(21), 5)
    assert [len(p) for p in pieces] == [5, 5, 5, 5]  # the 1 left over is < 5 // 2
    np.testing.assert_array_equal(np.concatenate(pieces), np.arange(20))
    assert [len(p) for p in split_subsequences(np.arange(23), 5)] == [5] * 4 + [3]
    with pytest.raises(ValueError, match="gives no subsequence"):
        split_subsequences(np.arange(2), 10)
    with pytest.raises(ValueError, match="length must be an int"):
        split_subsequences(np.arange(10), 0)
