"""The SM^2 ORU-exchange world in dm_control's domain pattern: MJCF, Physics, Task.

A 7-revolute-joint arm (loosely after CMU's Self-Mobile Space Manipulator, paper 001
section 4.2) stands on a truss beside an ORU mockup. Its gripper has two hooked jaws
that close under the handle's cap and a motorized driver between them whose blade sits
in the slot of the unit's hold-down screw. The unit rides on guide rails (a vertical
slide) and is held down by an equality constraint that the physics releases only once
the screw has turned `release_turns` times; the unit then lifts because the hooks bear
on the cap, not by any attachment.

The operator's hand-controller signal is the action: (Z velocity, grip, drive). The
Task turns it into joint commands by resolved-rate IK (`ik.py`) that holds x, y and the
tool orientation.
"""

import collections
import dataclasses
import functools
import math
import types
from importlib import resources

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from hmmskill.worlds.sm2 import ik

ARM_JOINTS = tuple(f"j{i}" for i in range(1, 8))
BODY_NAMES = (
    "base", "link1", "link2", "link3", "link4", "link5", "link6", "link7",
    "palm", "jaw_left", "jaw_right", "driver", "unit", "screw",
)
ACTION_NAMES = ("vz", "grip", "drive")

# Task geometry (m, world frame). The tool points down; at GRASP_HEIGHT the blade tip
# is 9 mm above the screw head, inside the slot, and the hooks are 15 mm under the cap.
HOLD_XY = (0.55, 0.0)
GRASP_HEIGHT = 0.503
JAW_TRAVEL = 0.032
# Tool frame: local z down, local y along world y (the jaws close along y).
TOOL_ROTATION = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
# Where the start-pose solve begins: elbow up, arm in the x-z plane.
_SOLVE_GUESS = np.array([0.0, 0.3, 0.0, 1.6, 0.0, 1.2, 0.0])

#: The world's MJCF (``arm.xml``), a template that ``model_xml`` fills in.
_MJCF = (resources.files(__package__) / "arm.xml").read_text()

# Each arm joint has an integrating position servo (ctrl = commanded joint velocity, its
# activation the position set-point) and a velocity servo fed the same command: together
# a PD loop with velocity feed-forward, so tracking has no velocity lag.
_ARM_ACTUATOR = (
    '    <intvelocity name="{j}_pos" joint="{j}" kp="{kp}" actrange="-3.2 3.2" forcerange="-80 80"/>\n'
    '    <velocity name="{j}_vel" joint="{j}" kv="{kv}" forcerange="-80 80"/>'
)


@dataclasses.dataclass(frozen=True)
class WorldParams:
    """Settings of the simulated robot and ORU mockup.

    timestep: physics step (s). control_timestep: IK/servo update period (s), a whole
    number of physics steps. sample_rate: rate (Hz) at which the data logger records
    and the hand-controller signal is read (40 Hz in paper 001); its period must be a
    whole number of control periods. release_turns: screw turns before the hold-down lets go.
    driver_speed: hex-driver speed (rad/s) at drive = 1. start_height: height (m) of the
    tool above the grasp height at the start. rest_spread: half-width (rad) of the
    uniform spread of the per-operation rest posture around the start posture.
    servo_kp, servo_kv: joint servo gains. max_servo_lead: bound (rad) on set-point
    minus joint angle, so a blocked arm does not wind up.
    """

    timestep: float = 0.0025
    control_timestep: float = 0.0125
    sample_rate: float = 40.0
    release_turns: float = 3.0
    driver_speed: float = 4.0 * math.pi
    start_height: float = 0.25
    rest_spread: float = 0.6
    servo_kp: float = 1000.0
    servo_kv: float = 150.0
    max_servo_lead: float = 0.05

    def __post_init__(self):
        for name in ("timestep", "control_timestep", "sample_rate", "release_turns", "driver_speed",
                     "start_height", "servo_kp", "servo_kv", "max_servo_lead"):
            if getattr(self, name) <= 0:
                raise ValueError(f"WorldParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.rest_spread < 0:
            raise ValueError(f"WorldParams.rest_spread must be >= 0, got {self.rest_spread!r}")
        if not _whole_multiple(self.control_timestep, self.timestep):
            raise ValueError(
                f"WorldParams.control_timestep must be a whole multiple of timestep "
                f"({self.timestep!r}), got {self.control_timestep!r}")
        if not _whole_multiple(1.0 / self.sample_rate, self.control_timestep):
            raise ValueError(
                f"WorldParams.sample_rate must make 1/sample_rate a whole multiple of "
                f"control_timestep ({self.control_timestep!r}), got {self.sample_rate!r}")
        if self.start_height > 0.35:
            raise ValueError(
                f"WorldParams.start_height must be <= 0.35 m (reach), got {self.start_height!r}")

    @property
    def n_sub_steps(self):
        """Physics steps per control step."""
        return round(self.control_timestep / self.timestep)

    @property
    def controls_per_sample(self):
        """Control steps per logged sample."""
        return round(1.0 / (self.sample_rate * self.control_timestep))


def _whole_multiple(value, unit):
    ratio = value / unit
    return round(ratio) >= 1 and abs(ratio - round(ratio)) < 1e-9


def model_xml(params=WorldParams()):
    """The MJCF of the world for `params`."""
    actuators = "\n".join(
        _ARM_ACTUATOR.format(j=j, kp=params.servo_kp, kv=params.servo_kv) for j in ARM_JOINTS)
    return _MJCF.format(
        timestep=params.timestep, release_angle=2.0 * math.pi * params.release_turns,
        jaw_travel=JAW_TRAVEL, arm_actuators=actuators)


class Physics(dm_mujoco.Physics):
    """Physics of the ORU exchange with named accessors; it owns the hold-down release."""

    @functools.cached_property
    def _ids(self):
        """Array addresses of the named elements, resolved once (named indexing is slow)."""
        m = self.model
        joint = lambda name: m.name2id(name, "joint")
        actuator = lambda name: m.name2id(name, "actuator")
        return types.SimpleNamespace(
            arm_qpos=np.array([m.jnt_qposadr[joint(j)] for j in ARM_JOINTS]),
            arm_dof=np.array([m.jnt_dofadr[joint(j)] for j in ARM_JOINTS]),
            arm_pos=np.array([actuator(f"{j}_pos") for j in ARM_JOINTS]),
            arm_vel=np.array([actuator(f"{j}_vel") for j in ARM_JOINTS]),
            arm_act=np.array([m.actuator_actadr[actuator(f"{j}_pos")] for j in ARM_JOINTS]),
            jaws_qpos=np.array([m.jnt_qposadr[joint(j)] for j in ("jaw_left", "jaw_right")]),
            jaws=np.array([actuator("jaw_left"), actuator("jaw_right")]),
            driver=actuator("driver"),
            screw=m.jnt_qposadr[joint("screw")],
            driver_qpos=m.jnt_qposadr[joint("driver")],
            unit=m.jnt_qposadr[joint("unit_lift")],
            tcp=m.name2id("tcp", "site"),
            hold_down=m.name2id("hold_down", "equality"),
            release_angle=float(m.numeric_data[m.name2id("release_angle", "numeric")]),
            bodies=np.array([m.name2id(b, "body") for b in BODY_NAMES]),
            tcp_velocity=slice(m.sensor_adr[m.name2id("tcp_velocity", "sensor")],
                               m.sensor_adr[m.name2id("tcp_velocity", "sensor")] + 3),
        )

    def step(self, nstep=1):
        """Advances the physics; releases the hold-down once the screw is out far enough.

        Checked after each call, i.e. at the control rate: the lock lets go at most one
        control period after the screw passes the release angle.
        """
        super().step(nstep)
        if not self.hold_down_released() and self.screw_angle() >= self.release_angle():
            self.data.eq_active[self._ids.hold_down] = 0

    def release_angle(self):
        return self._ids.release_angle

    def hold_down_released(self):
        return not bool(self.data.eq_active[self._ids.hold_down])

    def joint_angles(self):
        return self.data.qpos[self._ids.arm_qpos]

    def joint_velocities(self):
        return self.data.qvel[self._ids.arm_dof]

    def end_effector_position(self):
        return self.data.site_xpos[self._ids.tcp].copy()

    def end_effector_rotation(self):
        return self.data.site_xmat[self._ids.tcp].reshape(3, 3).copy()

    def end_effector_velocity(self):
        """World-frame linear velocity (m/s) of the tool centre point."""
        return self.data.sensordata[self._ids.tcp_velocity].copy()

    def end_effector_jacobian(self):
        """6 x 7 Jacobian (linear rows, then angular) of the tool centre point."""
        jac = np.zeros((6, self.model.nv))
        mujoco.mj_jacSite(self.model.ptr, self.data.ptr, jac[:3], jac[3:], self._ids.tcp)
        return jac[:, self._ids.arm_dof]

    def screw_angle(self):
        return float(self.data.qpos[self._ids.screw])

    def driver_angle(self):
        return float(self.data.qpos[self._ids.driver_qpos])

    def unit_height(self):
        """Lift (m) of the ORU above its seat."""
        return float(self.data.qpos[self._ids.unit])

    def jaw_closure(self):
        """Mean jaw travel as a fraction of full closure, 0 open to 1 closed."""
        left, right = self.data.qpos[self._ids.jaws_qpos]
        return float(0.5 * (left + right) / JAW_TRAVEL)

    def link_poses(self):
        """World positions (n, 3) and quaternions (n, 4, wxyz) of BODY_NAMES."""
        bodies = self._ids.bodies
        return self.data.xpos[bodies].copy(), self.data.xquat[bodies].copy()

    def set_arm_velocity(self, qdot, max_lead):
        """Commands joint velocities; keeps each servo set-point within max_lead of its joint."""
        ids = self._ids
        q = self.joint_angles()
        self.data.act[ids.arm_act] = np.clip(self.data.act[ids.arm_act], q - max_lead, q + max_lead)
        self.data.ctrl[ids.arm_pos] = qdot
        self.data.ctrl[ids.arm_vel] = qdot

    def set_tool(self, grip, drive_speed):
        self.data.ctrl[self._ids.jaws] = min(max(grip, 0.0), 1.0) * JAW_TRAVEL
        self.data.ctrl[self._ids.driver] = drive_speed

    def set_arm_configuration(self, q):
        """Puts the arm at rest at q, with the servo set-points on it."""
        ids = self._ids
        self.data.qpos[ids.arm_qpos] = q
        self.data.qvel[ids.arm_dof] = 0.0
        self.data.act[ids.arm_act] = q


@dataclasses.dataclass(frozen=True)
class GeomShape:
    """One geom for drawing the scene: its body (a BODY_NAMES entry, or "world" for the
    static truss and receptacle), MuJoCo type name, size as MuJoCo gives it (box: half
    sizes; capsule, cylinder: radius, half-length along local z), pose in the body frame
    (quaternion wxyz) and colour."""

    body: str
    kind: str
    size: tuple
    pos: tuple
    quat: tuple
    rgba: tuple


def scene_geometry(params=WorldParams()):
    """The geoms of the world, for replaying link poses in a 3D viewer (floor omitted)."""
    model = mujoco.MjModel.from_xml_string(model_xml(params))
    shapes = []
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        body_id = model.geom_bodyid[g]
        body = "world" if body_id == 0 else mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id)
        shapes.append(GeomShape(
            body=body, kind=mujoco.mjtGeom(model.geom_type[g]).name.removeprefix("mjGEOM_").lower(),
            size=_floats(model.geom_size[g]), pos=_floats(model.geom_pos[g]),
            quat=_floats(model.geom_quat[g]), rgba=_floats(model.geom_rgba[g])))
    return tuple(shapes)


def _floats(values):
    return tuple(float(v) for v in values)


def solve_configuration(model, position, rotation, q_start, q_rest, iterations=400):
    """Joint angles that put the tool at (position, rotation), by iterated DLS IK.

    Kinematics only (no dynamics), on a scratch MjData so the caller's state is untouched.
    """
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    qpos_adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
                for j in ARM_JOINTS]
    dofs = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)]
            for j in ARM_JOINTS]
    params = ik.IKParams(nullspace_gain=0.5, max_joint_speed=0.2)
    q = np.array(q_start, dtype=float)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(iterations):
        data.qpos[qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        jacobian = np.vstack([jacp[:, dofs], jacr[:, dofs]])
        error = np.concatenate([
            position - data.site_xpos[site],
            ik.orientation_error(data.site_xmat[site].reshape(3, 3), rotation)])
        q = q + ik.joint_velocities(jacobian, error, q, q_rest, params)
    return q


def start_position(params):
    """Tool centre point (m) at the start of an operation: above the grasp point."""
    return np.array([*HOLD_XY, GRASP_HEIGHT + params.start_height])


@functools.lru_cache(maxsize=8)
def start_posture(params):
    """The arm's start configuration for `params` (solved once, then cached)."""
    model = mujoco.MjModel.from_xml_string(model_xml(params))
    q = solve_configuration(model, start_position(params), TOOL_ROTATION,
                            _SOLVE_GUESS, _SOLVE_GUESS)
    q.flags.writeable = False
    return q


class OruExchange(base.Task):
    """Teleoperated ORU exchange: the action is the hand controller's (vz, grip, drive).

    Each episode starts with the tool `start_height` above the grasp height in one
    fixed start posture; the IK's rest posture is drawn from the task's random state
    (or given), so the self-motion, and with it the joint paths, differ per episode.
    """

    def __init__(self, params=WorldParams(), ik_params=ik.IKParams(), rest_posture=None,
                 random=None):
        super().__init__(random=random)
        self.params = params
        self.ik_params = ik_params
        self._fixed_rest = None if rest_posture is None else np.asarray(rest_posture, float)
        self.rest_posture = None
        self._hold = None
        self._z_ref = None

    def initialize_episode(self, physics):
        q0 = start_posture(self.params)
        if self._fixed_rest is None:
            spread = self.params.rest_spread
            self.rest_posture = q0 + self.random.uniform(-spread, spread, size=q0.shape)
        else:
            self.rest_posture = self._fixed_rest.copy()
        physics.set_arm_configuration(q0)
        self._hold = start_position(self.params)
        self._z_ref = self._hold[2]
        super().initialize_episode(physics)

    def action_spec(self, physics):
        return specs.BoundedArray(
            shape=(3,), dtype=np.float64, minimum=[-1.0, 0.0, -1.0], maximum=[1.0, 1.0, 1.0],
            name="\t".join(ACTION_NAMES))

    def before_step(self, action, physics):
        vz, grip, drive = np.asarray(action, dtype=float)
        p = self.ik_params
        position = physics.end_effector_position()
        lead = p.max_reference_lead
        self._z_ref = float(np.clip(self._z_ref + vz * self.params.control_timestep,
                                    position[2] - lead, position[2] + lead))
        target = np.array([self._hold[0], self._hold[1], self._z_ref])
        twist = np.concatenate([
            np.array([0.0, 0.0, vz]) + p.position_gain * (target - position),
            p.orientation_gain * ik.orientation_error(
                physics.end_effector_rotation(), TOOL_ROTATION)])
        qdot = ik.joint_velocities(physics.end_effector_jacobian(), twist,
                                   physics.joint_angles(), self.rest_posture, p)
        physics.set_arm_velocity(qdot, self.params.max_servo_lead)
        physics.set_tool(grip, drive * self.params.driver_speed)

    def get_observation(self, physics):
        obs = collections.OrderedDict()
        obs["joint_angles"] = physics.joint_angles()
        obs["end_effector_position"] = physics.end_effector_position()
        obs["end_effector_velocity"] = physics.end_effector_velocity()
        obs["jaw_closure"] = np.array([physics.jaw_closure()])
        obs["screw_angle"] = np.array([physics.screw_angle()])
        obs["unit_height"] = np.array([physics.unit_height()])
        obs["released"] = np.array([float(physics.hold_down_released())])
        return obs

    def get_reward(self, physics):
        """Fraction of the planned lift achieved by the unit (0 until it comes free)."""
        return min(physics.unit_height() / self.params.start_height, 1.0)


def make_environment(params=WorldParams(), ik_params=ik.IKParams(), rest_posture=None,
                     seed=None):
    """A control.Environment for the ORU exchange, stepped at params.control_timestep."""
    physics = Physics.from_xml_string(model_xml(params))
    task = OruExchange(params, ik_params, rest_posture=rest_posture, random=seed)
    return control.Environment(physics, task, time_limit=float("inf"),
                               n_sub_steps=params.n_sub_steps)
