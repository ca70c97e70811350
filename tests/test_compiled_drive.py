"""The compiled drive loop against the dm_control loop it repeats: bitwise the same drives."""

import math
from dataclasses import fields

import numpy as np
import pytest

from hmmskill.cascade import ACTIVATIONS, CascadeNetwork, NetworkCommittee
from hmmskill.worlds.driving import (
    CarSpec,
    ModelDriver,
    Perturbation,
    Road,
    RoadSpec,
    TaskSpec,
    _compiled,
    _geometry,
    drive,
    drives,
    make_driver,
    model_features,
)

TASK = TaskSpec(start_speed=(0.0, 1.0), preview_spacing=10.0, curvature_points=15)
EVERY_PERTURBATION = Perturbation(
    steer_noise=0.01, pedal_noise=150.0, swerve_rate=3.0, stop_rate=2.0, brake_stop_rate=3.0,
    surge_rate=3.0, drop_rate=2.0)


def assert_same_drive(a, b):
    for f in fields(a):
        if f.name != "wall_time":
            np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name),
                                          err_msg=f.name, strict=True)


def both(road, make_controller, n_steps, seed, **kwargs):
    reference = drive(road, make_controller(), n_steps, seed, engine="dm_control", **kwargs)
    compiled = drive(road, make_controller(), n_steps, seed, engine="compiled", **kwargs)
    assert_same_drive(reference, compiled)
    return reference


@pytest.fixture(scope="module")
def road():
    return Road.random(RoadSpec(length=4000.0), seed=3)


@pytest.fixture(scope="module")
def network(road):
    """A small network with every activation, trained on a perturbed demonstration."""
    demo = drive(road, make_driver("oliver"), 4000, seed=1, task=TASK,
                 perturbation=EVERY_PERTURBATION)
    X, Y = model_features(demo, 2, 1)
    net = CascadeNetwork(n_hidden=12, activations=tuple(ACTIVATIONS), n_candidates=2,
                         candidate_epochs=20, ridge=3e-3, random_state=0).fit(X, Y)
    assert set(net.activations_) != {net.activations_[0]}  # more than one activation
    return net


@pytest.mark.parametrize("name", ["oliver", "stan"])
@pytest.mark.parametrize("perturbation", [None, EVERY_PERTURBATION], ids=["clean", "perturbed"])
def test_a_synthetic_driver_drives_the_same_in_both_loops(road, name, perturbation):
    log = both(road, lambda: make_driver(name), 3000, 5, task=TASK, perturbation=perturbation)
    if perturbation is not None:  # the perturbations took place
        assert not np.array_equal(log.labels, log.commands)
        assert np.any(log.v_eta[1:] < 0.3 * log.v_eta[:-1])  # a stop or a drop


def test_put_backs_and_a_road_that_ends_are_the_same_in_both_loops():
    narrow = Road.random(RoadSpec(length=1500.0, lane_width=2.3), seed=4)
    log = both(narrow, lambda: make_driver("oliver"), 20000, 2, task=TaskSpec(reset_speed=9.0))
    assert log.resets > 3 and log.resets == log.off_road_events
    assert len(log) < 20000 and log.s[-1] < narrow.length  # stopped at the road's end
    kept_off = both(narrow, lambda: make_driver("oliver"), 3000, 2,
                    task=TaskSpec(reset_off_road=False))
    assert kept_off.resets == 0 and kept_off.off_road.any()


@pytest.mark.parametrize("n_prev_states,n_prev_commands", [(2, 1), (0, 3)])
def test_a_network_drives_the_same_in_both_loops(road, network, n_prev_states,
                                                  n_prev_commands):
    if (n_prev_states, n_prev_commands) != (2, 1):  # a network for this history
        demo = drive(road, make_driver("stan"), 3000, seed=1, task=TASK)
        X, Y = model_features(demo, n_prev_states, n_prev_commands)
        network = CascadeNetwork(n_hidden=3, n_candidates=2, candidate_epochs=10,
                                 random_state=1).fit(X, Y)
    for perturbation in (None, EVERY_PERTURBATION):
        both(road, lambda: ModelDriver(network, n_prev_states, n_prev_commands), 2500, 7,
             task=TASK, perturbation=perturbation)


def test_a_network_is_put_back_and_forgets_its_history_the_same_in_both_loops(network):
    narrow = Road.random(RoadSpec(length=3000.0, lane_width=2.2), seed=9)
    log = both(narrow, lambda: ModelDriver(network, 2, 1), 3000, 3, task=TASK)
    assert log.resets >= 2


def test_the_default_engine_compiles_what_it_can_and_steps_the_rest(road, network,
                                                                    monkeypatch):
    calls = []
    compiled_run = _compiled.run
    monkeypatch.setattr(_compiled, "run", lambda *a: calls.append(1) or compiled_run(*a))
    drive(road, make_driver("stan"), 50, 0)
    drive(road, ModelDriver(network, 2, 1), 50, 0)
    assert len(calls) == 2
    drive(road, ModelDriver(NetworkCommittee([network, network]), 2, 1), 50, 0)
    drive(road, make_driver("stan"), 50, 0, labeller=make_driver("oliver"))
    drive(road, ModelDriver(network, 2, 1, keep_features=True), 50, 0)
    assert len(calls) == 2


def test_the_compiled_engine_says_what_it_cannot_drive(road, network):
    with pytest.raises(ValueError, match="NetworkCommittee"):
        drive(road, ModelDriver(NetworkCommittee([network]), 2, 1), 10, 0, engine="compiled")
    with pytest.raises(ValueError, match="labeller"):
        drive(road, make_driver("stan"), 10, 0, labeller=make_driver("oliver"),
              engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        drive(road, make_driver("stan"), 10, 0, engine="numba")


def test_another_car_drives_the_same_in_both_loops(road):
    car = CarSpec(mass=1200.0, cornering_front=60000.0, n_sub_steps=2, physics_timestep=0.01)
    both(road, lambda: make_driver("stan"), 1500, 4, car=car, task=TASK)


def test_pythons_hypot_is_repeated_exactly():
    rng = np.random.default_rng(0)
    scale = 10.0 ** rng.uniform(-300, 300, size=(20000, 1))
    pairs = np.vstack([rng.normal(size=(20000, 2)) * 50, rng.normal(size=(20000, 2)) * scale,
                       [[0.0, 0.0], [0.0, -3.0], [5e-324, 0.0], [1e-310, 3e-310]]])
    hypot = _geometry._py_hypot.py_func
    wanted = [math.hypot(x, y) for x, y in pairs.tolist()]
    got = [hypot(x, y) for x, y in pairs.tolist()]
    assert got == wanted
    # and compiled, on the road-scale distances where libm's hypot differs from Python's
    compiled = np.array([_geometry._py_hypot(x, y) for x, y in pairs[:20000].tolist()])
    assert compiled.tolist() == wanted[:20000]
    assert np.count_nonzero(np.hypot(pairs[:20000, 0], pairs[:20000, 1]) != compiled) > 0



def test_a_drive_cut_into_short_calls_is_the_same_drive(road, network, monkeypatch):
    """The compiled loop runs in chunks between progress updates; every piece of state
    (the driver's, the perturber's, a network's history) carries over."""
    monkeypatch.setattr(drives, "_CHUNK", 7)
    both(road, lambda: make_driver("oliver"), 1500, 5, task=TASK,
         perturbation=EVERY_PERTURBATION)
    narrow = Road.random(RoadSpec(length=3000.0, lane_width=2.2), seed=9)
    log = both(narrow, lambda: ModelDriver(network, 2, 1), 1500, 3, task=TASK)
    assert log.resets >= 1
