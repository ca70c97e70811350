"""The recording pools of ``study=calibration`` (``studies/sigma/pools.py``): shapes,
independence of the recordings, determinism for a seed, the reaction delay's effect,
the warm-up, and the cache."""

import numpy as np
import pytest

from hmmskill.examples import EXPERT, write_style_set
from hmmskill.io.cache import ArrayCache
from hmmskill.io.trajectories import load_trajectory
from studies._app.run import RunContext
from studies.driving.settings import DrivingSettings
from studies.sigma import pools
from studies.sigma.pools import (
    WARM_UP_SECONDS,
    driver_recordings,
    example_recordings,
    toy_recordings,
)
from studies.toy.world import ToyWorld

SECONDS = 1.0  # 50 control steps a recording


def _ctx(tmp_path, seed=0, cached=True):
    cache = ArrayCache(tmp_path / "cache", enabled=cached)
    return RunContext(tmp_path, seed, "smoke", cache, None)


@pytest.fixture(scope="module")
def settings():
    return DrivingSettings()


def _all_differ(pool):
    return all(not np.array_equal(a, b) for i, a in enumerate(pool) for b in pool[i + 1:])


@pytest.mark.parametrize("name", ["oliver", "stan"])
def test_driver_pool_shapes_and_independent_drives(tmp_path, settings, name):
    pool = driver_recordings(settings, _ctx(tmp_path, cached=False), name, 3, SECONDS, "a")
    assert len(pool) == 3
    for rec in pool:
        assert rec.shape == (50, 2) and rec.dtype == np.float64
        assert np.isfinite(rec).all()
    assert _all_differ(pool)  # each drive its own road and noise
    # both commands move: the steering is not the start straight's zero
    assert all(np.ptp(rec[:, 0]) > 0 for rec in pool)


def test_driver_pool_is_fixed_by_seed_and_stream(tmp_path, settings):
    first = driver_recordings(settings, _ctx(tmp_path / "1", cached=False), "stan", 2,
                              SECONDS, "a")
    again = driver_recordings(settings, _ctx(tmp_path / "2", cached=False), "stan", 2,
                              SECONDS, "a")
    other_stream = driver_recordings(settings, _ctx(tmp_path / "3", cached=False), "stan",
                                     2, SECONDS, "b")
    other_seed = driver_recordings(settings, _ctx(tmp_path / "4", seed=1, cached=False),
                                   "stan", 2, SECONDS, "a")
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)
    for a in first:
        assert not any(np.array_equal(a, b) for b in other_stream + other_seed)
    # drive i does not depend on how many are drawn
    longer = driver_recordings(settings, _ctx(tmp_path / "5", cached=False), "stan", 3,
                               SECONDS, "a")
    for a, b in zip(first, longer):
        np.testing.assert_array_equal(a, b)


def test_reaction_delay_changes_the_drive(tmp_path, settings):
    ctx = _ctx(tmp_path, cached=False)
    base = driver_recordings(settings, ctx, "oliver", 2, SECONDS, "a")
    slow = driver_recordings(settings, ctx, "oliver", 2, SECONDS, "a", reaction_delay=0.3)
    for a, b in zip(base, slow):
        assert a.shape == b.shape
        assert not np.array_equal(a, b)
    with pytest.raises(ValueError, match="reaction_delay"):
        driver_recordings(settings, ctx, "oliver", 2, SECONDS, "a", reaction_delay=-0.1)


def test_warm_up_is_dropped(tmp_path, settings, monkeypatch):
    """A recording is the drive after WARM_UP_SECONDS: not the start from rest."""
    ctx = _ctx(tmp_path, cached=False)
    (late,) = driver_recordings(settings, ctx, "oliver", 1, 5.0, "a")
    monkeypatch.setattr(pools, "WARM_UP_SECONDS", 0.0)
    (start,) = driver_recordings(settings, ctx, "oliver", 1, WARM_UP_SECONDS + 5.0, "a")
    np.testing.assert_array_equal(start[-len(late):], late)
    # from rest Oliver accelerates at full throttle (after the pedal's lag); past the
    # warm-up, at cruising speed, his bang-bang pedal also brakes
    pedal_max = settings.car.build().pedal_max
    assert np.all(start[50:200, 1] == pedal_max)
    assert late[:, 1].min() < 0


def test_the_cache_returns_the_same_arrays(tmp_path, settings, monkeypatch):
    made = driver_recordings(settings, _ctx(tmp_path), "stan", 2, SECONDS, "a")
    assert len(list((tmp_path / "cache" / "recording_pool").iterdir())) == 1

    def no_driving(*args, **kwargs):
        raise AssertionError("drove although the pool is cached")

    monkeypatch.setattr(pools, "drive", no_driving)
    cached = driver_recordings(settings, _ctx(tmp_path), "stan", 2, SECONDS, "a")
    for a, b in zip(made, cached):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(AssertionError, match="drove"):  # another setting is another entry
        driver_recordings(settings, _ctx(tmp_path), "stan", 2, SECONDS, "a",
                          reaction_delay=0.1)


def test_driver_pool_refuses_bad_arguments(tmp_path, settings):
    ctx = _ctx(tmp_path, cached=False)
    with pytest.raises(ValueError, match="name"):
        driver_recordings(settings, ctx, "nobody", 2, SECONDS, "a")
    with pytest.raises(ValueError, match="n must"):
        driver_recordings(settings, ctx, "stan", 0, SECONDS, "a")
    with pytest.raises(ValueError, match="seconds"):
        driver_recordings(settings, ctx, "stan", 2, 0.001, "a")


def test_toy_pool(tmp_path):
    world = ToyWorld(run_steps=300)
    pool = toy_recordings(world, _ctx(tmp_path, cached=False), 4, "a")
    assert len(pool) == 4 and all(rec.shape == (300, 1) for rec in pool)
    assert _all_differ(pool)
    again = toy_recordings(world, _ctx(tmp_path, cached=False), 4, "a")
    other = toy_recordings(world, _ctx(tmp_path, cached=False), 4, "b")
    for a, b, c in zip(pool, again, other):
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)


def test_example_pool_is_the_demos_generator(tmp_path):
    pool = example_recordings(3, np.random.default_rng(5))
    assert len(pool) == 3
    assert all(rec.shape == pool[0].shape and rec.shape[1] == 2 for rec in pool)
    assert _all_differ(pool)
    for a, b in zip(pool, example_recordings(3, np.random.default_rng(5))):
        np.testing.assert_array_equal(a, b)
    # the same recordings as the demos/ files written from the same generator
    paths = write_style_set(tmp_path, "demo", EXPERT, 3, pools.DEMO_SECONDS,
                            np.random.default_rng(5))
    for rec, path in zip(pool, paths):
        saved = load_trajectory(path, time_column="time").data
        np.testing.assert_allclose(saved, rec, rtol=0, atol=1e-12)
