"""The synthetic movement generators (hmmskill.worlds.reaches, .strokes): recordings of
the promised shape, reproducible, and variants that change what they say."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill.perturbations import noise_level
from hmmskill.worlds.reaches import ReachGenerator, linear, minimum_jerk, superpose
from hmmskill.worlds.strokes import StrokeGenerator, lognormal

GENERATORS = [ReachGenerator, StrokeGenerator]


def speeds(recordings, rate):
    """Every sample's speed (units per second), pooled over the recordings."""
    return np.concatenate([np.linalg.norm(np.diff(r, axis=0), axis=1) * rate
                           for r in recordings])


def spread_of_moving_speed(recordings, rate):
    """Coefficient of variation of the speed while moving: 0 for a constant speed."""
    speed = speeds(recordings, rate)
    moving = speed[speed > 0.05]
    return moving.std() / moving.mean()


@pytest.mark.parametrize("generator", GENERATORS)
def test_recordings_have_the_promised_shape(generator):
    g = generator()
    recordings = g.sample(6, np.random.default_rng(0))
    assert len(recordings) == 6
    for r in recordings:
        assert r.ndim == 2 and r.shape[1] == g.dims and np.all(np.isfinite(r))
        assert g.rows[0] <= len(r) <= g.rows[1]
    assert (ReachGenerator().dims, ReachGenerator().rate) == (2, 50.0)
    assert (StrokeGenerator().dims, StrokeGenerator().rate) == (3, 100.0)


@settings(max_examples=15, deadline=None)
@given(low=st.integers(3, 300), extra=st.integers(0, 300), seed=st.integers(0, 10**6))
def test_rows_are_drawn_in_their_range(low, extra, seed):
    g = ReachGenerator(rows=(low, low + extra))
    lengths = [len(r) for r in g.sample(4, np.random.default_rng(seed))]
    assert all(low <= n <= low + extra for n in lengths)


@pytest.mark.parametrize("generator", GENERATORS)
def test_a_seed_gives_the_same_recordings(generator):
    first = generator().sample(3, np.random.default_rng(11))
    again = generator().sample(3, np.random.default_rng(11))
    other = generator().sample(3, np.random.default_rng(12))
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    assert any(a.shape != b.shape or not np.allclose(a, b) for a, b in zip(first, other))


def test_reaches_stay_between_targets_in_the_unit_square_and_rest_in_dwells():
    g = ReachGenerator(noise=0.0)
    recordings = g.sample(10, np.random.default_rng(1))
    pooled = np.concatenate(recordings)
    assert pooled.min() >= 0 and pooled.max() <= 1
    resting = (speeds(recordings, g.rate) < 1e-9).mean()
    # dwells of 0.15 s on average beside reaches of 0.9 s
    assert 0.05 < resting < 0.3


def test_a_single_stroke_rises_from_start_to_target():
    times = np.linspace(0, 2, 201)
    for shape in (minimum_jerk, linear, lambda u: lognormal(u, np.array([0.3]))):
        path = superpose(times, np.zeros(2), np.array([0.5]), np.array([1.0]),
                         np.array([[1.0, -2.0]]), shape)
        np.testing.assert_allclose(path[times <= 0.5], 0, atol=1e-12)
        after = path[times >= 1.5]
        np.testing.assert_allclose(after, np.broadcast_to([1.0, -2.0], after.shape),
                                   atol=1e-12)
        assert np.all(np.diff(path[:, 0]) >= -1e-12)
    half = superpose(np.array([1.0]), np.zeros(1), np.array([0.5]), np.array([1.0]),
                     np.array([[1.0]]), minimum_jerk)
    np.testing.assert_allclose(half, [[0.5]])   # minimum jerk is symmetric


@pytest.mark.parametrize("sigma", [0.2, 0.3, 0.35])
def test_a_lognormal_stroke_rises_quickly_and_ends_slowly(sigma):
    """The lognormal speed profile is skewed: its peak comes before the stroke is half
    done (the mode before the median), where minimum jerk peaks at half."""
    u = np.linspace(0, 1, 2001)
    done = lognormal(u, np.array(sigma))
    assert done[0] == 0 and done[-1] == pytest.approx(1) and np.all(np.diff(done) >= 0)
    peak = u[np.argmax(np.diff(done))]
    half = u[np.argmin(np.abs(done - 0.5))]
    assert peak < half - 0.02
    assert abs(u[np.argmax(np.diff(minimum_jerk(u)))] - 0.5) < 1e-3


@pytest.mark.parametrize("generator", GENERATORS)
def test_tempo_slows_every_movement_by_its_factor(generator):
    rng_seed = 4
    own = generator(noise=0.0).sample(60, np.random.default_rng(rng_seed))
    slow = generator(noise=0.0, tempo=1.3).sample(60, np.random.default_rng(rng_seed))
    ratio = speeds(slow, generator.rate).mean() / speeds(own, generator.rate).mean()
    assert ratio == pytest.approx(1 / 1.3, rel=0.07)


@pytest.mark.parametrize("generator", GENERATORS)
def test_the_constant_speed_profile_has_a_flatter_speed(generator):
    own = generator(noise=0.0).sample(40, np.random.default_rng(2))
    flat = generator(noise=0.0, profile="constant_speed").sample(
        40, np.random.default_rng(2))
    jerky = generator(noise=0.0, profile="jerky").sample(40, np.random.default_rng(2))
    rate = generator.rate
    assert spread_of_moving_speed(flat, rate) < 0.8 * spread_of_moving_speed(own, rate)
    assert spread_of_moving_speed(jerky, rate) > 1.1 * spread_of_moving_speed(own, rate)


@pytest.mark.parametrize("generator", GENERATORS)
def test_offset_moves_every_sample_and_amplitude_scales_about_the_centre(generator):
    own = generator().sample(3, np.random.default_rng(6))
    moved = generator(offset=0.2).sample(3, np.random.default_rng(6))
    for a, b in zip(own, moved):
        np.testing.assert_allclose(b - a, 0.2)
    assert np.concatenate(moved).mean() - np.concatenate(own).mean() == pytest.approx(0.2)
    dims = generator().dims
    per_dim = tuple(0.1 * (k + 1) for k in range(dims))
    for a, b in zip(own, generator(offset=per_dim).sample(3, np.random.default_rng(6))):
        np.testing.assert_allclose(b - a, np.broadcast_to(per_dim, a.shape))
    clean = generator(noise=0.0).sample(3, np.random.default_rng(6))
    half = generator(noise=0.0, amplitude=0.5).sample(3, np.random.default_rng(6))
    for a, b in zip(clean, half):
        np.testing.assert_allclose(b, 0.5 + 0.5 * (a - 0.5))


@pytest.mark.parametrize("generator", GENERATORS)
def test_the_second_difference_recovers_the_measurement_noise(generator):
    g = generator()
    levels = np.array([noise_level(r) for r in g.sample(20, np.random.default_rng(8))])
    np.testing.assert_allclose(levels.mean(axis=0), g.noise, rtol=0.05)
    louder = generator(noise=3 * g.noise).sample(20, np.random.default_rng(8))
    np.testing.assert_allclose(np.mean([noise_level(r) for r in louder], axis=0),
                               3 * g.noise, rtol=0.05)


@pytest.mark.parametrize("settings_, name", [
    (dict(profile="sigma_lognormal"), "profile"),
    (dict(rows=(2, 10)), "rows"),
    (dict(rows=(500, 400)), "rows"),
    (dict(rows=(400.5, 800)), "rows"),
    (dict(duration=(0.0, 1.0)), "duration"),
    (dict(dwell=(-0.1, 0.3)), "dwell"),
    (dict(noise=-0.01), "noise"),
    (dict(tempo=0.0), "tempo"),
    (dict(offset=(0.1, 0.2, 0.3)), "offset"),
    (dict(amplitude=-1.0), "amplitude"),
    (dict(rate=0.0), "rate"),
    (dict(dims=0), "dims"),
    (dict(jerk_frequency=40.0), "jerk_frequency"),
    (dict(jerk_depth=2.0), "jerk_depth"),
])
def test_bad_reach_settings_are_refused_by_name(settings_, name):
    with pytest.raises(ValueError, match=name):
        ReachGenerator(**settings_)


@pytest.mark.parametrize("settings_, name", [
    (dict(profile="minimum_jerk"), "profile"),
    (dict(via=-1.0), "via"),
    (dict(overlap=(0.5, 1.5)), "overlap"),
    (dict(sigma=(0.0, 0.3)), "sigma"),
])
def test_bad_stroke_settings_are_refused_by_name(settings_, name):
    with pytest.raises(ValueError, match=name):
        StrokeGenerator(**settings_)


def test_sample_refuses_a_bad_count_or_a_seed_in_place_of_a_generator():
    with pytest.raises(ValueError, match="n must"):
        ReachGenerator().sample(0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="rng"):
        ReachGenerator().sample(2, 0)
