"""Recording operations of the simulated operator on the simulated SM^2, and replaying them.

`record_operations` is the data set of paper 001 (100 operations by one operator,
logged at 40 Hz: joint positions, Cartesian position and velocity); `replay_operation`
is the "selection" use: the robot re-executes a chosen operation's command stream.
"""

import dataclasses

import numpy as np

from hmmskill.worlds.sm2 import _compiled, arm, ik
from hmmskill.worlds.sm2.operator import QUALITIES, Operator, OperatorParams

#: "compiled": the control steps between samples in compiled code (`_compiled`, the same
#: physics bit for bit, several times faster); "dm_control": `env.step` (the reference).
ENGINES = ("compiled", "dm_control")


@dataclasses.dataclass
class Operation:
    """One logged operation; arrays share the sample axis (40 Hz by default).

    index: 0-based number in the study (the paper counts from 1). quality: one of
    QUALITIES. t: sample times (s). joints: (T, 7) arm joint angles (rad). z, vz: tool
    centre point height (m) and vertical velocity (m/s). xy: (T, 2) its horizontal
    position. command_vz, grip, drive: the hand-controller signal applied from each
    sample to the next. phase: (T,) indices into PHASES. mistake_onsets: sample indices
    at which planted mistaken commands start. screw_angle (rad), unit_height (m).
    rest_posture: the IK's rest posture for this operation. body_names with
    body_positions (T, n, 3) and body_quaternions (T, n, 4, wxyz) replay the scene.
    """

    index: int
    quality: str
    t: np.ndarray
    joints: np.ndarray
    z: np.ndarray
    vz: np.ndarray
    xy: np.ndarray
    command_vz: np.ndarray
    grip: np.ndarray
    drive: np.ndarray
    phase: np.ndarray
    mistake_onsets: np.ndarray
    screw_angle: np.ndarray
    unit_height: np.ndarray
    rest_posture: np.ndarray
    body_names: tuple
    body_positions: np.ndarray
    body_quaternions: np.ndarray

    @property
    def duration(self):
        return len(self.t) / self.sample_rate

    @property
    def sample_rate(self):
        return 1.0 / (self.t[1] - self.t[0])

    def commands(self):
        """(T, 3) hand-controller stream (vz, grip, drive), as `replay_operation` uses it."""
        return np.column_stack([self.command_vz, self.grip, self.drive])


def operation_seeds(seed, index):
    """Independent seeds (operator, rest posture) of operation `index`.

    Derived from (seed, index) alone, so an operation does not depend on how many
    others are recorded.
    """
    operator_seq, posture_seq = np.random.SeedSequence(seed, spawn_key=(index,)).spawn(2)
    return operator_seq, int(posture_seq.generate_state(1)[0])


def _run(env, next_command, max_duration, engine="compiled"):
    """Steps env once per sample with next_command(observation) until it returns None."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    world = env.task.params
    log = {k: [] for k in ("t", "joints", "pos", "vel", "cmd", "screw", "unit",
                           "xpos", "xquat")}
    observation = env.reset().observation
    physics = env.physics
    if engine == "compiled":
        step = _compiled.stepper(env, world.controls_per_sample)
    max_samples = int(round(max_duration * world.sample_rate))
    for k in range(max_samples + 1):
        command = next_command(observation)
        if command is None:
            break
        if k == max_samples:
            raise RuntimeError(f"operation did not finish within max_duration={max_duration} s")
        xpos, xquat = physics.link_poses()
        for key, value in (("t", k / world.sample_rate), ("joints", physics.joint_angles()),
                           ("pos", observation["end_effector_position"]),
                           ("vel", observation["end_effector_velocity"]), ("cmd", command),
                           ("screw", physics.screw_angle()), ("unit", physics.unit_height()),
                           ("xpos", xpos), ("xquat", xquat)):
            log[key].append(value)
        if engine == "compiled":
            step(command)
            observation = env.task.get_observation(physics)
        else:
            for _ in range(world.controls_per_sample):
                observation = env.step(command).observation
    return {k: np.asarray(v) for k, v in log.items()}


def _operation(log, index, quality, phase, onsets, rest_posture):
    cmd = log["cmd"]
    return Operation(
        index=index, quality=quality, t=log["t"], joints=log["joints"],
        z=log["pos"][:, 2], vz=log["vel"][:, 2], xy=log["pos"][:, :2],
        command_vz=cmd[:, 0], grip=cmd[:, 1], drive=cmd[:, 2],
        phase=np.asarray(phase, dtype=np.int8), mistake_onsets=np.asarray(onsets, dtype=int),
        screw_angle=log["screw"], unit_height=log["unit"],
        rest_posture=np.asarray(rest_posture, dtype=float).copy(), body_names=arm.BODY_NAMES,
        body_positions=log["xpos"], body_quaternions=log["xquat"])


def start_operation(index, params, seed, world, ik_params):
    """The quality, the operator and the environment of operation `index` of the study
    seeded by `seed`: what the recording and a re-run in closed loop start from."""
    operator_seq, posture_seed = operation_seeds(seed, index)
    rng = np.random.default_rng(operator_seq)
    quality = QUALITIES[int(rng.choice(len(QUALITIES), p=params.quality_mix))]
    operator = Operator(params, quality, rng, world.sample_rate, arm.GRASP_HEIGHT,
                        arm.GRASP_HEIGHT + world.start_height)
    env = arm.make_environment(world, ik_params, seed=posture_seed)
    return quality, operator, env


def record_operation(index, params=OperatorParams(), seed=0, world=arm.WorldParams(),
                     ik_params=ik.IKParams(), max_duration=90.0, engine="compiled"):
    """Simulates operation `index` of the study seeded by `seed` (`engine`: ENGINES)."""
    quality, operator, env = start_operation(index, params, seed, world, ik_params)
    phase = []

    def next_command(observation):
        command = operator.act(observation)
        if command is not None:
            phase.append(operator.phase_index)
        return command

    log = _run(env, next_command, max_duration, engine)
    return _operation(log, index, quality, phase, operator.mistake_onsets,
                      env.task.rest_posture)


def record_operations(n_operations, params=OperatorParams(), seed=0, world=arm.WorldParams(),
                      ik_params=ik.IKParams(), max_duration=90.0, engine="compiled"):
    """The study's data: operations 0 .. n_operations - 1 of one simulated operator."""
    if n_operations < 1:
        raise ValueError(f"n_operations must be >= 1, got {n_operations!r}")
    return [record_operation(i, params, seed, world, ik_params, max_duration, engine)
            for i in range(n_operations)]


def replay_operation(operation, rest_posture=None, world=arm.WorldParams(),
                     ik_params=ik.IKParams(), engine="compiled"):
    """The robot re-executes `operation`'s command stream open-loop; returns what it did.

    rest_posture: the IK's rest posture for the replay (default: the recorded one, which
    reproduces the operation exactly; another one changes the joint paths only).
    Phase labels and mistake onsets are the recorded ones.
    """
    rest = operation.rest_posture if rest_posture is None else rest_posture
    env = arm.make_environment(world, ik_params, rest_posture=rest)
    commands = iter(operation.commands())
    log = _run(env, lambda observation: next(commands, None),
               max_duration=operation.duration + 1.0, engine=engine)
    return _operation(log, operation.index, operation.quality, operation.phase,
                      operation.mistake_onsets, rest)
