"""Pools of independent whole recordings, one pool per process ("family"), for the
two-sample test that ``study=calibration`` calibrates: its unit is a recording, so a
family is a list of (t, d) arrays drawn independently of each other, from which the
study draws its splits.

- ``driver_recordings``: a synthetic driver's commands {delta, P} (the signals the
  driving study encodes), one drive per recording, each on its own random road with its
  own drive seed; optionally with a longer reaction delay. Cached.
- ``toy_recordings``: the toy system's output under its stochastic input, as
  ``study=toy`` runs it.
- ``example_recordings``: demonstrations of the README example's demonstrator
  (``hmmskill.examples.EXPERT``), as long as the ``demos/`` files.

Each is fixed by the run's seed and the caller's ``stream``: the same stream gives the
same pool, another stream an independent one.
"""

from __future__ import annotations

import inspect
import logging
from dataclasses import asdict

import numpy as np

from hmmskill.examples import DEMO_RATE, EXPERT, write_examples
from hmmskill.worlds import difference
from hmmskill.worlds.driving import Road, drive, make_driver
from hmmskill.worlds.graded import driver_variant

from .._app.run import RunContext
from ..driving.drives import DRIVE_CODE
from ..driving.settings import DRIVERS, DrivingSettings
from ..toy.world import ToyWorld, as_runs, toy_inputs

log = logging.getLogger(__name__)

#: Seconds driven before a recording starts, and dropped. Every drive starts from rest
#: (``DrivingSettings.task.start_speed``) on the road's start straight: the driver first
#: accelerates (Oliver at full throttle), and its pedal and steering reach their
#: steady-state spread only at cruising speed, later for the smooth Stan than for
#: Oliver; a recording that kept this would be a start-up, not the driver's driving.
#: The value covers the slowest start seen over many seeds with a margin (the commit
#: that set it says how it was measured); drive steps are cheap (compiled loop), so
#: the margin costs little.
WARM_UP_SECONDS = 30.0

#: the length of a ``demos/`` file of ``python -m hmmskill.examples`` (its one home is
#: ``write_examples``'s default)
DEMO_SECONDS = inspect.signature(write_examples).parameters["seconds"].default


def driver_recordings(settings: DrivingSettings, ctx: RunContext, name: str, n: int,
                      seconds: float, stream: str,
                      reaction_delay: float = 0.0) -> list[np.ndarray]:
    """``n`` independent drives of subject ``name``: each its commands {delta, P} as a
    (round(seconds / dt), 2) array, after ``WARM_UP_SECONDS`` from rest that are dropped.

    Drive ``i`` is on the road of seed ``<stream>/<name>/<i>/road`` with the start and
    motor noise of seed ``<stream>/<name>/<i>/drive``. ``reaction_delay``: seconds added
    to the driver's reaction delay (``driver_variant``'s ``reaction_delay`` family;
    rounded to whole control steps by the driver). The seeds do not depend on it, so a
    delayed pool of the same stream drives the same roads with the same noise as the
    unchanged one (paired); for an independent pool, use another stream. Cached as one
    entry per pool, keyed by every setting that makes it.
    """
    if name not in DRIVERS:
        raise ValueError(f"name must be one of {DRIVERS}, got {name!r}")
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    dt = settings.car.build().control_timestep
    steps = int(round(seconds / dt))
    if steps < 1:
        raise ValueError(f"seconds must give at least one control step of {dt:g} s, "
                         f"got {seconds!r}")
    if not reaction_delay >= 0:
        raise ValueError(f"reaction_delay must be >= 0 s, got {reaction_delay!r}")
    params = settings.drivers[name].params.build()
    if reaction_delay:
        params = driver_variant(params, "reaction_delay", reaction_delay)
    warm_up = int(round(WARM_UP_SECONDS / dt))
    seeds = [(ctx.seed_for(f"{stream}/{name}/{i}/road"),
              ctx.seed_for(f"{stream}/{name}/{i}/drive")) for i in range(int(n))]
    key = {**settings._drive_key(), "driver": asdict(params), "seeds": seeds,
           "warm_up_steps": warm_up, "n_steps": steps}

    def make():
        log.info("recording pool: %d drives of %s, %g s each (+%g s warm-up), reaction "
                 "delay +%g s ...", n, name, seconds, WARM_UP_SECONDS, reaction_delay)
        road_spec, car = settings.road.build(), settings.car.build()
        task = settings.task.build()
        pool = {}
        for i, (road_seed, drive_seed) in enumerate(seeds):
            result = drive(Road.random(road_spec, road_seed), make_driver(params),
                           warm_up + steps, drive_seed, car=car, task=task)
            if len(result) < warm_up + steps:
                raise RuntimeError(f"drive {i} of {name} ended after {len(result)} of "
                                   f"{warm_up + steps} steps: the road is too short")
            pool[f"drive_{i:04d}"] = result.commands[warm_up:]
        return pool

    pool = ctx.cache.get_or_make("recording_pool", key, make, code=DRIVE_CODE)
    return [pool[f"drive_{i:04d}"] for i in range(int(n))]


def toy_recordings(world: ToyWorld, ctx: RunContext, n: int,
                   stream: str) -> list[np.ndarray]:
    """``n`` runs of the true system's output, each (run_steps, 1), from rest under the
    AR(1) input of the named stream ``input/<stream>`` (``toy_inputs``), as ``study=toy``
    makes its runs."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    x = toy_inputs(world, ctx, stream, n_runs=int(n))
    return as_runs(difference.simulate(difference.COEFFICIENTS["system"], x))


def example_recordings(n: int, rng: np.random.Generator) -> list[np.ndarray]:
    """``n`` demonstrations of ``EXPERT``, each (t, 2) {steer, pedal} at ``DEMO_RATE``, as
    long as the ``demos/`` files (``write_style_set`` with ``DEMO_SECONDS``)."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1, got {n!r}")
    n_segments = max(int(DEMO_SECONDS * DEMO_RATE) // EXPERT.segment, 1)
    return [EXPERT.sample(n_segments, rng)[0] for _ in range(int(n))]
