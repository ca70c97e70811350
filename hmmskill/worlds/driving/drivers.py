"""Synthetic drivers standing in for paper 000's two subjects, Oliver and Stan.

Both are built from standard human-driver models and see only what a driver sees: the
body-frame preview of the road median, the curvature coming up, and their own motion.

- Perception: every decision uses the observation from `reaction_delay` s ago.
- Steering, two-point preview (after Salvucci and Gray, 2004): with theta the visual
  angle of the median point at a given distance,
  `delta* = 2 (L + K v^2) / d_far * theta_far + near_gain * theta_near`.
  The far point, at `d_far = far_time * v`, with pure-pursuit geometry, anticipates
  the curve and corrects lane position and heading; `K` is the driver's learnt sense
  of the car's understeer (rad per m/s^2 of lateral acceleration), without which the
  car would settle to the outside of every curve. The near point adds quick
  compensatory correction.
- Speed choice: the highest speed from which the driver could slow, at
  `decel_plan`, to `sqrt(a_lat_max / |curvature|)` at every curve point in view,
  capped at `cruise_speed`.
- Motor output: Gaussian noise with a standard deviation growing with the size of the
  command (`noise_base + noise_gain * |command|`), then a first-order neuromuscular
  lag (`steer_lag`, `pedal_lag`). With `noise_time` > 0 the noise is slow (an
  Ornstein-Uhlenbeck process of that correlation time, one per control): a smooth
  driver's error drifts rather than jitters. With 0 it is drawn afresh for each command.

The styles differ in how commands are issued:

- "continuous" steering and "proportional" pedal (Stan): the command tracks its target
  every step, through long lags, with a low lateral-acceleration limit.
- "intermittent" steering (Oliver): the wheel is held until the target leaves a dead
  band, then a quick ballistic correction (`correction_time`) moves it to a noisy
  version of the target; a refractory period separates corrections. "bang_bang"
  pedal: full throttle or hard braking, switched with hysteresis on the speed error.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, fields, replace

import numpy as np

STEERING_MODES = ("continuous", "intermittent")
PEDAL_MODES = ("proportional", "bang_bang")


@dataclass(frozen=True)
class DriverParams:
    """Every parameter of a synthetic driver (SI units: s, m, rad, N, m/s, m/s^2).

    `wheelbase` and `understeer` are the driver's sense of the car in the far-point
    geometry; `speed_gain` (N per m/s) is the proportional pedal's response to a
    speed error; `throttle_max` and `brake_max` bound the pedal (the bang-bang levels).
    """

    steering_mode: str = "continuous"
    pedal_mode: str = "proportional"
    reaction_delay: float = 0.2
    steer_lag: float = 0.15
    pedal_lag: float = 0.4
    far_time: float = 1.6
    far_min: float = 15.0
    near_time: float = 0.35
    near_min: float = 6.0
    near_gain: float = 0.03
    wheelbase: float = 2.8
    understeer: float = 0.0035
    cruise_speed: float = 22.0
    a_lat_max: float = 2.5
    decel_plan: float = 1.5
    speed_gain: float = 750.0
    throttle_max: float = 2500.0
    brake_max: float = 3000.0
    speed_hysteresis: float = 1.0
    dead_band: float = 0.006
    correction_time: float = 0.1
    refractory: float = 0.25
    noise_base_steer: float = 0.001
    noise_gain_steer: float = 0.03
    noise_base_pedal: float = 30.0
    noise_gain_pedal: float = 0.05
    noise_time: float = 1.0

    def __post_init__(self):
        if self.steering_mode not in STEERING_MODES:
            raise ValueError(f"DriverParams.steering_mode must be one of {STEERING_MODES}, "
                             f"got {self.steering_mode!r}")
        if self.pedal_mode not in PEDAL_MODES:
            raise ValueError(f"DriverParams.pedal_mode must be one of {PEDAL_MODES}, "
                             f"got {self.pedal_mode!r}")
        positive = ("far_time", "far_min", "near_time", "near_min", "cruise_speed",
                    "wheelbase", "a_lat_max", "decel_plan", "speed_gain", "throttle_max", "brake_max",
                    "correction_time")
        non_negative = ("reaction_delay", "steer_lag", "pedal_lag", "near_gain", "understeer",
                        "speed_hysteresis", "dead_band", "refractory", "noise_base_steer",
                        "noise_gain_steer", "noise_base_pedal", "noise_gain_pedal",
                        "noise_time")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"DriverParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in non_negative:
            if not getattr(self, name) >= 0:
                raise ValueError(f"DriverParams.{name} must be >= 0, got {getattr(self, name)!r}")


PRESETS = {
    "stan": DriverParams(),
    "oliver": DriverParams(
        steering_mode="intermittent",
        pedal_mode="bang_bang",
        reaction_delay=0.2,
        steer_lag=0.05,
        pedal_lag=0.1,
        far_time=1.2,
        cruise_speed=27.0,
        a_lat_max=3.5,
        decel_plan=3.0,
        throttle_max=4000.0,
        brake_max=6000.0,
        speed_hysteresis=1.5,
        dead_band=0.004,
        correction_time=0.1,
        refractory=0.3,
        noise_base_steer=0.002,
        noise_gain_steer=0.15,
        noise_base_pedal=100.0,
        noise_gain_pedal=0.1,
        noise_time=0.0,
    ),
}


def driver_preset(name: str, **overrides) -> DriverParams:
    """The parameters of the named driver ("oliver" or "stan"), optionally changed."""
    if name not in PRESETS:
        raise ValueError(f"unknown driver preset name {name!r}; choose from {sorted(PRESETS)}")
    known = {f.name for f in fields(DriverParams)}
    unknown = set(overrides) - known
    if unknown:
        raise ValueError(f"unknown DriverParams field(s) {sorted(unknown)}")
    return replace(PRESETS[name], **overrides)


def _angle_at(preview: np.ndarray, distance: float) -> float:
    """Visual angle of the median point `distance` m from the driver's eye (rad)."""
    ranges = np.hypot(preview[:, 0], preview[:, 1])
    d = min(max(distance, ranges[0]), ranges[-1])
    x = np.interp(d, ranges, preview[:, 0])
    y = np.interp(d, ranges, preview[:, 1])
    return math.atan2(y, x)


class Driver:
    """A synthetic human driver: a stateful, stochastic controller.

    Call `reset(rng)` before a drive, then `driver(observation) -> (delta, pedal)`
    once per control step of `dt` s (the car's control timestep, 50 Hz by default).
    """

    def __init__(self, params: DriverParams, dt: float = 0.02):
        self.params = params
        self.dt = dt
        self._delay_steps = int(round(params.reaction_delay / dt))
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._seen = collections.deque(maxlen=self._delay_steps + 1)
        self._delta = 0.0
        self._pedal = 0.0
        self._noise = {"steer": 0.0, "pedal": 0.0}  # unit OU states
        # Intermittent steering: the held wheel angle and the correction in progress.
        self._hold = 0.0
        self._from = 0.0
        self._since_correction = math.inf
        # Bang-bang pedal: True while on the throttle, the level held since the switch.
        self._throttle = True
        self._level = None

    def __call__(self, observation) -> tuple[float, float]:
        self._seen.append(observation)
        obs = self._seen[0]  # the oldest kept: `reaction_delay` s ago once the buffer is full
        p = self.params
        v = max(float(obs["body_velocity"][0]), 1.0)
        preview = obs["preview"]
        d_far = max(p.far_min, p.far_time * v)
        d_near = max(p.near_min, p.near_time * v)
        target = (2.0 * (p.wheelbase + p.understeer * v * v) / d_far * _angle_at(preview, d_far)
                  + p.near_gain * _angle_at(preview, d_near))
        steer_cmd = self._steer(target)
        pedal_cmd = self._pedal_target(v, self._target_speed(obs["curvature_ahead"]))
        self._delta = self._lag(self._delta, steer_cmd, p.steer_lag)
        self._pedal = self._lag(self._pedal, pedal_cmd, p.pedal_lag)
        return self._delta, self._pedal

    def _lag(self, state, command, tau):
        """One step of a first-order lag (forward Euler; a lag under a step passes through)."""
        return state + min(1.0, self.dt / tau) * (command - state) if tau > 0 else command

    def _noisy(self, command, base, gain, channel):
        """`command` plus motor noise of standard deviation base + gain * |command|."""
        tau = self.params.noise_time
        if tau > 0:
            a = min(1.0, self.dt / tau)
            z = (1.0 - a) * self._noise[channel] + math.sqrt(a * (2.0 - a)) * self._rng.normal()
            self._noise[channel] = z
        else:
            z = self._rng.normal()
        return command + (base + gain * abs(command)) * z

    def _steer(self, target: float) -> float:
        p = self.params
        if p.steering_mode == "continuous":
            return self._noisy(target, p.noise_base_steer, p.noise_gain_steer, "steer")
        self._since_correction += self.dt
        if self._since_correction < p.correction_time:
            frac = self._since_correction / p.correction_time
            return self._from + frac * (self._hold - self._from)
        if self._since_correction >= p.refractory and abs(target - self._hold) > p.dead_band:
            # A ballistic correction: its endpoint is noisy in proportion to its size.
            self._from = self._hold
            step = target - self._hold
            self._hold = self._hold + self._noisy(step, p.noise_base_steer, p.noise_gain_steer,
                                                  "steer")
            self._since_correction = 0.0
            return self._from
        return self._hold

    def _target_speed(self, curvature_ahead: np.ndarray) -> float:
        p = self.params
        distance, k = curvature_ahead[:, 0], np.maximum(np.abs(curvature_ahead[:, 1]), 1e-6)
        v_curve = np.sqrt(p.a_lat_max / k)
        v_allowed = np.sqrt(v_curve ** 2 + 2.0 * p.decel_plan * distance)
        return min(p.cruise_speed, float(v_allowed.min()))

    def _pedal_target(self, v: float, v_target: float) -> float:
        p = self.params
        error = v_target - v
        if p.pedal_mode == "proportional":
            wanted = min(max(p.speed_gain * error, -p.brake_max), p.throttle_max)
            return self._noisy(wanted, p.noise_base_pedal, p.noise_gain_pedal, "pedal")
        switch = (self._throttle and error < -p.speed_hysteresis) or (
            not self._throttle and error > p.speed_hysteresis)
        if switch or self._level is None:
            self._throttle = error >= 0 if self._level is None else not self._throttle
            level = p.throttle_max if self._throttle else -p.brake_max
            self._level = self._noisy(level, p.noise_base_pedal, p.noise_gain_pedal, "pedal")
        return self._level


def make_driver(name_or_params) -> Driver:
    """A driver from a preset name ("oliver", "stan") or a `DriverParams`."""
    params = driver_preset(name_or_params) if isinstance(name_or_params, str) else name_or_params
    return Driver(params)
