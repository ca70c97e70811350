"""Correction in closed loop: each operation run again in the physics with the skill model
of the fold that held it out between the operator and the arm (`hmmskill.correction`),
against the raw operation and a replay of the best one; rows, `correction.csv`, a figure
and the recording."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun as rr

from hmmskill.correction import Corrector, Reference
from hmmskill.io.atomic import atomic_path
from hmmskill.io.progress import progress
from hmmskill.monitor import alarm_starts, window_end_samples
from hmmskill.worlds import sm2
from hmmskill.worlds.sm2 import arm, closed_loop

from .._app.run import RunContext
from .replay import _archetype

#: Where the raw and the corrected arm are drawn (m, world frame): side by side.
ARMS = {"raw": (0.0, 0.7, 0.0), "corrected": (0.0, -0.7, 0.0)}


def correction(study, operations, best, held_out, ctx: RunContext) -> None:
    """Raw against corrected against the best replayed, per operation and in total.

    Each operation is corrected by the skill model of the fold that held it out
    (`held_out`, a `detection.HeldOut`): that fold's encoder, HMM and calibrated monitor,
    and as reference its most likely training operation; nothing of the operation
    itself, and no label. An operation in which that monitor never alarms runs in
    closed loop exactly as recorded (what the monitor sees is the recording until its
    first alarm: tested), so only the others are simulated again. The mistaken
    operations are also run with the planted mistakes as an oracle monitor: what
    correction achieves once detection is perfect, with the reference's commands
    ("oracle") and, as the baseline that learns nothing, with the arm stopped while
    flagged ("oracle_stop")."""
    cfg = study.correction
    if not cfg.enabled:
        return
    window, hop = study.window_hop
    fs = operations[0].sample_rate
    settings = {"release_windows": cfg.release_windows,
                "takeover": int(round(cfg.takeover_time * fs)),
                "blend": int(round(cfg.blend_time * fs)),
                "max_samples": int(round(cfg.max_substitution_time * fs))}
    seed = ctx.seed_for("sm2/operations")
    references = []
    for reference in held_out.references(study, operations):
        stop = Reference(reference.commands * [0.0, 1.0, 1.0], reference.states,
                         reference.progress)  # Z velocity 0 while flagged
        references.append({"model": stop if cfg.policy == "stop" else reference,
                           "oracle": reference, "oracle_stop": stop})

    def rerun(op, monitor, policy, oracle=None):
        k = held_out.fold_of[op.index]
        model = held_out.models[k]
        corrector = Corrector(model.hmm, model.encoder, references[k][policy], monitor,
                              **settings)
        run = closed_loop.run_operation(op.index, corrector, study.SPACE, window, hop,
                                        study.operator_params(), seed,
                                        max_duration=study.max_duration, oracle=oracle)
        return run, corrector.log

    rows, shown = [], (None, (False, False))
    for op in progress(operations[:cfg.n_operations], desc="correction", unit="operation"):
        k = held_out.fold_of[op.index]
        simulated = bool(held_out.flags[op.index].any())
        if simulated:
            run, log = rerun(op, held_out.detectors[k], "model")
        else:
            run = closed_loop.ClosedLoopRun(op, op.commands(), np.ones(len(op.t)), False)
            log = {"statistic": held_out.statistics[op.index].tolist(),
                   "flag": [False] * len(held_out.statistics[op.index])}
        rows.append(_row(op, run, log, simulated))
        if op.quality == "mistaken":  # labels choose what the oracle runs, nothing else
            for policy in ("oracle", "oracle_stop"):
                oracle = closed_loop.PlantedMistakes()
                ideal, _ = rerun(op, oracle, policy, oracle)
                rows[-1].update({f"{policy}_{key}": v for key, v in
                                 closed_loop.outcome(ideal.operation, ideal).items()})
        spans = closed_loop.mistake_spans(run.proposed[:, 0], run.operation.mistake_onsets)
        interest = (op.quality == "mistaken",  # shown: the first substituting in a mistake
                    any(run.substituted[span].any() for span in spans))
        if shown[0] is None or interest > shown[1]:
            shown = ((op, run, log, held_out.thresholds[op.index]), interest)
    table = pd.DataFrame(rows)
    with atomic_path(ctx.output_dir / "correction.csv") as tmp:
        table.to_csv(tmp, index=False)
    _rows(table, closed_loop.outcome(sm2.replay_operation(operations[best])), best,
          cfg.policy, ctx)
    ctx.save_figure(_plot(*shown[0], window, hop, study.SPACE), "correction_example.png")
    _record(*shown[0], window, hop, ctx)


def _row(op, run, log, simulated):
    raw, corrected = closed_loop.outcome(op), closed_loop.outcome(run.operation, run)
    return {"trajectory": op.index + 1, "quality": op.quality, "simulated": simulated,
            **{f"raw_{k}": v for k, v in raw.items()},
            **{f"corrected_{k}": v for k, v in corrected.items()},
            "alarms": len(alarm_starts(log["flag"])),
            "substituted_share": float(run.substituted.mean()), "timed_out": run.timed_out}


def _pooled_rms(table, which):
    weights = table[f"{which}_duration"]
    return float(np.sqrt((table[f"{which}_rms_jerk"] ** 2 * weights).sum() / weights.sum()))


def _rows(t, replay, best, policy, ctx):
    n, add = len(t), ctx.results.add
    planted = int(t["raw_mistakes"].sum())
    how = (f"{n} operations, each with the skill model and label-free monitor of the fold "
           f"that held it out between operator and arm (policy: {policy})")
    add("correction/success_rate", float(t["corrected_success"].mean()),
        note=f"ORU unscrewed and lifted >= {closed_loop.SUCCESS_LIFT:g} of the planned lift; "
             f"{how}; {int(t['timed_out'].sum())} timed out")
    add("correction/raw/success_rate", float(t["raw_success"].mean()),
        note="the recorded operations, as the operator did them")
    add("correction/replay/success", float(replay["success"]),
        note=f"No. {best + 1} (the most likely) replayed open loop")
    for measure, name in (("duration", "duration"), ("path_length", "path_length")):
        add(f"correction/{name}_ratio",
            float(t[f"corrected_{measure}"].sum() / t[f"raw_{measure}"].sum()),
            note=f"corrected / raw, summed over the {n}; the best replayed for each: "
                 f"{n * replay[measure] / t[f'raw_{measure}'].sum():.3f}")
    add("correction/jerk_ratio", _pooled_rms(t, "corrected") / _pooled_rms(t, "raw"),
        note=f"RMS jerk of the tool (third differences at 40 Hz), pooled over time, "
             f"corrected / raw; the best replayed: "
             f"{replay['rms_jerk'] / _pooled_rms(t, 'raw'):.3f}")
    share = t["corrected_executed_share"].dropna()
    add("correction/mistakes_executed", int(t["corrected_mistakes_executed"].sum()),
        note=f"of {int(t['corrected_mistakes'].sum())} planted mistaken commands, those with "
             f"more than half of their commanded displacement passed to the arm; mean "
             f"share passed {share.mean() if len(share) else float('nan'):.2f}")
    add("correction/raw/mistakes_executed", int(t["raw_mistakes_executed"].sum()),
        note=f"of {planted} planted: all reach the arm without correction")
    m = t[t["quality"] == "mistaken"]
    for name, given in (("oracle", "the fold's most likely training operation's commands"),
                        ("oracle_stop", "Z velocity 0 (the arm stopped)")):
        if not len(m):
            break
        how = f"the {len(m)} mistaken operations, the planted mistakes as the monitor " \
              f"(an oracle), {given} while flagged"
        add(f"correction/{name}/mistakes_executed", int(m[f"{name}_mistakes_executed"].sum()),
            note=f"of {int(m[f'{name}_mistakes'].sum())} planted; {how}; mean share passed "
                 f"{m[f'{name}_executed_share'].mean():.2f}")
        add(f"correction/{name}/success_rate", float(m[f"{name}_success"].mean()), note=how)
        add(f"correction/{name}/duration_ratio",
            float(m[f"{name}_duration"].sum() / m["raw_duration"].sum()),
            note=f"corrected / raw; {how}")
        add(f"correction/{name}/jerk_ratio", _pooled_rms(m, name) / _pooled_rms(m, "raw"),
            note=f"corrected / raw; {how}")
    add("correction/simulated", int(t["simulated"].sum()),
        note=f"of the {n} operations, those the monitor alarmed in, run again in MuJoCo (the "
             f"others run exactly as recorded: the monitor sees the recording until it "
             f"alarms)")
    add("correction/substituted_share", float(t["substituted_share"].mean()),
        note="share of samples at which the arm got the reference's command (mean over "
             "operations)")
    add("correction/alarms_per_minute",
        float(t["alarms"].sum() / (t["corrected_duration"].sum() / 60)),
        note="alarms (runs of flagged windows of the operator's proposal) per minute of "
             "corrected operation")


def _plot(op, run, log, threshold, window, hop, space):
    """One operation: Z raw and corrected, the operator's and the executed command, alarms."""
    corrected = run.operation
    ends = window_end_samples(len(log["flag"]), window, hop) / op.sample_rate
    flags = np.array(log["flag"], dtype=bool)
    fig, (top, mid, bottom) = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    top.plot(op.t, op.z, "0.5", lw=1, label="raw (recorded)")
    top.plot(corrected.t, corrected.z, "C0", lw=1.2, label="corrected")
    top.set_ylabel("Z (m)")
    mid.plot(corrected.t, run.proposed[:, 0], "0.5", lw=1, label="operator's command")
    mid.plot(corrected.t, corrected.command_vz, "C0", lw=1, label="to the arm")
    mid.set_ylabel("Z velocity command (m/s)")
    bottom.plot(ends, log["statistic"], ".-", lw=0.8, ms=3,
                label="monitor of the operator's window after the executed past")
    bottom.axhline(threshold, color="r", lw=0.8, label=f"threshold ({threshold:.2f})")
    bottom.plot(ends[flags], np.asarray(log["statistic"])[flags], "rv", ms=6, label="alarm")
    bottom.set_ylabel("alarm statistic")
    bottom.set_xlabel("time (s); orange: planted mistaken commands of the corrected run")
    for span in closed_loop.mistake_spans(run.proposed[:, 0], corrected.mistake_onsets):
        for ax in (top, mid, bottom):
            ax.axvspan(corrected.t[span[0]], corrected.t[span[-1]], color="orange", alpha=0.3)
    for ax in (top, mid, bottom):
        ax.legend(fontsize=7, loc="best")
    top.set_title(f"Correction in closed loop ({space}): operation No. {op.index + 1} "
                  f"({op.quality})")
    return fig


def _record(op, run, log, threshold, window, hop, ctx):
    """The raw and the corrected arm side by side on one timeline, with the alarms."""
    shapes = arm.scene_geometry()
    dt = 1.0 / op.sample_rate
    for name, performed in (("raw", op), ("corrected", run.operation)):
        ctx.recording.static(f"correction/world/{name}", rr.Transform3D(translation=ARMS[name]))
        for body in dict.fromkeys(s.body for s in shapes):
            for g, shape in enumerate(s for s in shapes if s.body == body):
                ctx.recording.static(f"correction/world/{name}/{body}/geom{g}",
                                     _archetype(shape))
        for b, body in enumerate(performed.body_names):
            ctx.recording.poses(f"correction/world/{name}/{body}",
                                performed.body_positions[:, b],
                                performed.body_quaternions[:, b], seconds_per_step=dt)
        ctx.recording.series(f"correction/z/{name}", performed.z, seconds_per_step=dt)
    ctx.recording.series("correction/command/operator", run.proposed[:, 0], seconds_per_step=dt)
    ctx.recording.series("correction/command/arm", run.operation.command_vz,
                         seconds_per_step=dt)
    ends = window_end_samples(len(log["flag"]), window, hop)
    ctx.recording.series("correction/monitor/statistic", log["statistic"],
                         steps=ends, seconds_per_step=dt)
    ctx.recording.series("correction/monitor/threshold", np.full(len(ends), threshold),
                         steps=ends, seconds_per_step=dt)
    ctx.recording.series("correction/monitor/alarm", np.asarray(log["flag"], dtype=float),
                         steps=ends, seconds_per_step=dt)
