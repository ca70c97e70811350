"""Resolved-rate inverse kinematics for a redundant arm: arrays in, joint velocities out.

Damped least squares on the 6 x n end-effector Jacobian, with a projected-gradient
null-space term that pulls the joints toward a rest posture. With n = 7 and a 6-D task
there is one dimension of self-motion: the rest posture picks where the elbow goes
without moving the end effector, which is why the same Cartesian path can come with
very different joint paths (the redundancy remark of paper 001, section 4.2).
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IKParams:
    """Gains of the resolved-rate controller.

    damping: DLS damping lambda (rad-scale), keeps the solve bounded near singularities.
    position_gain, orientation_gain: Cartesian feedback (1/s) that removes drift from
        the held x, y, orientation and from the integrated Z reference.
    nullspace_gain: pull (1/s) toward the rest posture inside the null space.
    max_joint_speed: clip (rad/s) on every joint velocity.
    max_reference_lead: how far (m) the integrated Z reference may run ahead of the
        measured Z; bounds wind-up when the arm is blocked (lifting a locked unit).
    """

    damping: float = 0.01
    position_gain: float = 8.0
    orientation_gain: float = 8.0
    nullspace_gain: float = 0.6
    max_joint_speed: float = 2.0
    max_reference_lead: float = 0.005

    def __post_init__(self):
        for name in ("position_gain", "orientation_gain", "nullspace_gain"):
            if getattr(self, name) < 0:
                raise ValueError(f"IKParams.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("damping", "max_joint_speed", "max_reference_lead"):
            if getattr(self, name) <= 0:
                raise ValueError(f"IKParams.{name} must be > 0, got {getattr(self, name)!r}")


def orientation_error(rotation, target):
    """World-frame rotation vector (small-angle) that turns `rotation` toward `target`.

    The vee of the skew part of target @ rotation.T, i.e. half the sum of the column
    cross products r_i x t_i.
    """
    m = target @ rotation.T
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def joint_velocities(jacobian, twist, q, q_rest, params):
    """Joint velocities realising `twist` (6,: linear then angular) plus null-space motion.

    qdot = J# twist + (I - J# J) k (q_rest - q), with J# = J^T (J J^T + lambda^2 I)^-1.
    """
    jjt = jacobian @ jacobian.T + params.damping**2 * np.eye(jacobian.shape[0])
    pseudo_inverse = np.linalg.solve(jjt, jacobian).T
    nullspace = np.eye(jacobian.shape[1]) - pseudo_inverse @ jacobian
    qdot = pseudo_inverse @ twist + nullspace @ (params.nullspace_gain * (q_rest - q))
    return np.clip(qdot, -params.max_joint_speed, params.max_joint_speed)
