"""Paper 000's parameter budget: the codebook size whose HMM has well under one free
parameter per `symbols_per_parameter` training symbols, and that model's numbers beside
the paper's codebook (the joint space's seven 256-level streams outgrow its data)."""

from __future__ import annotations

import dataclasses

import numpy as np

from hmmskill.length_control import residual_auc, stratified_auc
from hmmskill.metrics import roc_auc

from .detection import mean_rows, measure
from .folds import stratified_folds
from .schema import SIGNALS, Sm2Study
from .training import encode, train


def parameter_budget(study: Sm2Study, operations, n_windows: int, ctx) -> None:
    """Rows `budget/...`: parameters per swept level, the chosen level, its model's AUCs
    (on the same operations as the main rows) and its monitor (on held-out folds)."""
    cfg = study.budget
    columns = SIGNALS[study.SPACE](operations[0]).shape[1]
    streams = columns if study.encoder.layout == "streams" else 1
    fits = []
    for levels in cfg.levels:
        n_params = study.hmm.build([levels] * streams, 0).free_parameters()
        fits.append(n_params * cfg.symbols_per_parameter <= n_windows)
        ctx.results.add(f"budget/levels_{levels}/free_parameters", n_params,
                        note=f"{n_windows / n_params:.2f} training symbols per parameter"
                             f" ({'within' if fits[-1] else 'over'} the budget of "
                             f"{cfg.symbols_per_parameter:g})")
    if not any(fits):
        ctx.results.add("budget/levels", float("nan"),
                        note=f"no swept level {cfg.levels} keeps {cfg.symbols_per_parameter:g}"
                             f" symbols per parameter with {n_windows} symbols")
        return
    chosen = max(level for level, ok in zip(cfg.levels, fits) if ok)
    ctx.results.add("budget/levels", chosen, paper=study.encoder.n_levels,
                    note=f"the largest swept codebook with >= {cfg.symbols_per_parameter:g} "
                         f"training symbols per free parameter (paper 000's rule)")
    small = dataclasses.replace(study, encoder=dataclasses.replace(study.encoder,
                                                                    n_levels=chosen))
    encoder, symbols = encode(small, operations, ctx)
    hmm = train(small, encoder, symbols, ctx.seed_for("sm2/hmm"))[0]
    lengths = np.array([len(s) for s in symbols])
    total = hmm.score_many(symbols)
    smooth = np.array([op.quality == "smooth" for op in operations])
    if smooth.all() or not smooth.any():
        return
    ctx.results.add("budget/auc/total", roc_auc(total, smooth),
                    note=f"as auc/total, with {chosen}-level codebooks")
    ctx.results.add("budget/auc/per_symbol", roc_auc(total / lengths, smooth),
                    note=f"as auc/per_symbol, with {chosen}-level codebooks")
    ctx.results.add("budget/auc/length_controlled",
                    stratified_auc(total, smooth, lengths, study.length_strata)[0],
                    note=f"as auc/length_controlled, with {chosen}-level codebooks")
    ctx.results.add("budget/auc/length_controlled/residual",
                    residual_auc(total, smooth, lengths),
                    note=f"as auc/length_controlled/residual, with {chosen}-level codebooks")
    folds = stratified_folds([op.quality for op in operations], study.monitor.folds,
                             ctx.rng("sm2/folds"))
    name = study.monitor.detector
    _, measured = measure(small, operations, folds, study.encoder.spectrum, chosen, [name],
                          ctx)
    mean_rows("budget/monitor", measured[name][1],
              f"as monitor/paper_encoding/{name}/... with {chosen}-level codebooks", ctx)
