"""Paper 001's last claims as findings (1 holds, 0 does not), read from the rows the
held-out monitor, the correction and the pace executor wrote, so a sweep's summary
counts each as k of n seeds."""

from __future__ import annotations

import math

#: finding: (what it asks, {quantity: (comparison, bound)}); a bound may name a row.
GOALS = {
    "monitor_sees_mistakes": ("held-out window AUC >= 0.9",
                              {"monitor/window_auc": (">=", 0.9)}),
    "monitor_detects": ("held-out detection >= 0.8 within the tolerance at <= 1 false "
                        "alarm a minute",
                        {"monitor/detection_rate": (">=", 0.8),
                         "monitor/false_alarms_per_minute": ("<=", 1.0)}),
    "correction_keeps_mistakes_out": (
        "label-free correction: at most 0.25 of the raw mistakes reach the arm, every ORU "
        "out, duration ratio <= 1.05",
        {"correction/mistakes_executed": ("<=", ("correction/raw/mistakes_executed", 0.25)),
         "correction/success_rate": (">=", 1.0),
         "correction/duration_ratio": ("<=", 1.05)}),
    "sluggish_removed": ("sluggish operations executed within 1.2 of the smooth median, "
                         "every one a success",
                         {"sluggish/duration_ratio": ("<=", 1.2),
                          "sluggish/success_rate": (">=", 1.0)}),
}


def goals(ctx) -> None:
    """One `finding/<goal>` row per goal whose rows this run wrote."""
    table = ctx.results.to_frame()
    values = dict(zip(table["quantity"], table[ctx.results.value_column]))
    for name, (what, tests) in GOALS.items():
        if not all(q in values for q in tests):
            continue
        holds = all(_holds(float(values[q]), op, _bound(bound, values))
                    for q, (op, bound) in tests.items())
        ctx.results.add(f"finding/{name}", int(holds), note=what)


def _bound(bound, values) -> float:
    if isinstance(bound, tuple):
        quantity, share = bound
        return share * float(values[quantity])
    return float(bound)


def _holds(value: float, op: str, bound: float) -> bool:
    if math.isnan(value):
        return False
    return value >= bound if op == ">=" else value <= bound
