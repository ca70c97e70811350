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

This module makes the drives (cached); ``models`` trains and chooses the models."""

from __future__ import annotations

import logging
from dataclasses import asdict

from hmmskill.worlds.driving import (
    DriveLog,
    Perturbation,
    Road,
    drive,
    make_driver,
)

from .._app.run import RunContext
from .settings import DrivingSettings

log = logging.getLogger(__name__)

#: The code that makes a drive: hashed into its cache key (hmmskill.io.cache), so an
#: edit to any of it is never answered from the cache.
DRIVE_CODE = ("hmmskill.worlds.driving", "numpy", "mujoco", "dm_control")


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


def _unperturbed_drive(settings: DrivingSettings, name: str, ctx: RunContext, what: str,
                       stream: str) -> DriveLog:
    """The subject driving as it does, on the road and with the noise of ``stream``."""
    params = settings.drivers[name].params.build()
    return _cached_drive(settings, ctx, f"{name} {what}", {"driver": asdict(params)},
                         ctx.seed_for(f"road/{stream}"), lambda: make_driver(params),
                         settings.n_steps, ctx.seed_for(f"drive/{stream}"))


def source_drive(settings: DrivingSettings, name: str, ctx: RunContext) -> DriveLog:
    """The subject's ordinary drive: the validating HMM's source data."""
    return _unperturbed_drive(settings, name, ctx, "source", name)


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
    return _unperturbed_drive(settings, name, ctx, "on the test road", f"{name}_model")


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
