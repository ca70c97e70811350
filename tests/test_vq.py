"""The vector quantizer's fast paths: blocked nearest-codeword search equals scipy's vq on
the whole array, an LBG fit through it equals a fit through vq; the refinement's compiled
kernels equal brute force, and the refinement (shifts, final_tol) leaves the stages as
they are and only lowers the distortion."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.cluster.vq import vq

from hmmskill import _vq_numba
from hmmskill import vq as vq_module
from hmmskill.vq import LBG, nearest


def whole_array_nearest(X, codebook):
    """The reference: one vq call on all rows (what `nearest` was before the blocks)."""
    codes, dist = vq(X, codebook, check_finite=False)
    return codes.astype(np.intp), dist**2


def assert_same_as_vq(X, codebook):
    codes, sq = nearest(X, codebook)
    ref_codes, ref_sq = whole_array_nearest(X, codebook)
    assert codes.dtype == np.intp
    # Equal to rounding: vq's GEMM may sum a dot product in another order for another
    # block shape (seen on one CPU: 5e-13 on distances near 15), so the bound is the
    # rounding of ||x||^2 + ||c||^2 - 2 x.c, a few ulps of its largest term; a code may
    # differ from vq's only where both codewords are that near (ties, far from the origin).
    scale = (X**2).sum(axis=1) + (codebook**2).sum(axis=1).max()
    bound = 64 * np.finfo(float).eps * scale
    assert np.all(np.abs(sq - ref_sq) <= bound)
    differ = codes != ref_codes
    exact = [((X - codebook[c]) ** 2).sum(axis=1) for c in (codes, ref_codes)]
    assert np.all(np.abs(exact[0] - exact[1])[differ] <= 2 * bound[differ])


def clustered(rng, n, d, k, offset=0.0):
    centres = rng.normal(size=(k, d)) * 5
    return offset + centres[rng.integers(k, size=n)] + rng.normal(size=(n, d))


@pytest.mark.parametrize("block", [7, 100, 131_072])  # rows of 1, a few and all at once
@pytest.mark.parametrize("d", [3, 16])  # vq's plain loop (< 5 features) and its GEMM path
def test_nearest_equals_vq_on_random_tied_and_offset_data(monkeypatch, block, d):
    monkeypatch.setattr(vq_module, "BLOCK_DISTANCES", block)
    rng = np.random.default_rng(block + d)
    X = clustered(rng, 1001, d, 9)  # 1001: the last block is short
    codebook = X[rng.choice(len(X), 37, replace=False)]
    assert_same_as_vq(X, codebook)
    # Ties: repeated rows and repeated codewords (a copy must never win over the first)
    tied_book = np.vstack([codebook[:5], codebook[:5], codebook[5:]])
    tied_X = np.vstack([X[:300], X[:300], tied_book])
    assert_same_as_vq(tied_X, tied_book)
    assert nearest(tied_book, tied_book)[0][5:10].tolist() == list(range(5))
    # Far from the origin (where ||x||^2 dominates the GEMM's terms) and near RANGE_LIMIT
    for offset in (1e6, vq_module.RANGE_LIMIT):
        far = clustered(rng, 500, d, 4, offset=offset)
        assert_same_as_vq(far, far[:20] + rng.normal(size=(20, d)))


def test_nearest_of_no_rows_is_empty():
    codes, sq = nearest(np.zeros((0, 16)), np.ones((4, 16)))
    assert codes.shape == sq.shape == (0,)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), d=st.integers(1, 20),
       k=st.integers(1, 70), block=st.integers(1, 500), scale=st.sampled_from([1e-3, 1.0, 1e5]),
       grid=st.booleans())
def test_nearest_equals_vq_for_any_shape_and_block(seed, n, d, k, block, scale, grid):
    rng = np.random.default_rng(seed)

    def draw(size):  # grid: small integers, many exact ties
        return rng.integers(-2, 3, size=size).astype(float) if grid else rng.normal(size=size)

    X, codebook = scale * draw((n, d)), scale * draw((k, d))
    original = vq_module.BLOCK_DISTANCES
    vq_module.BLOCK_DISTANCES = block  # hypothesis runs examples inside one test call
    try:
        assert_same_as_vq(X, codebook)
    finally:
        vq_module.BLOCK_DISTANCES = original


def test_a_fit_through_blocks_equals_a_fit_through_whole_array_vq(monkeypatch):
    rng = np.random.default_rng(5)
    X = np.abs(clustered(rng, 6000, 16, 40))
    fast = LBG(64, random_state=3).fit(X)
    monkeypatch.setattr(vq_module, "nearest", whole_array_nearest)
    reference = LBG(64, random_state=3).fit(X)
    np.testing.assert_array_equal(fast.codebook_, reference.codebook_)
    assert fast.n_iter_ == reference.n_iter_
    assert fast.distortion_history_ == reference.distortion_history_
    for a, b in zip(fast.lloyd_history_, reference.lloyd_history_, strict=True):
        np.testing.assert_array_equal(a, b)


def brute_force_sq(X, codebook):
    return ((X[:, None, :] - codebook[None, :, :]) ** 2).sum(axis=2)


def tie_heavy(rng, n, d, k):
    """Rows and codewords on a small integer grid (exact ties), with repeated codewords."""
    codebook = rng.integers(-2, 3, size=(k, d)).astype(float)
    codebook = np.vstack([codebook, codebook[: k // 3]])
    return rng.integers(-2, 3, size=(n, d)).astype(float), codebook


@pytest.mark.parametrize("kind", ["clustered", "ties", "offset"])
def test_the_neighbour_search_equals_brute_force_from_any_guess(kind):
    rng = np.random.default_rng(len(kind))
    if kind == "ties":
        X, codebook = tie_heavy(rng, 800, 3, 30)
    else:
        X = clustered(rng, 800, 16, 12, offset=1e6 if kind == "offset" else 0.0)
        codebook = X[rng.choice(len(X), 40, replace=False)] + rng.normal(size=(40, 16))
    D = brute_force_sq(X, codebook)
    want = D.argmin(axis=1)  # the lowest index among equals, as the kernel promises
    for guess in (want, rng.integers(len(codebook), size=len(X))):
        codes, sq = _vq_numba.nearest_from(X, codebook, guess)
        np.testing.assert_array_equal(codes, want)
        np.testing.assert_allclose(sq, D.min(axis=1), rtol=1e-12, atol=1e-12)
    second = np.sort(D, axis=1)[:, 1]  # a repeated nearest codeword is its own second
    np.testing.assert_allclose(_vq_numba.second_nearest_sq(X, codebook, want), second,
                               rtol=1e-12, atol=1e-12)


def test_a_cell_of_two_blobs_splits_into_them():
    rng = np.random.default_rng(4)
    blobs = np.vstack([rng.normal(size=(50, 3)), rng.normal(size=(70, 3)) + [20.0, 0, 0]])
    X = np.vstack([blobs, [[5.0, 5.0, 5.0]]])
    codes = np.r_[np.zeros(120, dtype=np.intp), 1]  # cell 1: one vector, cannot split
    halves, after, ok = _vq_numba.split_cells(X, codes, 2, 5)
    assert ok.tolist() == [True, False]
    means = [blobs[:50].mean(axis=0), blobs[50:].mean(axis=0)]
    found = sorted(halves[0].tolist())
    np.testing.assert_allclose(found, sorted(m.tolist() for m in means), rtol=1e-12)
    within = sum(((blobs[s] - m) ** 2).sum() for s, m in zip((slice(0, 50), slice(50, None)),
                                                             means))
    assert after[0] == pytest.approx(within, rel=1e-12)


def test_the_refinement_leaves_the_stages_and_lowers_the_distortion():
    X = np.abs(clustered(np.random.default_rng(8), 4000, 16, 30))
    default = LBG(48, random_state=2).fit(X)  # 48: a last stage that splits only some cells
    assert default.shift_history_ == [] and default.refine_history_ == []
    assert default.distortion_ == default.distortion_history_[-1]
    for options in ({"final_tol": 0.0}, {"shift_rounds": 3}, {"shift_rounds": 3,
                                                              "final_tol": 1e-5}):
        refined = LBG(48, random_state=2, **options).fit(X)
        assert refined.distortion_history_ == default.distortion_history_, options
        for a, b in zip(refined.lloyd_history_, default.lloyd_history_, strict=True):
            np.testing.assert_array_equal(a, b)
        assert refined.distortion_ < default.distortion_, options
        assert refined.n_iter_ > default.n_iter_
        np.testing.assert_allclose(refined.distortion_,
                                   nearest(X, refined.codebook_)[1].mean(), rtol=1e-9)
        if "shift_rounds" in options:
            shifts = np.array(refined.shift_history_)
            assert shifts[0] == default.distortion_ and (np.diff(shifts) < 0).all()
            assert 1 <= len(shifts) - 1 <= 3 and refined.n_shifted_ >= len(shifts) - 1
        if "final_tol" in options:
            history = np.array(refined.refine_history_)
            assert history[0] == (refined.shift_history_ or [default.distortion_])[-1]
            assert history[-1] == refined.distortion_
            drop = history[-2] - history[-1]
            assert drop <= options["final_tol"] * history[-1] or len(history) == 101


def test_a_shift_moves_a_redundant_codeword_to_the_cell_that_needs_two():
    rng = np.random.default_rng(6)
    centre = np.array([0.0, 10.0, 0.0, 0.0])
    P = rng.normal(size=(100, 4)) * 0.1 + centre  # one tight blob holding two codewords
    Q1, Q2 = (rng.normal(size=(80, 4)) * 0.1 + [sign * 10.0, 0, 0, 0] for sign in (-1, 1))
    X = np.vstack([P, Q1, Q2])
    codebook = np.vstack([centre + [0.05, 0, 0, 0], centre - [0.05, 0, 0, 0],
                          np.vstack([Q1, Q2]).mean(axis=0)])  # one codeword for two blobs
    codes, sq = nearest(X, codebook)
    new, moved = vq_module._shifted(X, codebook, codes, sq)
    assert moved == 1
    # One codeword stays in P (the other of the pair left), the others are Q1's and Q2's
    assert np.sum(np.linalg.norm(new - centre, axis=1) < 1) == 1
    for blob in (Q1, Q2):
        assert np.linalg.norm(new - blob.mean(axis=0), axis=1).min() < 1e-9


def test_a_shift_round_that_does_not_help_is_undone(monkeypatch):
    X = np.abs(clustered(np.random.default_rng(8), 2000, 16, 30))
    default = LBG(16, random_state=2).fit(X)
    # A "shift" that throws codeword 0 far away: Lloyd cannot end below the stages' end
    monkeypatch.setattr(vq_module, "_shifted",
                        lambda X, codebook, codes, sq: (codebook + (np.arange(16) == 0)[:, None]
                                                        * 1e6, 1))
    undone = LBG(16, random_state=2, shift_rounds=2).fit(X)
    np.testing.assert_array_equal(undone.codebook_, default.codebook_)
    assert undone.shift_history_ == [default.distortion_] and undone.n_shifted_ == 0
    assert undone.distortion_ == default.distortion_
    assert undone.n_iter_ > default.n_iter_  # the undone round's iterations are counted


@pytest.mark.parametrize("setting, value, message", [
    ("final_tol", -1e-3, "final_tol must be >= 0 or None"),
    ("final_tol", float("nan"), "final_tol must be >= 0 or None"),
    ("shift_rounds", -1, "shift_rounds must be an integer >= 0"),
    ("shift_rounds", 1.5, "shift_rounds must be an integer >= 0")])
def test_a_bad_refinement_setting_is_named(setting, value, message):
    with pytest.raises(ValueError, match=message):
        LBG(4, **{setting: value})
