"""The SM^2 arm's control steps between two logged samples, compiled (numba).

Between two samples of the hand controller the environment takes
``controls_per_sample`` control steps, each the Task's resolved-rate IK and servo
set-points (``OruExchange.before_step``), dm_control's physics step (``mj_step2``,
``mj_step`` for the remaining substeps, ``mj_step1``) and the hold-down release
(``Physics.step``). In Python most of a step's time is spent outside MuJoCo; here the
same step runs compiled, calling MuJoCo's C API on the environment's own ``MjData``.
It repeats the Python code's arithmetic in the same order, with the same BLAS and
LAPACK calls on arrays of the same layouts, so the arm moves bit for bit as it does
under ``control.Environment.step``; the tests check that on recorded, replayed and
corrected operations, and ``engine="dm_control"`` keeps the Python steps as the reference.
"""

from __future__ import annotations

import glob
import os

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numba import types
from numba.core.types import ExternalFunction

from hmmskill.worlds.sm2 import arm

__all__ = ["stepper"]

llvm.load_library_permanently(
    glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))[0])
_step = ExternalFunction("mj_step", types.void(types.intp, types.intp))
_step1 = ExternalFunction("mj_step1", types.void(types.intp, types.intp))
_step2 = ExternalFunction("mj_step2", types.void(types.intp, types.intp))
_jac_site = ExternalFunction(
    "mj_jacSite", types.void(types.intp, types.intp, types.intp, types.intp, types.int32))

# Indices of the ``gains`` array.
(G_DT, G_LEAD, G_POSITION, G_ORIENTATION, G_DAMPING2, G_NULLSPACE, G_MAX_SPEED,
 G_SERVO_LEAD, G_DRIVER_SPEED, G_JAW_TRAVEL, G_RELEASE) = range(11)


@numba.njit(cache=True, nogil=True)
def _step_control(m, d, nv, n_sub, site_xpos, site_xmat, qpos, act, ctrl, eq_active, ids,
                  arm_ids, gains, hold, rotation_target, rest, z_ref, vz, grip, drive):
    tcp, jaw_left, jaw_right, driver, screw, hold_down = ids
    arm_qpos, arm_dof, arm_pos, arm_vel, arm_act = arm_ids
    # OruExchange.before_step
    position = site_xpos[tcp].copy()
    lead = gains[G_LEAD]
    z = z_ref[0] + vz * gains[G_DT]
    z_ref[0] = min(max(z, position[2] - lead), position[2] + lead)  # np.clip
    target = np.array([hold[0], hold[1], z_ref[0]])
    rotation = site_xmat[tcp].reshape(3, 3).copy()
    m_err = rotation_target @ rotation.T  # ik.orientation_error
    twist = np.empty(6)
    linear = np.array([0.0, 0.0, vz])
    for i in range(3):
        twist[i] = linear[i] + gains[G_POSITION] * (target[i] - position[i])
    orientation = 0.5 * np.array([m_err[2, 1] - m_err[1, 2], m_err[0, 2] - m_err[2, 0],
                                  m_err[1, 0] - m_err[0, 1]])
    for i in range(3):
        twist[3 + i] = gains[G_ORIENTATION] * orientation[i]
    jacp = np.zeros((3, nv))
    jacr = np.zeros((3, nv))
    _jac_site(m, d, jacp.ctypes.data, jacr.ctypes.data, tcp)
    n_arm = arm_dof.size
    jacobian = np.empty((6, n_arm))
    for j in range(n_arm):
        for i in range(3):
            jacobian[i, j] = jacp[i, arm_dof[j]]
            jacobian[3 + i, j] = jacr[i, arm_dof[j]]
    q = np.empty(n_arm)
    for j in range(n_arm):
        q[j] = qpos[arm_qpos[j]]
    # ik.joint_velocities: numpy's solve returns a C-ordered array, so its transpose is
    # F-ordered; the same layout here makes the products the same BLAS calls.
    jjt = jacobian @ jacobian.T + gains[G_DAMPING2] * np.eye(6)
    pseudo_inverse = np.ascontiguousarray(np.linalg.solve(jjt, jacobian)).T
    nullspace = np.eye(n_arm) - pseudo_inverse @ jacobian
    qdot = pseudo_inverse @ twist + nullspace @ (gains[G_NULLSPACE] * (rest - q))
    top = gains[G_MAX_SPEED]
    # Physics.set_arm_velocity and set_tool
    servo_lead = gains[G_SERVO_LEAD]
    for j in range(n_arm):
        qdot[j] = min(max(qdot[j], -top), top)
        a = act[arm_act[j]]
        act[arm_act[j]] = min(max(a, q[j] - servo_lead), q[j] + servo_lead)
        ctrl[arm_pos[j]] = qdot[j]
        ctrl[arm_vel[j]] = qdot[j]
    jaws = min(max(grip, 0.0), 1.0) * gains[G_JAW_TRAVEL]
    ctrl[jaw_left] = jaws
    ctrl[jaw_right] = jaws
    ctrl[driver] = drive * gains[G_DRIVER_SPEED]
    # dm_control's legacy Physics.step, then the hold-down release of arm.Physics.step
    _step2(m, d)
    for _ in range(n_sub - 1):
        _step(m, d)
    _step1(m, d)
    if eq_active[hold_down] != 0 and qpos[screw] >= gains[G_RELEASE]:
        eq_active[hold_down] = 0


@numba.njit(cache=True, nogil=True)
def _control_steps(m, d, nv, n_sub, n_controls, site_xpos, site_xmat, qpos, act, ctrl,
                   eq_active, ids, arm_ids, gains, hold, rotation_target, rest, z_ref, vz,
                   grip, drive):
    for _ in range(n_controls):
        _step_control(m, d, nv, n_sub, site_xpos, site_xmat, qpos, act, ctrl, eq_active,
                      ids, arm_ids, gains, hold, rotation_target, rest, z_ref, vz, grip,
                      drive)


def stepper(env, n_controls: int):
    """``step(command)``: ``n_controls`` control steps of ``env`` (an
    ``arm.make_environment``, just reset) with the hand-controller ``command``
    (vz, grip, drive), as ``env.step`` would. The settings and the MjData's arrays are
    gathered once here, not once per sample."""
    physics, task = env.physics, env.task
    ids, params, p = physics._ids, task.params, task.ik_params
    data = physics.data.ptr
    gains = np.array([params.control_timestep, p.max_reference_lead, p.position_gain,
                      p.orientation_gain, p.damping**2, p.nullspace_gain, p.max_joint_speed,
                      params.max_servo_lead, params.driver_speed, arm.JAW_TRAVEL,
                      ids.release_angle])
    fixed = (physics.model.ptr._address, data._address, physics.model.nv,
             params.n_sub_steps, n_controls, data.site_xpos, data.site_xmat, data.qpos,
             data.act, data.ctrl, data.eq_active,
             (int(ids.tcp), int(ids.jaws[0]), int(ids.jaws[1]), int(ids.driver),
              int(ids.screw), int(ids.hold_down)),
             (ids.arm_qpos, ids.arm_dof, ids.arm_pos, ids.arm_vel, ids.arm_act),
             gains, np.asarray(task._hold, dtype=float), arm.TOOL_ROTATION,
             np.asarray(task.rest_posture, dtype=float))
    z_ref = np.array([task._z_ref])

    def step(command) -> None:
        vz, grip, drive = np.asarray(command, dtype=float)
        with physics.check_invalid_state():
            _control_steps(*fixed, z_ref, float(vz), float(grip), float(drive))
        task._z_ref = float(z_ref[0])

    return step
