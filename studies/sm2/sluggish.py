"""Sluggish motion removed in closed loop: held-out operations run again with a
`hmmskill.pace.PaceExecutor` between the operator and the arm; rows and `sluggish.csv`."""

from __future__ import annotations

import pandas as pd

from hmmskill.io.atomic import atomic_path
from hmmskill.io.progress import progress
from hmmskill.pace import PaceExecutor
from hmmskill.worlds.sm2 import closed_loop

from .schema import SIGNALS


def remove_sluggish(hmm, encoder, reference, calibration, calibration_progress, operations,
                    space, window, hop, params, seed, max_duration=90.0,
                    **settings) -> pd.DataFrame:
    """One row per operation of `operations`, each run in closed loop through an executor
    calibrated on `calibration` (the symbol sequences of a good operator's operations)
    with `calibration_progress` (their tool heights, per sample).

    hmm, encoder: the skill model; reference: the `Reference` of the best-ranked
    operation; space, window, hop, params, seed, max_duration: as
    `closed_loop.run_operation` takes them (seed: the one the operations were
    simulated with); settings: `PaceExecutor`'s. An operation in which the executor
    never takes over runs exactly as recorded (until its first take-over the executor
    sees the recording: `takes_over` replays it through the same calls), so only the
    others are simulated again. Columns: index, quality, raw_duration, duration (as
    executed), success, raw_success, taken_over (share of samples), simulated.
    """
    executor = PaceExecutor(hmm, encoder, reference, **settings).fit(
        calibration, calibration_progress)
    rows = []
    for op in operations:
        raw = closed_loop.outcome(op)
        simulated = takes_over(executor, op, space, window, hop)
        if simulated:
            run = closed_loop.run_operation(op.index, executor, space, window, hop, params,
                                            seed, max_duration=max_duration)
            done, share = closed_loop.outcome(run.operation, run), run.substituted.mean()
        else:
            done, share = raw, 0.0
        rows.append({"index": op.index, "quality": op.quality,
                     "raw_duration": raw["duration"], "duration": done["duration"],
                     "success": done["success"], "raw_success": raw["success"],
                     "taken_over": float(share), "simulated": simulated})
    return pd.DataFrame(rows)


def takes_over(executor, op, space, window, hop) -> bool:
    """Whether `executor` takes over anywhere in recorded operation `op`, fed the calls
    `closed_loop.run_operation` makes while every command passes."""
    signal = {"cartesian": op.z, "velocity": op.vz}[space]
    commands = op.commands()
    executor.reset()
    for k in range(len(commands)):
        if k >= window - 1 and (k - window + 1) % hop == 0:
            measured = signal[k - window + 1:k + 1]
            executor.observe(measured, measured)
        executor.command(commands[k], [op.z[k]])
        if executor.weight > 0:
            return True
    return False


def sluggish(study, operations, held_out, ctx) -> None:
    """Rows `sluggish/...`: every operation run by the executor of the fold that held it
    out (that fold's skill model and reference, calibrated on its calibration
    operations), its executed duration against its raw one and the smooth median."""
    cfg = study.sluggish
    if not cfg.enabled:
        return
    window, hop = study.window_hop
    signal = SIGNALS[study.SPACE]
    tables = []
    references = held_out.references(study, operations)
    for m, reference in progress(list(zip(held_out.models, references)), desc="sluggish",
                                 unit="fold"):
        calibration = [operations[i] for i in m.calibration]
        tables.append(remove_sluggish(
            m.hmm, m.encoder, reference,
            m.symbols([signal(op) for op in calibration]), [op.z for op in calibration],
            [operations[i] for i in m.test], study.SPACE, window, hop,
            study.operator_params(), ctx.seed_for("sm2/operations"),
            max_duration=study.max_duration, **cfg.settings()))
    table = pd.concat(tables).sort_values("index")
    with atomic_path(ctx.output_dir / "sluggish.csv") as tmp:
        table.to_csv(tmp, index=False)
    _rows(table, ctx)


def _rows(t, ctx) -> None:
    add = ctx.results.add
    smooth_median = float(t.loc[t.quality == "smooth", "raw_duration"].median())
    slow = t[t.quality == "sluggish"]
    how = (f"mean duration of the {len(slow)} held-out sluggish operations over the median "
           f"raw duration of the {int((t.quality == 'smooth').sum())} smooth ones "
           f"({smooth_median:.1f} s)")
    add("sluggish/duration_ratio", float(slow.duration.mean() / smooth_median),
        note=f"executed with the pace executor between operator and arm; {how} "
             f"(goal: <= 1.2)")
    add("sluggish/raw/duration_ratio", float(slow.raw_duration.mean() / smooth_median),
        note=f"as the operator did them; {how}")
    add("sluggish/success_rate", float(slow.success.mean()),
        note="sluggish operations executed: ORU unscrewed and lifted")
    for quality in ("smooth", "mistaken"):
        some = t[t.quality == quality]
        add(f"sluggish/{quality}/duration_ratio",
            float(some.duration.sum() / some.raw_duration.sum()),
            note=f"executed / raw, summed over the {len(some)} held-out {quality} "
                 f"operations: what the executor costs where nothing is slow; "
                 f"{int((some.duration > some.raw_duration + 0.5).sum())} of them longer "
                 f"by more than 0.5 s")
        add(f"sluggish/{quality}/success_rate", float(some.success.mean()),
            note=f"held-out {quality} operations executed")
    add("sluggish/taken_over_share", float(slow.taken_over.mean()),
        note="share of the samples of a sluggish operation at which the executor had the "
             "arm (mean)")
