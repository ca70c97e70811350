"""The SM^2 study's run: data, encoding and training, ranking, online update (all on every
operation, as the paper), then the monitor and the correction on held-out folds, and
selection; each step a call into this package's modules."""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from hmmskill.io.recording import bar_view, series_view

from .._app.run import RunContext
from .budget import parameter_budget
from .correction import correction
from .data import data_rows, load_operations
from .detection import monitor
from .figures import typical_plot
from .folds import stratified_folds
from .goals import goals
from .online import online
from .ranking import ranking_results, write_scores
from .replay import selection
from .schema import Sm2Cartesian, Sm2Joint, Sm2Study, Sm2Velocity
from .sluggish import sluggish
from .training import encode, train, training_results

#: the three studies (``studies._app.registry``): their schemas, one run
__all__ = ["Sm2Cartesian", "Sm2Joint", "Sm2Velocity", "blueprint", "run"]


def blueprint(study=None) -> rrb.Blueprint:
    """Three tabs: the operations (the arms and their signals, on ``step``), training and
    ranking (static bar charts: they are not on the operations' time), correction."""
    return rrb.Blueprint(rrb.Tabs(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="SM^2: replay (centre), best, worst"),
            rrb.Tabs(
                rrb.Vertical(series_view("signals/z", "Z position (m)"),
                             series_view("signals/vz", "Z velocity (m/s)"), name="motion"),
                rrb.Vertical(series_view("signals/joints", "joint angles of the replay (rad)"),
                             series_view("hmm/symbol", "symbols"), name="joints, symbols"),
                rrb.Vertical(series_view("hmm/log_increment", "log P(o_t | past)"),
                             series_view("hmm/monitor",
                                   "the monitor's alarm statistic and threshold"),
                             name="monitor"),
            ),
            column_shares=[3, 2], name="operations"),
        rrb.Grid(
            bar_view(origin="hmm/training/loglik",
                             name="training: rise in log P per iteration"),
            bar_view(origin="hmm/convergence/best",
                             name="Figure 7, best operation: rise per iteration"),
            bar_view(origin="hmm/convergence/worst",
                             name="Figure 7, worst operation: rise per iteration"),
            bar_view(origin="scores", name="Figures 8-10: score per trajectory"),
            bar_view(origin="online/spearman",
                             name="online vs batch ranking: Spearman after n operations"),
            name="training and ranking"),
        rrb.Horizontal(
            rrb.Spatial3DView(origin="correction/world", name="raw (left) and corrected arm"),
            rrb.Vertical(
                series_view("correction/z", "Z position (m)"),
                series_view("correction/command",
                      "Z velocity: operator's command, to the arm (m/s)"),
                series_view("correction/monitor",
                      "monitor of the operator's window: statistic, threshold, alarm"),
            ),
            column_shares=[3, 2], name="correction"),
    ), rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def run(study: Sm2Study, ctx: RunContext) -> None:
    operations = load_operations(study, ctx)
    qualities = np.array([op.quality for op in operations])
    data_rows(study, operations, ctx)
    ctx.save_figure(typical_plot(operations), "fig4_5_typical.png")

    encoder, symbols = encode(study, operations, ctx)
    lengths = np.array([len(s) for s in symbols])
    hmm, per_iteration, curve = train(study, encoder, symbols,
                                      ctx.seed_for("sm2/hmm"))
    totals = hmm.score_many(symbols)
    scores = {"total": totals, "per_symbol": totals / lengths}
    ranked = scores[study.rank_by]
    best, worst = int(np.argmax(ranked)), int(np.argmin(ranked))
    training_results(study, hmm, curve, per_iteration, best, worst, lengths, ctx)
    ranking_results(study, scores, qualities, lengths, best, worst, ctx)
    if study.budget.enabled:
        parameter_budget(study, operations, int(lengths.sum()), ctx)

    online(study, encoder.n_symbols_, symbols, ranked, ctx)
    folds = stratified_folds(qualities, study.monitor.folds, ctx.rng("sm2/folds"))
    held_out = monitor(study, operations, folds, ctx)
    write_scores(study, operations, scores, lengths, held_out.flags, ctx)
    selection(study, hmm, encoder, symbols, operations, best, worst, held_out, ctx)
    correction(study, operations, best, held_out, ctx)
    sluggish(study, operations, held_out, ctx)
    goals(ctx)
