"""What the driving studies share: the simulated subjects, their demonstrations, and the
training and closed-loop testing of their cascade-network models (paper 000, section 3).

``study=driving`` (Table 2) and ``study=model_selection`` (sigma as a guide to the
model's architecture) both start from the same world: a random road of fixed
statistics, the MuJoCo car, and the two synthetic subjects. Every drive and every
trained model is cached, keyed by the settings and seeds that made it, so the studies
share them when their settings agree.

For each subject:

- the **source drive**: ``drive_minutes`` of ordinary driving, the data of the
  validating HMM (the paper's source sequence);
- the **demonstrations**: ``drive_minutes`` more on another road while the car is
  perturbed (``demonstrations``: motor noise, swerves, forced stops at random and while
  the driver brakes, throttle surges, speed drops; see
  ``hmmskill.worlds.driving.perturb``), labelled with the
  driver's own commands (DART); ``train_samples`` rows of it train the model, their
  previous command disturbed by noise of ``command_noise`` times its spread (each
  network its own draw; ``jitter_previous_commands``);
- the **model**: ``model_candidates`` cascade networks of the same settings and
  different seeds, and (``committee``) their mean output as one more candidate; each
  drives ``validation_roads`` roads under the demonstrations' perturbations (so a
  candidate that cannot pull away after a stop shows it there), and the one that
  drives best there is kept (``validation_rank``: sound on every road, at least 0.8 of
  its driver's speed with at most 2 departures per 10 minutes; then fewer slow roads,
  fewer departures, speed closest to its driver's), as the paper chose its models "so
  that the model keeps to the road". No HMM and no sigma take part in that choice;
- optionally (``dagger_iterations`` > 0; off by default) DAgger: the kept model drives,
  the synthetic driver labels the states it visits, and the model is retrained on all
  data. It needs an expert who can label any state, which a person cannot be, so it is
  an upper bound on what more data could do, not a reproduction of the paper;
- the **test drive**: the kept model drives ``drive_minutes`` on a new road; the
  driver drives the same road from the same start (``reference``), so that the model's
  speed can be compared with its driver's on the same curves.
"""

from __future__ import annotations

import functools
import logging
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List

import numpy as np

from hmmskill.cascade import CascadeNetwork, NetworkCommittee
from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.pipeline import cut
from hmmskill.worlds.driving import (
    CarSpec,
    DriveLog,
    DriverParams,
    ModelDriver,
    Perturbation,
    Road,
    RoadSpec,
    TaskSpec,
    drive,
    jitter_previous_commands,
    make_driver,
    model_features,
)
from hmmskill.worlds.driving.drivers import PRESETS

from .._app.config import EncoderConfig, HMMConfig, mirror, require, require_positive
from .._app.run import RunContext
from .._app.symbols import train_hmm

log = logging.getLogger(__name__)

DRIVERS = ("oliver", "stan")
#: A sound model: on a road, at least this share of its driver's mean
#: speed, and at most this many lane departures per 10 minutes (the drivers have none).
SOUND_SPEED_RATIO = 0.8
SOUND_DEPARTURES = 2
#: The code that makes a drive, and a trained and tested model: hashed into their cache
#: keys (hmmskill.io.cache), so an edit to any of it is never answered from the cache.
DRIVE_CODE = ("hmmskill.worlds.driving", "numpy", "mujoco", "dm_control")
MODEL_CODE = (*DRIVE_CODE, "hmmskill.cascade", "hmmskill._ndekf", "studies.driving.data",
              "numba")

RoadSpecConfig = mirror(RoadSpec, "study.road", __name__)
CarSpecConfig = mirror(CarSpec, "study.car", __name__)
TaskSpecConfig = mirror(TaskSpec, "study.task", __name__)
PerturbationConfig = mirror(Perturbation, "study.demonstrations", __name__)
DriverParamsConfig = mirror(DriverParams, "study.drivers.*.params", __name__)


@dataclass
class DriverConfig:
    """One subject: every parameter of its synthetic driver (``DriverParams``; SI units:
    s, m, rad, N, m/s, m/s^2), and its model's size (paper 000: Oliver's network has 32
    hidden units and 10 previous states, Stan's 30 and 2)."""

    params: DriverParamsConfig = field(default_factory=DriverParamsConfig)
    hidden_units: int = 30
    prev_states: int = 2
    prev_commands: int = 1


def _subjects() -> dict[str, DriverConfig]:
    """Oliver: sharp, discontinuous corrections (intermittent steering with a dead band,
    ballistic corrections), bang-bang pedal, harder to learn; Stan: smooth and calm.
    Their parameters are the library's presets (``hmmskill.worlds.driving.PRESETS``)."""
    return {"oliver": DriverConfig(DriverParamsConfig.of(PRESETS["oliver"]), 32, 10),
            "stan": DriverConfig(DriverParamsConfig.of(PRESETS["stan"]), 30, 2)}


@dataclass
class DrivingSettings:
    """The simulated subjects, their demonstrations and models, and the validating HMMs:
    the driving world that ``study=driving``, ``study=model_selection`` and the sigma
    studies share. Drives and models are cached, so the studies reuse each other's when
    these settings agree.

    drive_minutes: each subject's drive (paper: about 10 min, 30,000 samples);
    train_samples: drawn from it at random (paper: 10,000). road, car, task: the
    library's specs, but every drive starts from rest, as a subject's does, and the
    models' 15 preview points, 10 m apart, cover the 150 m the drivers plan their speed
    from. demonstrations: the training drive's perturbations (DART; stops and throttle
    surges per minute, ``worlds/driving/perturb.py``). cascade: ``CascadeNetwork``
    settings (the paper's node-decoupled EKF; ridge 3e-3, a closed-loop regularizer).
    command_noise: (delta, P) noise on the training rows' previous command, in units of
    its spread, the label still the driver's. model_candidates networks are trained per
    driver; the first sound on all validation_roads (validation_minutes each) drives
    the test; committee: the candidates' mean output as one more candidate.
    dagger_iterations: DAgger rounds (an upper bound: a person cannot label).
    subsequence: symbols per training subsequence (the paper gives none); the encoder
    takes paper 000's power spectra of {delta, P} joined, 64 levels.
    """

    drive_minutes: float = 10.0
    train_samples: int = 10_000
    road: RoadSpecConfig = field(default_factory=RoadSpecConfig)
    car: CarSpecConfig = field(default_factory=CarSpecConfig)
    task: TaskSpecConfig = field(default_factory=lambda: TaskSpecConfig(
        start_speed=[0.0, 1.0], preview_spacing=10.0, curvature_points=15))
    demonstrations: PerturbationConfig = field(default_factory=lambda: PerturbationConfig(
        stop_rate=1.0, surge_rate=2.0))
    drivers: Dict[str, DriverConfig] = field(default_factory=_subjects)
    cascade: Dict[str, Any] = field(default_factory=lambda: {
        "trainer": "ndekf", "n_candidates": 8, "candidate_epochs": 100, "ridge": 3.0e-3})
    model_candidates: int = 3
    committee: bool = False
    validation_minutes: float = 5.0
    validation_roads: int = 3
    command_noise: List[float] = field(default_factory=lambda: [0.0, 0.1])
    dagger_iterations: int = 0
    subsequence: int = 100
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=64))
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=30))

    def __post_init__(self):
        require_positive("study", self, "drive_minutes", "train_samples",
                         "model_candidates", "validation_minutes", "validation_roads",
                         "subsequence")
        require(len(self.command_noise) == 2 and min(self.command_noise) >= 0,
                "study.command_noise", list(self.command_noise),
                "a pair (delta, P) of numbers >= 0")
        require(self.dagger_iterations >= 0, "study.dagger_iterations",
                self.dagger_iterations, ">= 0")
        require(sorted(self.drivers) == sorted(DRIVERS), "study.drivers",
                sorted(self.drivers), f"the two subjects {DRIVERS}")
        try:
            CascadeNetwork(**self.cascade)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"study.cascade: {exc}") from exc
        for key in ("drive_minutes", "validation_minutes"):
            steps = self.steps(getattr(self, key))
            require(self.encoder.window <= steps, "study.encoder.window", self.encoder.window,
                    f"<= the {steps} steps of study.{key} = {getattr(self, key):g} min")
        for name, driver in self.drivers.items():
            require_positive(f"study.drivers.{name}", driver, "hidden_units",
                             "prev_commands")
            require(driver.prev_states >= 0, f"study.drivers.{name}.prev_states",
                    driver.prev_states, ">= 0")

    @property
    def n_steps(self) -> int:
        return self.steps(self.drive_minutes)

    def steps(self, minutes: float) -> int:
        return int(round(minutes * 60 / self.car.build().control_timestep))

    def _drive_key(self) -> dict:
        return {"road": asdict(self.road), "car": asdict(self.car),
                "task": asdict(self.task)}


@dataclass
class TrainedModel:
    """A subject's kept model, how it was chosen, and its drive on the test road."""

    test: DriveLog
    reference: DriveLog
    arrays: dict

    @property
    def speed_ratio(self) -> float:
        """Mean speed on the test road over the driver's on the same road."""
        return float(self.test.v_eta.mean() / self.reference.v_eta.mean())


def _cached_drive(settings: DrivingSettings, ctx: RunContext, kind: str, key: dict,
                  road_seed: int, controller_factory, n_steps: int, drive_seed: int,
                  perturbation: Perturbation | None = None) -> DriveLog:
    key = {**settings._drive_key(), **key, "road_seed": road_seed, "drive_seed": drive_seed,
           "n_steps": n_steps}

    def make():
        log.info("driving: %s, %.1f min on a random road ...", kind,
                 n_steps * settings.car.build().control_timestep / 60)
        road = Road.random(settings.road.build(), road_seed)
        result = drive(road, controller_factory(), n_steps, drive_seed,
                       car=settings.car.build(), task=settings.task.build(),
                       perturbation=perturbation)
        log.info("driving: %s done in %.1f s wall, %d off-road events, mean speed "
                 "%.1f m/s", kind, result.wall_time, result.off_road_events,
                 result.v_eta.mean())
        return result.to_arrays()

    return DriveLog.from_arrays(ctx.cache.get_or_make("driving_drive", {**key, "kind": kind},
                                                      make, code=DRIVE_CODE))


def source_drive(settings: DrivingSettings, name: str, ctx: RunContext) -> DriveLog:
    """The subject's ordinary drive: the validating HMM's source data."""
    params = settings.drivers[name].params.build()
    return _cached_drive(settings, ctx, f"{name} source", {"driver": asdict(params)},
                         ctx.seed_for(f"road/{name}"), lambda: make_driver(params),
                         settings.n_steps, ctx.seed_for(f"drive/{name}"))


def demonstrations(settings: DrivingSettings, name: str, ctx: RunContext) -> DriveLog:
    """The subject's perturbed training drive (DART), labelled with its own commands."""
    params = settings.drivers[name].params.build()
    perturbation = settings.demonstrations.build()
    return _cached_drive(settings, ctx, f"{name} demonstrations",
                         {"driver": asdict(params), "perturbation": asdict(perturbation)},
                         ctx.seed_for(f"road/{name}_demonstrations"),
                         lambda: make_driver(params), settings.n_steps,
                         ctx.seed_for(f"drive/{name}_demonstrations"), perturbation)


def reference_drive(settings: DrivingSettings, name: str, ctx: RunContext) -> DriveLog:
    """The subject on its model's test road from the same start."""
    params = settings.drivers[name].params.build()
    return _cached_drive(settings, ctx, f"{name} on the test road", {"driver": asdict(params)},
                         ctx.seed_for(f"road/{name}_model"), lambda: make_driver(params),
                         settings.n_steps, ctx.seed_for(f"drive/{name}_model"))


def validation_road_seeds(settings: DrivingSettings, name: str, ctx: RunContext) -> list:
    """The seeds of the subject's ``validation_roads`` roads (one per road)."""
    return [ctx.seed_for(f"road/{name}_validation" + (f"{i + 1}" if i else ""))
            for i in range(settings.validation_roads)]


def validation_references(settings: DrivingSettings, name: str,
                          ctx: RunContext) -> list[DriveLog]:
    """The subject on each validation road, under the demonstrations' perturbations and
    from the same start as its models' validation drives: held-out expert data."""
    params = settings.drivers[name].params.build()
    perturbation = settings.demonstrations.build()
    key = {"driver": asdict(params), "perturbation": asdict(perturbation)}
    return [_cached_drive(settings, ctx, f"{name} on the validation road", key, seed,
                          lambda: make_driver(params),
                          settings.steps(settings.validation_minutes),
                          ctx.seed_for(f"drive/{name}_model"), perturbation)
            for seed in validation_road_seeds(settings, name, ctx)]


def train_model(settings: DrivingSettings, name: str, ctx: RunContext,
                hidden_units: int | None = None,
                prev_states: int | None = None) -> TrainedModel:
    """Train, choose and test the subject's model (see the module notes); cached.

    ``hidden_units`` and ``prev_states`` default to the subject's settings; the model
    selection study varies them.
    """
    driver = settings.drivers[name]
    hidden_units = driver.hidden_units if hidden_units is None else hidden_units
    prev_states = driver.prev_states if prev_states is None else prev_states
    prev_commands = driver.prev_commands
    params = driver.params.build()
    reference = reference_drive(settings, name, ctx)
    seeds = {purpose: ctx.seed_for(f"{purpose}/{name}") for purpose in
             ("samples", "dagger")}
    road_seed = ctx.seed_for(f"road/{name}_model")
    validation_seeds = validation_road_seeds(settings, name, ctx)
    drive_seed = ctx.seed_for(f"drive/{name}_model")
    net_seeds = [ctx.seed_for(f"cascade/{name}/{k}") for k in range(settings.model_candidates)]
    key = {**settings._drive_key(), "driver": asdict(params), "hidden_units": hidden_units,
           "prev_states": prev_states, "prev_commands": prev_commands,
           "perturbation": asdict(settings.demonstrations), "cascade": settings.cascade,
           "train_samples": settings.train_samples, "n_steps": settings.n_steps,
           "validation_minutes": settings.validation_minutes,
           "command_noise": list(settings.command_noise),
           "dagger_iterations": settings.dagger_iterations, "validation": "perturbed",
           "committee": settings.committee,
           "seeds": [road_seed, *validation_seeds, drive_seed, *seeds.values(), *net_seeds]}
    car, task = settings.car.build(), settings.task.build()
    perturbation = settings.demonstrations.build()
    validation_roads = [Road.random(settings.road.build(), seed) for seed in validation_seeds]
    n_validation = settings.steps(settings.validation_minutes)

    def model_driver(net):
        return ModelDriver(net, prev_states, prev_commands)

    def fit(X, Y, seed):
        """A network fitted on (X, Y), and the rows it was fitted on."""
        if max(settings.command_noise) > 0:  # each network its own draw of the noise
            X = jitter_previous_commands(X, prev_states, settings.command_noise,
                                         np.random.default_rng([seed, 1]), prev_commands)
        return CascadeNetwork(n_hidden=hidden_units, random_state=seed,
                              **settings.cascade).fit(X, Y), X

    def refit(X, Y, k):  # candidate k again, on more data (DAgger)
        if k == len(net_seeds):  # each member its own jitter: its rms on the clean rows
            return NetworkCommittee(fit(X, Y, seed)[0] for seed in net_seeds), X
        return fit(X, Y, net_seeds[k])

    def validate(k, net, what):
        ratios, departures, labels = [], 0, []
        for road, reference in zip(validation_roads, references()):
            trial = drive(road, model_driver(net), n_validation, drive_seed,
                          car=car, task=task, perturbation=perturbation)
            ratios.append(trial.v_eta.mean() / reference.v_eta.mean())
            departures += trial.off_road_events
            labels.append(trial.labels)
        log.info("driving: %s drives the validation road%s: %d off-road events, speed "
                 "%s of %s's", what, "s" if len(ratios) > 1 else "", departures,
                 ", ".join(f"{r:.2f}" for r in ratios), name)
        return (*validation_rank(ratios, departures, settings.validation_minutes), k, net,
                ratios, np.array(labels))

    @functools.cache  # read from the cache once, not once per candidate
    def references() -> list[DriveLog]:
        return validation_references(settings, name, ctx)

    def make():
        X, Y = model_features(demonstrations(settings, name, ctx), prev_states, prev_commands)
        rng = np.random.default_rng(seeds["samples"])
        rows = rng.choice(len(X), size=min(settings.train_samples, len(X)), replace=False)
        X, Y = X[rows], Y[rows]
        candidates, nets, fitted_rows = [], [], []
        for k, seed in enumerate(net_seeds):
            log.info("driving: training %s's cascade network %d/%d (%d units, %d inputs, "
                     "%d samples) ...", name, k + 1, len(net_seeds), hidden_units,
                     X.shape[1], len(X))
            net, rows_fitted = fit(X, Y, seed)
            nets.append(net)
            fitted_rows.append(rows_fitted)
            candidates.append(validate(k, net, f"candidate {k + 1}"))
        if settings.committee and len(nets) > 1:
            candidates.append(validate(len(nets), NetworkCommittee(nets),
                                       f"the committee of the {len(nets)} networks"))
            fitted_rows.append(X)  # each member its own jitter: its rms on the clean rows
        *_, chosen, net, _, validation_labels = min(candidates, key=lambda c: c[:5])
        X_fitted = fitted_rows[chosen]
        for iteration in range(settings.dagger_iterations):
            visited = drive(validation_roads[0], model_driver(net), n_validation,
                            seeds["dagger"] + iteration, car=car, task=task,
                            labeller=make_driver(params))
            Xd, Yd = model_features(visited, prev_states, prev_commands)
            X, Y = np.vstack([X, Xd]), np.vstack([Y, Yd])
            net, X_fitted = refit(X, Y, chosen)
            log.info("driving: DAgger iteration %d: %d samples", iteration + 1, len(X))
        members = net.networks if isinstance(net, NetworkCommittee) else [net]
        # on the rows the network was fitted on (with their jittered previous commands)
        rms = np.sqrt(np.mean((net.predict(X_fitted) - Y) ** 2, axis=0))
        # offline evaluation data: the driver's own validation drives, never trained on
        held_out = [model_features(r, prev_states, prev_commands) for r in references()]
        X_held, Y_held = (np.vstack(part) for part in zip(*held_out))
        log.info("driving: %s's model (candidate %d) drives %.1f min on a new road ...",
                 name, chosen + 1, settings.drive_minutes)
        result = drive(Road.random(settings.road.build(), road_seed), model_driver(net),
                       settings.n_steps, drive_seed, car=car, task=task)
        log.info("driving: %s's model done in %.1f s wall, %d off-road events, speed "
                 "%.2f of its driver's", name, result.wall_time, result.off_road_events,
                 result.v_eta.mean() / reference.v_eta.mean())
        return {**result.to_arrays(), "train_rms": rms,
                "activations": np.array(members[0].activations_),
                "history": np.mean([m.history_ for m in members], axis=0),
                "n_inputs": np.array(X.shape[1]), "members": np.array(len(members)),
                "chosen": np.array(chosen),
                # per candidate: its departures, then its speed ratio on each road
                "validation": np.array([[c[2], *c[6]] for c in
                                        sorted(candidates, key=lambda c: c[4])]),
                "validation_labels": validation_labels,
                "held_out_labels": Y_held, "held_out_predictions": net.predict(X_held)}

    arrays = ctx.cache.get_or_make("driving_model", key, make, code=MODEL_CODE)
    return TrainedModel(DriveLog.from_arrays(arrays), reference, arrays)


def is_sound(ratios, departures: int, minutes: float) -> bool:
    """Did a model drive like its driver on roads of ``minutes`` each?

    ``ratios``: its mean speed over its driver's on each road; ``departures``: its lane
    departures on all of them. Sound: ``SOUND_SPEED_RATIO`` of the driver's speed or
    more on every road, at most ``SOUND_DEPARTURES`` per 10 minutes of driving.
    """
    return (min(ratios) >= SOUND_SPEED_RATIO
            and departures * 10 / (len(ratios) * minutes) <= SOUND_DEPARTURES)


def validation_rank(ratios, departures: int, minutes: float) -> tuple:
    """How a candidate drove its validation roads, as a key that sorts the best first.

    First the candidates sound on every road (``is_sound``), then fewer roads driven too
    slowly, fewer departures, and mean speed closest to the driver's.
    """
    slow = sum(r < SOUND_SPEED_RATIO for r in ratios)
    return (not is_sound(ratios, departures, minutes), slow, departures,
            float(np.mean(np.abs(np.subtract(ratios, 1)))))


def driving_findings(table) -> dict[str, bool]:
    """Paper 000's findings on Table 2 (rows: compared drives, columns: the HMMs).

    Rows ``oliver_model`` and ``stan_model`` are needed for the last two.
    """
    findings = {"styles_far_apart":
                max(table.loc["stan", "oliver"], table.loc["oliver", "stan"]) < 0.5}
    if "oliver_model" in table.index:
        findings["models_closer_to_own_driver"] = bool(
            table.loc["oliver_model", "oliver"] > table.loc["oliver_model", "stan"]
            and table.loc["stan_model", "stan"] > table.loc["stan_model", "oliver"])
        findings["calm_model_closer_than_sharp"] = bool(
            table.loc["stan_model", "stan"] > table.loc["oliver_model", "oliver"])
    return findings


def command_symbols(settings: DrivingSettings, drives: dict[str, DriveLog],
                    ctx: RunContext) -> tuple[SymbolEncoder, dict, dict]:
    """The commands {delta, P} of every drive as symbols, and as HMM subsequences.

    One codebook from both subjects' source drives (paper 000, section 4.1: so that the
    results are "not the consequence of biased preprocessing").
    """
    encoder = settings.encoder.build(random_state=ctx.seed_for("encoder"))
    encoder.fit([drives[name].commands for name in DRIVERS])
    symbols = {name: encoder.encode(d.commands) for name, d in drives.items()}
    pieces = {name: cut([sym], settings.subsequence) for name, sym in symbols.items()}
    return encoder, symbols, pieces


def validating_hmm(settings: DrivingSettings, encoder: SymbolEncoder, pieces,
                   name: str, ctx: RunContext) -> DiscreteHMM:
    """The left-right HMM trained on one drive's subsequences (seeded by the drive's name)."""
    return train_hmm(settings.hmm, encoder.n_symbols_, pieces, ctx.seed_for(f"hmm/{name}"))
