"""The simulators against the clock: driving and SM^2, in the dm_control loop and
compiled, one car and cars on threads."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from .._app.run import RunContext
from .schema import BenchmarkStudy
from .timing import Timing


def _driving_speed(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """The driving simulator against the clock: one drive in the dm_control loop (Python
    per step, the reference) and in the compiled loop (the same drive, bitwise), one
    core each; then one car per core driven at once on threads (the compiled loop
    releases the GIL), as car-seconds simulated per second."""
    from concurrent.futures import ThreadPoolExecutor

    from hmmskill.worlds.driving import Road, RoadSpec, drive, make_driver

    n_steps = int(round(study.sim_drive_minutes * 60 * 50))
    road = Road.random(RoadSpec(), ctx.seed_for("bench/road"))
    seed = ctx.seed_for("bench/drive")
    drive(road, make_driver("stan"), 50, seed, engine="compiled")  # load or compile it
    logs = {engine: drive(road, make_driver("stan"), n_steps, seed, engine=engine)
            for engine in ("dm_control", "compiled")}
    timings = []
    for engine, log_ in logs.items():
        simulated = len(log_) / 50.0
        ctx.results.add(f"sim/driving/{engine}/realtime_factor", simulated / log_.wall_time,
                        note=f"{simulated / 60:.1f} min of driving (MuJoCo car, driver stan, "
                             f"road queries) in {log_.wall_time:.2f} s on one core")
        ctx.results.add(f"sim/driving/{engine}/step_us_per_step",
                        log_.wall_time / len(log_) * 1e6,
                        note="per 20 ms control step (driver, task, physics), one core")
        timings.append(Timing("sim/driving", engine, log_.wall_time,
                              f"{len(log_)} control steps at 50 Hz, 4 physics substeps each"))
    ctx.results.add("sim/driving/compiled_speedup",
                    logs["dm_control"].wall_time / logs["compiled"].wall_time,
                    note="the dm_control loop's time over the compiled loop's, same drive")
    n_cars = os.cpu_count() or 1
    roads = [Road.random(RoadSpec(), ctx.seed_for(f"bench/road{i}")) for i in range(n_cars)]
    started = time.perf_counter()
    with ThreadPoolExecutor(n_cars) as pool:
        batch = list(pool.map(lambda r: drive(r, make_driver("stan"), n_steps, seed), roads))
    wall = time.perf_counter() - started
    ctx.results.add("sim/driving/batched/car_seconds_per_second",
                    sum(len(log_) for log_ in batch) / 50.0 / wall,
                    note=f"{n_cars} cars on {n_cars} threads at once, compiled loop")
    timings.append(Timing("sim/driving_batched", f"{n_cars}_threads", wall,
                          f"{n_cars} drives of {n_steps} steps at once"))
    return timings + _driving_step_parts(len(logs["dm_control"]), logs["dm_control"].wall_time,
                                         ctx)


def _driving_step_parts(n_steps: int, whole: float, ctx: RunContext) -> list[Timing]:
    """Where a control step of the dm_control loop goes: the car's physics (the Python
    tyre model and MuJoCo's ``mj_step``, 4 substeps) and MuJoCo alone, each timed for
    ``n_steps`` steps from a car rolling at 15 m/s with a fixed command; the rest of the
    drive's time is the task's and the driver's Python (observations, road look-ups,
    preview)."""
    import mujoco

    from hmmskill.worlds.driving.car import CarPhysics, CarSpec

    car = CarSpec()

    def rolling():
        physics = CarPhysics.from_spec(car)
        physics.set_state(0.0, 0.0, 0.0, 15.0)
        physics.set_command(0.01, 500.0)
        return physics

    physics = rolling()
    started = time.perf_counter()
    for _ in range(n_steps):
        physics.step(car.n_sub_steps)
    with_tyres = time.perf_counter() - started
    physics = rolling()
    model, data = physics.model.ptr, physics.data.ptr
    started = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data, car.n_sub_steps)
    bare = time.perf_counter() - started
    for part, seconds in (("physics", with_tyres), ("mj_step", bare)):
        ctx.results.add(f"sim/driving/{part}_us_per_step", seconds / n_steps * 1e6,
                        note="per 20 ms control step, one core: " + {
                            "physics": "tyre model in Python + MuJoCo, 4 substeps",
                            "mj_step": "MuJoCo alone, 4 substeps"}[part])
    ctx.results.add("sim/driving/dm_control/python_share", 1 - bare / whole,
                    note=f"of the dm_control loop's time, outside MuJoCo: tyre model "
                         f"{(with_tyres - bare) / whole:.0%}, driver and task "
                         f"{(whole - with_tyres) / whole:.0%}")
    return [Timing("sim/driving_physics", "python_tyres", with_tyres,
                   f"{n_steps} steps of the car's physics alone"),
            Timing("sim/driving_physics", "mj_step", bare,
                   f"{n_steps} steps of MuJoCo alone")]


def _sm2_speed(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """Simulated teleoperated ORU exchanges against the clock, the arm stepped by
    dm_control's ``env.step`` (the reference) and by the compiled control steps (the
    same operations, bitwise), one after the other."""
    from hmmskill.worlds.sm2 import OperatorParams
    from hmmskill.worlds.sm2.record import record_operation, record_operations

    seed = ctx.seed_for("bench/sm2")
    record_operation(0, OperatorParams(), seed)  # load or compile the compiled steps
    timings, seconds = [], {}
    for engine in ("dm_control", "compiled"):
        started = time.perf_counter()
        operations = record_operations(study.sim_operations, OperatorParams(), seed,
                                       engine=engine)
        seconds[engine] = time.perf_counter() - started
        simulated = sum(op.duration for op in operations)
        ctx.results.add(f"sim/sm2/{engine}/realtime_factor", simulated / seconds[engine],
                        note=f"{len(operations)} operations, {simulated:.0f} s of operation "
                             f"in {seconds[engine]:.2f} s (7-DOF arm, IK, operator, 400 Hz "
                             f"physics)")
        timings.append(Timing("sim/sm2", engine, seconds[engine],
                              f"{len(operations)} operations at 40 Hz"))
    ctx.results.add("sim/sm2/compiled_speedup", seconds["dm_control"] / seconds["compiled"],
                    note="env.step's time over the compiled control steps', same operations")
    return timings


#: Simulator timings, run after the rest: functions ``(study, ctx) -> list[Timing]``.
SIMULATOR_BENCHMARKS: tuple[Callable[[BenchmarkStudy, RunContext], list[Timing]], ...] = (
    _driving_speed, _sm2_speed)
