"""Tests of the SM^2 ORU-exchange world, its IK, the operator model and the recorder."""

import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # no display here; nothing below renders

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hmmskill.worlds.sm2 import arm, ik, operator, record  # noqa: E402

FS = arm.WorldParams().sample_rate
ONLY = {q: dataclasses.replace(operator.OperatorParams(), quality_mix=mix)
        for q, mix in zip(operator.QUALITIES, np.eye(3).tolist())}


def run_commands(env, commands):
    """Steps env through (vz, grip, drive) samples; returns per-sample tcp position,
    velocity, unit height, the state logged before each command is applied."""
    physics = env.physics
    log = []
    for command in commands:
        log.append((*physics.end_effector_position(), *physics.end_effector_velocity(),
                    physics.unit_height()))
        for _ in range(env.task.params.controls_per_sample):
            env.step(command)
    log.append((*physics.end_effector_position(), *physics.end_effector_velocity(),
                physics.unit_height()))
    return np.array(log)


def move(distance, duration, grip=0.0, drive=0.0):
    vz = operator.minimum_jerk_velocity(distance, duration, FS)
    return [(v, grip, drive) for v in vz]


def hold(seconds, grip=0.0, drive=0.0):
    return [(0.0, grip, drive)] * int(round(seconds * FS))


def reversals(op, threshold=0.01):
    """Samples of the move phases where Z velocity opposes the phase's direction."""
    direction = np.select([op.phase == operator.PHASES.index("down"),
                           op.phase == operator.PHASES.index("up")], [-1.0, 1.0], 0.0)
    return np.flatnonzero(op.vz * direction < -threshold)


def pauses(op):
    """Number of stretches in which the operator gives no Z command."""
    still = (op.command_vz == 0).astype(int)
    return int(np.sum(np.diff(still) == 1))


@pytest.fixture(scope="module")
def by_quality():
    """Two operations of each quality (same seeds, quality forced through the mix)."""
    return {q: [record.record_operation(i, params, seed=11) for i in range(2)]
            for q, params in ONLY.items()}


def test_params_fail_naming_the_field():
    with pytest.raises(ValueError, match=r"OperatorParams\.peak_speed.*-0\.1"):
        operator.OperatorParams(peak_speed=-0.1)
    with pytest.raises(ValueError, match=r"OperatorParams\.quality_mix"):
        operator.OperatorParams(quality_mix=(0.5, 0.5, 0.5))
    with pytest.raises(ValueError, match=r"OperatorParams\.hesitation_time"):
        operator.OperatorParams(hesitation_time=(1.0, 0.5))
    with pytest.raises(ValueError, match=r"WorldParams\.sample_rate"):
        arm.WorldParams(sample_rate=33.0)
    with pytest.raises(ValueError, match=r"IKParams\.damping"):
        ik.IKParams(damping=0.0)


def test_minimum_jerk_profile_is_bell_shaped_and_exact():
    v = operator.minimum_jerk_velocity(0.2, 2.0, FS)
    assert v.sum() / FS == pytest.approx(0.2)
    assert np.argmax(v) in (len(v) // 2 - 1, len(v) // 2)
    np.testing.assert_allclose(v, v[::-1])
    assert v[0] < 0.01 * v.max()


def test_environment_is_deterministic_with_named_observations():
    def rollout(seed):
        env = arm.make_environment(seed=seed)
        env.reset()
        return [env.step([-0.05, 0.0, 0.0]).observation for _ in range(40)], env

    a, env = rollout(3)
    b, _ = rollout(3)
    assert list(a[0]) == ["joint_angles", "end_effector_position", "end_effector_velocity",
                          "jaw_closure", "screw_angle", "unit_height", "released"]
    assert env.observation_spec()["joint_angles"].shape == (7,)
    for x, y in zip(a, b):
        for key in x:
            np.testing.assert_array_equal(x[key], y[key])


def test_ik_tracks_commanded_z_velocity_and_holds_xy():
    env = arm.make_environment(seed=0)
    env.reset()
    commands = move(-0.2, 2.0) + hold(0.5) + move(0.02, 0.3) + hold(0.5)
    log = run_commands(env, commands)
    vz_cmd = np.array([c[0] for c in commands])
    # The state logged after a sample shows the command held during it.
    error = log[1:, 5] - vz_cmd
    assert np.sqrt(np.mean(error**2)) < 0.006  # m/s, against peaks of 0.19 m/s (measured 0.0042)
    assert np.abs(error).max() < 0.02
    assert log[-1, 2] - log[0, 2] == pytest.approx(-0.18, abs=1e-3)
    assert np.abs(log[:, 0] - arm.HOLD_XY[0]).max() < 1e-3
    assert np.abs(log[:, 1] - arm.HOLD_XY[1]).max() < 1e-3
    tilt = ik.orientation_error(env.physics.end_effector_rotation(), arm.TOOL_ROTATION)
    assert np.linalg.norm(tilt) < 1e-3  # rad


def test_rest_posture_changes_joint_paths_not_the_cartesian_path():
    q0 = arm.start_posture(arm.WorldParams())
    commands = move(-0.25, 2.5) + hold(1.0) + move(0.2, 2.0) + hold(0.5)
    paths = []
    for rest in (q0 + np.array([0.5, 0, -0.5, 0, 0.5, 0, -0.5]),
                 q0 + np.array([-0.5, 0, 0.5, 0, -0.5, 0, 0.5])):
        env = arm.make_environment(rest_posture=rest)
        env.reset()
        joints = []
        z = []
        for command in commands:
            for _ in range(env.task.params.controls_per_sample):
                env.step(command)
            joints.append(env.physics.joint_angles())
            z.append(env.physics.end_effector_position()[2])
        paths.append((np.array(joints), np.array(z)))
    (ja, za), (jb, zb) = paths
    assert np.abs(ja - jb).max() > 0.3  # rad
    assert np.abs(za - zb).max() < 0.002  # m


def test_screw_must_turn_before_the_unit_lifts():
    env = arm.make_environment(seed=0)
    env.reset()
    physics = env.physics
    run_commands(env, move(arm.GRASP_HEIGHT - arm.start_position(env.task.params)[2], 2.5)
                 + hold(1.0, grip=1.0))
    assert physics.jaw_closure() > 0.95
    # Pulling up while locked: the hooks meet the cap, the unit stays on its seat.
    log = run_commands(env, move(0.1, 1.0, grip=1.0) + hold(0.5, grip=1.0))
    assert np.abs(log[:, 6]).max() < 0.001
    assert physics.end_effector_position()[2] < arm.GRASP_HEIGHT + 0.02
    assert not physics.hold_down_released()
    # Unscrew: the driver's blade turns the screw until the hold-down lets go.
    while not physics.hold_down_released():
        run_commands(env, hold(0.1, grip=1.0, drive=1.0))
        assert physics.time() < 20.0
    assert physics.screw_angle() >= physics.release_angle()
    z_before = physics.end_effector_position()[2]
    log = run_commands(env, move(0.2, 2.0, grip=1.0) + hold(0.5, grip=1.0))
    rise = physics.end_effector_position()[2] - z_before
    # Plus the Z reference's lead, which the blocked pull left standing.
    assert rise == pytest.approx(0.2 + env.task.ik_params.max_reference_lead, abs=0.003)
    # The unit rides on the hooks, which bear on the cap after 15 mm of free travel.
    lift = log[:, 2] - arm.GRASP_HEIGHT - log[:, 6]
    np.testing.assert_allclose(lift, 0.015, atol=0.001)
    assert physics.unit_height() > 0.2


def test_recording_is_seeded_and_each_operation_independent():
    ops = record.record_operations(2, seed=5)
    again = record.record_operation(1, seed=5)
    for field in ("joints", "z", "vz", "command_vz", "phase", "body_positions"):
        np.testing.assert_array_equal(getattr(ops[1], field), getattr(again, field))
    assert ops[1].quality == again.quality
    other = record.record_operation(1, seed=6)
    assert other.z.shape != again.z.shape or not np.array_equal(other.z, again.z)
    op = ops[0]
    n = len(op.t)
    assert op.joints.shape == (n, 7) and op.z.shape == op.vz.shape == op.phase.shape == (n,)
    assert op.body_positions.shape == (n, len(op.body_names), 3)
    assert op.body_quaternions.shape == (n, len(op.body_names), 4)
    np.testing.assert_allclose(np.linalg.norm(op.body_quaternions, axis=-1), 1.0, atol=1e-9)
    assert np.all(np.diff(op.phase) >= 0) and set(op.phase) == {0, 1, 2, 3}
    assert op.unit_height[-1] > 0.2 and op.screw_angle[-1] > 2 * np.pi * 3


def test_replay_reproduces_the_recorded_z_path(by_quality):
    op = by_quality["smooth"][0]
    same = record.replay_operation(op)
    np.testing.assert_allclose(same.z, op.z, atol=1e-9)
    other_rest = op.rest_posture + np.array([-0.4, 0, 0.4, 0, -0.4, 0, 0.4])
    replayed = record.replay_operation(op, rest_posture=other_rest)
    assert len(replayed.t) == len(op.t)
    assert np.abs(replayed.z - op.z).max() < 0.001  # m
    assert np.abs(replayed.joints - op.joints).max() > 0.2
    assert replayed.unit_height[-1] == pytest.approx(op.unit_height[-1], abs=0.003)


def test_each_quality_has_its_signature(by_quality):
    smooth, sluggish, mistaken = (by_quality[q] for q in operator.QUALITIES)
    assert all(op.quality == q for q in operator.QUALITIES for op in by_quality[q])
    for slow, fast in zip(sluggish, smooth):
        assert slow.duration > 1.3 * fast.duration
        assert pauses(slow) > pauses(fast)
        assert np.abs(slow.vz).max() < np.abs(fast.vz).max()
    for op in smooth + sluggish:
        assert op.mistake_onsets.size == 0
        assert reversals(op).size == 0
    for op in mistaken:
        assert op.mistake_onsets.size >= 1
        found = reversals(op)
        for onset in op.mistake_onsets:
            # A wrong-way command reverses at once; an overshoot when it is corrected.
            assert np.any((found >= onset) & (found <= onset + 2 * FS))
