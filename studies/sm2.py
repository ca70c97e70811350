"""Paper 001, section 5: HMM skill models of the SM^2 ORU exchange, in one space per study.

`sm2_cartesian` (Z position), `sm2_joint` (seven joints, one codebook per joint, the
product emission) and `sm2_velocity` (Z velocity) share everything here and differ
only in their schema's SPACE and defaults. Each study:

1. simulates the operator's 100 operations once (cached, shared by the three studies);
2. encodes them (16-point Hamming windows every 8 points, 16 FFT amplitudes, LBG) and
   trains a 5-state Bakis HMM with Baum-Welch, scoring every operation after each
   iteration (Figure 7) and at the end (Figures 8-10, `scores.csv`);
3. measures what the paper could not: how well the score separates smooth operations
   from sluggish or mistaken ones (the simulated operator's quality labels, which
   training and encoding never see);
4. the paper's three uses of the model: online update (operations fed one by one to
   `partial_fit`, ranking compared with batch training), correction (a causal monitor
   on per-window forward-score increments, scored against the planted mistakes) and
   selection (the best operation replayed by the robot and recorded).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import ClassVar, List

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb
from scipy.stats import spearmanr

from hmmskill.io.atomic import atomic_path
from hmmskill.io.figures import label_point, ranking_plot
from hmmskill.io.progress import progress
from hmmskill.metrics import free_parameters, iterations_to_converge, roc_auc
from hmmskill.monitor import alarm_starts, score_alarms, window_end_samples
from hmmskill.worlds import sm2
from hmmskill.worlds.sm2 import arm
from hmmskill.worlds.sm2.io import FORMAT_VERSION, from_arrays, to_arrays

from .app import InputError, RunContext
from .config import (
    EncoderConfig,
    HMMConfig,
    check_codebook,
    check_model,
    require,
    require_positive,
)

log = logging.getLogger(__name__)

RANK_BY = ("total", "per_symbol")
#: The signal each space's HMM learns, as a (T, d) array of one operation.
SIGNALS = {
    "cartesian": lambda op: op.z[:, None],
    "joint": lambda op: op.joints,
    "velocity": lambda op: op.vz[:, None],
}
#: The code that simulates the operations, hashed into their cache entry's key.
SIMULATION = ("hmmskill.worlds.sm2", "numpy", "mujoco", "dm_control")
#: Where each run of the arm is drawn in the 3D view (m, world frame): side by side.
RUN_OFFSETS = {"replay": (0.0, 0.0, 0.0), "best": (0.0, 1.4, 0.0), "worst": (0.0, -1.4, 0.0)}


@dataclass
class Sm2Study:
    """Settings shared by the three SM^2 studies; a subclass fixes SPACE and the defaults.

    n_operations, quality_mix (smooth, sluggish, mistaken), max_duration (s): the
    simulated data set (the world and IK keep their defaults). rank_by: which score
    ranks ("total" log P(O|lambda) as the paper, or "per_symbol", its mean per window).
    converge_fraction: iterations_to_converge is the first iteration whose training
    log-likelihood is within this fraction of the total rise of its final value.
    online_batch: operations per `partial_fit` call; online_every: rank all operations
    after every this many arrivals. monitor_quantile: the monitor's threshold is this
    quantile of all training increments; monitor_tolerance: seconds after a mistake's
    onset in which a flag counts as its detection.
    """

    SPACE: ClassVar[str] = ""
    FIGURE: ClassVar[int] = 0
    PAPER: ClassVar[dict] = {}

    name: str = ""
    n_operations: int = 100
    quality_mix: List[float] = field(default_factory=lambda: [0.6, 0.2, 0.2])
    max_duration: float = 90.0
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        window=16, hop=8, spectrum="amplitude", fft_mode="twosided", n_levels=256))
    hmm: HMMConfig = field(default_factory=HMMConfig)
    rank_by: str = "total"
    converge_fraction: float = 0.01
    online_batch: int = 1
    online_every: int = 10
    monitor_quantile: float = 0.02
    monitor_tolerance: float = 1.0

    def __post_init__(self):
        require_positive("study", self, "n_operations", "max_duration", "converge_fraction",
                         "online_batch", "online_every", "monitor_tolerance")
        require(self.n_operations >= 4, "study.n_operations", self.n_operations, ">= 4")
        require(self.rank_by in RANK_BY, "study.rank_by", self.rank_by, f"one of {RANK_BY}")
        require(0 < self.monitor_quantile < 0.5, "study.monitor_quantile",
                self.monitor_quantile, "in (0, 0.5)")
        require(self.converge_fraction < 1, "study.converge_fraction",
                self.converge_fraction, "< 1")
        check_model(self)
        layout = "streams" if self.SPACE == "joint" else "joined"
        require(self.encoder.layout == layout, "study.encoder.layout", self.encoder.layout,
                f"{layout!r} in the {self.SPACE} space")
        try:
            self.operator_params()
        except ValueError as exc:
            raise ValueError(f"study.quality_mix: {exc}") from exc

    def operator_params(self) -> sm2.OperatorParams:
        return sm2.OperatorParams(quality_mix=tuple(float(p) for p in self.quality_mix))


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Tabs(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="SM^2: replay (centre), best, worst"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="signals/z", name="Z position (m)"),
                rrb.TimeSeriesView(origin="signals/vz", name="Z velocity (m/s)"),
                rrb.TimeSeriesView(origin="signals/joints",
                                   name="joint angles of the replay (rad)"),
                rrb.TimeSeriesView(origin="hmm/symbol", name="symbols"),
                rrb.TimeSeriesView(origin="hmm/log_increment",
                                   name="log P(o_t | past): the monitor"),
            ),
            column_shares=[3, 2], name="operations"),
        rrb.Vertical(
            rrb.TimeSeriesView(origin="hmm/training", name="training log-likelihood"),
            rrb.TimeSeriesView(origin="hmm/convergence", name="Figure 7: best and worst"),
            rrb.TimeSeriesView(origin="scores", name="Figures 8-10: score per trajectory"),
            rrb.TimeSeriesView(origin="online", name="online vs batch ranking"),
            name="training"),
    ))


def run(study: Sm2Study, ctx: RunContext) -> None:
    operations = load_operations(study, ctx)
    qualities = np.array([op.quality for op in operations])
    _data_rows(study, operations, ctx)
    _typical_figure(operations, ctx)

    signals = [SIGNALS[study.SPACE](op) for op in operations]
    try:  # a codebook larger than the data's variety fails here, not inside LBG
        check_codebook(study.encoder, signals, f"the {len(operations)} simulated operations")
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    encoder = study.encoder.build(random_state=ctx.seed_for("sm2/encoder"))
    log.info("%s: encoding (LBG, %d levels)", study.name, study.encoder.n_levels)
    symbols = encoder.fit_transform(signals)
    lengths = np.array([len(s) for s in symbols])
    log.info("%s: %d operations -> %d symbols (%s codebook(s) of %s)", study.name,
             len(symbols), lengths.sum(), encoder.n_streams_, encoder.n_symbols_)

    hmm, per_iteration, curve = train(study, encoder.n_symbols_, symbols,
                                      ctx.seed_for("sm2/hmm"))
    totals = hmm.score_many(symbols)
    scores = {"total": totals, "per_symbol": totals / lengths}
    ranked = scores[study.rank_by]
    best, worst = int(np.argmax(ranked)), int(np.argmin(ranked))
    _training_results(study, hmm, curve, per_iteration, best, worst, lengths, ctx)
    _ranking_results(study, scores, qualities, lengths, best, worst, ctx)

    _online(study, encoder.n_symbols_, symbols, ranked, ctx)
    increments, flags = _monitor(study, hmm, encoder, symbols, operations, ctx)
    _write_scores(study, operations, scores, lengths, flags, ctx)
    _selection(study, hmm, encoder, operations, best, worst, increments, ctx)


# ---------------------------------------------------------------------------- data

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


def _data_rows(study: Sm2Study, operations, ctx: RunContext) -> None:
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


def train(study: Sm2Study, n_symbols, symbols, seed: int):
    """Batch Baum-Welch on all operations; returns the HMM, the score of every operation
    under the initial model and after each iteration (n_iter + 1, n), and the training
    log-likelihood after k = 0 .. n_iter updates (the initial model first)."""
    hmm = study.hmm.build(n_symbols, seed)
    per_iteration = [hmm.initialize().score_many(symbols)]  # iteration 0: the initial model
    log.info("training a %d-state %s HMM, %d iterations", study.hmm.n_states,
             study.hmm.topology, study.hmm.n_iter)
    study.hmm.fit(hmm, symbols, init=False,  # starts from the model just scored
                  callback=lambda k, model: per_iteration.append(model.score_many(symbols)))
    per_iteration = np.array(per_iteration)
    curve = per_iteration.sum(axis=1)
    return hmm, per_iteration, curve


def _training_results(study, hmm, curve, per_iteration, best, worst, lengths, ctx):
    converged = iterations_to_converge(curve, study.converge_fraction)
    ctx.results.add(
        "iterations_to_converge", converged, paper="about 6",
        note=f"first iteration whose training log-likelihood is within "
             f"{study.converge_fraction:.0%} of the total rise (initial model to the "
             f"{study.hmm.n_iter}th update) from its final value")
    if len(curve) > 6:
        ctx.results.add("loglik_rise_at_6", float((curve[6] - curve[0]) / (curve[-1] - curve[0])),
                        paper="converged after about 6",
                        note="share of the training log-likelihood's total rise reached "
                             "after 6 iterations")
    n_params = free_parameters(hmm)
    ctx.results.add("hmm/free_parameters", n_params,
                    note=f"{lengths.sum()} training symbols, "
                         f"{lengths.sum() / n_params:.2f} per parameter (paper 000 asks for "
                         f"well over 1)")
    ctx.recording.series("hmm/training/loglik", curve, timeline="iteration")
    steps = np.arange(len(per_iteration))
    for idx, word in ((best, "best"), (worst, "worst")):
        ctx.recording.series(f"hmm/convergence/{word}", per_iteration[:, idx], steps=steps,
                             timeline="iteration")
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for idx, word, style in ((best, "best", "-"), (worst, "worst", ":")):
        ax.plot(steps, per_iteration[:, idx], style, marker="o", ms=3,
                label=f"No. {idx + 1} (final {word})")
    ax.axvline(converged, color="0.6", lw=0.8, label=f"converged ({converged})")
    ax.set_xlabel("iteration")
    ax.set_ylabel("log P(O | lambda)")
    ax.set_title(f"Figure 7 counterpart ({study.SPACE}): forward score per iteration")
    ax.legend(fontsize=8)
    ctx.save_figure(fig, f"fig7_convergence_{study.SPACE}.png")


# ---------------------------------------------------------------------------- ranking

def _ranking_results(study, scores, qualities, lengths, best, worst, ctx):
    numbers = np.arange(1, len(qualities) + 1)
    mismatch = "our trajectory numbers cannot match the paper's (different recordings)"
    for idx, word in ((best, "best"), (worst, "worst")):
        ctx.results.add(word, int(numbers[idx]), paper=study.PAPER[word],
                        note=f"No. {idx + 1} is {qualities[idx]} ({lengths[idx]} symbols); "
                             f"ranked by {study.rank_by}; {mismatch}")
    smooth = qualities == "smooth"
    meaning = {
        "total": "log P(O|lambda), the paper's score (favours short operations)",
        "per_symbol": "log P(O|lambda) / T (how typical the windows are, whatever the length)",
        "length_only": "minus the number of symbols: the baseline that shows what "
                       "duration alone gives"}
    others = {"rest": "sluggish or mistaken", "sluggish": "sluggish", "mistaken": "mistaken"}
    for rank_by, score in (*scores.items(), ("length_only", -lengths.astype(float))):
        for versus, other in others.items():
            sel = smooth | (qualities == versus) if versus != "rest" else slice(None)
            quantity = f"auc/{rank_by}" + ("" if versus == "rest" else f"/vs_{versus}")
            if smooth[sel].all() or not smooth[sel].any():
                ctx.results.add(quantity, float("nan"), note="a class is missing")
                continue
            ctx.results.add(quantity, roc_auc(score[sel], smooth[sel]),
                            note=f"P(a smooth operation scores above a {other} one) by "
                                 f"{meaning[rank_by]}; labels never seen by training")
    ctx.recording.series(f"scores/{study.rank_by}", scores[study.rank_by], steps=numbers,
                         timeline="trajectory")
    fig = ranking_plot(scores[study.rank_by],
                       f"Figure {study.FIGURE} counterpart ({study.SPACE}): "
                       f"score of every trajectory",
                       "log P(O | lambda)" + (" per symbol" if study.rank_by == "per_symbol"
                                              else ""), labels=qualities)
    ctx.save_figure(fig, f"fig{study.FIGURE}_scores_{study.SPACE}.png")


def _write_scores(study, operations, scores, lengths, flags, ctx):
    ranked = scores[study.rank_by]
    frame = pd.DataFrame({
        "trajectory": [op.index + 1 for op in operations],
        "score": ranked,
        "quality": [op.quality for op in operations],
        "score_total": scores["total"],
        "score_per_symbol": scores["per_symbol"],
        "rank": (-ranked).argsort(kind="stable").argsort() + 1,
        "n_samples": [len(op.t) for op in operations],
        "n_symbols": lengths,
        "n_mistakes": [len(op.mistake_onsets) for op in operations],
        "monitor_alarms": [len(alarm_starts(f)) for f in flags],
    })
    with atomic_path(ctx.output_dir / "scores.csv") as tmp:
        frame.to_csv(tmp, index=False)


# ---------------------------------------------------------------------------- online

def online_models(study: Sm2Study, n_symbols, symbols, seed: int):
    """Feed the operations in arrival order to `partial_fit`, `online_batch` at a time.

    Yields (operations seen, model) after each call. `partial_fit` accumulates each
    batch's expected counts under the model as it was when the batch arrived and
    re-estimates from all counts so far (incremental EM, one pass over the data):
    fed everything in one call it is `fit(n_iter=1)` from the same initial model.
    """
    hmm = study.hmm.build(n_symbols, seed)
    for start in range(0, len(symbols), study.online_batch):
        hmm.partial_fit(symbols[start:start + study.online_batch], floor=study.hmm.floor)
        yield min(start + study.online_batch, len(symbols)), hmm


def _online(study, n_symbols, symbols, batch_scores, ctx):
    lengths = np.array([len(s) for s in symbols])
    seen, rho = [], []
    for n_seen, hmm in online_models(study, n_symbols, symbols, ctx.seed_for("sm2/hmm")):
        if n_seen % study.online_every and n_seen != len(symbols):
            continue
        totals = hmm.score_many(symbols)
        score = totals if study.rank_by == "total" else totals / lengths
        seen.append(n_seen)
        rho.append(spearmanr(score, batch_scores).statistic)
        ctx.results.add(f"online/spearman_after_{n_seen}", float(rho[-1]),
                        note=f"ranking of all {len(symbols)} by the model updated online "
                             f"with the first {n_seen} (partial_fit, batches of "
                             f"{study.online_batch}) against batch training on all "
                             f"({study.hmm.n_iter} iterations)")
    ctx.recording.series("online/spearman", rho, steps=seen, timeline="arrivals")
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(seen, rho, "o-")
    ax.set_xlabel("operations fed to the online update")
    ax.set_ylabel("Spearman rho with the batch ranking")
    ax.set_ylim(min(0.0, min(rho)) - 0.05, 1.05)
    ax.set_title(f"Online update ({study.SPACE}): ranking of all {len(symbols)} operations")
    ctx.save_figure(fig, "online_convergence.png")


# ---------------------------------------------------------------------------- monitor

def _evaluate_monitor(increments, operations, threshold, window, hop, tolerance):
    """Detections, delays (samples) and false alarms per quality at one threshold."""
    detected, delays, false_alarms = [], [], {q: [] for q in sm2.QUALITIES}
    for op, inc in zip(operations, increments):
        ends = window_end_samples(len(inc), window, hop)
        hit, delay, false = score_alarms(ends[alarm_starts(inc < threshold)],
                                         op.mistake_onsets, tolerance)
        detected.extend(hit)
        delays.extend(delay)
        false_alarms[op.quality].append(false)
    return detected, delays, false_alarms


#: Threshold quantiles swept for the monitor's operating curve.
CURVE_QUANTILES = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)


def _monitor(study, hmm, encoder, symbols, operations, ctx):
    """Flag windows whose log P(o_t | past) falls below a label-free threshold."""
    increments = [hmm.log_increments(s) for s in symbols]
    pooled = np.concatenate(increments)
    threshold = float(np.quantile(pooled, study.monitor_quantile))
    flags = [inc < threshold for inc in increments]
    window, hop = encoder.window, encoder.effective_hop
    fs = operations[0].sample_rate
    tolerance = int(round(study.monitor_tolerance * fs))
    detected, delays, false_alarms = _evaluate_monitor(increments, operations, threshold,
                                                       window, hop, tolerance)
    near_mistake = []
    for op, inc in zip(operations, increments):
        gap = (window_end_samples(len(inc), window, hop)[None, :]
               - np.asarray(op.mistake_onsets)[:, None])
        near_mistake.append(((gap >= 0) & (gap <= tolerance)).any(axis=0))
    minutes = sum(op.duration for op in operations) / 60
    ctx.results.add("monitor/threshold", threshold,
                    note=f"the {study.monitor_quantile:g} quantile of log P(o_t | past) over "
                         f"all training windows (no labels)")
    ctx.results.add("monitor/detection_rate",
                    float(np.mean(detected)) if detected else float("nan"),
                    note=f"{int(np.sum(detected))} of {len(detected)} planted mistaken "
                         f"commands flagged by a window ending within "
                         f"{study.monitor_tolerance:g} s after the onset")
    ctx.results.add("monitor/detection_delay_s",
                    float(np.mean(delays)) / fs if delays else float("nan"),
                    note="mean, from the onset to the end of the first flagged window")
    for quality, counts in false_alarms.items():
        ctx.results.add(f"monitor/false_alarms_per_operation/{quality}",
                        float(np.mean(counts)) if counts else float("nan"),
                        note="alarms (runs of flagged windows) detecting no planted "
                             "mistake" + (", outside the mistakes' tolerance windows"
                                          if quality == "mistaken" else ""))
    ctx.results.add("monitor/false_alarms_per_minute",
                    sum(map(sum, false_alarms.values())) / minutes,
                    note=f"over all {len(operations)} operations ({minutes:.1f} min)")
    near_mistake = np.concatenate(near_mistake)
    ctx.results.add("monitor/window_auc",
                    roc_auc(-np.concatenate(increments), near_mistake)
                    if 0 < near_mistake.sum() < len(near_mistake) else float("nan"),
                    note="threshold-free: P(a window ending within the tolerance after a "
                         "mistake's onset has a lower log P(o_t | past) than any other "
                         "window); 0.5 is chance")
    curve = []
    for q in CURVE_QUANTILES:
        hits, _, false = _evaluate_monitor(increments, operations,
                                           float(np.quantile(pooled, q)), window, hop,
                                           tolerance)
        curve.append((q, float(np.mean(hits)) if hits else float("nan"),
                      sum(map(sum, false.values())) / minutes))
        ctx.results.add(f"monitor/curve/quantile_{q:g}", curve[-1][1],
                        note=f"detection rate at the {q:g} quantile threshold; "
                             f"{curve[-1][2]:.2f} false alarms per minute")
    _monitor_curve_figure(study, curve, ctx)
    _monitor_figure(study, encoder, operations, increments, flags, threshold, ctx)
    return increments, flags


def _monitor_curve_figure(study, curve, ctx):
    ctx.save_figure(monitor_curve_plot(curve, study.SPACE), "monitor_operating_curve.png")


def monitor_curve_plot(curve, space: str):
    """Detection rate against false alarms as the label-free threshold moves; each point
    labelled with its threshold quantile (inside the axes)."""
    q, hit, false = (np.array(c, dtype=float) for c in zip(*curve))
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    ax.plot(false, hit, "o-")
    ax.set_xlabel("false alarms per minute")
    ax.set_ylabel("planted mistakes detected")
    ax.set_ylim(-0.05, 1.05)
    ax.margins(x=0.08)
    for qi, x, y in zip(q, false, hit):
        if np.isfinite(x) and np.isfinite(y):
            label_point(ax, f"q={qi:g}", (x, y), fontsize=7, offset=5)
    ax.set_title(f"Mistake monitor ({space}): threshold quantile swept")
    return fig





def _monitor_figure(study, encoder, operations, increments, flags, threshold, ctx):
    mistaken = [i for i, op in enumerate(operations) if len(op.mistake_onsets)]
    i = mistaken[0] if mistaken else 0
    op, inc, flag = operations[i], increments[i], flags[i]
    ends = window_end_samples(len(inc), encoder.window,
                              encoder.effective_hop) / op.sample_rate
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    top.plot(op.t, op.z, "k-", lw=1)
    top.set_ylabel("Z (m)")
    bottom.plot(ends, inc, ".-", lw=0.8, ms=3, label="log P(o_t | past)")
    bottom.axhline(threshold, color="r", lw=0.8, label=f"threshold ({threshold:.2f})")
    bottom.plot(ends[flag], inc[flag], "rv", ms=6, label="flagged")
    for ax in (top, bottom):
        for onset in op.mistake_onsets:
            ax.axvline(op.t[onset], color="orange", lw=1.2)
    bottom.set_xlabel("time (s); orange: planted mistaken command")
    bottom.set_ylabel("nats")
    bottom.legend(fontsize=7)
    top.set_title(f"Monitor ({study.SPACE}): operation No. {op.index + 1} ({op.quality})")
    ctx.save_figure(fig, "monitor_example.png")


# ---------------------------------------------------------------------------- selection

def _selection(study, hmm, encoder, operations, best, worst, increments, ctx):
    """Replay the most likely performance on the robot; record it beside best and worst."""
    chosen = operations[best]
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
    replay_increments = hmm.log_increments(encoder.transform(SIGNALS[study.SPACE](replay)))
    ctx.results.add("replay/nominal_posture/score", float(replay_increments.sum()),
                    note=f"log P(O|lambda) of the replay; the recording scored "
                         f"{increments[best].sum():.1f} (joint space sees the other "
                         f"joint paths, Cartesian space does not)")
    _log_scene(ctx)
    runs = (("replay", replay, replay_increments), ("best", chosen, increments[best]),
            ("worst", operations[worst], increments[worst]))
    for name, op, increment in runs:
        _log_run(study, name, op, encoder, increment, ctx)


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


def _log_run(study, name, op, encoder, increment, ctx):
    """Body poses, Z, vertical velocity, symbols and monitor increments of one run."""
    dt = 1.0 / op.sample_rate
    for b, body in enumerate(op.body_names):
        ctx.recording.poses(f"world/{name}/{body}", op.body_positions[:, b],
                            op.body_quaternions[:, b], seconds_per_step=dt)
    ctx.recording.series(f"signals/z/{name}", op.z, seconds_per_step=dt)
    ctx.recording.series(f"signals/vz/{name}", op.vz, seconds_per_step=dt)
    if name == "replay":
        for j in range(op.joints.shape[1]):
            ctx.recording.series(f"signals/joints/j{j + 1}", op.joints[:, j],
                                 seconds_per_step=dt)
    symbols = encoder.transform(SIGNALS[study.SPACE](op)).reshape(len(increment), -1)
    ends = window_end_samples(len(increment), encoder.window, encoder.effective_hop)
    for r in range(symbols.shape[1]):
        suffix = f"/j{r + 1}" if symbols.shape[1] > 1 else ""
        ctx.recording.series(f"hmm/symbol/{name}{suffix}", symbols[:, r], steps=ends,
                             seconds_per_step=dt)
    ctx.recording.series(f"hmm/log_increment/{name}", increment, steps=ends,
                         seconds_per_step=dt)


# ---------------------------------------------------------------------------- figure 4/5

def _typical_figure(operations, ctx: RunContext) -> None:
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
    ctx.save_figure(fig, "fig4_5_typical.png")
