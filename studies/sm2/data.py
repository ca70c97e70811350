"""The simulated operations (cached, shared by the three studies) and their data rows."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from hmmskill.io.progress import progress
from hmmskill.worlds import sm2
from hmmskill.worlds.sm2.io import FORMAT_VERSION, from_arrays, to_arrays

from .._app.run import RunContext
from .schema import Sm2Study

log = logging.getLogger(__name__)

#: The code that simulates the operations, hashed into their cache entry's key.
SIMULATION = ("hmmskill.worlds.sm2", "numpy", "mujoco", "dm_control")


def load_operations(study: Sm2Study, ctx: RunContext) -> list[sm2.Operation]:
    """The simulated operations, from the cache when these settings made them before."""
    params = study.operator_params()
    world, ik_params = sm2.WorldParams(), sm2.IKParams()
    seed = ctx.seed_for("sm2/operations")
    key = {"format": FORMAT_VERSION, "n_operations": study.n_operations, "seed": seed,
           "max_duration": study.max_duration, "operator": dataclasses.asdict(params),
           "world": dataclasses.asdict(world), "ik": dataclasses.asdict(ik_params)}

    def make():
        operations = []
        for i in progress(range(study.n_operations), desc="simulating operations",
                          unit="operation"):
            operations.append(sm2.record_operation(i, params, seed, world, ik_params,
                                                   study.max_duration))
            if (i + 1) % 10 == 0 or i + 1 == study.n_operations:
                log.info("simulated %d / %d operations", i + 1, study.n_operations)
        return to_arrays(operations)

    return from_arrays(ctx.cache.get_or_make("sm2_operations", key, make, code=SIMULATION))


def data_rows(study: Sm2Study, operations, ctx: RunContext) -> None:
    durations = np.array([op.duration for op in operations])
    ctx.results.add("data/n_operations", len(operations), paper=100,
                    note="simulated operator on the simulated SM^2, 40 Hz")
    for quality in sm2.QUALITIES:
        sel = np.array([op.quality == quality for op in operations])
        ctx.results.add(f"data/{quality}", int(sel.sum()),
                        note=f"mean duration {durations[sel].mean():.1f} s" if sel.any()
                        else "none drawn")
    ctx.results.add("data/mistakes_planted", int(sum(len(op.mistake_onsets)
                                                     for op in operations)))

