"""The vector quantizer's fast paths: blocked nearest-codeword search equals scipy's vq on
the whole array, an LBG fit through it equals a fit through vq, and final_tol only
refines the last stage."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.cluster.vq import vq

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
    np.testing.assert_array_equal(codes, ref_codes)
    np.testing.assert_array_equal(sq, ref_sq)  # bit for bit, not to a tolerance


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
    draw = (lambda size: rng.integers(-2, 3, size=size).astype(float)) if grid else rng.normal
    X, codebook = scale * draw((n, d)), scale * draw((k, d))  # grid: many exact ties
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


def test_final_tol_refines_the_last_stage_alone():
    X = np.abs(clustered(np.random.default_rng(8), 4000, 16, 30))
    default = LBG(48, random_state=2).fit(X)  # 48: a last stage that splits only some cells
    same = LBG(48, random_state=2, final_tol=default.tol).fit(X)
    np.testing.assert_array_equal(same.codebook_, default.codebook_)
    tight = LBG(48, random_state=2, final_tol=0.0).fit(X)
    # The earlier stages are the default's, step for step; the last runs on from there.
    for a, b in zip(tight.lloyd_history_[:-1], default.lloyd_history_[:-1], strict=True):
        np.testing.assert_array_equal(a, b)
    last, last_default = tight.lloyd_history_[-1], default.lloyd_history_[-1]
    np.testing.assert_array_equal(last[:len(last_default)], last_default)
    assert len(last) > len(last_default)
    assert tight.distortion_ < default.distortion_
    assert last[-1] >= last[-2] or len(last) == tight.max_iter + 1  # no drop left, or max_iter


@pytest.mark.parametrize("value", [-1e-3, float("nan")])
def test_a_bad_final_tol_is_named(value):
    with pytest.raises(ValueError, match="final_tol must be >= 0 or None"):
        LBG(4, final_tol=value)
