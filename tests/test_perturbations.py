"""The standard changes of one recording (hmmskill.perturbations): each does what its
name says, on any number of columns, and refuses bad arguments by name."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill.perturbations import (
    PERTURBATIONS,
    amplitude,
    constant_speed,
    jerky,
    keeping_noise,
    motion_and_noise,
    noise,
    noise_level,
    offset,
    tempo,
)
from hmmskill.worlds.reaches import ReachGenerator, minimum_jerk

RATE = 50.0


def smooth(t=500, d=2):
    """A smooth multi-column signal: slow sines of different phase and scale."""
    time = np.arange(t) / RATE
    return np.stack([(k + 1) * np.sin(0.7 * time + k) for k in range(d)], axis=1)


def arc_by_minimum_jerk(t=200):
    """A quarter circle of radius 1 traversed once with a minimum-jerk timing: the
    speed rises from 0 and falls back to 0."""
    angle = 0.5 * np.pi * minimum_jerk(np.linspace(0, 1, t))
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def speeds(x):
    return np.linalg.norm(np.diff(x, axis=0), axis=1)


@pytest.fixture(scope="module")
def reaches():
    return ReachGenerator().sample(12, np.random.default_rng(5))


@settings(max_examples=40, deadline=None)
@given(t=st.integers(3, 300), d=st.integers(1, 3), factor=st.floats(0.4, 2.5))
def test_tempo_changes_the_length_by_the_factor_and_keeps_the_path(t, d, factor):
    x = np.random.default_rng(t).normal(size=(t, d)).cumsum(axis=0)
    if round(t * factor) < 3:
        with pytest.raises(ValueError, match="factor"):
            tempo(x, factor)
        return
    out = tempo(x, factor)
    assert out.shape == (round(t * factor), d)
    np.testing.assert_array_equal(out[0], x[0])
    np.testing.assert_allclose(out[-1], x[-1])
    assert np.all(out >= x.min(axis=0) - 1e-12) and np.all(out <= x.max(axis=0) + 1e-12)


def test_tempo_of_a_ramp_is_the_ramp_on_the_new_number_of_samples():
    ramp = np.stack([np.linspace(0, 1, 101), np.linspace(3, -1, 101)], axis=1)
    slow = tempo(ramp, 1.3)
    np.testing.assert_allclose(slow, np.stack([np.linspace(0, 1, 131),
                                               np.linspace(3, -1, 131)], axis=1))
    # the same motion 30% slower: each step is 1/1.3 of its own
    np.testing.assert_allclose(speeds(slow).mean() / speeds(ramp).mean(), 100 / 130)
    np.testing.assert_array_equal(tempo(ramp, 1.0), ramp)


def test_constant_speed_gives_a_constant_speed_along_the_same_path():
    x = arc_by_minimum_jerk()
    out = constant_speed(x)
    assert out.shape == x.shape
    np.testing.assert_allclose(out[[0, -1]], x[[0, -1]])
    step = speeds(out)[5:-5]
    assert step.std() / step.mean() < 0.01
    assert speeds(x)[5:-5].std() / speeds(x)[5:-5].mean() > 0.3   # it was not constant
    # still on the circle (chords of a fine polyline stay within a hair of it)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1, atol=1e-3)


def test_constant_speed_measures_each_column_in_units_of_its_spread():
    x = arc_by_minimum_jerk() * [1.0, 1000.0]
    scaled = constant_speed(x)
    np.testing.assert_allclose(scaled, constant_speed(x / [1.0, 1000.0]) * [1.0, 1000.0])


def test_constant_speed_leaves_a_still_recording_unchanged_and_skips_dwells():
    still = np.ones((20, 3))
    np.testing.assert_array_equal(constant_speed(still), still)
    # a dwell in the middle of a ramp: the re-timed ramp no longer stops
    dwell = np.concatenate([np.linspace(0, 1, 50), np.ones(30), np.linspace(1, 2, 50)])
    out = constant_speed(np.stack([dwell, np.zeros(130)], axis=1))
    np.testing.assert_allclose(np.diff(out[:, 0]), 2 / 129)


@pytest.mark.parametrize("depth", [0.25, 0.5, 0.8])
def test_jerky_speeds_alternate_between_one_plus_and_one_minus_depth(depth):
    ramp = np.stack([np.linspace(0, 1, 401), np.linspace(0, 2, 401)], axis=1)
    out = jerky(ramp, RATE, frequency=2.0, depth=depth)
    assert out.shape == ramp.shape
    np.testing.assert_allclose(out[[0, -1]], ramp[[0, -1]])
    step = speeds(out)
    np.testing.assert_allclose(step.max() / step.min(), (1 + depth) / (1 - depth),
                               rtol=1e-6)
    assert np.all(np.diff(out[:, 0]) > 0)
    np.testing.assert_allclose(jerky(ramp, RATE, depth=0.0), ramp, atol=1e-12)


def test_noise_level_recovers_white_noise_on_a_smooth_signal():
    rng = np.random.default_rng(0)
    x = smooth(4000, 3) + rng.normal(size=(4000, 3)) * [0.01, 0.1, 1.0]
    np.testing.assert_allclose(noise_level(x), [0.01, 0.1, 1.0], rtol=0.06)


@pytest.mark.parametrize("factor", [1.0, 2.0, 5.0])
def test_noise_raises_the_noise_level_by_the_factor(factor):
    rng = np.random.default_rng(1)
    x = smooth(4000) + rng.normal(scale=0.02, size=(4000, 2))
    out = noise(x, factor, np.random.default_rng(2))
    np.testing.assert_allclose(noise_level(out) / noise_level(x), factor, rtol=0.08)
    np.testing.assert_array_equal(noise(x, factor, np.random.default_rng(2)), out)
    if factor == 1.0:
        np.testing.assert_array_equal(out, x)


def test_offset_and_amplitude_are_exact():
    x = smooth(50, 3)
    np.testing.assert_array_equal(offset(x, 0.5), x + 0.5)
    np.testing.assert_array_equal(offset(x, [1.0, -2.0, 0.0]), x + [1.0, -2.0, 0.0])
    center = np.array([0.1, 0.0, -3.0])
    np.testing.assert_allclose(amplitude(x, 0.5, center), center + 0.5 * (x - center))
    np.testing.assert_allclose(amplitude(x, 2.0, 0.0), 2 * x)
    np.testing.assert_allclose(amplitude(amplitude(x, 0.5, center), 2.0, center), x)


@pytest.mark.parametrize("call, name", [
    (lambda: tempo(np.zeros(10), 1.3), "x must be a 2-D"),
    (lambda: tempo(np.zeros((2, 2)), 1.3), "x must have at least 3 samples"),
    (lambda: tempo(np.full((5, 2), np.nan), 1.3), "x must be finite"),
    (lambda: tempo(np.zeros((10, 2)), 0.0), "factor"),
    (lambda: tempo(np.zeros((10, 2)), np.inf), "factor"),
    (lambda: jerky(np.zeros((10, 2)), 0.0), "rate"),
    (lambda: jerky(np.zeros((10, 2)), 50.0, frequency=30.0), "frequency"),
    (lambda: jerky(np.zeros((10, 2)), 50.0, depth=1.5), "depth"),
    (lambda: noise(np.zeros((10, 2)), 0.5, np.random.default_rng(0)), "factor"),
    (lambda: noise(np.zeros((10, 2)), 2.0, 0), "rng"),
    (lambda: offset(np.zeros((10, 2)), [1.0, 2.0, 3.0]), "shift"),
    (lambda: amplitude(np.zeros((10, 2)), -1.0, 0.0), "factor"),
    (lambda: amplitude(np.zeros((10, 2)), 0.5, [0.0, 1.0, 2.0]), "center"),
    (lambda: motion_and_noise(np.zeros((10, 2)), window=4), "window"),
    (lambda: PERTURBATIONS["offset"](np.zeros((10, 2)), 50.0, None, []), "reference"),
    (lambda: PERTURBATIONS["offset"](np.zeros((10, 2)), 50.0, None,
                                     [np.zeros((5, 3))]), "reference"),
])
def test_errors_name_the_argument(call, name):
    with pytest.raises(ValueError, match=name):
        call()


def test_keeping_noise_without_a_change_gives_the_recording_back(reaches):
    for x in reaches[:3]:
        np.testing.assert_allclose(keeping_noise(lambda m: m, x), x, atol=1e-12)
    short = np.random.default_rng(0).normal(size=(4, 2))
    np.testing.assert_allclose(keeping_noise(lambda m: m, short), short, atol=1e-12)


def test_the_registry_holds_the_standard_changes_with_their_words():
    assert list(PERTURBATIONS) == ["tempo_slow", "tempo_fast", "bang_bang", "jerky",
                                   "noise_x5", "offset", "half_amplitude"]
    assert PERTURBATIONS["tempo_slow"].describe == "a tempo change of 30% (slower)"
    for name, change in PERTURBATIONS.items():
        assert change.name == name and change.describe


@pytest.mark.parametrize("name", list(PERTURBATIONS))
def test_every_change_gives_a_recording_of_the_same_columns_reproducibly(name, reaches):
    change = PERTURBATIONS[name]
    x = reaches[0]
    out = change(x, RATE, np.random.default_rng(3), reaches)
    assert out.ndim == 2 and out.shape[1] == x.shape[1] and np.all(np.isfinite(out))
    np.testing.assert_array_equal(change(x, RATE, np.random.default_rng(3), reaches), out)
    assert not np.allclose(out[:min(len(out), len(x))], x[:min(len(out), len(x))])
    expected = {"tempo_slow": round(len(x) * 1.3), "tempo_fast": round(len(x) / 1.3)}
    assert len(out) == expected.get(name, len(x))


@pytest.mark.parametrize("name", ["tempo_slow", "tempo_fast", "bang_bang", "jerky",
                                  "half_amplitude"])
def test_changes_of_the_motion_keep_the_recordings_noise(name, reaches):
    """Interpolating the raw recording would average its noise away (the plain tempo
    does), so that a check could see the change by the noise alone."""
    ratio = [noise_level(PERTURBATIONS[name](x, RATE, None, reaches)) / noise_level(x)
             for x in reaches]
    np.testing.assert_allclose(np.mean(ratio, axis=0), 1, atol=0.06)
    plain = np.mean([noise_level(tempo(x, 1.3)) / noise_level(x) for x in reaches])
    assert plain < 0.7


def test_bang_bang_flattens_the_motions_speed_of_a_noisy_recording(reaches):
    def spread_of_speed(x):
        step = speeds(motion_and_noise(x)[0])
        return step.std() / step.mean()

    before = np.mean([spread_of_speed(x) for x in reaches])
    after = np.mean([spread_of_speed(PERTURBATIONS["bang_bang"](x, RATE, None, reaches))
                     for x in reaches])
    assert after < 0.6 * before


def test_offset_and_half_amplitude_are_sized_by_the_reference(reaches):
    pooled = np.concatenate(reaches)
    x = reaches[1]
    moved = PERTURBATIONS["offset"](x, RATE, None, reaches)
    np.testing.assert_allclose(moved - x, np.broadcast_to(0.2 * pooled.std(axis=0),
                                                          x.shape))
    half = PERTURBATIONS["half_amplitude"](x, RATE, None, reaches)
    motion = motion_and_noise(x)[0]
    np.testing.assert_allclose(half - x, 0.5 * (pooled.mean(axis=0) - motion), atol=1e-12)
