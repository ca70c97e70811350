"""Signal to symbols: spectra, LBG, SymbolEncoder (paper 000 Fig. 3, paper 001 sec. 5.1)."""

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill.encoding import SymbolEncoder
from hmmskill.spectra import Normalizer, n_coefficients, n_windows, short_time_spectra
from hmmskill.vq import LBG, stage_sizes


def signals(n=3, t=400, d=3, seed=0):
    """Smooth random-walk trajectories with different offsets and scales per dimension."""
    rng = np.random.default_rng(seed)
    return [
        np.cumsum(rng.normal(size=(t + 10 * i, d)), axis=0) * np.arange(1, d + 1) + 5.0
        for i in range(n)
    ]


def direct_spectra(x, window, hop, spectrum, onesided):
    """The definition: Hamming window * segment -> FFT -> |.| or |.|^2, per dimension."""
    w = scipy.signal.get_window("hamming", window)
    out = []
    for p in range((len(x) - window) // hop + 1):
        seg = x[p * hop : p * hop + window]
        f = np.fft.rfft if onesided else np.fft.fft
        mag = np.abs(f(w[:, None] * seg, axis=0)).T  # (d, F)
        out.append(mag**2 if spectrum == "power" else mag)
    return np.array(out)


# --- spectra ---------------------------------------------------------------------------


@pytest.mark.parametrize("window,hop", [(16, 8), (16, 5), (15, 4), (8, 8)])
@pytest.mark.parametrize("spectrum", ["amplitude", "power"])
@pytest.mark.parametrize("fft_mode", ["twosided", "onesided"])
def test_spectra_match_direct_numpy(window, hop, spectrum, fft_mode):
    x = np.random.default_rng(1).normal(size=(103, 2))
    got = short_time_spectra(x, window, hop, spectrum, fft_mode)
    want = direct_spectra(x, window, hop, spectrum, fft_mode == "onesided")
    assert got.shape == (n_windows(103, window, hop), 2, n_coefficients(window, fft_mode))
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("onesided", [True, False])
def test_spectra_match_scipy_stft_up_to_its_scaling(onesided):
    """scipy.signal.stft divides by sum(window); without padding the windows coincide."""
    window, hop = 16, 8
    x = np.random.default_rng(2).normal(size=(200, 2))
    w = scipy.signal.get_window("hamming", window)
    _, _, z = scipy.signal.stft(
        x.T, window="hamming", nperseg=window, noverlap=window - hop, boundary=None,
        padded=False, detrend=False, return_onesided=onesided, scaling="spectrum",
    )  # (d, F, T)
    got = short_time_spectra(x, window, hop, "amplitude", "onesided" if onesided else "twosided")
    np.testing.assert_allclose(got, np.abs(z).transpose(2, 0, 1) * w.sum(), rtol=1e-10)


def test_paper_001_sixteen_amplitudes_per_window():
    x = np.random.default_rng(3).normal(size=(400, 1))
    assert short_time_spectra(x, 16).shape == (49, 1, 16)
    assert short_time_spectra(x, 16, fft_mode="onesided").shape == (49, 1, 9)


@settings(max_examples=60, deadline=None)
@given(t=st.integers(2, 300), window=st.integers(2, 40), hop=st.integers(1, 40))
def test_window_count_formula(t, window, hop):
    expected = (t - window) // hop + 1 if t >= window else 0
    assert n_windows(t, window, hop) == expected
    if t >= window:
        x = np.zeros((t, 1))
        assert short_time_spectra(x, window, hop).shape[0] == expected
    if window % 2 == 0 and t >= window:
        assert n_windows(t, window, window // 2) == int(2 * t / window) - 1


def test_normalizer_pools_sources_and_handles_constant_dimension():
    rng = np.random.default_rng(4)
    a = np.column_stack([rng.normal(3, 2, 500), np.full(500, 7.0)])
    b = np.column_stack([rng.normal(-1, 1, 300), np.full(300, 7.0)])
    norm = Normalizer().fit([a, b])
    pooled = np.vstack([a, b])
    np.testing.assert_allclose(norm.mean_, pooled.mean(axis=0))
    np.testing.assert_allclose(norm.scale_, [pooled[:, 0].std(), 1.0])
    np.testing.assert_array_equal(norm.constant_, [False, True])
    z = norm.transform(pooled)
    np.testing.assert_allclose(z.mean(axis=0), 0, atol=1e-12)
    np.testing.assert_allclose(z[:, 0].std(), 1)
    np.testing.assert_array_equal(z[:, 1], 0.0)
    # another trajectory gets the source's numbers, deviations of the constant kept raw
    other = np.column_stack([np.full(10, 3.0), np.full(10, 9.0)])
    np.testing.assert_allclose(norm.transform(other)[:, 1], 2.0)
    np.testing.assert_allclose(norm.transform(other)[:, 0], (3.0 - norm.mean_[0]) / norm.scale_[0])


# --- LBG -------------------------------------------------------------------------------


def clustered(n=600, d=4, k=10, seed=5):
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=5, size=(k, d))
    return centres[rng.integers(k, size=n)] + rng.normal(size=(n, d))


def test_stage_sizes():
    assert stage_sizes(1) == [1]
    assert stage_sizes(8) == [1, 2, 4, 8]
    assert stage_sizes(12) == [1, 2, 4, 8, 12]


@pytest.mark.parametrize("n_levels", [1, 2, 5, 16, 37])
def test_lbg_reaches_exactly_n_levels_with_no_empty_cell(n_levels):
    X = clustered()
    q = LBG(n_levels, random_state=0).fit(X)
    assert q.codebook_.shape == (n_levels, X.shape[1])
    assert q.counts_.sum() == len(X) and q.counts_.min() >= 1
    assert len(np.unique(q.encode(X))) == n_levels
    assert len(q.distortion_history_) == len(stage_sizes(n_levels)) == len(q.lloyd_history_)


def test_lbg_distortion_non_increasing_over_stages_and_lloyd_iterations():
    X = clustered()
    q = LBG(24, tol=1e-4, random_state=1).fit(X)
    stages = np.array(q.distortion_history_)
    assert np.all(np.diff(stages) <= 1e-12 * stages[0])
    lloyd = np.concatenate(q.lloyd_history_)
    assert np.all(np.diff(lloyd) <= 1e-12 * lloyd[0])
    assert stages[-1] < 0.5 * stages[0]
    # the final distortion is that of the final codebook
    sq = ((X[:, None, :] - q.codebook_[None]) ** 2).sum(-1).min(axis=1)
    assert q.distortion_ == pytest.approx(sq.mean(), rel=1e-10)


def test_lbg_reseeds_empty_cells():
    """Heavy duplicates leave split copies with no vectors; re-seeding must fill them."""
    rng = np.random.default_rng(6)
    X = np.vstack([np.zeros((500, 2)), rng.normal(size=(20, 2))])
    q = LBG(16, random_state=0).fit(X)
    assert q.counts_.min() >= 1


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(8, 80),
    d=st.integers(1, 6),
    n_levels=st.integers(1, 8),
)
def test_encode_is_brute_force_nearest_codeword(seed, n, d, n_levels):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d)) * rng.uniform(0.1, 10, size=d)
    q = LBG(n_levels, random_state=seed).fit(X)
    Y = rng.normal(size=(50, d)) * 3
    sq = ((Y[:, None, :] - q.codebook_[None]) ** 2).sum(-1)
    codes = q.encode(Y)
    np.testing.assert_allclose(sq[np.arange(len(Y)), codes], sq.min(axis=1), rtol=1e-9, atol=1e-12)


def test_lbg_too_few_distinct_vectors():
    X = np.repeat(np.eye(3), 10, axis=0)
    with pytest.raises(ValueError, match="3 distinct vectors, fewer than n_levels=4"):
        LBG(4).fit(X)
    assert LBG(3, random_state=0).fit(X).counts_.tolist() == [10, 10, 10]


@pytest.mark.parametrize(
    "kwargs,field",
    [({"n_levels": 0}, "n_levels"), ({"tol": -1.0}, "tol"), ({"max_iter": 0}, "max_iter"),
     ({"split_eps": 0.0}, "split_eps")],
)
def test_lbg_bad_settings(kwargs, field):
    with pytest.raises(ValueError, match=field):
        LBG(**kwargs)


def test_lbg_bad_input():
    X = clustered(n=50)
    with pytest.raises(RuntimeError, match="not fitted"):
        LBG(2).encode(X)
    X[7, 2] = np.nan
    with pytest.raises(ValueError, match="row 7, column 2"):
        LBG(2).fit(X)
    q = LBG(2, random_state=0).fit(clustered(n=50))
    with pytest.raises(ValueError, match="3 columns"):
        q.encode(np.zeros((5, 3)))


def test_lbg_deterministic():
    X = clustered()
    a, b = LBG(13, random_state=3).fit(X), LBG(13, random_state=3).fit(X)
    np.testing.assert_array_equal(a.codebook_, b.codebook_)
    assert a.distortion_history_ == b.distortion_history_


# --- SymbolEncoder ---------------------------------------------------------------------


def test_joined_layout_shapes_and_alphabet():
    src = signals()
    enc = SymbolEncoder(window=16, n_levels=8, layout="joined", random_state=0).fit(src)
    assert enc.n_dims_ == 3 and enc.n_streams_ == 1 and enc.n_symbols_ == 8
    assert enc.codebooks_[0].codebook_.shape == (8, 3 * 16)
    sym = enc.encode(src[1])
    assert sym.shape == (enc.n_windows(len(src[1])),) == (int(2 * 410 / 16) - 1,)
    assert np.issubdtype(sym.dtype, np.integer) and sym.min() >= 0 and sym.max() < 8


def test_streams_layout_shapes_and_alphabets():
    src = signals()
    enc = SymbolEncoder(window=16, n_levels=8, layout="streams", fft_mode="onesided",
                        spectrum="power", random_state=0)
    out = enc.fit_transform(src)
    assert enc.n_streams_ == 3 and enc.n_symbols_ == [8, 8, 8]
    assert [cb.codebook_.shape for cb in enc.codebooks_] == [(8, 9)] * 3
    assert [o.shape for o in out] == [(enc.n_windows(len(x)), 3) for x in src]
    for r in range(3):
        assert set(np.concatenate([o[:, r] for o in out])) == set(range(8))
    for o, x in zip(out, src):
        np.testing.assert_array_equal(o, enc.encode(x))


def test_normalizer_fitted_on_source_applied_unchanged_to_others():
    src = signals()
    enc = SymbolEncoder(window=16, n_levels=8, random_state=0).fit(src)
    pooled = np.vstack(src)
    np.testing.assert_allclose(enc.normalizer_.mean_, pooled.mean(axis=0))
    np.testing.assert_allclose(enc.normalizer_.scale_, pooled.std(axis=0))
    mean, scale = enc.normalizer_.mean_.copy(), enc.normalizer_.scale_.copy()
    other = signals(n=1, t=300, seed=9)[0] * 3.0 - 40.0
    got = enc.encode(other)
    np.testing.assert_array_equal(enc.normalizer_.mean_, mean)
    np.testing.assert_array_equal(enc.normalizer_.scale_, scale)
    spec = short_time_spectra((other - mean) / scale, 16)
    np.testing.assert_array_equal(got, enc.codebooks_[0].encode(spec.reshape(len(spec), -1)))


def test_encoder_deterministic_for_fixed_seed():
    src = signals()
    kw = dict(window=16, n_levels=8, layout="streams")
    a = SymbolEncoder(**kw, random_state=4).fit_transform(src)
    b = SymbolEncoder(**kw, random_state=4).fit_transform(src)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_encoder_passes_the_lbg_refinements_on():
    src = signals()
    kw = dict(window=16, n_levels=16, random_state=3)
    plain = SymbolEncoder(**kw).fit(src).codebooks_[0]
    refined = SymbolEncoder(**kw, shift_rounds=3, final_tol=1e-5).fit(src).codebooks_[0]
    assert (refined.shift_rounds, refined.final_tol) == (3, 1e-5)
    assert plain.shift_history_ == [] and plain.refine_history_ == []
    assert len(refined.refine_history_) >= 1
    assert refined.distortion_ <= plain.distortion_


@pytest.mark.parametrize(
    "kwargs,field",
    [({"window": 1}, "window"), ({"hop": 0}, "hop"), ({"spectrum": "phase"}, "spectrum"),
     ({"fft_mode": "centered"}, "fft_mode"), ({"layout": "stacked"}, "layout"),
     ({"n_levels": 0}, "n_levels"), ({"tol": -0.1}, "tol"),
     ({"shift_rounds": -1}, "shift_rounds"), ({"final_tol": -1.0}, "final_tol")],
)
def test_encoder_bad_settings(kwargs, field):
    with pytest.raises(ValueError, match=field):
        SymbolEncoder(**kwargs)


def test_encoder_bad_input():
    src = signals()
    enc = SymbolEncoder(window=16, n_levels=4, random_state=0)
    with pytest.raises(RuntimeError, match="not fitted"):
        enc.encode(src[0])
    with pytest.raises(ValueError, match="empty list"):
        enc.fit([])
    with pytest.raises(TypeError, match="list of"):
        enc.fit(src[0])
    with pytest.raises(ValueError, match=r"trajectory 1 must be a \(t, d\) array"):
        enc.fit([src[0], src[1][:, 0]])
    bad = [x.copy() for x in src]
    bad[2][17, 1] = np.nan
    with pytest.raises(ValueError, match="trajectory 2 has a non-finite value nan at sample 17, dimension 1"):
        enc.fit(bad)
    bad[2][17, 1] = np.inf
    with pytest.raises(ValueError, match="trajectory 2 .* inf at sample 17"):
        enc.fit(bad)
    with pytest.raises(ValueError, match="trajectory 1 has 15 samples, fewer than the window of 16"):
        enc.fit([src[0], src[1][:15]])
    with pytest.raises(ValueError, match="trajectory 1 has 2 dimensions, expected 3"):
        enc.fit([src[0], src[1][:, :2]])
    assert not hasattr(enc, "codebooks_")  # every failure came before any work
    enc.fit(src)
    with pytest.raises(ValueError, match="trajectory 0 has 2 dimensions, expected 3"):
        enc.encode(src[0][:, :2])
    with pytest.raises(ValueError, match="trajectory 1 has a non-finite"):
        enc.transform([src[0], bad[2]])


def test_encoder_too_few_windows_for_the_codebook():
    src = signals(n=1, t=40)  # 4 windows of 16
    with pytest.raises(ValueError, match="codebook of the joined spectra: X has 4 distinct"):
        SymbolEncoder(window=16, n_levels=8).fit(src)
