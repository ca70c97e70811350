"""Paper 001 on a user's own files: rank recorded operations by most likely performance.

``python -m studies study=rank data.source='operations/*.csv'
[data.labels=FILE 'data.good=[smooth]']``

The encoder and a left-right HMM are fitted on all operations; each operation (one
file, one symbol sequence) is scored with the forward algorithm, total, per symbol and
held for length, and ranked (Figure 8); the score of every operation after each
Baum-Welch iteration is the training curve (Figure 7). With labels, the AUC of the
ranking against them. Two warnings say when the ranking may be an artefact: a score
that follows the recordings' length, and an AUC below one half.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, List, Optional

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb
from scipy.stats import spearmanr

from hmmskill.io.figures import ranking_plot
from hmmskill.io.recording import bar_view, series_view
from hmmskill.io.trajectories import Trajectory, TrajectoryError
from hmmskill.metrics import roc_auc
from hmmskill.pipeline import SymbolHMM

from .._app.config import (
    EncoderConfig,
    HMMConfig,
    check_model,
    require,
    require_positive,
)
from .._app.run import RunContext
from .data import (
    FLOOR_ZERO,
    SOURCE,
    DataConfig,
    budget_note,
    check_source,
    entity_name,
    load_sets,
    record_trajectory,
    write_table,
)

log = logging.getLogger(__name__)
#: what each ``study.rank_by`` ranks by (T: the operation's number of symbols; a + b T:
#: the least-squares line of the total score on T over all operations)
MEASURES = {"total": "log P(O|lambda)", "per_symbol": "log P(O|lambda) / T",
            "length_controlled": "log P(O|lambda) - (a + b T)"}
RANK_BY = tuple(MEASURES)
#: the results row of each measure's AUC against the labels (the length-controlled one
#: has the name and meaning of the SM^2 studies' residual row)
AUC_ROWS = {"total": "auc/total", "per_symbol": "auc/per_symbol",
            "length_controlled": "auc/length_controlled/residual"}
LABEL_COLUMNS = ("label", "quality")

#: A ranking score whose Spearman correlation with the operations' symbol count exceeds
#: this in magnitude is said to follow length (``warning/length_effect``): it may rank
#: durations rather than performance. One half is the usual bound of a strong
#: correlation: a judgement, not a test (with few operations chance can reach it).
LENGTH_RHO_LIMIT = 0.5
#: A labelled AUC below this (chance) means the score orders the good operations below
#: the bad ones (``warning/auc_below_half``).
AUC_CHANCE = 0.5


@dataclass
class RankData(DataConfig):
    """The operations, and optionally a CSV of quality labels for them.

    ``labels``: columns ``trajectory`` (the file's stem) and ``label`` or ``quality``;
    ``good``: the label values (compared as text) that count as good performance.
    """

    source: Any = "examples/operations/*.csv"
    labels: Optional[str] = None
    good: List[str] = field(default_factory=lambda: ["good"])

    def __post_init__(self):
        super().__post_init__()
        require(len(self.good) > 0, "data.good", self.good,
                "a non-empty list of labels")


@dataclass
class RankStudy:
    """Forward scores and ranking of every operation (paper 001, Figures 7-8)."""

    name: str = "rank"
    data: RankData = field(default_factory=RankData)
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(n_levels=32))
    hmm: HMMConfig = field(default_factory=HMMConfig)
    rank_by: str = "total"
    symbols_per_parameter: float = 10.0
    record_each_end: int = 3

    def __post_init__(self):
        check_model(self)
        require(self.rank_by in RANK_BY, "study.rank_by", self.rank_by, f"one of {RANK_BY}")
        require_positive("study", self, "symbols_per_parameter")
        require(self.record_each_end >= 0, "study.record_each_end", self.record_each_end,
                ">= 0")


VALUE_COLUMN = "value"  # a user's own data: nothing is reproduced


def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Vertical(
        series_view("data", "best and worst operations"),
        series_view("hmm/window_loglik", "log P(window | earlier windows)"),
        rrb.Horizontal(*[bar_view(origin=f"hmm/{what}", name=name) for what, name in (
            ("training/loglik", "HMM training: rise in log P per iteration"),
            ("iteration_score/best", "best operation: rise in its score per iteration"),
            ("iteration_score/worst", "worst operation: rise in its score per iteration"))]),
        row_shares=[2, 2, 1],
    ), rrb.TimePanel(timeline="sample", state="collapsed"), collapse_panels=True)


def load_labels(path: str, trajectories: list[Trajectory], good: list[str]) -> pd.DataFrame:
    """The labelled trajectories' ``label`` (text) and ``good`` (bool), by name; checked.

    Raises ``TrajectoryError`` naming the file for a missing file or column, a repeated
    or unknown trajectory, or labels that do not give both classes.
    """
    file = Path(path)
    if not file.is_file():
        raise TrajectoryError(
            f"{file}: data.labels: no such file (cwd: {Path.cwd()})")
    try:
        table = pd.read_csv(file, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (OSError, ValueError) as error:
        raise TrajectoryError(f"{file}: cannot be read as CSV: {error}") from error
    column = next((c for c in LABEL_COLUMNS if c in table.columns), None)
    if "trajectory" not in table.columns or column is None:
        raise TrajectoryError(
            f"{file}: needs the columns 'trajectory' and 'label' (or 'quality'); it has "
            f"{', '.join(map(repr, table.columns))}")
    repeated = table["trajectory"][table["trajectory"].duplicated()]
    if len(repeated):
        raise TrajectoryError(f"{file}: trajectory {repeated.iloc[0]!r} is labelled twice")
    names = {t.name for t in trajectories}
    unknown = [n for n in table["trajectory"] if n not in names]
    if unknown:
        line = int(table.index[table["trajectory"] == unknown[0]][0]) + 2
        raise TrajectoryError(
            f"{file}: line {line} labels {unknown[0]!r}, which is not a file stem of "
            f"data.source ({len(unknown)} such labels)")
    values = table[column].str.strip()
    if (values == "").any():
        line = int(np.flatnonzero((values == "").to_numpy())[0]) + 2
        raise TrajectoryError(
            f"{file}: line {line} gives trajectory {table['trajectory'].iloc[line - 2]!r} "
            f"an empty {column!r}: label every listed trajectory, or leave it out of the "
            "file (unlabelled operations are left out of the AUC)")
    labels = pd.DataFrame({"label": values.to_numpy(),
                           "good": values.isin(good).to_numpy()}, index=table["trajectory"])
    if labels.good.all() or not labels.good.any():
        which = "every" if labels.good.all() else "no"
        raise TrajectoryError(
            f"{file}: data.good={good} makes {which} "
            f"labelled trajectory good (the {column!r} values are "
            f"{', '.join(sorted(set(values)))}); an AUC needs both classes")
    return labels


def run(study: RankStudy, ctx: RunContext) -> None:
    sets, study.encoder.window = load_sets(study.data, {SOURCE: study.data.source},
                                           study.encoder.window)
    operations = sets[SOURCE]
    check_source(study.encoder, operations, "data.source")
    labels = None if study.data.labels is None else load_labels(
        study.data.labels, operations, study.data.good)
    names = [t.name for t in operations]

    # each operation one sequence (WHOLE), the HMM's alphabet the encoder's
    model = SymbolHMM(study.encoder.build(random_state=ctx.seed_for("encoder")),
                      study.hmm.build(None, ctx.seed_for("hmm")))
    curve = []  # every operation's score after each iteration: Figure 7
    study.hmm.fit(model, [t.data for t in operations],
                  callback=lambda k, hmm: curve.append(hmm.score_many(model.symbols_)))
    encoder, hmm, symbols = model.encoder_, model.hmm_, model.symbols_
    lengths = np.array([len(s) for s in symbols])
    budget = budget_note(hmm, int(lengths.sum()), "HMM of the operations",
                         study.symbols_per_parameter)
    if study.hmm.floor == 0:
        budget = "; ".join(filter(None, [budget, FLOOR_ZERO]))
    curve = np.array(curve)  # (iterations, operations)
    scores = {"total": curve[-1], "per_symbol": curve[-1] / lengths,
              "length_controlled": held_for_length(curve[-1], lengths)}
    total, per_symbol, key = scores["total"], scores["per_symbol"], scores[study.rank_by]
    order = np.argsort(-key, kind="stable")
    rank = np.empty(len(order), dtype=int)
    rank[order] = np.arange(1, len(order) + 1)

    ctx.results.add("hmm/free_parameters", hmm.free_parameters(), note="; ".join(filter(None, [
        f"{study.hmm.n_states}-state {study.hmm.topology}, alphabet {encoder.n_symbols_}; "
        f"{lengths.sum()} training symbols in {len(operations)} operations", budget])))
    _training(ctx, hmm, curve, names, order)
    for i, name in enumerate(names):
        ctx.results.add(f"score/{name}/total", total[i],
                        note=f"log P(O|lambda), rank {rank[i]} of {len(names)} by "
                             f"{study.rank_by}; {lengths[i]} symbols")
        ctx.results.add(f"score/{name}/per_symbol", per_symbol[i],
                        note=MEASURES["per_symbol"])
    for what, i in (("best", order[0]), ("worst", order[-1])):
        ctx.results.add(f"ranking/{what}", names[i], note=f"by {study.rank_by}: {key[i]:.4g}")
    aucs = None if labels is None else _auc(ctx, labels, names, scores, study)
    _artefacts(ctx, scores, lengths, aucs, study.rank_by)

    table = pd.DataFrame({"rank": rank, "trajectory": names,
                          "path": [str(t.path) for t in operations],
                          "samples": [len(t) for t in operations], "symbols": lengths,
                          "loglik_total": total, "loglik_per_symbol": per_symbol,
                          "loglik_length_controlled": scores["length_controlled"]})
    plot_labels = None
    if labels is not None:
        known = labels.reindex(names)
        table["label"] = known.label.fillna("").to_numpy()
        table["good"] = known.good.to_numpy()
        plot_labels = known.label.fillna("(unlabelled)").to_numpy()
    write_table(ctx, table.sort_values("rank"), "ranking.csv")
    ctx.save_figure(ranking_plot(key, f"every operation's score ({study.rank_by})",
                                 MEASURES[study.rank_by], plot_labels), "ranking.png")
    ends = dict.fromkeys([*order[:study.record_each_end],
                          *order[::-1][:study.record_each_end]])
    for i in ends:
        record_trajectory(ctx, f"rank{rank[i]:03d}_{entity_name(names[i])}", operations[i],
                          hmm.log_increments(symbols[i]), encoder.effective_hop,
                          study.encoder.window)


def _training(ctx: RunContext, hmm, curve: np.ndarray, names: list[str], order) -> None:
    """Figure 7: the training log-likelihood, and each operation's score per iteration."""
    iterations = np.arange(1, len(curve) + 1)
    ctx.recording.training_curve("hmm/training/loglik", hmm.history_)
    for i, word in ((order[0], "best"), (order[-1], "worst")):
        ctx.recording.training_curve(f"hmm/iteration_score/{word}", curve[:, i])
    gain = curve.sum(axis=1) - hmm.history_[0]
    reached = int(np.argmax(gain >= 0.99 * gain[-1])) + 1
    ctx.results.add("training/loglik_first", float(hmm.history_[0]),
                    note="total training log-likelihood under the initial parameters")
    ctx.results.add("training/loglik_last", float(curve[-1].sum()),
                    note=f"after {len(curve)} iterations")
    ctx.results.add("training/iterations_to_99pct", reached,
                    note="iterations until the summed score gained 99% of its final gain")
    fig, ax = plt.subplots(figsize=(6, 3.6))
    ax.plot(iterations, curve, color="0.8", lw=0.6)
    for i, word in ((order[0], "best"), (order[-1], "worst")):
        ax.plot(iterations, curve[:, i], "o-", ms=3, label=f"{word}: {names[i]}")
    ax.set_xlabel("Baum-Welch iteration")
    ax.set_ylabel("log P(O|lambda)")
    ax.set_title("each operation's score during training")
    ax.legend(fontsize=8)
    ctx.save_figure(fig, "training_scores.png")


def held_for_length(total, lengths) -> np.ndarray:
    """Each operation's total score held for length: its residual after the least-squares
    line a + b T of the total score on the symbol count T, fitted over all operations.

    The score whose AUC ``hmmskill.length_control.residual_auc`` gives (which returns only
    the AUC); a ranking needs each operation's value. Equal lengths leave total - mean.
    """
    total, lengths = np.asarray(total, dtype=float), np.asarray(lengths, dtype=float)
    design = np.stack([np.ones_like(lengths), lengths], axis=1)
    return total - design @ np.linalg.lstsq(design, total, rcond=None)[0]


def length_spearman(score, lengths) -> float:
    """Spearman's rho of a score with the symbol count; NaN where either is constant."""
    if np.ptp(score) == 0 or np.ptp(lengths) == 0:
        return float("nan")
    return float(spearmanr(score, lengths).statistic)


def _auc(ctx, labels: pd.DataFrame, names, scores: dict, study) -> dict:
    """``auc/...`` of every measure against the labels; returns them by measure."""
    labelled = np.array([n in labels.index for n in names])
    good = labels.good.reindex(names, fill_value=False).to_numpy(dtype=bool)
    if not labelled.all():
        log.warning("%d of %d operations have no label; the AUC leaves them out",
                    (~labelled).sum(), len(names))
    aucs = {}
    for what, score in scores.items():
        ranked = " (the ranking's measure)" if what == study.rank_by else ""
        held = (", the total score's residual after a least-squares line on the symbol "
                "count over all operations" if what == "length_controlled" else "")
        aucs[what] = roc_auc(score[labelled], good[labelled])
        ctx.results.add(AUC_ROWS[what], aucs[what],
                        note=f"{good[labelled].sum()} good vs {(~good[labelled]).sum()} "
                             f"others, labels {study.data.good} as good{held}{ranked}")
    return aucs


def _artefacts(ctx, scores: dict, lengths, aucs: Optional[dict], rank_by: str) -> None:
    """Whether the ranking may be an artefact: ``length_spearman/MEASURE`` for every
    measure, ``warning/length_effect`` (1 or 0) for the ranking's, and with labels
    ``warning/auc_below_half``; each warning also in the log."""
    rho = {what: length_spearman(score, lengths) for what, score in scores.items()}
    for what, r in rho.items():
        ctx.results.add(f"length_spearman/{what}", r,
                        note=f"Spearman rho of {MEASURES[what]} with the symbol count over "
                             f"{len(lengths)} operations; beyond +-{LENGTH_RHO_LIMIT} the "
                             "score follows length" + (" (the ranking's measure)"
                                                       if what == rank_by else ""))
    follows = bool(abs(rho[rank_by]) > LENGTH_RHO_LIMIT)  # NaN: lengths equal, no effect
    if follows:
        others = sorted((w for w in rho if w != rank_by and np.isfinite(rho[w])),
                        key=lambda w: abs(rho[w]))
        instead = (f"rank by study.rank_by={others[0]} (rho {rho[others[0]]:.2f})"
                   if others else "rank by another measure")
        note = (f"the ranking by {rank_by} follows recording length (rho {rho[rank_by]:.2f} "
                f"with the symbol count, |rho| > {LENGTH_RHO_LIMIT}): it may rank durations "
                f"rather than performance; {instead}, or keep it only if length is itself "
                "the quality you mean (slow operations take longer)")
        log.warning(note)
    elif np.isnan(rho[rank_by]):
        note = "every operation has the same number of symbols, or one score: no length effect"
    else:
        note = (f"the ranking by {rank_by} does not follow length (|rho| "
                f"{abs(rho[rank_by]):.2f} <= {LENGTH_RHO_LIMIT})")
    ctx.results.add("warning/length_effect", int(follows), note=note)
    if aucs is None:
        return
    below = bool(aucs[rank_by] < AUC_CHANCE)
    if below:
        note = (f"{AUC_ROWS[rank_by]} {aucs[rank_by]:.2f} < {AUC_CHANCE}: the score orders "
                "good recordings below bad ones (worse than chance), often a length or "
                f"tempo effect (see length_spearman/{rank_by}); check that data.good names "
                "the good labels, and compare " + ", ".join(
                    f"{AUC_ROWS[w]} {a:.2f}" for w, a in aucs.items() if w != rank_by))
        log.warning(note)
    else:
        note = (f"{AUC_ROWS[rank_by]} {aucs[rank_by]:.2f} >= {AUC_CHANCE}: good recordings "
                "rank above bad ones more often than not")
    ctx.results.add("warning/auc_below_half", int(below), note=note)
