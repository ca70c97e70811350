"""The moving-block and whole-recording bootstrap of sigma (issue 22: intervals that
respect the dependence of consecutive subsequences)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill.hmm import DiscreteHMM
from hmmskill.similarity import (
    bootstrap_log_per_symbol,
    bootstrap_similarity,
    stochastic_similarity,
)


@pytest.fixture(scope="module")
def model_and_pieces():
    rng = np.random.default_rng(0)
    hmm = DiscreteHMM(3, 6, "ergodic", random_state=0).fit(
        [rng.integers(0, 6, 50) for _ in range(5)], n_iter=5)
    source = [rng.integers(0, 6, int(n)) for n in rng.integers(20, 40, 30)]
    other = [np.minimum(rng.integers(0, 6, int(n)), 3) for n in rng.integers(20, 40, 20)]
    return hmm, source, other


def ar1(n, phi, seed):
    """Piece scores that follow an AR(1): consecutive pieces strongly alike."""
    rng = np.random.default_rng(seed)
    x = np.empty(n)
    x[0] = rng.normal()
    for k in range(1, n):
        x[k] = phi * x[k - 1] + np.sqrt(1 - phi**2) * rng.normal()
    return x


def test_block_one_draws_exactly_the_independent_bootstrap(model_and_pieces):
    hmm, source, other = model_and_pieces
    low, high, reps = bootstrap_similarity(hmm, source, other, n_boot=300, block=1,
                                           random_state=7)
    rng = np.random.default_rng(7)
    logs = []
    for seqs in (source, other):
        loglik, lengths = hmm.score_many(seqs), np.array([len(s) for s in seqs])
        idx = rng.integers(0, len(seqs), size=(300, len(seqs)))
        logs.append(loglik[idx].sum(axis=1) / lengths[idx].sum(axis=1))
    np.testing.assert_array_equal(reps, np.exp(logs[1] - logs[0]))
    assert (low, high) == tuple(np.quantile(reps, [0.025, 0.975]))


def test_blocks_are_runs_of_consecutive_pieces_as_documented():
    loglik, lengths = np.arange(10.0) ** 2, np.arange(1.0, 11.0)
    reps = bootstrap_log_per_symbol(loglik, lengths, n_boot=50, block=3, random_state=2)
    starts = np.random.default_rng(2).integers(0, 8, size=(50, 4))  # ceil(10 / 3) blocks
    idx = (starts[:, :, None] + np.arange(3)).reshape(50, 12)[:, :10]
    np.testing.assert_array_equal(reps, loglik[idx].sum(1) / lengths[idx].sum(1))


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 30), extra=st.integers(0, 5), seed=st.integers(0, 2**16))
def test_a_block_of_every_piece_makes_every_replicate_the_whole_set(n, extra, seed):
    rng = np.random.default_rng(seed)
    loglik, lengths = -rng.exponential(size=n), rng.integers(1, 50, n).astype(float)
    reps = bootstrap_log_per_symbol(loglik, lengths, n_boot=20, block=n + extra,
                                    random_state=seed)
    np.testing.assert_allclose(reps, loglik.sum() / lengths.sum(), rtol=1e-12)


def test_whole_set_block_gives_a_zero_width_interval_at_sigma(model_and_pieces):
    hmm, source, other = model_and_pieces
    low, high, _ = bootstrap_similarity(hmm, source, other, n_boot=50, block=len(source))
    assert low == pytest.approx(high, rel=1e-12)
    assert low == pytest.approx(stochastic_similarity(hmm, source, other), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_on_autocorrelated_scores_blocks_widen_the_interval(seed):
    """AR(1) piece scores with lag-1 correlation 0.9: the mean's true spread is about
    sqrt(19) = 4.4 times the independent one; blocks of 10 recover over half of it."""
    loglik, lengths = ar1(300, 0.9, seed), np.ones(300)
    independent = bootstrap_log_per_symbol(loglik, lengths, 2000, block=1, random_state=0)
    blocked = bootstrap_log_per_symbol(loglik, lengths, 2000, block=10, random_state=0)
    assert blocked.std() > 2 * independent.std()
    white, ones = ar1(3000, 0.0, seed), np.ones(3000)  # long: blocks cost nothing here
    assert bootstrap_log_per_symbol(white, ones, 2000, block=10, random_state=0).std() == (
        pytest.approx(bootstrap_log_per_symbol(white, ones, 2000, block=1,
                                               random_state=0).std(), rel=0.2))


def test_groups_resample_whole_recordings():
    loglik, lengths = np.arange(12.0), np.full(12, 2.0)
    groups = np.repeat([5, 1, 9], 4)  # labels need not be 0..g-1 nor sorted
    reps = bootstrap_log_per_symbol(loglik, lengths, n_boot=40, groups=groups,
                                    random_state=4)
    totals = np.array([np.sum(loglik[groups == g]) for g in (1, 5, 9)])
    idx = np.random.default_rng(4).integers(0, 3, size=(40, 3))
    np.testing.assert_allclose(reps, totals[idx].sum(1) / (8.0 * 3))
    one_each = bootstrap_log_per_symbol(loglik, lengths, 40, groups=np.arange(12),
                                        random_state=4)
    np.testing.assert_array_equal(
        one_each, bootstrap_log_per_symbol(loglik, lengths, 40, block=1, random_state=4))


def test_the_default_block_is_the_cube_root_rule_or_one_recording():
    loglik, lengths = ar1(125, 0.5, 0), np.ones(125)
    default = bootstrap_log_per_symbol(loglik, lengths, 30, random_state=1)
    np.testing.assert_array_equal(
        default, bootstrap_log_per_symbol(loglik, lengths, 30, block=5, random_state=1))
    groups = np.repeat(np.arange(25), 5)
    np.testing.assert_array_equal(
        bootstrap_log_per_symbol(loglik, lengths, 30, groups=groups, random_state=1),
        bootstrap_log_per_symbol(loglik, lengths, 30, block=1, groups=groups,
                                 random_state=1))


@pytest.mark.parametrize("block", [0, -2, 2.5, True, "3"])
def test_a_bad_block_is_named(model_and_pieces, block):
    hmm, source, other = model_and_pieces
    with pytest.raises(ValueError, match=r"^block must be an int >= 1 or None, got"):
        bootstrap_similarity(hmm, source, other, block=block)


def test_bad_groups_and_scores_are_named(model_and_pieces):
    hmm, source, other = model_and_pieces
    with pytest.raises(ValueError, match=r"^source_groups must label each of the 30 pieces"):
        bootstrap_similarity(hmm, source, other, source_groups=np.zeros(29))
    with pytest.raises(ValueError, match=r"^other_groups must label each of the 20 pieces"):
        bootstrap_similarity(hmm, source, other, other_groups=np.zeros((20, 2)))
    with pytest.raises(ValueError, match="^loglik and lengths must be non-empty"):
        bootstrap_log_per_symbol(np.zeros(3), np.ones(4))
    with pytest.raises(ValueError, match="^loglik and lengths must be non-empty"):
        bootstrap_log_per_symbol([], [])
    with pytest.raises(ValueError, match="^n_boot must be an int >= 1"):
        bootstrap_log_per_symbol(np.zeros(3), np.ones(3), n_boot=0)


def test_symmetric_bootstrap_pairs_each_draw_under_both_hmms():
    """A replicate scores one draw of each set under both HMMs: with the same set and
    HMM on both sides every replicate is exactly 1 (unpaired draws would scatter), and
    with whole sets as blocks every replicate is the point value."""
    from hmmskill.similarity import bootstrap_symmetric_similarity, symmetric_similarity

    rng = np.random.default_rng(0)
    u = [rng.integers(0, 4, 30) for _ in range(12)]
    v = [np.minimum(rng.integers(0, 6, 30), 3) for _ in range(9)]
    hmm_u = DiscreteHMM(3, 4, random_state=0).fit(u, n_iter=5)
    hmm_v = DiscreteHMM(3, 4, random_state=1).fit(v, n_iter=5)
    low, high, same = bootstrap_symmetric_similarity(hmm_u, hmm_u, u, u, n_boot=50,
                                                     random_state=3)
    np.testing.assert_allclose(same, 1.0, rtol=1e-12)
    _, _, whole = bootstrap_symmetric_similarity(hmm_u, hmm_v, u, v, n_boot=20, block=30,
                                                 random_state=3)
    np.testing.assert_allclose(whole, symmetric_similarity(hmm_u, hmm_v, u, v), rtol=1e-12)
    groups_u, groups_v = np.repeat(np.arange(4), 3), np.repeat(np.arange(3), 3)
    a = bootstrap_symmetric_similarity(hmm_u, hmm_v, u, v, n_boot=200, random_state=5,
                                       groups_u=groups_u, groups_v=groups_v)
    b = bootstrap_symmetric_similarity(hmm_u, hmm_v, u, v, n_boot=200, random_state=5,
                                       groups_u=groups_u, groups_v=groups_v)
    np.testing.assert_array_equal(a[2], b[2])
    assert a[0] < symmetric_similarity(hmm_u, hmm_v, u, v) < a[1]
