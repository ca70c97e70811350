"""A stochastic teleoperator for the ORU exchange: hand-controller commands from observations.

The operator moves in minimum-jerk sub-movements (bell-shaped velocity), each planned
from the measured end-effector height toward a target with size-dependent motor noise,
separated by reaction pauses; between the task's phases (down, grasp, unscrew, up)
there are short pauses. Three qualities of operation (paper 001, section 4.2):

- smooth: one primary sub-movement that slightly undershoots, then small corrections;
- sluggish: lower peak speed, the distance split over several sub-movements, extra
  hesitation pauses (also while grasping and unscrewing), so longer operations;
- mistaken: smooth, but with planted mistaken commands: a brief wrong-direction
  sub-movement in the middle of a move, or an overshoot of the lift target, each
  followed by a correction. Their onsets are recorded.

The operator knows nothing of MuJoCo: it reads an observation mapping with
"end_effector_position", "jaw_closure" and "released" and returns (vz, grip, drive).
"""

import dataclasses

import numpy as np

QUALITIES = ("smooth", "sluggish", "mistaken")
PHASES = ("down", "grasp", "unscrew", "up")
# Where a mistake may be planted: an overshoot going down would drive the tool into
# the unit, so overshoots are planted on the lift only.
MISTAKE_SLOTS = (("down", "wrong_direction"), ("up", "wrong_direction"), ("up", "overshoot"))


def _check_range(name, value, low=0.0, integer=False):
    if len(value) != 2 or not value[0] <= value[1] or value[0] < low:
        raise ValueError(f"OperatorParams.{name} must be a (low, high) pair with "
                         f"{low} <= low <= high, got {value!r}")
    if integer and not all(float(v).is_integer() for v in value):
        raise ValueError(f"OperatorParams.{name} must hold integers, got {value!r}")


@dataclasses.dataclass(frozen=True)
class OperatorParams:
    """Everything random about the operator. Lengths in m, speeds in m/s, times in s.

    quality_mix: probabilities of (smooth, sluggish, mistaken).
    peak_speed: peak speed of a smooth primary sub-movement; peak_speed_jitter: its
        relative spread (uniform, +-).
    primary_fraction: share of the distance a primary sub-movement aims at (humans
        undershoot, then correct).
    amplitude_noise: relative s.d. of a sub-movement's amplitude (noise grows with size).
    velocity_noise: relative s.d. of the commanded velocity, smoothed over
        velocity_noise_time.
    min_submovement_time: shortest sub-movement; correction_speed: peak speed of
        corrective sub-movements.
    position_tolerance: the operator stops correcting inside this band.
    max_submovements: corrective sub-movements allowed per move.
    reaction_time: pause between sub-movements; phase_pause: pause before each phase.
    jaw_closed: jaw closure (0-1) at which the operator sees the grasp as made.
    sluggish_speed_factor: peak-speed multiplier when sluggish; sluggish_submovements:
        how many sub-movements a sluggish move is split into; hesitation_probability,
        hesitation_time: chance and length of an extra pause at each gap when sluggish.
    mistakes_per_operation: how many mistakes a mistaken operation carries (at most 3,
        one per slot of MISTAKE_SLOTS).
    wrong_direction_distance, wrong_direction_time: size and length of a wrong-way
        sub-movement; mistake_position: where in a move (fraction of the distance)
        the wrong-way command comes; overshoot_distance: how far past the lift target.
    """

    quality_mix: tuple = (0.6, 0.2, 0.2)
    peak_speed: float = 0.18
    peak_speed_jitter: float = 0.1
    primary_fraction: float = 0.95
    amplitude_noise: float = 0.02
    velocity_noise: float = 0.03
    velocity_noise_time: float = 0.1
    min_submovement_time: float = 0.3
    correction_speed: float = 0.05
    position_tolerance: float = 0.003
    max_submovements: int = 6
    reaction_time: tuple = (0.15, 0.3)
    phase_pause: tuple = (0.3, 0.6)
    jaw_closed: float = 0.95
    sluggish_speed_factor: float = 0.55
    sluggish_submovements: tuple = (2, 4)
    hesitation_probability: float = 0.5
    hesitation_time: tuple = (0.4, 1.0)
    mistakes_per_operation: tuple = (1, 2)
    wrong_direction_distance: tuple = (0.01, 0.03)
    wrong_direction_time: tuple = (0.3, 0.5)
    mistake_position: tuple = (0.3, 0.6)
    overshoot_distance: tuple = (0.03, 0.06)

    def __post_init__(self):
        mix = np.asarray(self.quality_mix, dtype=float)
        if mix.shape != (3,) or (mix < 0).any() or not np.isclose(mix.sum(), 1.0):
            raise ValueError("OperatorParams.quality_mix must be 3 non-negative "
                             f"probabilities summing to 1, got {self.quality_mix!r}")
        for name in ("peak_speed", "min_submovement_time", "correction_speed",
                     "position_tolerance", "velocity_noise_time"):
            if getattr(self, name) <= 0:
                raise ValueError(f"OperatorParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("peak_speed_jitter", "amplitude_noise", "velocity_noise"):
            if not 0 <= getattr(self, name) < 0.5:
                raise ValueError(f"OperatorParams.{name} must be in [0, 0.5), "
                                 f"got {getattr(self, name)!r}")
        for name in ("primary_fraction", "jaw_closed", "sluggish_speed_factor"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"OperatorParams.{name} must be in (0, 1], "
                                 f"got {getattr(self, name)!r}")
        if not 0 <= self.hesitation_probability <= 1:
            raise ValueError("OperatorParams.hesitation_probability must be in [0, 1], "
                             f"got {self.hesitation_probability!r}")
        if self.max_submovements < 1:
            raise ValueError(f"OperatorParams.max_submovements must be >= 1, "
                             f"got {self.max_submovements!r}")
        for name in ("reaction_time", "phase_pause", "hesitation_time",
                     "wrong_direction_distance", "wrong_direction_time", "overshoot_distance"):
            _check_range(name, getattr(self, name))
        _check_range("sluggish_submovements", self.sluggish_submovements, 1, integer=True)
        _check_range("mistakes_per_operation", self.mistakes_per_operation, 1, integer=True)
        if self.mistakes_per_operation[1] > len(MISTAKE_SLOTS):
            raise ValueError(f"OperatorParams.mistakes_per_operation must be at most "
                             f"{len(MISTAKE_SLOTS)}, got {self.mistakes_per_operation!r}")
        _check_range("mistake_position", self.mistake_position)
        if self.mistake_position[1] >= self.primary_fraction:
            raise ValueError("OperatorParams.mistake_position must end before "
                             f"primary_fraction ({self.primary_fraction!r}), "
                             f"got {self.mistake_position!r}")


def minimum_jerk_velocity(distance, duration, sample_rate):
    """Velocity samples of a minimum-jerk movement; they sum to `distance` exactly.

    v(s) = 30 s^2 (1 - s)^2 distance / duration with s = t / duration, sampled at the
    middle of each sample period (zero-order hold between samples).
    """
    n = max(1, int(round(duration * sample_rate)))
    s = (np.arange(n) + 0.5) / n
    shape = s**2 * (1.0 - s) ** 2
    return distance * sample_rate * shape / shape.sum()


class Operator:
    """One operation's operator: call `act(observation)` once per sample until it is done.

    quality: one of QUALITIES; rng: numpy Generator (all randomness comes from it);
    sample_rate: Hz of the hand-controller signal; grasp_height, lift_height: the Z
    targets (m) of the down and up moves.
    """

    def __init__(self, params, quality, rng, sample_rate, grasp_height, lift_height):
        if quality not in QUALITIES:
            raise ValueError(f"quality must be one of {QUALITIES}, got {quality!r}")
        self.params = params
        self.quality = quality
        self.rng = rng
        self.sample_rate = sample_rate
        self.targets = {"down": grasp_height, "up": lift_height}
        self.phase = PHASES[0]
        self.mistake_onsets = []
        self.done = False
        self._sample = 0
        self._observation = None
        self._grip = 0.0
        self._noise = 0.0
        self._mistakes = self._plant_mistakes()
        self._script = self._operation()

    def _plant_mistakes(self):
        if self.quality != "mistaken":
            return set()
        low, high = self.params.mistakes_per_operation
        count = int(self.rng.integers(low, high + 1))
        chosen = self.rng.choice(len(MISTAKE_SLOTS), size=count, replace=False)
        return {MISTAKE_SLOTS[i] for i in chosen}

    def act(self, observation):
        """The command (vz, grip, drive) for this sample, or None once the operation is over."""
        self._observation = observation
        try:
            command = next(self._script)
        except StopIteration:
            self.done = True
            return None
        self._sample += 1
        return np.array(command, dtype=float)

    @property
    def phase_index(self):
        return PHASES.index(self.phase)

    def _z(self):
        return float(self._observation["end_effector_position"][2])

    def _uniform(self, bounds):
        return float(self.rng.uniform(*bounds))

    # The script: generators that yield one (vz, grip, drive) per sample.

    def _operation(self):
        yield from self._move("down")
        yield from self._grasp()
        yield from self._unscrew()
        yield from self._move("up")
        yield from self._pause(self._uniform(self.params.phase_pause))

    def _pause(self, duration, drive=0.0):
        for _ in range(int(round(duration * self.sample_rate))):
            yield 0.0, self._grip, drive

    def _gap(self, base_range):
        """A pause: base length, plus a hesitation when sluggish."""
        duration = self._uniform(base_range)
        if self.quality == "sluggish" and self.rng.random() < self.params.hesitation_probability:
            duration += self._uniform(self.params.hesitation_time)
        yield from self._pause(duration)

    def _submovement(self, distance, peak_speed, onset_at=None):
        """One minimum-jerk sub-movement; marks a mistake onset where its path passes onset_at."""
        p = self.params
        distance *= 1.0 + p.amplitude_noise * self.rng.standard_normal()
        duration = max(1.875 * abs(distance) / peak_speed, p.min_submovement_time)
        velocity = minimum_jerk_velocity(distance, duration, self.sample_rate)
        if onset_at is not None:
            travelled = np.cumsum(velocity) / self.sample_rate
            passed = np.flatnonzero(np.abs(travelled) >= abs(onset_at))
            self.mistake_onsets.append(self._sample + int(passed[0] if passed.size else 0))
        decay = np.exp(-1.0 / (p.velocity_noise_time * self.sample_rate))
        for v in velocity:
            # Signal-dependent motor noise, low-passed so the command stays hand-like.
            self._noise = decay * self._noise + np.sqrt(1 - decay**2) * self.rng.standard_normal()
            yield v * (1.0 + p.velocity_noise * self._noise), self._grip, 0.0

    def _peak_speed(self):
        p = self.params
        speed = p.peak_speed * (1.0 + self._uniform((-p.peak_speed_jitter, p.peak_speed_jitter)))
        return speed * (p.sluggish_speed_factor if self.quality == "sluggish" else 1.0)

    def _move(self, phase):
        """Move the tool to the phase's Z target: primary sub-movement(s), then corrections."""
        p = self.params
        self.phase = phase
        yield from self._gap(p.phase_pause)
        target = self.targets[phase]
        start = self._z()
        direction = np.sign(target - start)
        distance = abs(target - start)
        # Way-points (as fractions of the distance) of the planned primary sub-movements.
        if self.quality == "sluggish":
            low, high = p.sluggish_submovements
            n = int(self.rng.integers(low, high + 1))
            waypoints = list(np.cumsum(self.rng.dirichlet(np.ones(n))) * p.primary_fraction)
        else:
            waypoints = [p.primary_fraction]
        if (phase, "wrong_direction") in self._mistakes:
            waypoints.insert(0, self._uniform(p.mistake_position))
        overshoot = (phase, "overshoot") in self._mistakes
        if overshoot:
            waypoints[-1] = 1.0 + self._uniform(p.overshoot_distance) / distance
        speed = self._peak_speed()
        for k, fraction in enumerate(waypoints):
            if k:
                yield from self._gap(p.reaction_time)
            if k == 1 and (phase, "wrong_direction") in self._mistakes:
                self.mistake_onsets.append(self._sample)
                yield from self._submovement(
                    -direction * self._uniform(p.wrong_direction_distance), speed)
                yield from self._gap(p.reaction_time)
            remaining = start + direction * fraction * distance - self._z()
            last = overshoot and k == len(waypoints) - 1
            yield from self._submovement(
                remaining, speed, onset_at=(target - self._z()) if last else None)
        for _ in range(p.max_submovements):
            error = target - self._z()
            if abs(error) <= p.position_tolerance:
                break
            yield from self._gap(p.reaction_time)
            yield from self._submovement(error, p.correction_speed)

    def _grasp(self):
        self.phase = "grasp"
        yield from self._gap(self.params.phase_pause)
        self._grip = 1.0
        while float(self._observation["jaw_closure"][0]) < self.params.jaw_closed:
            yield 0.0, self._grip, 0.0

    def _unscrew(self):
        """Drive until the hold-down lets go (the operator watches for it), then stop."""
        p = self.params
        self.phase = "unscrew"
        yield from self._gap(p.reaction_time)
        interrupted = (self.quality == "sluggish"
                       and self.rng.random() < p.hesitation_probability)
        driven = 0
        while not float(self._observation["released"][0]):
            if interrupted and driven == int(0.5 * self.sample_rate):
                yield from self._pause(self._uniform(p.hesitation_time))
            driven += 1
            yield 0.0, self._grip, 1.0
        yield from self._pause(self._uniform(p.reaction_time), drive=1.0)
