"""The SM^2 studies' figures: each function draws one and returns it."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from hmmskill.io.figures import label_point
from hmmskill.monitor import window_end_samples
from hmmskill.worlds import sm2


def convergence_plot(per_iteration, best: int, worst: int, converged: int, space: str):
    """Figure 7 counterpart: the best and the worst operation's score per iteration."""
    steps = np.arange(len(per_iteration))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for idx, word, style in ((best, "best", "-"), (worst, "worst", ":")):
        ax.plot(steps, per_iteration[:, idx], style, marker="o", ms=3,
                label=f"No. {idx + 1} (final {word})")
    ax.axvline(converged, color="0.6", lw=0.8, label=f"converged ({converged})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("log P(O | lambda)")
    ax.set_title(f"Figure 7 counterpart ({space}): forward score per iteration")
    ax.legend(fontsize=8)
    return fig


def monitor_curve_plot(curves, space: str):
    """Detection rate against false alarms per minute, one line per detector, as the
    label-free alarm budget moves; each point labelled with its budget (alarms/min).
    ``curves``: {detector: [(budget, detection rate, false alarms/min), ...]}, or one
    such list."""
    if not isinstance(curves, dict):
        curves = {"monitor": curves}
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, curve in curves.items():
        budget, hit, false = (np.array(c, dtype=float) for c in zip(*curve))
        ax.plot(false, hit, "o-", label=name)
        points = {}  # budgets that end on one point (a saturated threshold) share a label
        for b, x, y in zip(budget, false, hit):
            if np.isfinite(x) and np.isfinite(y):
                points.setdefault((x, y), []).append(f"{b:g}")
        for (x, y), budgets in points.items():
            label_point(ax, ", ".join(budgets), (x, y), fontsize=6, offset=4)
    ax.axvline(1.0, color="0.6", lw=0.8, ls=":")
    ax.axhline(0.8, color="0.6", lw=0.8, ls=":", label="goal (>= 0.8 at <= 1/min)")
    ax.set_xlabel("false alarms per minute")
    ax.set_ylabel("planted mistakes detected within the tolerance")
    ax.set_ylim(-0.05, 1.05)
    ax.margins(x=0.08)
    ax.legend(fontsize=7)
    ax.set_title(f"Mistake monitors ({space}, held-out folds): alarm budget (alarms/min) "
                 f"swept", fontsize=10)
    return fig


def monitor_example_plot(operations, statistics, flags, thresholds, window: int, hop: int,
                         space: str, detector: str):
    """The first mistaken operation's Z and its alarm statistic, alarms and planted onsets;
    `thresholds` per operation (each its held-out fold's)."""
    mistaken = [i for i, op in enumerate(operations) if len(op.mistake_onsets)]
    i = mistaken[0] if mistaken else 0
    op, stat, flag, threshold = operations[i], statistics[i], flags[i], thresholds[i]
    ends = window_end_samples(len(stat), window, hop) / op.sample_rate
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    top.plot(op.t, op.z, "k-", lw=1)
    top.set_ylabel("Z (m)")
    bottom.plot(ends, stat, ".-", lw=0.8, ms=3, label=f"{detector} statistic")
    bottom.axhline(threshold, color="r", lw=0.8, label=f"threshold ({threshold:.2f})")
    bottom.plot(ends[flag], stat[flag], "rv", ms=6, label="in alarm")
    for ax in (top, bottom):
        for onset in op.mistake_onsets:
            ax.axvline(op.t[onset], color="orange", lw=1.2)
    bottom.set_xlabel("time (s); orange: planted mistaken command")
    bottom.set_ylabel("standardized")
    bottom.legend(fontsize=7)
    top.set_title(f"Monitor ({space}, held out): operation No. {op.index + 1} ({op.quality})")
    return fig


def typical_plot(operations):
    """Figures 4 and 5 counterpart: four typical operations in joint space and in Z."""
    chosen = []
    for quality in (*sm2.QUALITIES, "smooth"):
        pick = next((i for i, op in enumerate(operations)
                     if op.quality == quality and i not in chosen), None)
        if pick is not None:
            chosen.append(pick)
    fig, axes = plt.subplots(2, len(chosen), figsize=(3.2 * len(chosen), 5.2),
                             sharex="col", squeeze=False)
    for col, i in enumerate(chosen):
        op = operations[i]
        axes[0, col].plot(op.t, op.joints, lw=0.9)
        axes[0, col].set_title(f"No. {i + 1} ({op.quality})", fontsize=9)
        axes[1, col].plot(op.t, op.z, "k-", lw=1)
        for onset in op.mistake_onsets:
            axes[1, col].axvline(op.t[onset], color="orange", lw=1)
        axes[1, col].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("joint angles (rad)")
    axes[1, 0].set_ylabel("Z (m)")
    fig.suptitle("Figures 4/5 counterpart: joint paths differ (redundancy), Z paths alike")
    return fig
