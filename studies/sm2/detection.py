"""The mistake monitor on held-out folds: every encoding and detector of
`hmmskill.monitor`, and the Mahalanobis baseline, fitted and calibrated on the training
folds and scored on the held-out one, measured side by side against the planted
mistakes."""

from __future__ import annotations

import dataclasses

import numpy as np

from hmmskill.metrics import roc_auc
from hmmskill.monitor import (
    alarm_starts,
    budget_threshold,
    score_alarms,
    window_end_samples,
)

from .figures import monitor_curve_plot, monitor_example_plot
from .folds import FoldModel, fit_folds
from .schema import SIGNALS, Sm2Study

#: The rows each monitor gets, as `monitor/<encoding>/<detector>/<row>`.
ROWS = ("window_auc", "detection_rate", "false_alarms_per_minute", "detection_delay_s")


@dataclasses.dataclass
class HeldOut:
    """The kept monitor, each operation scored by the fold that held it out: `models`
    and `detectors` per fold, `fold_of` each operation's fold, `statistics` and
    `flags` per operation, `thresholds` per operation (its fold's)."""

    models: list[FoldModel]
    detectors: list
    fold_of: np.ndarray
    statistics: list[np.ndarray]
    flags: list[np.ndarray]
    thresholds: np.ndarray
    _references: list = dataclasses.field(default_factory=list, repr=False)

    def references(self, study: Sm2Study, operations) -> list:
        """Per fold, its most likely training operation as a `Reference` (computed once,
        for the correction and the pace executor alike)."""
        if not self._references:
            self._references = [m.reference(operations, study.SPACE, study.rank_by)
                                for m in self.models]
        return self._references

    def judge(self, fold: int, signal: np.ndarray) -> tuple[np.ndarray, float]:
        """The alarm statistic of a new (T, d) signal under one fold's monitor, and its
        threshold."""
        symbols = self.models[fold].encoder.encode(signal)
        detector = self.detectors[fold]
        return detector.statistics(symbols), detector.threshold_


def near_onsets(onsets, ends, tolerance: int) -> np.ndarray:
    """Per window end (sample): does it fall within the tolerance after an onset?"""
    gap = np.asarray(ends)[None, :] - np.asarray(onsets, dtype=int)[:, None]
    return ((gap >= 0) & (gap <= tolerance)).any(axis=0)


def minutes_outside(op, tolerance: int) -> float:
    """Minutes of the operation outside the tolerance after each onset: the time in which
    an alarm is false."""
    return float((~near_onsets(op.mistake_onsets, np.arange(len(op.t)), tolerance)).sum()
                 / op.sample_rate / 60)


def score_fold(statistics, threshold, operations, window: int, hop: int,
               tolerance: int) -> dict:
    """One monitor (its threshold, or one per operation) on held-out operations: window
    AUC (windows ending within the tolerance after an onset against the rest),
    detection per planted onset (an alarm within the tolerance after it), delays, and
    false alarms (alarms detecting no onset) per minute outside the tolerances."""
    hits, delays, false, near = [], [], 0, []
    thresholds = np.broadcast_to(threshold, (len(operations),))
    for op, stat, level in zip(operations, statistics, thresholds):
        ends = window_end_samples(len(stat), window, hop)
        hit, delay, n_false = score_alarms(ends[alarm_starts(stat > level)],
                                           op.mistake_onsets, tolerance)
        hits.extend(hit)
        delays.extend(delay)
        false += n_false
        near.append(near_onsets(op.mistake_onsets, ends, tolerance))
    near, pooled = np.concatenate(near), np.concatenate(statistics)
    minutes = sum(minutes_outside(op, tolerance) for op in operations)
    return {"window_auc": roc_auc(pooled, near) if 0 < near.sum() < len(near) else np.nan,
            "detection_rate": float(np.mean(hits)) if hits else np.nan,
            "false_alarms_per_minute": false / minutes,
            "detection_delay_s": (float(np.mean(delays)) / operations[0].sample_rate
                                  if delays else np.nan),
            "hits": int(np.sum(hits)), "onsets": len(hits), "false": false,
            "minutes": minutes}


def mean_rows(name: str, folds: list[dict], what: str, ctx) -> None:
    """`name/<row>` as the mean over folds, with the pooled counts in the note."""
    hits, onsets = sum(f["hits"] for f in folds), sum(f["onsets"] for f in folds)
    false, minutes = sum(f["false"] for f in folds), sum(f["minutes"] for f in folds)
    notes = {"window_auc": "threshold-free: P(a window ending within the tolerance after "
                           "an onset scores above another); 0.5 is chance",
             "detection_rate": f"{hits} of {onsets} planted mistakes alarmed within the "
                               f"tolerance",
             "false_alarms_per_minute": f"{false} false alarms in {minutes:.1f} min of "
                                        f"held-out operation outside the tolerances",
             "detection_delay_s": "from the onset to the end of the first alarmed window"}
    for row in ROWS:
        values = np.array([f[row] for f in folds], dtype=float)
        ctx.results.add(f"{name}/{row}", float(np.nanmean(values)) if np.isfinite(values).any()
                        else float("nan"),
                        note=f"mean over {len(folds)} held-out folds; {notes[row]}; {what}")


def measure(study: Sm2Study, operations, folds, spectrum: str, n_levels: int, names, ctx,
            models: list[FoldModel] | None = None):
    """Fold models with ``spectrum`` windows and ``n_levels`` codewords (fitted here unless
    given), and each detector of ``names`` calibrated per fold and scored on its
    held-out operations: (models, {name: (per fold: the fitted detector and its
    held-out statistics), [score_fold per fold]})."""
    cfg = study.monitor
    window, hop = study.window_hop
    tolerance = study.tolerance_samples(operations[0].sample_rate)
    signals = [SIGNALS[study.SPACE](op) for op in operations]
    models = models or fit_folds(study, operations, spectrum, n_levels,
                                 ctx.seed_for("sm2/encoder"), ctx.seed_for("sm2/hmm"), folds)
    symbols = [m.symbols(signals) for m in models]  # every operation, per fold
    out = {}
    for name in names:
        detectors, scored = [], []
        for m, seqs in zip(models, symbols):
            minutes = m.calibration_minutes(operations)
            detector = cfg.build(name, ctx.seed_for("sm2/monitor")).fit(
                m.hmm, [seqs[i] for i in m.calibration], minutes)
            stats = [detector.statistics(seqs[i]) for i in m.test]
            scored.append(score_fold(stats, detector.threshold_,
                                     [operations[i] for i in m.test], window, hop, tolerance))
            detectors.append((detector, stats))
        out[name] = (detectors, scored)
    return models, out


def how(study: Sm2Study) -> str:
    cfg = study.monitor
    return (f"{cfg.alarm} alarm, threshold for at most {cfg.alarms_per_minute:g} alarms/min "
            f"on smooth operations of the training folds that the model was not fitted on")


def monitor(study: Sm2Study, operations, folds, ctx) -> HeldOut:
    """Rows per encoding and detector, the baseline's, and the kept combination's under
    `monitor/...`; returns the kept monitor, every operation scored by its held-out fold."""
    cfg = study.monitor
    paper, levels = study.encoder.spectrum, cfg.n_levels or study.encoder.n_levels
    runs = {("paper_encoding", paper, study.encoder.n_levels): None}
    runs.update({(e, e, levels): None for e in (*cfg.encodings, cfg.encoding)})
    for label, spectrum, n_levels in runs:
        models, measured = measure(study, operations, folds, spectrum, n_levels,
                                   cfg.compare, ctx)
        for name, (_, scored) in measured.items():
            mean_rows(f"monitor/{label}/{name}", scored, f"{spectrum} windows, {n_levels} "
                      f"codewords, {name} score, {how(study)}", ctx)
        baseline = _baseline(study, operations, models)
        mean_rows(f"monitor/{label}/baseline", baseline, f"no HMM: Mahalanobis distance of "
                  f"each {spectrum} window from the calibration windows; {how(study)}", ctx)
        if label == cfg.encoding:
            kept = models, *measured[cfg.detector]
            mean_rows("monitor", kept[2], f"the kept monitor: {spectrum} windows, "
                       f"{cfg.detector} score, {how(study)} (goal: AUC >= 0.9, detection "
                       f">= 0.8 at <= 1 false alarm a minute)", ctx)
            mean_rows("monitor/baseline", baseline, f"no HMM: Mahalanobis distance of each "
                      f"{spectrum} window (the kept encoding's) from the calibration "
                      f"windows; {how(study)}", ctx)
    models, detectors, _ = kept
    held_out = _held_out(models, detectors, len(operations))
    _false_alarms_by_quality(study, operations, held_out, ctx)
    _curves(study, operations, models, held_out, ctx)
    window, hop = study.window_hop
    ctx.save_figure(monitor_example_plot(operations, held_out.statistics, held_out.flags,
                                         held_out.thresholds, window, hop, study.SPACE,
                                         f"{cfg.encoding}, {cfg.detector}"),
                    "monitor_example.png")
    return held_out


def _false_alarms_by_quality(study, operations, held_out, ctx):
    """The kept monitor's false alarms per minute on each quality's held-out operations:
    a threshold set on smooth ones meets sluggish motion as something it never saw."""
    window, hop = study.window_hop
    tolerance = study.tolerance_samples(operations[0].sample_rate)
    for quality in dict.fromkeys(op.quality for op in operations):
        chosen = [i for i, op in enumerate(operations) if op.quality == quality]
        scored = score_fold([held_out.statistics[i] for i in chosen],
                            held_out.thresholds[chosen], [operations[i] for i in chosen],
                            window, hop, tolerance)
        ctx.results.add(f"monitor/false_alarms_per_minute/{quality}",
                        scored["false_alarms_per_minute"],
                        note=f"{scored['false']} false alarms in {scored['minutes']:.1f} min of "
                             f"the {len(chosen)} {quality} operations, each scored by the "
                             f"fold that held it out")


def _baseline(study, operations, models) -> list[dict]:
    """The Mahalanobis distance of the fold encoders' window features, fitted and
    thresholded on each fold's calibration operations, scored on its held-out ones."""
    window, hop = study.window_hop
    tolerance = study.tolerance_samples(operations[0].sample_rate)
    signals = [SIGNALS[study.SPACE](op) for op in operations]
    scored = []
    for m in models:
        features = m.encoder.features(signals)
        minutes = m.calibration_minutes(operations)
        baseline = study.monitor.baseline().fit([features[i] for i in m.calibration],
                                                minutes)
        scored.append(score_fold([baseline.statistics(features[i]) for i in m.test],
                                 baseline.threshold_, [operations[i] for i in m.test],
                                 window, hop, tolerance))
    return scored


def _held_out(models, detectors, n: int) -> HeldOut:
    fold_of = np.empty(n, dtype=int)
    statistics, thresholds = [None] * n, np.empty(n)
    for k, (m, (detector, stats)) in enumerate(zip(models, detectors)):
        for i, s in zip(m.test, stats):
            fold_of[i], statistics[i], thresholds[i] = k, s, detector.threshold_
    flags = [s > h for s, h in zip(statistics, thresholds)]
    return HeldOut(models, [d for d, _ in detectors], fold_of, statistics, flags, thresholds)


def _curves(study, operations, models, held_out, ctx):
    """The kept monitor's operating curve as the calibration budget moves (per fold)."""
    cfg = study.monitor
    window, hop = study.window_hop
    tolerance = study.tolerance_samples(operations[0].sample_rate)
    calibrated = [[detector.statistics(s) for s in m.symbols(
        [SIGNALS[study.SPACE](operations[i]) for i in m.calibration])]
        for m, detector in zip(models, held_out.detectors)]  # once, for every budget
    curve = []
    for budget in cfg.curve_budgets:
        scored = []
        for m, statistics in zip(models, calibrated):
            level = budget_threshold(statistics, m.calibration_minutes(operations), budget)
            scored.append(score_fold([held_out.statistics[i] for i in m.test], level,
                                     [operations[i] for i in m.test], window, hop,
                                     tolerance))
        curve.append((budget, sum(f["hits"] for f in scored) / max(sum(f["onsets"]
                                                                      for f in scored), 1),
                      sum(f["false"] for f in scored) / sum(f["minutes"] for f in scored)))
    ctx.save_figure(monitor_curve_plot({f"{cfg.encoding}, {cfg.detector}": curve},
                                       study.SPACE), "monitor_operating_curve.png")
