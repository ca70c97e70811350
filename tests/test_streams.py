"""StreamEncoder and its window features: what each feature means on signals built to
have a known value, the streams' names and alphabets, the normalizer fitted once, the
settings' checks, determinism, and the estimator contract."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import get_window

from hmmskill._estimator import NotFittedError
from hmmskill.spectra import n_windows
from hmmskill.streams import (
    DEFAULT_FEATURES, DEFAULT_LEVELS, FEATURES, PER_COLUMN, StreamEncoder,
    window_features,
)
from hmmskill.worlds.reaches import ReachGenerator

FLOOR = 1e-12  # the floor added to a mean square before its log (streams' own)
LOG_FLOOR = np.log(FLOOR)


def features(z, feature, window=16, hop=8):
    return window_features(np.asarray(z, dtype=float), window, hop, feature)


@pytest.fixture(scope="module")
def reaches():
    return ReachGenerator(rows=(150, 250)).sample(6, np.random.default_rng(0))


# --- window_features: meanings on constructed signals ---------------------------------

def test_constant_signal_has_its_level_and_every_other_feature_at_the_floor():
    z = np.full((64, 2), [0.7, -1.3])
    np.testing.assert_allclose(features(z, "level"), np.tile([0.7, -1.3], (7, 1)),
                               rtol=1e-12)
    np.testing.assert_allclose(features(z, "velocity"), 0.0, atol=1e-12)
    np.testing.assert_allclose(features(z, "speed"), 0.5 * LOG_FLOOR, atol=1e-6)
    np.testing.assert_allclose(features(z, "roughness"), LOG_FLOOR, atol=1e-6)
    np.testing.assert_allclose(features(z, "wobble"), 0.5 * LOG_FLOOR, atol=1e-6)


def test_ramp_has_its_slope_as_velocity_and_no_roughness_or_wobble():
    t = np.arange(100.0)
    a = 0.3
    window, hop = 16, 8
    ramp = (a * t)[:, None]
    assert features(ramp, "velocity").ravel() == pytest.approx(a, rel=1e-10)
    assert features(ramp, "speed").ravel() == pytest.approx(np.log(a), rel=1e-9)
    # a ramp's level climbs by a per sample of hop, and sits within half a sample of
    # the window's centre (scipy's periodic Hamming window is centred on sample K / 2)
    level = features(ramp, "level").ravel()
    np.testing.assert_allclose(np.diff(level), a * hop, rtol=1e-10)
    starts = np.arange(n_windows(100, window, hop)) * hop
    assert np.all(np.abs(level / a - (starts + (window - 1) / 2)) <= 0.5)
    assert features(ramp, "roughness").ravel() == pytest.approx(LOG_FLOOR, abs=1e-3)
    assert features(ramp, "wobble").ravel() == pytest.approx(0.5 * LOG_FLOOR, abs=1e-3)
    # signed velocity, unsigned speed
    assert features(-ramp, "velocity").ravel() == pytest.approx(-a, rel=1e-10)
    assert features(-ramp, "speed").ravel() == pytest.approx(np.log(a), rel=1e-9)
    # speed is the norm of the slopes over the columns
    plane = np.column_stack([0.3 * t, -0.4 * t])
    assert features(plane, "speed").ravel() == pytest.approx(np.log(0.5), rel=1e-9)
    np.testing.assert_allclose(features(plane, "velocity"), np.tile([0.3, -0.4], (11, 1)),
                               rtol=1e-10)


def test_quadratic_has_no_wobble_but_a_roughness_of_its_second_difference():
    t = np.arange(100.0)
    b = 0.05
    quadratic = (b * t**2)[:, None]
    # the second difference of b t^2 is 2b everywhere
    assert features(quadratic, "roughness").ravel() == pytest.approx(np.log(4 * b**2),
                                                                      rel=1e-9)
    assert features(quadratic, "wobble").ravel() == pytest.approx(0.5 * LOG_FLOOR, abs=1e-3)
    # the least-squares slope of a parabola over a symmetric window: its derivative at
    # the window's centre
    centres = np.arange(11) * 8 + 7.5
    assert features(quadratic, "velocity").ravel() == pytest.approx(2 * b * centres,
                                                                     rel=1e-9)
    # a cubic is no quadratic: it wobbles
    cubic = (0.01 * (t - 50) ** 3)[:, None]
    assert np.all(features(cubic, "wobble") > 0.5 * np.log(1e-6))


def test_white_noise_roughness_is_the_log_of_six_times_its_variance():
    rng = np.random.default_rng(1)
    s = 0.2
    noise = s * rng.normal(size=(20_000, 1))
    rough = features(noise, "roughness", window=400, hop=400).ravel()
    # the second difference of white noise of std s has variance 6 s^2
    assert np.mean(rough) == pytest.approx(np.log(6 * s**2), abs=0.05)
    # five times the noise: roughness up by log 25, wobble and speed up by log 5
    for feature, gain in (("roughness", np.log(25)), ("wobble", np.log(5))):
        up = features(5 * noise, feature) - features(noise, feature)
        np.testing.assert_allclose(up, gain, atol=1e-6)
    # the speed too, where a window's slope is well above the floor
    speed = features(noise, "speed")
    moving = speed > 0.5 * np.log(1e-6)
    assert moving.mean() > 0.9
    up = features(5 * noise, "speed") - speed
    np.testing.assert_allclose(up[moving], np.log(5), atol=1e-5)


def test_noise_on_a_smooth_motion_raises_roughness_by_about_log_25():
    rng = np.random.default_rng(2)
    t = np.arange(2000) / 50.0
    motion = np.sin(2 * np.pi * 0.5 * t)[:, None]
    white = rng.normal(size=motion.shape)
    base = features(motion + 0.01 * white, "roughness", window=32, hop=16)
    noisier = features(motion + 0.05 * white, "roughness", window=32, hop=16)
    assert np.mean(noisier - base) == pytest.approx(np.log(25), abs=0.1)


def test_spectrum_is_the_one_sided_power_spectrum_of_every_column_joined():
    rng = np.random.default_rng(3)
    z = rng.normal(size=(80, 3))
    spectrum = features(z, "spectrum", window=16, hop=8)
    assert spectrum.shape == (n_windows(80, 16, 8), 3 * 9)
    # a constant column: the Hamming window's own spectrum, 0.54 K in bin 0, 0.23 K
    # in bin 1 and nothing above
    flat = features(np.ones((40, 1)), "spectrum", window=16, hop=8)
    np.testing.assert_allclose(flat[:, 0], (0.54 * 16) ** 2, rtol=1e-9)
    np.testing.assert_allclose(flat[:, 1], (0.23 * 16) ** 2, rtol=1e-9)
    np.testing.assert_allclose(flat[:, 2:], 0.0, atol=1e-20)


def test_features_shapes_and_the_hop_pick_the_windows():
    rng = np.random.default_rng(4)
    z = rng.normal(size=(101, 3))
    window, hop = 12, 5
    count = n_windows(101, window, hop)
    for feature in FEATURES[1:]:
        out = features(z, feature, window, hop)
        columns = 3 if feature in PER_COLUMN else 1
        assert out.shape == (count, columns), feature
        # window i is z[i * hop : i * hop + window]
        i = count - 1
        alone = features(z[i * hop:i * hop + window], feature, window, hop)
        np.testing.assert_allclose(out[i], alone[0], rtol=1e-12, atol=1e-12)
    weights = get_window("hamming", window)
    np.testing.assert_allclose(features(z, "level", window, hop)[2],
                               weights @ z[10:22] / weights.sum(), rtol=1e-12)


def test_unknown_feature_is_a_value_error():
    with pytest.raises(ValueError, match="feature"):
        features(np.zeros((32, 1)), "jerk")


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), window=st.integers(4, 24), hop=st.integers(1, 9),
       shift=st.floats(-5, 5), gain=st.floats(0.2, 5))
def test_features_under_offsets_trends_and_scaling(seed, window, hop, shift, gain):
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(window + 3 * hop, 2))
    level = features(z, "level", window, hop)
    # an offset moves the level by itself and nothing else
    np.testing.assert_allclose(features(z + shift, "level", window, hop), level + shift,
                               atol=1e-9)
    for feature in ("velocity", "speed", "roughness", "wobble"):
        np.testing.assert_allclose(features(z + shift, feature, window, hop),
                                   features(z, feature, window, hop), atol=1e-7)
    # a straight line changes the velocity by its slope; roughness and wobble not at all
    line = np.arange(len(z))[:, None] * np.array([0.1, -0.2])
    np.testing.assert_allclose(features(z + line, "velocity", window, hop),
                               features(z, "velocity", window, hop) + [0.1, -0.2],
                               atol=1e-9)
    for feature in ("roughness", "wobble"):
        np.testing.assert_allclose(features(z + line, feature, window, hop),
                                   features(z, feature, window, hop), atol=1e-7)
    # scaling: signed features scale, log features shift by log(gain) (twice for the
    # mean square); a sign flip changes only the signed ones
    np.testing.assert_allclose(features(gain * z, "velocity", window, hop),
                               gain * features(z, "velocity", window, hop), rtol=1e-9,
                               atol=1e-12)
    # (a window of small slopes feels the speed's floor: 1e-12 on a square of ~1e-8)
    for feature, power, tol in (("speed", 1, 1e-3), ("roughness", 2, 1e-6),
                                ("wobble", 1, 1e-6)):
        np.testing.assert_allclose(features(gain * z, feature, window, hop),
                                   features(z, feature, window, hop) + power * np.log(gain),
                                   atol=tol)
        np.testing.assert_allclose(features(-z, feature, window, hop),
                                   features(z, feature, window, hop), atol=1e-12)
    np.testing.assert_allclose(features(-z, "velocity", window, hop),
                               -features(z, "velocity", window, hop), atol=1e-12)


# --- StreamEncoder --------------------------------------------------------------------

def test_defaults_are_the_documented_ones():
    encoder = StreamEncoder()
    assert encoder.features == DEFAULT_FEATURES
    assert encoder.n_levels == DEFAULT_LEVELS
    assert set(DEFAULT_LEVELS) == set(FEATURES)
    assert set(DEFAULT_FEATURES) <= set(FEATURES) and set(PER_COLUMN) <= set(FEATURES)
    # a default mapping is the encoder's own: changing one leaves the module's alone
    encoder.n_levels["level"] = 3
    assert DEFAULT_LEVELS["level"] == 32 and StreamEncoder().n_levels["level"] == 32


def test_stream_names_follow_features_with_a_stream_per_column_for_level_and_velocity(
        reaches):
    encoder = StreamEncoder(window=8, features=("speed", "level", "roughness", "velocity",
                                                "wobble", "spectrum"),
                            n_levels=4, random_state=0).fit(reaches)
    assert encoder.stream_names_ == ["speed", "level/0", "level/1", "roughness",
                                     "velocity/0", "velocity/1", "wobble", "spectrum"]
    assert encoder.n_streams_ == 8 and encoder.n_dims_ == 2
    assert encoder.n_symbols_ == [4] * 8
    assert len(encoder.codebooks_) == 8


def test_transform_gives_one_int_column_per_stream_within_its_alphabet(reaches):
    encoder = StreamEncoder(window=10, hop=4, n_levels={"level": 6, "speed": 3,
                                                        "roughness": 4, "wobble": 5},
                            random_state=0).fit(reaches)
    assert encoder.stream_names_ == ["level/0", "level/1", "speed", "roughness", "wobble"]
    assert encoder.n_symbols_ == [6, 6, 3, 4, 5]
    symbols = encoder.transform(reaches)
    assert len(symbols) == len(reaches)
    for x, q in zip(reaches, symbols):
        assert q.shape == (encoder.n_windows(len(x)), 5)
        assert np.issubdtype(q.dtype, np.integer)
        assert np.all(q >= 0) and np.all(q < np.array(encoder.n_symbols_))
    # every codeword is used on the data it was fitted on
    pooled = np.concatenate(symbols)
    for r, size in enumerate(encoder.n_symbols_):
        assert set(np.unique(pooled[:, r])) == set(range(size))
    # T: the whole windows of 10 samples, every 4
    short = StreamEncoder(window=10, hop=4, features=("level", "roughness"), n_levels=4,
                          random_state=0).fit(reaches)
    assert [len(q) for q in short.transform(reaches)] == [(len(x) - 10) // 4 + 1
                                                          for x in reaches]
    # a trajectory is encoded alone as it is among others
    np.testing.assert_array_equal(encoder.transform([reaches[2]])[0], symbols[2])
    np.testing.assert_array_equal(encoder.fit_transform(reaches)[3], symbols[3])


def test_the_stream_codes_are_the_nearest_codewords_of_the_features(reaches):
    encoder = StreamEncoder(window=8, features=("roughness", "velocity"), n_levels=5,
                            random_state=1).fit(reaches)
    x = reaches[1]
    z = encoder.normalizer_.transform(x)
    symbols = encoder.transform([x])[0]
    for r, (feature, column) in enumerate([("roughness", 0), ("velocity", 0),
                                           ("velocity", 1)]):
        values = window_features(z, 8, 4, feature)[:, column]
        codebook = encoder.codebooks_[r].codebook_.ravel()
        nearest = np.argmin(np.abs(values[:, None] - codebook[None, :]), axis=1)
        np.testing.assert_array_equal(symbols[:, r], nearest)


def test_normalizer_is_fitted_on_the_fit_set_and_an_offset_moves_the_level_codes(reaches):
    encoder = StreamEncoder(window=8, n_levels={"level": 8, "speed": 4, "roughness": 4,
                                                "wobble": 4}, random_state=0).fit(reaches)
    pooled = np.concatenate(reaches)
    np.testing.assert_allclose(encoder.normalizer_.mean_, pooled.mean(axis=0))
    np.testing.assert_allclose(encoder.normalizer_.scale_, pooled.std(axis=0))
    mean = encoder.normalizer_.mean_.copy()
    spread = pooled.std(axis=0)
    shifted = [x + [spread[0], 0.0] for x in reaches]
    before, after = encoder.transform(reaches), encoder.transform(shifted)
    np.testing.assert_array_equal(encoder.normalizer_.mean_, mean)  # not refitted

    def level(symbols, r):  # the mean codeword of a level stream, normalized units
        codebook = encoder.codebooks_[r].codebook_.ravel()
        return np.mean(codebook[np.concatenate(symbols)[:, r]])

    # one spread in column 0, in the source's units: the level/0 codewords rise by
    # most of one (the top codeword caps it), level/1 does not move
    assert level(after, 0) - level(before, 0) > 0.7
    np.testing.assert_array_equal(np.concatenate(after)[:, 1], np.concatenate(before)[:, 1])
    # the other streams do not see an offset (round-off may move a boundary window)
    changed = np.mean(np.concatenate(after)[:, 2:] != np.concatenate(before)[:, 2:])
    assert changed < 0.01


def test_n_levels_as_a_mapping_may_name_features_not_in_use(reaches):
    encoder = StreamEncoder(window=8, features=("wobble",), n_levels={"wobble": 3,
                                                                      "spectrum": 99},
                            random_state=0).fit(reaches)
    assert encoder.stream_names_ == ["wobble"] and encoder.n_symbols_ == [3]


@pytest.mark.parametrize("bad, key", [
    ({"n_levels": {"level": 4, "speed": 4, "roughness": 4}}, "n_levels"),
    ({"n_levels": 1}, "n_levels"),
    ({"n_levels": 4.0}, "n_levels"),
    ({"n_levels": {"level": 4, "speed": 4, "roughness": 4, "wobble": True}}, "n_levels"),
    ({"features": ("level", "jerk")}, "features"),
    ({"features": ("level", "speed", "level")}, "features"),
    ({"features": ()}, "features"),
    ({"window": 3}, "window"),
    ({"window": 8.0}, "window"),
    ({"hop": 0}, "hop"),
    ({"n_levels": 32, "max_windows": 31}, "max_windows"),
    ({"n_levels": 8, "max_windows": 7}, "max_windows"),
])
def test_bad_settings_are_value_errors_naming_the_setting(bad, key):
    with pytest.raises(ValueError, match=key):
        StreamEncoder(**bad)
    # set after construction: fit checks them again
    encoder = StreamEncoder(window=8, n_levels=4).set_params(**bad)
    with pytest.raises(ValueError, match=key):
        encoder.fit(ReachGenerator(rows=(60, 80)).sample(2, np.random.default_rng(0)))


def test_transform_before_fit_is_a_not_fitted_error(reaches):
    with pytest.raises(NotFittedError, match="not fitted"):
        StreamEncoder().transform(reaches)
    # a refit whose codebook fails leaves the encoder unfitted, not half-refitted
    encoder = StreamEncoder(window=8, n_levels=4, random_state=0).fit(reaches)
    with pytest.raises(ValueError, match="codebook of the level/0 stream"):
        encoder.fit([np.zeros((50, 2)), np.ones((40, 2))])
    with pytest.raises(NotFittedError):
        encoder.transform(reaches)


def test_transform_checks_the_dimension(reaches):
    encoder = StreamEncoder(window=8, n_levels=4, random_state=0).fit(reaches)
    with pytest.raises(ValueError):
        encoder.transform([np.zeros((50, 3))])


def test_fit_is_deterministic_for_a_seed(reaches):
    def encoded(seed, **changes):
        encoder = StreamEncoder(window=8, n_levels=8, random_state=seed, **changes)
        return encoder.fit(reaches), np.concatenate(encoder.transform(reaches))

    first, symbols = encoded(5)
    again, symbols_again = encoded(5)
    for a, b in zip(first.codebooks_, again.codebooks_):
        np.testing.assert_array_equal(a.codebook_, b.codebook_)
    np.testing.assert_array_equal(symbols, symbols_again)
    # with subsampling, the seed picks the windows
    _, sub = encoded(5, max_windows=40)
    _, sub_again = encoded(5, max_windows=40)
    _, sub_other = encoded(6, max_windows=40)
    np.testing.assert_array_equal(sub, sub_again)
    assert not np.array_equal(sub, sub_other)


def test_max_windows_draws_its_windows_from_every_trajectory():
    """Two trajectories far apart: a codebook of the first max_windows windows would
    see only the first; a random draw sees both."""
    t = np.linspace(0, 1, 400)[:, None]
    low, high = np.sin(20 * t), 10 + np.sin(20 * t)
    encoder = StreamEncoder(window=8, features=("level",), n_levels=4, max_windows=40,
                            random_state=0).fit([low, high])
    codebook = encoder.normalizer_.scale_ * encoder.codebooks_[0].codebook_.ravel() + \
        encoder.normalizer_.mean_
    assert codebook.min() < 2 and codebook.max() > 8
    symbols = encoder.transform([low, high])
    assert not set(np.unique(symbols[0])) & set(np.unique(symbols[1]))


def test_max_windows_subsampling_keeps_every_codeword(reaches):
    encoder = StreamEncoder(window=8, n_levels=8, max_windows=8 * 3,
                            random_state=0).fit(reaches)
    assert encoder.n_symbols_ == [8] * encoder.n_streams_
    full = StreamEncoder(window=8, n_levels=8, random_state=0).fit(reaches)
    # trained on fewer windows, the codebooks are others
    assert any(not np.allclose(a.codebook_, b.codebook_)
               for a, b in zip(encoder.codebooks_, full.codebooks_))


def test_sklearn_clone_get_params_and_set_params(reaches):
    from sklearn.base import clone

    encoder = StreamEncoder(window=10, hop=3, features=("speed", "level"),
                            n_levels={"speed": 4, "level": 6}, max_windows=100,
                            random_state=7)
    params = encoder.get_params()
    given = {"window": 10, "hop": 3, "features": ("speed", "level"),
             "n_levels": {"speed": 4, "level": 6}, "tol": 1e-3, "max_iter": 100,
             "max_windows": 100, "random_state": 7}
    assert {key: params[key] for key in given} == given
    encoder.fit(reaches)
    copy = clone(encoder)
    assert copy.get_params() == params
    assert not hasattr(copy, "codebooks_")
    np.testing.assert_array_equal(np.concatenate(copy.fit(reaches).transform(reaches)),
                                  np.concatenate(encoder.transform(reaches)))
    assert encoder.set_params(window=12) is encoder and encoder.window == 12
    with pytest.raises(ValueError, match="invalid parameter"):
        encoder.set_params(levels=4)
