"""Tests of the driving simulator, the synthetic drivers and the learned-model adapter."""

import math

import numpy as np
import pytest

from hmmskill.cascade import CascadeNetwork
from hmmskill.worlds.driving import (
    CarSpec,
    DriverParams,
    ModelDriver,
    Perturbation,
    Perturber,
    Road,
    RoadSpec,
    TaskSpec,
    drive,
    driver_preset,
    jitter_previous_commands,
    make_driver,
    make_environment,
    model_features,
)

SMOKE_STEPS = 3000  # 60 s of driving at 50 Hz


@pytest.fixture(scope="module")
def road():
    return Road.random(RoadSpec(length=3000.0), seed=7)


@pytest.fixture(scope="module")
def smoke_logs(road):
    return {name: drive(road, make_driver(name), SMOKE_STEPS, seed=11,
                        task=TaskSpec(reset_off_road=False))
            for name in ("oliver", "stan")}


class Constant:
    """A controller that always asks for the same commands."""

    def __init__(self, delta, pedal):
        self.command = (delta, pedal)

    def reset(self, rng):
        pass

    def __call__(self, observation):
        return self.command


# --- road ------------------------------------------------------------------------------

def test_random_road_is_seeded():
    a, b = Road.random(RoadSpec(length=2000.0), 3), Road.random(RoadSpec(length=2000.0), 3)
    c = Road.random(RoadSpec(length=2000.0), 4)
    np.testing.assert_array_equal(a.polyline(5.0), b.polyline(5.0))
    assert a.n_segments != c.n_segments or not np.allclose(a.curvatures, c.curvatures)


def test_random_road_is_continuous_and_varied(road):
    s = road.segment_s[1:-1]
    x0, y0, h0 = road.point(s - 1e-7)
    x1, y1, h1 = road.point(s + 1e-7)
    assert np.max(np.hypot(x1 - x0, y1 - y0)) < 1e-5
    assert np.max(np.abs(h1 - h0)) < 1e-5
    steps = np.diff(road.polyline(1.0), axis=0)
    assert np.allclose(np.hypot(*steps.T)[:-1], 1.0, atol=1e-3)
    k = road.curvatures
    assert (k > 0).any() and (k < 0).any() and (k == 0).any()
    assert np.all(np.abs(road.segment_heading) <= RoadSpec().max_heading + 1e-9)


def test_straight_road_projection_and_preview():
    road = Road.from_segments([("straight", 200.0)], lane_width=6.0)
    s, offset = road.project(10.0, 1.0)
    assert s == pytest.approx(10.0) and offset == pytest.approx(1.0)
    assert road.heading_error(0.1, s) == pytest.approx(0.1)
    preview = road.preview(10.0, 1.0, 0.0, s, n_points=15, spacing=5.0)
    np.testing.assert_allclose(preview[:, 0], 5.0 * np.arange(1, 16))
    np.testing.assert_allclose(preview[:, 1], -1.0)
    # Turned by 90 degrees to the left, the road ahead lies to the car's right.
    turned = road.preview(10.0, 0.0, math.pi / 2, s, n_points=3, spacing=5.0)
    np.testing.assert_allclose(turned, [[0.0, -5.0], [0.0, -10.0], [0.0, -15.0]], atol=1e-12)


@pytest.mark.parametrize("radius", [50.0, -50.0])
def test_arc_projection_and_preview(radius):
    road = Road.from_segments([("arc", radius, math.pi / 2)], lane_width=6.0)
    r, sign = abs(radius), math.copysign(1.0, radius)
    assert road.length == pytest.approx(r * math.pi / 2)
    x, y, h = road.point(r * math.pi / 4)
    assert (x, y, h) == pytest.approx((r * math.sin(math.pi / 4),
                                       sign * r * (1 - math.cos(math.pi / 4)), sign * math.pi / 4))
    # A point 2 m towards the centre (0, sign * r) lies 2 m to the inside of the turn.
    cx, cy = 0.0, sign * r
    px, py = x + 2.0 * (cx - x) / r, y + 2.0 * (cy - y) / r
    s, offset = road.project(px, py)
    assert s == pytest.approx(r * math.pi / 4)
    assert offset == pytest.approx(2.0 * sign)
    preview = road.preview(0.0, 0.0, 0.0, 0.0, n_points=15, spacing=5.0)
    phi = 5.0 * np.arange(1, 16) / r
    np.testing.assert_allclose(preview[:, 0], r * np.sin(phi), atol=1e-9)
    np.testing.assert_allclose(preview[:, 1], sign * r * (1 - np.cos(phi)), atol=1e-9)
    np.testing.assert_allclose(road.curvature_ahead(0.0, 3, 10.0), [[0, sign / r], [10, sign / r],
                                                                     [20, sign / r]])


def test_road_continues_straight_past_its_end():
    road = Road.from_segments([("straight", 10.0), ("arc", 20.0, math.pi / 2)], lane_width=6.0)
    x_end, y_end, h_end = road.point(road.length)
    x, y, h = road.point(road.length + 5.0)
    assert (x, y, h) == pytest.approx((x_end, y_end + 5.0, h_end))
    s, offset = road.project(x_end + 1.0, y_end + 5.0, s_hint=road.length)
    assert s == pytest.approx(road.length + 5.0) and offset == pytest.approx(-1.0)
    starts_curved = Road.from_segments([("arc", -30.0, 1.0)], lane_width=6.0)
    s, offset = starts_curved.project(-4.0, 0.5)
    assert s == pytest.approx(-4.0) and offset == pytest.approx(0.5)


# --- car physics and the environment -------------------------------------------------------

def test_environment_specs_and_observation():
    road = Road.from_segments([("straight", 500.0)], lane_width=6.0)
    env = make_environment(road, seed=0)
    spec = env.action_spec()
    np.testing.assert_array_equal(spec.minimum, [-0.2, -8000.0])
    np.testing.assert_array_equal(spec.maximum, [0.2, 4000.0])
    obs = env.reset().observation
    assert obs["preview"].shape == (15, 2) and obs["body_velocity"].shape == (3,)
    assert set(env.observation_spec()) == set(obs)
    assert 12.0 <= obs["body_velocity"][0] <= 16.0
    env.physics.free()


def test_control_limits_are_enforced():
    road = Road.from_segments([("straight", 500.0)], lane_width=6.0)
    high = drive(road, Constant(1.0, 20000.0), 20, seed=0)
    low = drive(road, Constant(-1.0, -20000.0), 20, seed=0)
    np.testing.assert_array_equal(high.delta, 0.2)
    np.testing.assert_array_equal(high.pedal, 4000.0)
    np.testing.assert_array_equal(low.delta, -0.2)
    np.testing.assert_array_equal(low.pedal, -8000.0)


def test_pedal_accelerates_and_braking_stops_without_reversing():
    road = Road.from_segments([("straight", 2000.0)], lane_width=6.0)
    faster = drive(road, Constant(0.0, 4000.0), 250, seed=0)
    assert faster.v_eta[-1] > faster.v_eta[0] + 10.0
    stopped = drive(road, Constant(0.0, -8000.0), 400, seed=0)
    assert stopped.v_eta[-1] == pytest.approx(0.0, abs=0.05)
    assert stopped.v_eta.min() > -1e-3
    assert np.all(np.diff(stopped.s[-100:]) > -1e-6)  # standing, not rolling back


def test_steady_cornering_matches_the_bicycle_model():
    road = Road.from_segments([("straight", 5000.0)], lane_width=6.0)
    task = TaskSpec(start_speed=(15.0, 15.0), start_offset=0.0, reset_off_road=False)
    log = drive(road, Constant(0.03, 300.0), 600, seed=0, task=task)
    v, omega = log.v_eta[-1], log.omega[-1]
    car = CarSpec()
    # Linear bicycle model: delta = L / R + K_us * a_lat, understeer gradient K_us.
    k_us = car.mass / car.wheelbase * (car.cg_to_rear / car.cornering_front
                                       - car.cg_to_front / car.cornering_rear)
    expected = car.wheelbase * omega / v + k_us * v * omega
    assert expected == pytest.approx(0.03, rel=0.05)


def test_drive_is_deterministic_per_seed(road):
    a = drive(road, make_driver("stan"), 1000, seed=5)
    b = drive(road, make_driver("stan"), 1000, seed=5)
    c = drive(road, make_driver("stan"), 1000, seed=6)
    for name in ("delta", "pedal", "x", "y", "yaw", "omega", "v_xi", "v_eta", "preview"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.allclose(a.delta, c.delta)
    assert not np.allclose(a.pedal, c.pedal)


def test_leaving_the_road_counts_once_and_reset_puts_the_car_back():
    road = Road.from_segments([("straight", 3000.0)], lane_width=6.0)

    class SwerveOnce(Constant):
        def __call__(self, observation):
            return (0.05, 0.0) if observation["s"] < 30.0 else (0.0, 0.0)

    task = TaskSpec(start_speed=(15.0, 15.0), start_offset=0.0, reset_off_road=False)
    gone = drive(road, SwerveOnce(0, 0), 400, seed=0, task=task)
    assert gone.off_road_events == 1 and gone.resets == 0
    assert gone.off_road.sum() > 50  # it stayed off the road, still one event
    swerving = drive(road, Constant(0.05, 0.0), 1000, seed=0,
                     task=TaskSpec(reset_off_road=True, reset_speed=8.0))
    assert swerving.off_road_events >= 2
    assert swerving.resets == swerving.off_road_events
    # The row of the step that left the road already holds the car put back.
    back = np.flatnonzero(swerving.off_road)[0]
    assert abs(swerving.lateral_offset[back]) < 1e-9
    assert abs(swerving.heading_error[back]) < 1e-9
    assert swerving.v_eta[back] <= 8.0 + 1e-9


# --- drivers ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["oliver", "stan"])
def test_driver_stays_on_the_road_at_realistic_speed(smoke_logs, name):
    log = smoke_logs[name]
    assert len(log) == SMOKE_STEPS
    assert log.off_road_events == 0
    assert not log.off_road.any()
    assert 10.0 <= log.v_eta[500:].mean() <= 30.0
    assert log.v_eta.max() < 32.0


def test_oliver_is_sharper_than_stan(smoke_logs):
    oliver, stan = smoke_logs["oliver"], smoke_logs["stan"]

    def switches(pedal):
        return int(np.sum(np.diff(np.sign(pedal)) != 0))

    def steer_rate_p99(delta):
        return np.percentile(np.abs(np.diff(delta)) / 0.02, 99)

    def steer_rate_kurtosis(delta):
        # Intermittent control: the wheel mostly still, with bursts of fast motion.
        rate = np.diff(delta)
        return np.mean((rate - rate.mean()) ** 4) / np.var(rate) ** 2

    assert switches(oliver.pedal) > 3 * switches(stan.pedal)
    assert steer_rate_p99(oliver.delta) > 2 * steer_rate_p99(stan.delta)
    assert steer_rate_kurtosis(oliver.delta) > 2 * steer_rate_kurtosis(stan.delta)
    assert np.abs(oliver.pedal).mean() > np.abs(stan.pedal).mean()


def test_driver_commands_depend_on_history():
    road = Road.from_segments([("straight", 500.0)], lane_width=6.0)
    env = make_environment(road, seed=0)
    obs = env.reset().observation
    env.physics.free()
    driver = make_driver("stan")
    driver.reset(np.random.default_rng(0))
    first = driver(obs)
    later = [driver(obs) for _ in range(30)][-1]
    assert first[1] != pytest.approx(later[1], abs=1.0)  # the pedal lag still moving


def test_bad_configs_fail_with_the_field_named():
    with pytest.raises(ValueError, match="lane_width"):
        RoadSpec(lane_width=-1.0)
    with pytest.raises(ValueError, match="arc_radius"):
        RoadSpec(arc_radius=(100.0, 50.0))
    with pytest.raises(ValueError, match="bob"):
        driver_preset("bob")
    with pytest.raises(ValueError, match="reaction_delay"):
        DriverParams(reaction_delay=-0.1)
    with pytest.raises(ValueError, match="steering_mode"):
        DriverParams(steering_mode="wild")
    with pytest.raises(ValueError, match="not_a_field"):
        driver_preset("stan", not_a_field=1.0)
    with pytest.raises(ValueError, match="mass"):
        CarSpec(mass=0.0)
    with pytest.raises(ValueError, match="preview_points"):
        TaskSpec(preview_points=0)
    with pytest.raises(ValueError, match="lane_width"):
        make_environment(Road.from_segments([("straight", 10.0)], lane_width=1.0))


# --- learned-model adapter ---------------------------------------------------------------

class PreviewModel:
    """A stand-in learned model: pure pursuit on a preview point, speed hold."""

    def __init__(self, n_prev_states):
        self.offset = 3 * (n_prev_states + 1) + 2  # where the preview starts in X

    def predict(self, X):
        x = X[:, self.offset + 10]  # the sixth preview point, 30 m ahead
        y = X[:, self.offset + 11]
        delta = 5.6 * y / (x * x + y * y)
        pedal = 600.0 * (18.0 - X[:, 1])  # X[:, 1] is the current v_eta
        return np.stack([delta, pedal], axis=1)


@pytest.mark.parametrize("n_prev", [2, 10])
def test_model_driver_features_equal_model_features(road, n_prev):
    controller = ModelDriver(PreviewModel(n_prev), n_prev_states=n_prev, keep_features=True)
    log = drive(road, controller, 600, seed=1)
    X, Y = model_features(log, n_prev)
    assert X.shape == (len(log) - n_prev, 3 * (n_prev + 1) + 2 + 30)
    np.testing.assert_array_equal(X, np.array(controller.features[n_prev:]))
    np.testing.assert_array_equal(Y, log.commands[n_prev:])
    np.testing.assert_array_equal(X[:, :3], log.states[n_prev:])
    np.testing.assert_array_equal(X[:, 3 * (n_prev + 1):3 * (n_prev + 1) + 2],
                                  log.commands[n_prev - 1:-1])
    assert log.off_road_events == 0


def test_model_features_rejects_bad_history(road):
    log = drive(road, make_driver("stan"), 5, seed=0)
    with pytest.raises(ValueError, match="n_prev_states"):
        model_features(log, -1)
    with pytest.raises(ValueError, match="too short"):
        model_features(log, 10)


@pytest.mark.parametrize("n_prev,n_cmd", [(2, 1), (0, 3)])
def test_jitter_disturbs_only_the_previous_commands_by_their_spread(road, n_prev, n_cmd):
    log = drive(road, make_driver("oliver"), 1500, seed=3)
    X, _ = model_features(log, n_prev, n_cmd)
    before = X.copy()
    out = jitter_previous_commands(X, n_prev, 0.2, np.random.default_rng(0), n_cmd)
    np.testing.assert_array_equal(X, before)  # a copy: the rows themselves are kept
    first = 3 * (n_prev + 1)
    cols = np.arange(first, first + 2 * n_cmd)
    others = np.setdiff1d(np.arange(X.shape[1]), cols)
    np.testing.assert_array_equal(out[:, others], X[:, others])
    noise = out[:, cols] - X[:, cols]
    assert np.all(noise != 0)
    np.testing.assert_allclose(noise.std(axis=0) / X[:, cols].std(axis=0), 0.2, rtol=0.1)
    np.testing.assert_allclose(noise.mean(axis=0) / X[:, cols].std(axis=0), 0, atol=0.03)
    np.testing.assert_array_equal(
        jitter_previous_commands(X, n_prev, 0.0, np.random.default_rng(0), n_cmd), X)
    pedal_only = jitter_previous_commands(X, n_prev, (0.0, 0.2), np.random.default_rng(0),
                                          n_cmd)
    np.testing.assert_array_equal(pedal_only[:, cols[0::2]], X[:, cols[0::2]])  # delta
    assert np.all(pedal_only[:, cols[1::2]] != X[:, cols[1::2]])  # P


def test_jitter_names_its_bad_inputs(road):
    X, _ = model_features(drive(road, make_driver("stan"), 50, seed=0), 2)
    with pytest.raises(ValueError, match="scale"):
        jitter_previous_commands(X, 2, -0.1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="scale"):
        jitter_previous_commands(X, 2, (0.1, -0.1), np.random.default_rng(0))
    with pytest.raises(ValueError, match="previous commands at columns 9..10"):
        jitter_previous_commands(X[:, :10], 2, 0.1, np.random.default_rng(0))


def test_cascade_model_with_ridge_drives_a_new_road_like_its_driver():
    # The closed loop of paper 000 in small: Stan's cascade model, trained on 2 min,
    # drives 1 min of an unseen road. With the ridge recommended for closed-loop use
    # it keeps to the road near Stan's speed; with the default ridge (1e-6) the same
    # model brakes to a standstill (measured), its pedal drifting with no restoring force.
    spec = RoadSpec(length=4000.0)
    source = drive(Road.random(spec, 1), make_driver("stan"), 6000, seed=101)
    X, Y = model_features(source, 2)
    net = CascadeNetwork(n_hidden=4, n_candidates=2, candidate_epochs=30, ridge=3e-3,
                         random_state=1).fit(X, Y)
    model = drive(Road.random(spec, 51), ModelDriver(net, 2), 3000, seed=201)
    assert len(model) == 3000
    assert model.off_road_events <= 1
    speed, source_speed = model.v_eta[500:].mean(), source.v_eta[500:].mean()
    assert 0.8 * source_speed < speed < 1.2 * source_speed


# --- rendering -------------------------------------------------------------------------------

def test_driver_view_shows_the_road(road):
    from hmmskill.worlds.driving.render import ASPHALT, render_driver_view

    env = make_environment(road, seed=0)
    env.reset()
    try:
        image = render_driver_view(env.physics, road, height=60, width=80)
    finally:
        env.physics.free()
    assert image.shape == (60, 80, 3) and image.dtype == np.uint8
    grey = np.asarray(ASPHALT[:3]) * 255
    lower = image[30:].reshape(-1, 3).astype(float)
    # Lit asphalt keeps its grey hue; the fraction of such pixels in the lower half.
    near_grey = (np.ptp(lower, axis=1) < 20) & (np.abs(lower.mean(axis=1) - grey.mean()) < 40)
    assert near_grey.mean() > 0.2
    assert image[:20].mean(axis=(0, 1))[2] > image[:20].mean(axis=(0, 1))[0]  # blue sky above


def test_model_driver_forgets_the_states_before_a_put_back():
    class Echo:
        def predict(self, X):
            return np.zeros((len(X), 2))

    driver = ModelDriver(Echo(), n_prev_states=2, keep_features=True)
    driver.reset(np.random.default_rng(0))
    obs = [{"body_velocity": np.array([v, 0.0, 0.0]), "command": np.array([0.0, 100.0 * v]),
            "preview": np.zeros((15, 2))} for v in (20.0, 19.0, 10.0)]
    driver(obs[0])
    driver(obs[1])
    driver.on_put_back()
    driver(obs[2])
    fresh = ModelDriver(Echo(), n_prev_states=2, keep_features=True)
    fresh.reset(np.random.default_rng(0))
    fresh(obs[2])
    np.testing.assert_array_equal(driver.features[-1], fresh.features[-1])


# --- perturbed demonstrations (DART) and labelled drives (DAgger) ---------------------------

def test_a_clean_drive_is_labelled_with_its_own_commands(smoke_logs):
    log = smoke_logs["stan"]
    np.testing.assert_array_equal(log.labels, log.commands)


def test_perturbed_drive_executes_disturbed_commands_and_keeps_the_drivers_labels(road):
    spec = Perturbation(steer_noise=0.02, pedal_noise=800.0, swerve_rate=6.0, stop_rate=2.0)
    clean = drive(road, make_driver("stan"), SMOKE_STEPS, seed=3)
    perturbed = drive(road, make_driver("stan"), SMOKE_STEPS, seed=3, perturbation=spec)
    gap = perturbed.commands - perturbed.labels
    assert np.std(gap[:, 0]) > 0.005 and np.std(gap[:, 1]) > 200.0
    # The labels are the driver's choices within the car's limits.
    assert np.abs(perturbed.label_delta).max() <= 0.2
    assert perturbed.label_pedal.min() >= -8000.0 and perturbed.label_pedal.max() <= 4000.0
    # Training pairs take the executed command as input and the label as target.
    X, Y = model_features(perturbed, 2)
    np.testing.assert_array_equal(Y, perturbed.labels[2:])
    np.testing.assert_array_equal(X[:, 9:11], perturbed.commands[1:-1])
    # The same seed without a perturbation is the clean drive: the disturbance has its
    # own random stream.
    again = drive(road, make_driver("stan"), SMOKE_STEPS, seed=3, perturbation=Perturbation())
    np.testing.assert_array_equal(again.commands, clean.commands)


def test_a_stop_halts_the_car_at_once_holds_the_brake_and_releases():
    spec = Perturbation(stop_rate=60.0 * 50, stop_brake=6000.0, stop_hold=1.0)
    perturber = Perturber(spec, dt=0.02)
    perturber.reset(np.random.default_rng(0))
    # The first step starts a stop: the car's speed goes to zero and the pedal is
    # overridden by one brake level, whatever the driver asks.
    first = perturber((0.01, 3000.0))
    assert perturber.speed_factor() == 0.0
    assert first[0] == 0.01 and -6000.0 <= first[1] < 0.0
    # Held for stop_hold = 50 steps in all, at the same level, without a second stop.
    held = [perturber((0.0, 3000.0)) for _ in range(49)]
    assert all(pedal == first[1] for _, pedal in held)
    assert perturber.speed_factor() == 1.0  # the speed is taken once, at the start
    # Then the driver's pedal passes again (no new stop with a zero rate).
    released = Perturber(Perturbation(stop_hold=1.0), dt=0.02)
    released.reset(np.random.default_rng(0))
    assert released((0.0, 3000.0)) == (0.0, 3000.0) and released.speed_factor() == 1.0


def test_braking_stops_come_only_while_the_driver_brakes():
    # A certain stop per step of braking, none otherwise (no other disturbance).
    perturber = Perturber(Perturbation(brake_stop_rate=60.0 * 50, stop_hold=0.02), dt=0.02)
    perturber.reset(np.random.default_rng(1))
    for _ in range(20):
        assert perturber((0.0, 1500.0)) == (0.0, 1500.0)  # throttle: never stopped
        assert perturber.speed_factor() == 1.0
    executed = perturber((0.0, -800.0))  # the driver brakes: the car is stopped
    assert perturber.speed_factor() == 0.0 and -6000.0 <= executed[1] < 0.0
    assert Perturbation(brake_stop_rate=1.0).active and not Perturbation().active


def test_a_throttle_surge_holds_the_pedal_then_lets_the_driver_back():
    # A certain surge at the first step (then none: it only starts when none runs,
    # and the rate is zero once the test swaps the spec for a quiet one).
    perturber = Perturber(Perturbation(surge_rate=60.0 * 50, surge_time=0.5,
                                       surge_pedal=3500.0), dt=0.02)
    perturber.reset(np.random.default_rng(0))
    executed = [perturber((0.01, -5000.0)) for _ in range(25)]
    # 0.5 s = 25 steps of the surge's throttle, whatever the driver asks; the steering
    # and the car's speed are the driver's and the road's.
    assert all(e == (0.01, 3500.0) for e in executed)
    assert perturber.speed_factor() == 1.0
    perturber.spec = Perturbation()
    assert perturber((0.0, -5000.0)) == (0.0, -5000.0)
    # A stop overrides a surge: its brake wins.
    both = Perturber(Perturbation(surge_rate=60.0 * 50, stop_rate=60.0 * 50), dt=0.02)
    both.reset(np.random.default_rng(0))
    assert both((0.0, 0.0))[1] < 0
    assert Perturbation(surge_rate=1.0).active


def test_surges_in_demonstrations_show_the_driver_braking_against_the_throttle(road):
    spec = Perturbation(surge_rate=6.0, surge_time=2.0)
    log = drive(road, make_driver("oliver"), SMOKE_STEPS, seed=4, perturbation=spec)
    surging = log.pedal == 4000.0
    wanted_brake = surging & (log.label_pedal < 0)
    # Oliver's bang-bang pedal is at full throttle when he chooses it too (4000 N and
    # his noise): the surges are the rows where he wants the brake and gets throttle.
    assert wanted_brake.sum() > 25
    clean = drive(road, make_driver("oliver"), SMOKE_STEPS, seed=4)
    assert not np.any((clean.pedal == 4000.0) & (clean.label_pedal < 0))
    assert log.v_eta.max() > clean.v_eta.max()


def test_stops_in_demonstrations_show_the_driver_pulling_away(road):
    spec = Perturbation(stop_rate=3.0, stop_hold=2.0)
    log = drive(road, make_driver("oliver"), SMOKE_STEPS, seed=4, perturbation=spec)
    standing = log.v_eta < 0.1
    assert standing.sum() > 50
    # While standing under the forced brake, the driver asks for throttle.
    assert np.median(log.label_pedal[standing]) > 0
    # After every stop the car pulls away: above 5 m/s within 5 s of standing.
    ends = np.flatnonzero(standing[:-1] & ~standing[1:])
    assert len(ends) >= 2
    for end in ends[ends < len(log) - 250]:
        assert log.v_eta[end:end + 250].max() > 5.0


def test_dagger_labeller_labels_the_states_another_controller_visits():
    # A left curve that a car with the wheel held straight cannot follow.
    curve = Road.from_segments([("arc", 80.0, 1.5), ("straight", 500.0)], lane_width=6.0)
    log = drive(curve, Constant(0.0, 500.0), 300, seed=2, labeller=make_driver("stan"))
    np.testing.assert_array_equal(log.commands, np.tile([0.0, 500.0], (300, 1)))
    assert log.label_delta[50:].mean() > 0.02  # the driver would steer left, into the curve
    assert not np.allclose(log.label_pedal, 500.0)


def test_bad_perturbation_settings_name_the_field():
    with pytest.raises(ValueError, match="Perturbation.stop_rate must be >= 0"):
        Perturbation(stop_rate=-1.0)
    with pytest.raises(ValueError, match="Perturbation.noise_time must be > 0"):
        Perturbation(noise_time=0.0)
    with pytest.raises(ValueError, match="Perturbation.surge_time must be > 0"):
        Perturbation(surge_time=0.0)
    with pytest.raises(ValueError, match="Perturbation.surge_rate must be >= 0"):
        Perturbation(surge_rate=-2.0)


def test_a_speed_drop_takes_most_of_the_speed_at_once_and_the_driver_recovers(road):
    spec = Perturbation(drop_rate=2.0, drop_to=0.2)
    log = drive(road, make_driver("stan"), SMOKE_STEPS, seed=8, perturbation=spec)
    # A drop is a jump down in one step, far beyond what braking can do (8000 N at
    # 1500 kg is 0.11 m/s per step).
    jumps = np.flatnonzero(np.diff(log.v_eta) < -2.0)
    assert len(jumps) >= 1
    for k in jumps:
        assert log.v_eta[k + 1] <= 0.2 * log.v_eta[k] + 0.2
        if k < len(log) - 500:
            assert log.v_eta[k + 1:k + 500].max() > 10.0  # back to speed within 10 s
    np.testing.assert_array_equal(log.labels, log.commands)  # commands are the driver's
