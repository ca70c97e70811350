"""Drives on a road, their logs, and the learned-model driver of paper 000, section 3.

Timing convention (50 Hz): row k of a `DriveLog` holds the state observed at t[k]
and the command (delta[k], pedal[k]) applied from t[k] to t[k+1]. The paper's model
maps the current and previous states, the previous command and the road preview at
step k to the command of the next step, which in this convention is
`(delta[k], pedal[k])` given `command[k-1]`.

A drive's training label at step k, `(label_delta[k], label_pedal[k])`, is the command
the demonstrator chose there. It equals the applied command unless the drive was
perturbed (`.perturb`: the car executed a disturbed command, DART) or labelled by
another controller than the one driving (DAgger: the model drives, the driver labels).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields

import numpy as np

from hmmskill.io.progress import progress
from hmmskill.worlds.driving import _compiled
from hmmskill.worlds.driving.car import CarSpec, TaskSpec, make_environment
from hmmskill.worlds.driving.drivers import Driver
from hmmskill.worlds.driving.perturb import Perturbation, Perturber
from hmmskill.worlds.driving.road import Road

ENGINES = ("auto", "compiled", "dm_control")
#: control steps per call of the compiled loop (about 0.1 s), between progress updates
_CHUNK = 5000


@dataclass
class DriveLog:
    """A drive as 50 Hz arrays (length n) plus its event counts.

    `preview` is (n, 15, 2): body-frame (forward, left) median points. `off_road[k]`
    is True when the step that led to row k ended off the road (with resets on, row k
    then already holds the car put back). `off_road_events` counts transitions into
    the off-road state; `resets` counts put-backs on the road.
    `wall_time` is the seconds the drive took to simulate, controller included.
    """

    t: np.ndarray
    delta: np.ndarray
    pedal: np.ndarray
    omega: np.ndarray
    v_xi: np.ndarray
    v_eta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    s: np.ndarray
    lateral_offset: np.ndarray
    heading_error: np.ndarray
    preview: np.ndarray
    off_road: np.ndarray
    label_delta: np.ndarray
    label_pedal: np.ndarray
    off_road_events: int
    resets: int
    wall_time: float

    def __len__(self) -> int:
        return int(self.t.size)

    def to_arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """Every field as a numpy array (for caches and files; no pickle)."""
        return {prefix + f.name: np.asarray(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "") -> "DriveLog":
        """Inverse of `to_arrays`."""
        values = {f.name: arrays[prefix + f.name] for f in fields(cls)}
        for name in ("off_road_events", "resets"):
            values[name] = int(values[name])
        values["wall_time"] = float(values["wall_time"])
        return cls(**values)

    @property
    def states(self) -> np.ndarray:
        """(n, 3) states {v_xi, v_eta, omega}, the paper's state vector."""
        return np.stack([self.v_xi, self.v_eta, self.omega], axis=1)

    @property
    def commands(self) -> np.ndarray:
        """(n, 2) applied commands {delta, P}."""
        return np.stack([self.delta, self.pedal], axis=1)

    @property
    def labels(self) -> np.ndarray:
        """(n, 2) commands {delta, P} the demonstrator chose (the training targets)."""
        return np.stack([self.label_delta, self.label_pedal], axis=1)


def drive(road: Road, controller, n_steps: int, seed, car: CarSpec = CarSpec(),
          task: TaskSpec = TaskSpec(), perturbation: Perturbation | None = None,
          labeller=None, engine: str = "auto") -> DriveLog:
    """Drive `road` for `n_steps` control steps (fewer if the road ends first).

    `controller` has `reset(rng)` and `__call__(observation) -> (delta, pedal)`, and
    optionally `on_put_back()`, called when the task has just put the car back on the
    road (a teleport: a controller's memory of the states before it no longer applies).
    One seed fixes everything random: the start state and the controller's generator.

    With `perturbation` the car executes a disturbed version of the controller's
    command (and may lose speed at once) and the log's labels keep the controller's
    own (DART). With `labeller`, a
    second controller sees the same observations and its commands are the labels while
    `controller` drives (DAgger).

    `engine`: "dm_control" steps the dm_control environment from Python, for any
    controller (the reference); "compiled" runs the same steps in compiled code
    (`_compiled`, bitwise the same drive, several times faster) for a synthetic
    `Driver` or a `ModelDriver` over a `CascadeNetwork`, without a labeller; "auto"
    (the default) takes the compiled loop where it applies.
    """
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    unsupported = _not_compilable(controller, labeller)
    if engine == "compiled" and unsupported:
        raise ValueError(f"engine='compiled' cannot drive this: {unsupported}; "
                         f"use engine='dm_control'")
    task_seed, controller_seed, perturb_seed, labeller_seed = \
        np.random.SeedSequence(seed).generate_state(4)
    env = make_environment(road, car, task, seed=int(task_seed))
    controller.reset(np.random.default_rng(controller_seed))
    perturber = None
    if perturbation is not None and perturbation.active:
        perturber = Perturber(perturbation, car.control_timestep)
        perturber.reset(np.random.default_rng(perturb_seed))
    if labeller is not None:
        labeller.reset(np.random.default_rng(labeller_seed))
    start = time.perf_counter()
    timestep = env.reset()
    if engine != "dm_control" and not unsupported:
        return _drive_compiled(env, controller, n_steps, perturbation,
                               np.random.default_rng(perturb_seed), start)
    n_preview = task.preview_points
    cols = {name: np.empty(n_steps) for name in (
        "delta", "pedal", "omega", "v_xi", "v_eta", "x", "y", "yaw", "s",
        "lateral_offset", "heading_error", "label_delta", "label_pedal")}
    preview = np.empty((n_steps, n_preview, 2))
    off_road = np.empty(n_steps, dtype=bool)
    n = 0
    resets_seen = 0
    for k in progress(range(n_steps), desc="driving", unit="step"):
        obs = timestep.observation
        cols["v_eta"][k], cols["v_xi"][k], cols["omega"][k] = obs["body_velocity"]
        cols["x"][k], cols["y"][k], cols["yaw"][k] = obs["pose"]
        cols["s"][k] = obs["s"]
        cols["lateral_offset"][k] = obs["lateral_offset"]
        cols["heading_error"][k] = obs["heading_error"]
        preview[k] = obs["preview"]
        off_road[k] = obs["off_road"]
        if env.task.resets > resets_seen:
            resets_seen = env.task.resets
            getattr(controller, "on_put_back", lambda: None)()
        chosen = controller(obs)
        label = chosen if labeller is None else labeller(obs)
        executed = chosen if perturber is None else perturber(chosen)
        if perturber is not None and (factor := perturber.speed_factor()) != 1.0:
            v_eta, v_xi, omega = env.physics.body_velocity()
            env.physics.set_state(*env.physics.pose(), factor * v_eta, factor * v_xi,
                                  factor * omega)
        timestep = env.step(executed)
        cols["delta"][k], cols["pedal"][k] = env.physics.command()
        cols["label_delta"][k] = min(max(label[0], -car.steer_limit), car.steer_limit)
        cols["label_pedal"][k] = min(max(label[1], car.pedal_min), car.pedal_max)
        n = k + 1
        if timestep.last():
            break
    wall = time.perf_counter() - start
    dt = car.control_timestep
    env.physics.free()
    trimmed = {name: col[:n] for name, col in cols.items()}
    return DriveLog(t=dt * np.arange(n), preview=preview[:n], off_road=off_road[:n],
                    off_road_events=env.task.off_road_events, resets=env.task.resets,
                    wall_time=wall, **trimmed)


def _not_compilable(controller, labeller) -> str:
    """Why the compiled loop cannot run this drive ("" if it can)."""
    if labeller is not None:
        return "a labeller (DAgger) is given"
    if type(controller) is Driver:
        return ""
    if type(controller) is not ModelDriver:
        return f"the controller is a {type(controller).__name__}"
    if controller.keep_features:
        return "the ModelDriver keeps its features"
    if not callable(getattr(controller.model, "fast_path", None)):
        return f"the ModelDriver's model is a {type(controller.model).__name__}"
    return ""


def _drive_compiled(env, controller, n_steps: int, perturbation: Perturbation | None,
                    perturber_rng: np.random.Generator, start: float) -> DriveLog:
    """`drive`'s loop in compiled code, from the environment just reset."""
    physics, task = env.physics, env.task
    road, car, spec = task.road, task.car, task.spec
    data = physics.data.ptr
    ts = np.array([task._s, task._offset, task._off_road, task._left_road], dtype=float)
    counts = np.array([task.off_road_events, task.resets], dtype=np.int64)
    cols = np.empty((len(_compiled.COLUMNS), n_steps))
    preview = np.empty((n_steps, spec.preview_points, 2))
    off_road = np.empty(n_steps, dtype=bool)
    empty_f, empty_i = np.empty(0), np.empty(0, dtype=np.int64)
    if isinstance(controller, Driver):
        kind, (driver, modes, delay) = 0, _compiled.driver_settings(controller.params,
                                                                    controller.dt)
        driver_rng = controller._rng
        net = {"x": np.empty((2, 0)), "bias": np.empty(2), "codes": empty_i,
               "hidden": np.empty((0, 0)), "out": np.empty((2, 0))}
        n_prev_states, n_prev_commands = 0, 1
    else:
        kind, driver, modes, delay, driver_rng = 1, empty_f, empty_i, 0, perturber_rng
        net = controller.model.fast_path()
        n_prev_states, n_prev_commands = controller.n_prev_states, controller.n_prev_commands
    args = (physics.model.ptr._address, data._address, data.qpos, data.qvel,
            data.qfrc_applied, data.userdata,
            (road.segment_s, road.curvatures, road.segment_x, road.segment_y,
             road.segment_heading), road.lengths,
            _compiled.car_settings(car), car.n_sub_steps,
            _compiled.task_settings(spec, task.max_offset), spec.reset_off_road,
            spec.curvature_spacing * np.arange(spec.curvature_points), ts, counts,
            kind, driver, modes, delay, driver_rng,
            np.ascontiguousarray(net["x"]), net["bias"], net["codes"],
            np.ascontiguousarray(net["hidden"]), np.ascontiguousarray(net["out"]),
            n_prev_states, n_prev_commands,
            _compiled.perturbation_settings(perturbation, car.control_timestep),
            perturber_rng, cols, preview, off_road,
            *_compiled.new_state(n_steps, spec.curvature_points))
    loop = args[-1]
    with physics.check_invalid_state(), \
            progress(total=n_steps, desc="driving", unit="step") as bar:
        for first in range(0, n_steps, _CHUNK):
            ended = _compiled.run(*args, first, min(first + _CHUNK, n_steps))
            bar.update(int(loop[2]) - first)
            if ended:
                break
    n = int(loop[2])
    wall = time.perf_counter() - start
    physics.free()
    columns = {name: cols[i, :n].copy() for i, name in enumerate(_compiled.COLUMNS)}
    return DriveLog(t=car.control_timestep * np.arange(n), preview=preview[:n],
                    off_road=off_road[:n], off_road_events=int(counts[0]),
                    resets=int(counts[1]), wall_time=wall, **columns)


def _history_size(n_prev_states: int, n_prev_commands: int) -> int:
    if int(n_prev_states) != n_prev_states or n_prev_states < 0:
        raise ValueError(f"n_prev_states must be an integer >= 0, got {n_prev_states!r}")
    if int(n_prev_commands) != n_prev_commands or n_prev_commands < 1:
        raise ValueError(f"n_prev_commands must be an integer >= 1, got {n_prev_commands!r}")
    return max(n_prev_states, n_prev_commands)


def model_features(log: DriveLog, n_prev_states: int, n_prev_commands: int = 1):
    """Training pairs (X, Y) of paper 000's control-strategy model from a drive.

    Row j of X, for step k = j + max(n_prev_states, n_prev_commands):
    states {v_xi, v_eta, omega} at k, k-1, ..., k-n_prev_states; commands {delta, P}
    at k-1, ..., k-n_prev_commands; the preview at k flattened as (x1, y1, ..., x15, y15).
    Row j of Y is the label {delta, P} at k: the command the demonstrator chose, which
    is the applied one unless the drive was perturbed or labelled by another controller.
    """
    first = _history_size(n_prev_states, n_prev_commands)
    n = len(log)
    if n <= first:
        raise ValueError(f"a drive of {n} steps is too short for a history of {first}")
    states, commands = log.states, log.commands
    k = np.arange(first, n)
    parts = [states[k - lag] for lag in range(n_prev_states + 1)]
    parts += [commands[k - lag] for lag in range(1, n_prev_commands + 1)]
    parts.append(log.preview[k].reshape(k.size, -1))
    return np.concatenate(parts, axis=1), log.labels[k]


def jitter_previous_commands(X: np.ndarray, n_prev_states: int, scale,
                             rng: np.random.Generator, n_prev_commands: int = 1) -> np.ndarray:
    """A copy of training rows X (`model_features`) whose previous commands carry
    Gaussian noise of `scale` times each command column's standard deviation.

    `scale` is one number for both commands or a pair (delta, P).

    A model that reads its previous command learns from clean rows to copy it: a
    bang-bang pedal equals the previous pedal in all rows but the switches, so a
    network's small error at one step is copied at the next and grows (measured: its
    full throttle decays and the car slows to a standstill). With the input disturbed
    and the label still the driver's own command, the rows show the driver's command
    returning to its level from a nearby one: noise injection on the model's input,
    DART's idea without changing the drive.
    """
    _history_size(n_prev_states, n_prev_commands)
    scale = np.broadcast_to(np.asarray(scale, dtype=float), (2,))
    if not np.all(scale >= 0):
        raise ValueError(f"scale must be >= 0 (one number or a pair), got {scale.tolist()!r}")
    first = 3 * (n_prev_states + 1)
    cols = slice(first, first + 2 * n_prev_commands)
    out = np.array(X, dtype=float)
    if out.ndim != 2 or out.shape[1] < cols.stop:
        raise ValueError(f"X of shape {out.shape} has no previous commands at columns "
                         f"{first}..{cols.stop - 1}")
    block = out[:, cols]
    spread = np.tile(scale, n_prev_commands) * block.std(axis=0)
    out[:, cols] = block + spread * rng.standard_normal(block.shape)
    return out


class ModelDriver:
    """A controller that drives with a learned model `model.predict(X) -> (n, 2)`.

    It builds, from its own observation history, exactly the feature vector that
    `model_features` builds from a log, and calls the model's one-row fast path
    `predict_one(x)` where it has one. Until enough history exists (the first
    steps of a drive) the oldest state and command seen stand in for missing ones;
    before the first command, the observed command is the car's initial zero.
    `features` keeps every vector it built, for checking.
    """

    def __init__(self, model, n_prev_states: int, n_prev_commands: int = 1,
                 keep_features: bool = False):
        _history_size(n_prev_states, n_prev_commands)
        self.model = model
        self.n_prev_states = n_prev_states
        self.n_prev_commands = n_prev_commands
        self.keep_features = keep_features
        self.features: list[np.ndarray] = []

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the history (the model itself is deterministic; rng is unused)."""
        self._states: list[np.ndarray] = []
        self._commands: list[np.ndarray] = []
        self.features = []

    def on_put_back(self) -> None:
        """The car was just put back on the road: forget the states before the jump.

        Otherwise the jump in speed and position reads, through the previous states,
        as a violent deceleration, and the model brakes hard right after every reset.
        """
        self._states = []
        self._commands = []

    def __call__(self, observation) -> tuple[float, float]:
        v_eta, v_xi, omega = observation["body_velocity"]
        self._states.insert(0, np.array([v_xi, v_eta, omega]))
        # The observed command is the one applied over the previous step.
        self._commands.insert(0, np.asarray(observation["command"], dtype=float))
        del self._states[self.n_prev_states + 1:]
        del self._commands[self.n_prev_commands:]
        states = [self._states[min(i, len(self._states) - 1)]
                  for i in range(self.n_prev_states + 1)]
        commands = [self._commands[min(i, len(self._commands) - 1)]
                    for i in range(self.n_prev_commands)]
        x = np.concatenate(states + commands + [np.asarray(observation["preview"]).ravel()])
        if self.keep_features:
            self.features.append(x)
        predict_one = getattr(self.model, "predict_one", None)
        y = predict_one(x) if predict_one is not None else self.model.predict(x[None, :])
        delta, pedal = np.asarray(y, dtype=float).reshape(2)
        return float(delta), float(pedal)
