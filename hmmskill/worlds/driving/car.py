"""The car of paper 000's driving simulator as a dm_control domain.

Model: a planar rigid chassis (slide x, slide y, hinge yaw) with a car's mass and yaw
inertia. Contacts are disabled; all horizontal forces come from a bicycle tyre model
that `CarPhysics.step` evaluates before every MuJoCo substep and applies as generalised
forces (`qfrc_applied`), so MuJoCo integrates them:

- lateral tyre force per axle: `F = F_max tanh(C alpha / F_max)`, linear with cornering
  stiffness C at small slip angle alpha and saturating at the friction limit
  `F_max = mu * (static axle load)`; the front axle is steered by delta;
- slip angles use `max(v_eta, v_low)` as the rolling speed, and steering fades out
  below `v_low`, so the model stays well-conditioned and steering cannot move a
  standing car;
- pedal P > 0 drives (force along the chassis); P < 0 brakes with |P| against the
  direction of travel, scaled by `tanh(v_eta / v_stop)` so that braking stops the car
  but never pushes it backwards; rolling resistance is scaled the same way;
- aerodynamic drag `0.5 rho CdA v_eta |v_eta|`.

Commands are clipped to the paper's limits (-0.2 <= delta <= 0.2 rad,
-8000 <= P <= 4000 N) by the task and kept in `data.userdata`, part of MuJoCo's state.
Control runs at 50 Hz over `n_sub_steps` physics steps (default 4 of 5 ms).

Lane departure: the car is off the road when the whole car no longer fits on it, i.e.
`|lateral offset| > lane_width / 2 - car width / 2`. A transition into that state is
one event; with `TaskSpec.reset_off_road` the car is then put back on the median at
the same arc length, with the road's heading and at most `reset_speed`.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from dm_control.mujoco import engine
from dm_control.rl import control
from dm_control.suite import base
from dm_env import specs

from hmmskill.worlds.driving.road import Road

GRAVITY = 9.81


@dataclass(frozen=True)
class CarSpec:
    """Mass properties, tyres, resistances and command limits of the car (SI units)."""

    mass: float = 1500.0
    yaw_inertia: float = 2500.0
    cg_to_front: float = 1.2
    cg_to_rear: float = 1.6
    cornering_front: float = 80000.0
    cornering_rear: float = 90000.0
    friction: float = 0.9
    rolling_resistance: float = 0.015
    drag_area: float = 0.7
    air_density: float = 1.2
    width: float = 1.8
    body_length: float = 4.5
    v_low: float = 2.0
    v_stop: float = 0.5
    steer_limit: float = 0.2
    pedal_min: float = -8000.0
    pedal_max: float = 4000.0
    physics_timestep: float = 0.005
    n_sub_steps: int = 4

    def __post_init__(self):
        positive = ("mass", "yaw_inertia", "cg_to_front", "cg_to_rear", "cornering_front",
                    "cornering_rear", "friction", "width", "body_length", "v_low", "v_stop",
                    "steer_limit", "pedal_max", "physics_timestep", "n_sub_steps")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"CarSpec.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("rolling_resistance", "drag_area", "air_density"):
            if getattr(self, name) < 0:
                raise ValueError(f"CarSpec.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.pedal_min < 0:
            raise ValueError(f"CarSpec.pedal_min must be < 0 (braking), got {self.pedal_min!r}")
        if int(self.n_sub_steps) != self.n_sub_steps:
            raise ValueError(f"CarSpec.n_sub_steps must be an integer, got {self.n_sub_steps!r}")

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front + self.cg_to_rear

    @property
    def control_timestep(self) -> float:
        return self.physics_timestep * self.n_sub_steps


@dataclass(frozen=True)
class TaskSpec:
    """What the driver observes and how episodes start and recover.

    `preview_points` median points `preview_spacing` m apart form the body-frame
    preview (paper 000: 15 points); `curvature_ahead` gives (distance, curvature) at
    `curvature_points` arc lengths `curvature_spacing` m apart, from the car's position on.
    """

    preview_points: int = 15
    preview_spacing: float = 5.0
    curvature_points: int = 20
    curvature_spacing: float = 10.0
    start_s: float = 5.0
    start_speed: tuple[float, float] = (12.0, 16.0)
    start_offset: float = 0.3
    reset_off_road: bool = True
    reset_speed: float = 10.0

    def __post_init__(self):
        for name in ("preview_points", "curvature_points"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                raise ValueError(f"TaskSpec.{name} must be an integer >= 1, got {getattr(self, name)!r}")
        for name in ("preview_spacing", "curvature_spacing", "reset_speed"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TaskSpec.{name} must be > 0, got {getattr(self, name)!r}")
        if self.start_s < 0:
            raise ValueError(f"TaskSpec.start_s must be >= 0, got {self.start_s!r}")
        if not 0 <= self.start_speed[0] <= self.start_speed[1]:
            raise ValueError(f"TaskSpec.start_speed must be a range 0 <= min <= max, got {self.start_speed!r}")
        if self.start_offset < 0:
            raise ValueError(f"TaskSpec.start_offset must be >= 0, got {self.start_offset!r}")


def car_xml(car: CarSpec) -> str:
    """MJCF of the planar car: chassis joints, inertia, visual geoms and two cameras."""
    a, b, w = car.cg_to_front, car.cg_to_rear, car.width
    body_x = 0.5 * (a - b)
    half_len = 0.5 * car.body_length
    wheels = "\n".join(
        f'<geom name="wheel_{n}" type="cylinder" size="0.33 0.12" pos="{x} {y} 0.33" '
        f'euler="90 0 0" material="tyre" group="2"/>'
        for n, x, y in (("fl", a, 0.5 * w - 0.15), ("fr", a, -0.5 * w + 0.15),
                        ("rl", -b, 0.5 * w - 0.15), ("rr", -b, -0.5 * w + 0.15)))
    # Cameras look along their -z axis; these xyaxes point them along the car's +x,
    # tilted down a little. The car's own geoms are in group 2, which the driver's
    # view hides (the eye sits inside the cabin).
    return f"""
<mujoco model="car">
  <compiler angle="degree"/>
  <option timestep="{car.physics_timestep}">
    <flag contact="disable"/>
  </option>
  <size nuserdata="2"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="0"/>
    <!-- Clip planes are fractions of the model extent, which the 5 km ground plane
         makes 1000 m: near at 0.2 m, far at 1000 m. -->
    <map znear="0.0002" zfar="1"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.4 0.4 0.4"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.45 0.65 0.9" rgb2="0.9 0.95 1"
             width="64" height="64"/>
    <texture name="grass" type="2d" builtin="checker" rgb1="0.3 0.5 0.25" rgb2="0.33 0.55 0.27"
             width="64" height="64"/>
    <material name="grass" texture="grass" texrepeat="400 400"/>
    <material name="paint" rgba="0.75 0.12 0.1 1"/>
    <material name="glass" rgba="0.2 0.25 0.3 1"/>
    <material name="tyre" rgba="0.1 0.1 0.1 1"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 50" dir="0.3 0.2 -1"/>
    <geom name="ground" type="plane" size="5000 5000 1" material="grass"/>
    <body name="car">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{car.mass}" diaginertia="{0.3 * car.yaw_inertia} {car.yaw_inertia} {car.yaw_inertia}"/>
      <geom name="chassis" type="box" pos="{body_x} 0 0.55" size="{half_len} {0.5 * w} 0.25" material="paint" group="2"/>
      <geom name="cabin" type="box" pos="{body_x - 0.3} 0 1.05" size="{0.45 * half_len} {0.45 * w} 0.25" material="glass" group="2"/>
      {wheels}
      <camera name="driver" pos="{body_x + 0.3} 0.35 1.35" xyaxes="0 -1 0 0.15 0 1"/>
      <camera name="chase" pos="-12 0 4.5" xyaxes="0 -1 0 0.3 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""


class CarPhysics(engine.Physics):
    """Physics of the car with named accessors and the tyre model in `step`."""

    car: CarSpec

    @classmethod
    def from_spec(cls, car: CarSpec) -> "CarPhysics":
        physics = cls.from_xml_string(car_xml(car))
        physics.car = car
        return physics

    def pose(self) -> np.ndarray:
        """(x, y, yaw) of the centre of gravity in the world."""
        return self.data.qpos[:3].copy()

    def body_velocity(self) -> np.ndarray:
        """(v_eta longitudinal, v_xi lateral, omega yaw rate) in the car's frame."""
        vx, vy, omega = self.data.qvel[:3]
        yaw = self.data.qpos[2]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * vx + s * vy, -s * vx + c * vy, omega])

    def speed(self) -> float:
        """Magnitude of the planar velocity (m/s)."""
        vx, vy = self.data.qvel[:2]
        return math.hypot(vx, vy)

    def command(self) -> np.ndarray:
        """The applied (clipped) commands (delta, pedal)."""
        return self.data.userdata[:2].copy()

    def set_command(self, delta: float, pedal: float) -> None:
        """Clip (delta, pedal) to the car's limits and hold them until the next call."""
        car = self.car
        self.data.userdata[0] = min(max(delta, -car.steer_limit), car.steer_limit)
        self.data.userdata[1] = min(max(pedal, car.pedal_min), car.pedal_max)

    def set_state(self, x, y, yaw, v_eta, v_xi=0.0, omega=0.0) -> None:
        """Place the car at a pose with a body-frame velocity."""
        c, s = math.cos(yaw), math.sin(yaw)
        self.data.qpos[:3] = (x, y, yaw)
        self.data.qvel[:3] = (c * v_eta - s * v_xi, s * v_eta + c * v_xi, omega)
        self.forward()  # so that body and camera positions follow the new pose at once

    def tyre_forces(self) -> tuple[float, float, float]:
        """World-frame force (Fx, Fy) and yaw moment on the chassis for the current state."""
        car = self.car
        x, y, yaw = self.data.qpos[:3]
        vx, vy, omega = self.data.qvel[:3]
        delta, pedal = self.data.userdata[:2]
        c, s = math.cos(yaw), math.sin(yaw)
        v_eta, v_xi = c * vx + s * vy, -s * vx + c * vy
        a, b = car.cg_to_front, car.cg_to_rear
        v_roll = max(abs(v_eta), car.v_low)
        steer = delta * min(1.0, abs(v_eta) / car.v_low)
        alpha_f = steer - math.atan2(v_xi + a * omega, v_roll)
        alpha_r = -math.atan2(v_xi - b * omega, v_roll)
        load = car.friction * car.mass * GRAVITY / car.wheelbase
        fmax_f, fmax_r = load * b, load * a
        fy_f = fmax_f * math.tanh(car.cornering_front * alpha_f / fmax_f)
        fy_r = fmax_r * math.tanh(car.cornering_rear * alpha_r / fmax_r)
        moving = math.tanh(v_eta / car.v_stop)
        drive = pedal if pedal > 0 else pedal * moving
        resist = (car.rolling_resistance * car.mass * GRAVITY * moving
                  + 0.5 * car.air_density * car.drag_area * v_eta * abs(v_eta))
        cs, ss = math.cos(steer), math.sin(steer)
        fx_b = drive - resist - fy_f * ss
        fy_b = fy_f * cs + fy_r
        moment = a * fy_f * cs - b * fy_r
        return c * fx_b - s * fy_b, s * fx_b + c * fy_b, moment

    def step(self, nstep: int = 1) -> None:
        """Advance `nstep` physics steps, re-evaluating the tyre forces before each."""
        model, data = self.model.ptr, self.data.ptr
        qfrc = self.data.qfrc_applied
        with self.check_invalid_state():
            for _ in range(nstep):
                qfrc[:3] = self.tyre_forces()
                mujoco.mj_step(model, data)


class DrivingTask(base.Task):
    """Follow a road: observations are what a driver sees and feels; no reward shaping.

    The reward is 1 per step on the road and 0 off it; the episode ends when the car
    passes the end of the road.
    """

    def __init__(self, road: Road, car: CarSpec = CarSpec(), spec: TaskSpec = TaskSpec(),
                 random=None):
        super().__init__(random=random)
        if not road.lane_width > car.width:
            raise ValueError(f"lane_width {road.lane_width!r} must exceed the car's width "
                             f"{car.width!r}")
        self.road = road
        self.car = car
        self.spec = spec
        self.off_road_events = 0
        self.resets = 0
        self._s = 0.0
        self._offset = 0.0
        self._off_road = False
        self._left_road = False

    @property
    def max_offset(self) -> float:
        """Largest |lateral offset| at which the whole car is still on the road."""
        return 0.5 * (self.road.lane_width - self.car.width)

    def action_spec(self, physics):
        car = self.car
        return specs.BoundedArray((2,), np.float64, minimum=(-car.steer_limit, car.pedal_min),
                                  maximum=(car.steer_limit, car.pedal_max), name="delta_pedal")

    def initialize_episode(self, physics):
        spec, rnd = self.spec, self.random
        x, y, h = (float(v) for v in self.road.point(spec.start_s))
        offset = rnd.uniform(-spec.start_offset, spec.start_offset)
        speed = rnd.uniform(*spec.start_speed)
        physics.set_state(x - offset * math.sin(h), y + offset * math.cos(h), h, speed)
        physics.data.userdata[:2] = 0.0
        self.off_road_events = 0
        self.resets = 0
        self._s = spec.start_s
        self._off_road = False
        self._update_road_state(physics)
        self._left_road = self._off_road
        super().initialize_episode(physics)

    def before_step(self, action, physics):
        physics.set_command(float(action[0]), float(action[1]))

    def after_step(self, physics):
        self._update_road_state(physics)
        # Reported off-road for this step even when the car is put back at once.
        self._left_road = self._off_road
        if self._off_road and self.spec.reset_off_road:
            x, y, h = (float(v) for v in self.road.point(self._s))
            speed = min(physics.body_velocity()[0], self.spec.reset_speed)
            physics.set_state(x, y, h, max(speed, 0.0))
            mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
            self.resets += 1
            self._update_road_state(physics)
        super().after_step(physics)

    def _update_road_state(self, physics):
        x, y, _ = physics.data.qpos[:3]
        self._s, self._offset = self.road.project(x, y, s_hint=self._s)
        off = abs(self._offset) > self.max_offset
        if off and not self._off_road:
            self.off_road_events += 1
        self._off_road = off

    def get_observation(self, physics):
        spec = self.spec
        x, y, yaw = physics.pose()
        obs = collections.OrderedDict()
        obs["body_velocity"] = physics.body_velocity()
        obs["command"] = physics.command()
        obs["preview"] = self.road.preview(x, y, yaw, self._s, spec.preview_points,
                                           spec.preview_spacing)
        obs["curvature_ahead"] = self.road.curvature_ahead(self._s, spec.curvature_points,
                                                           spec.curvature_spacing)
        obs["pose"] = np.array([x, y, yaw])
        obs["s"] = np.float64(self._s)
        obs["lateral_offset"] = np.float64(self._offset)
        obs["heading_error"] = np.float64(self.road.heading_error(yaw, self._s))
        obs["off_road"] = np.bool_(self._left_road)
        return obs

    def get_reward(self, physics):
        return 0.0 if self._left_road else 1.0

    def get_termination(self, physics):
        return 1.0 if self._s >= self.road.length else None


def make_environment(road: Road, car: CarSpec = CarSpec(), task: TaskSpec = TaskSpec(),
                     seed=None, time_limit: float = float("inf")) -> control.Environment:
    """A dm_control environment driving `road`; `seed` seeds the task's start state."""
    physics = CarPhysics.from_spec(car)
    return control.Environment(physics, DrivingTask(road, car, task, random=seed),
                               time_limit=time_limit, n_sub_steps=car.n_sub_steps,
                               legacy_step=False)
