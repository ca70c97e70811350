"""The driving world's settings: the road, car and task specs, the two subjects (their
drivers' parameters and their models' sizes), the demonstrations' perturbations, the
models' training and choice, and the validating HMMs."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List

from hmmskill.cascade import CascadeNetwork
from hmmskill.worlds.driving import (
    CarSpec,
    DriverParams,
    Perturbation,
    RoadSpec,
    TaskSpec,
)
from hmmskill.worlds.driving.drivers import PRESETS

from .._app.config import EncoderConfig, HMMConfig, mirror, require, require_positive

log = logging.getLogger(__name__)


DRIVERS = ("oliver", "stan")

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
