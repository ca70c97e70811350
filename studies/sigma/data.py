"""A synthetic driver changed by a known amount (``hmmskill.worlds.graded``) on the road
of the learned models' test drive, cached like the driving study's drives: the
processes of known distance that ``study=sensitivity`` and ``study=measures`` judge
sigma on, beside the toy system (``studies.toy.world``)."""

from __future__ import annotations

import logging
from dataclasses import asdict

from hmmskill.worlds.driving import DriveLog, Road, drive, make_driver
from hmmskill.worlds.graded import driver_variant

from .._app.run import RunContext
from ..driving.drives import DRIVE_CODE
from ..driving.settings import DrivingSettings

log = logging.getLogger(__name__)


def graded_drive(settings: DrivingSettings, ctx: RunContext, name: str, family: str,
                 level: float, rerun: bool = False) -> DriveLog:
    """Subject ``name`` changed by ``level`` of ``family``, ``drive_minutes`` on the road
    of its model's test drive, from the same start as its reference drive there (same
    road and drive seeds): at the unchanged level it is that drive, and a paired RMS
    against it compares the same curves. ``rerun``: another drive seed (other motor
    noise and start) on the same road."""
    params = driver_variant(settings.drivers[name].params.build(), family, level)
    road_seed = ctx.seed_for(f"road/{name}_model")
    drive_seed = ctx.seed_for(f"drive/{name}_model" + ("/rerun" if rerun else ""))
    key = {**settings._drive_key(), "driver": asdict(params), "road_seed": road_seed,
           "drive_seed": drive_seed, "n_steps": settings.n_steps}

    def make():
        log.info("graded drive: %s, %s %g ...", name, family, level)
        result = drive(Road.random(settings.road.build(), road_seed), make_driver(params),
                       settings.n_steps, drive_seed, car=settings.car.build(),
                       task=settings.task.build())
        return result.to_arrays()

    return DriveLog.from_arrays(ctx.cache.get_or_make("graded_drive", key, make,
                                                      code=DRIVE_CODE))
