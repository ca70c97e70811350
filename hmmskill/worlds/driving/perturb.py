"""Perturbed demonstrations: the executed command differs from the one the driver chose.

Behaviour cloning drifts into states no demonstration visited (compounding error), and a
model that has never seen a recovery cannot make one. The remedy used with people in
simulators is to perturb the car while they drive and record their corrections (DART,
Laskey et al. 2017): the car executes a disturbed command, the driver keeps driving on
what the car does, and the training label is the command the driver chose. The kinds
of disturbance, each a setting of :class:`Perturbation` (all off by default):

- motor noise (DART): slow Ornstein-Uhlenbeck noise of `steer_noise` rad and
  `pedal_noise` N standard deviation and `noise_time` s correlation time, added to the
  executed command;
- swerves: at a rate of `swerve_rate` per minute the steering is held at a random angle
  up to `swerve_angle` rad for `swerve_time` s, and the driver brings the car back into
  the lane;
- stops: at a rate of `stop_rate` per minute the car is stopped at once and held
  there for `stop_hold` s by a brake of up to `stop_brake` N (uniform, one level per
  stop) that overrides the driver's pedal; the driver then pulls away;
- stops while braking: at a rate of `brake_stop_rate` per minute of the driver's own
  braking (chosen pedal < 0), the same stop: the error of a learned driver that brakes
  harder than its driver before a curve and comes to a standstill there, where the
  driver would have slowed and driven on;
- throttle surges: at a rate of `surge_rate` per minute the executed pedal is held at
  `surge_pedal` N for `surge_time` s (a stuck throttle) whatever the driver chooses; the
  car runs faster than the driver wants, into the next curve as like as not, and the
  labels show the driver braking against a throttle: the switch from throttle to brake
  that a learned driver makes late, where a bang-bang pedal shows it once in many rows;
- speed drops: at a rate of `drop_rate` per minute the car loses most of its speed at
  once (multiplied by a factor uniform in [0, `drop_to`]), as after a collision with a
  soft obstacle, and the driver accelerates back to speed.

Stops show a model the state where learned drivers otherwise stay: standing, with the
brake as the previous command, where the driver would accelerate. The stop is immediate
rather than braked down from speed because braking from speed against the driver's
wish would show "brake, then throttle" at every speed, and models trained on that
brake too little before curves (they drove faster than their driver and left the
road more often: docs/notebook/results_2026-12-18.md). A drop keeps the driver's own commands throughout.

The perturbation never sees the road: it acts on the command stream and on the car's
speed only, so a log of a perturbed drive holds both what the car did (`delta`,
`pedal`) and what the driver wanted (`label_delta`, `label_pedal`, see :mod:`.drive`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Perturbation:
    """Settings of the disturbances of a demonstration drive (SI units; rates per minute)."""

    steer_noise: float = 0.0
    pedal_noise: float = 0.0
    noise_time: float = 0.5
    swerve_rate: float = 0.0
    swerve_angle: float = 0.05
    swerve_time: float = 0.5
    stop_rate: float = 0.0
    stop_brake: float = 6000.0
    stop_hold: float = 2.0
    brake_stop_rate: float = 0.0
    surge_rate: float = 0.0
    surge_time: float = 2.0
    surge_pedal: float = 4000.0
    drop_rate: float = 0.0
    drop_to: float = 0.3

    def __post_init__(self):
        for name in ("steer_noise", "pedal_noise", "swerve_rate", "stop_rate", "stop_hold",
                     "swerve_angle", "drop_rate", "brake_stop_rate", "surge_rate"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"Perturbation.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("noise_time", "swerve_time", "stop_brake", "surge_time", "surge_pedal"):
            if not getattr(self, name) > 0:
                raise ValueError(f"Perturbation.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 <= self.drop_to <= 1:
            raise ValueError(f"Perturbation.drop_to must be in [0, 1], got {self.drop_to!r}")

    @property
    def active(self) -> bool:
        return (self.steer_noise > 0 or self.pedal_noise > 0 or self.swerve_rate > 0
                or self.stop_rate > 0 or self.brake_stop_rate > 0 or self.drop_rate > 0
                or self.surge_rate > 0)


class Perturber:
    """Turns the driver's chosen command into the executed one, step by step.

    ``reset(rng)`` before a drive; ``perturber(command) -> executed`` once per control
    step of ``dt`` s; then ``speed_factor()``: the factor to multiply the car's velocity
    by at this step (1 but where a stop or a speed drop begins).
    """

    def __init__(self, spec: Perturbation, dt: float):
        self.spec = spec
        self.dt = dt
        self.reset(np.random.default_rng(0))

    def reset(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._noise = np.zeros(2)
        self._swerve_left = 0.0   # seconds of the current swerve still to go
        self._swerve_delta = 0.0
        self._stop = 0.0          # seconds of the current stop still to go
        self._stop_brake = 0.0
        self._surge_left = 0      # steps of the current throttle surge still to go
        self._factor = 1.0        # the speed factor of this step

    def _event(self, rate_per_minute: float) -> bool:
        return rate_per_minute > 0 and self._rng.random() < rate_per_minute * self.dt / 60.0

    def __call__(self, command) -> tuple[float, float]:
        spec, dt = self.spec, self.dt
        delta, pedal = float(command[0]), float(command[1])
        braking = pedal < 0
        # Slow motor noise, an OU process of unit variance per channel.
        a = min(1.0, dt / spec.noise_time)
        self._noise = (1 - a) * self._noise + math.sqrt(a * (2 - a)) * self._rng.normal(size=2)
        delta += spec.steer_noise * self._noise[0]
        pedal += spec.pedal_noise * self._noise[1]
        if self._swerve_left <= 0 and self._event(spec.swerve_rate):
            self._swerve_left = spec.swerve_time
            self._swerve_delta = self._rng.uniform(-spec.swerve_angle, spec.swerve_angle)
        if self._swerve_left > 0:
            self._swerve_left -= dt
            delta = self._swerve_delta
        if self._surge_left <= 0 and self._event(spec.surge_rate):
            self._surge_left = max(1, round(spec.surge_time / dt))
        if self._surge_left > 0:
            self._surge_left -= 1
            pedal = spec.surge_pedal
        self._factor = 1.0
        if self._stop <= 0 and (self._event(spec.stop_rate)
                                or (braking and self._event(spec.brake_stop_rate))):
            self._stop = spec.stop_hold
            self._stop_brake = self._rng.uniform(0.0, spec.stop_brake)
            self._factor = 0.0
        elif self._event(spec.drop_rate):
            self._factor = float(self._rng.uniform(0.0, spec.drop_to))
        if self._stop > 0:
            self._stop -= dt
            pedal = -self._stop_brake
        return delta, pedal

    def speed_factor(self) -> float:
        return self._factor
