"""Selection: the most likely performance replayed by the robot, recorded beside the
best and the worst operation (rerun)."""

from __future__ import annotations

import numpy as np
import rerun as rr

from hmmskill.monitor import window_end_samples
from hmmskill.worlds import sm2
from hmmskill.worlds.sm2 import arm

from .._app.run import RunContext
from .schema import SIGNALS

#: Where each run of the arm is drawn in the 3D view (m, world frame): side by side.
RUN_OFFSETS = {"replay": (0.0, 0.0, 0.0), "best": (0.0, 1.4, 0.0), "worst": (0.0, -1.4, 0.0)}
#: Each run's line colour: the replay blue, the best operation green, the worst red.
RUN_COLOURS = {"replay": (60, 120, 200), "best": (40, 160, 80), "worst": (210, 60, 60)}


def selection(study, hmm, encoder, symbols, operations, best, worst, held_out, ctx):
    """Replay the most likely performance on the robot; record it beside best and worst,
    each with its forward-score increments and the statistic of the monitor of the fold
    that held the best or worst out (`held_out`, a `detection.HeldOut`)."""
    chosen = operations[best]
    increments = {i: hmm.log_increments(symbols[i]) for i in (best, worst)}
    exact = sm2.replay_operation(chosen)
    ctx.results.add("replay/max_z_error_m", float(np.max(np.abs(exact.z - chosen.z))),
                    note=f"No. {best + 1}'s command stream replayed with its recorded "
                         f"rest posture: reproduces the recording")
    # The robot's own nominal null-space posture: same commands, other joint paths.
    replay = sm2.replay_operation(chosen, rest_posture=arm.start_posture(sm2.WorldParams()))
    n = min(len(replay.z), len(chosen.z))
    ctx.results.add("replay/nominal_posture/z_rms_m",
                    float(np.sqrt(np.mean((replay.z[:n] - chosen.z[:n]) ** 2))),
                    note="replayed with the nominal rest posture: Z follows the commands")
    ctx.results.add("replay/nominal_posture/joint_rms_rad",
                    float(np.sqrt(np.mean((replay.joints[:n] - chosen.joints[:n]) ** 2))),
                    note="... while the joint paths differ (redundancy, section 4.2)")
    replay_increments = hmm.log_increments(encoder.encode(SIGNALS[study.SPACE](replay)))
    ctx.results.add("replay/nominal_posture/score", float(replay_increments.sum()),
                    note=f"log P(O|lambda) of the replay; the recording scored "
                         f"{increments[best].sum():.1f} (joint space sees the other "
                         f"joint paths, Cartesian space does not)")
    _log_scene(ctx)
    judged = {"replay": held_out.judge(held_out.fold_of[best], SIGNALS[study.SPACE](replay)),
              "best": (held_out.statistics[best], held_out.thresholds[best]),
              "worst": (held_out.statistics[worst], held_out.thresholds[worst])}
    runs = (("replay", replay, replay_increments), ("best", chosen, increments[best]),
            ("worst", operations[worst], increments[worst]))
    for name, op, increment in runs:
        _log_run(study, name, op, encoder, increment, judged[name], ctx)


def _log_scene(ctx: RunContext) -> None:
    """Each run's static geoms, once, under world/<run>/<body> (moved by the poses)."""
    shapes = arm.scene_geometry()
    for name, offset in RUN_OFFSETS.items():
        ctx.recording.static(f"world/{name}", rr.Transform3D(translation=offset))
        for body in dict.fromkeys(s.body for s in shapes):
            for g, shape in enumerate(s for s in shapes if s.body == body):
                ctx.recording.static(f"world/{name}/{body}/geom{g}", _archetype(shape))


def _archetype(shape):
    """The rerun archetype drawing one MuJoCo geom in its body frame."""
    quat = np.array(shape.quat)[[1, 2, 3, 0]]  # rerun wants (x, y, z, w)
    colour = [np.array(shape.rgba)]
    if shape.kind == "box":
        return rr.Boxes3D(half_sizes=[shape.size], centers=[shape.pos], quaternions=[quat],
                          colors=colour, fill_mode="solid")
    if shape.kind == "sphere":
        return rr.Ellipsoids3D(radii=[shape.size[0]], centers=[shape.pos], colors=colour,
                               fill_mode="solid")
    radius, half = shape.size[0], shape.size[1]
    if shape.kind == "cylinder":
        return rr.Cylinders3D(lengths=[2 * half], radii=[radius], centers=[shape.pos],
                              quaternions=[quat], colors=colour, fill_mode="solid")
    if shape.kind == "capsule":
        # rerun's capsule starts at its origin and runs along +z; MuJoCo's is centred.
        w, x, y, z = shape.quat
        axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        return rr.Capsules3D(lengths=[2 * half], radii=[radius],
                             translations=[np.array(shape.pos) - half * axis],
                             quaternions=[quat], colors=colour)
    raise ValueError(f"no drawing for geom kind {shape.kind!r}")


def _log_run(study, name, op, encoder, increment, judged, ctx):
    """Body poses, Z, vertical velocity, symbols, increments and the monitor of one run
    (`judged`: its held-out monitor's statistic per window and threshold)."""
    dt = 1.0 / op.sample_rate
    for b, body in enumerate(op.body_names):
        ctx.recording.poses(f"world/{name}/{body}", op.body_positions[:, b],
                            op.body_quaternions[:, b], seconds_per_step=dt)
    colour = RUN_COLOURS.get(name)
    ctx.recording.series(f"signals/z/{name}", op.z, seconds_per_step=dt, color=colour)
    ctx.recording.series(f"signals/vz/{name}", op.vz, seconds_per_step=dt, color=colour)
    if name == "replay":
        for j in range(op.joints.shape[1]):
            ctx.recording.series(f"signals/joints/j{j + 1}", op.joints[:, j],
                                 seconds_per_step=dt)
    symbols = encoder.encode(SIGNALS[study.SPACE](op)).reshape(len(increment), -1)
    ends = window_end_samples(len(increment), encoder.window, encoder.effective_hop)
    for r in range(symbols.shape[1]):
        suffix = f"/j{r + 1}" if symbols.shape[1] > 1 else ""
        ctx.recording.series(f"hmm/symbol/{name}{suffix}", symbols[:, r], steps=ends,
                             seconds_per_step=dt)
    ctx.recording.series(f"hmm/log_increment/{name}", increment, steps=ends,
                         seconds_per_step=dt, color=colour)
    statistic, threshold = judged
    ctx.recording.series(f"hmm/monitor/{name}", statistic, steps=ends, seconds_per_step=dt,
                         color=colour)
    ctx.recording.series(f"hmm/monitor/{name}_threshold", np.full(len(ends), threshold),
                         steps=ends, seconds_per_step=dt)

