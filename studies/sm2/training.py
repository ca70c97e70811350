"""Batch Baum-Welch on all operations, scored after every iteration (Figure 7)."""

from __future__ import annotations

import logging

import numpy as np

from hmmskill.metrics import iterations_to_converge
from hmmskill.pipeline import SymbolHMM

from .._app.config import check_codebook
from .._app.run import InputError, RunContext
from .figures import convergence_plot
from .schema import SIGNALS, Sm2Study

log = logging.getLogger(__name__)


def encode(study: Sm2Study, operations, ctx: RunContext):
    """The fitted encoder (normalize, 16-point spectra, LBG) and every operation's symbols."""
    signals = [SIGNALS[study.SPACE](op) for op in operations]
    try:  # a codebook larger than the data's variety fails here, not inside LBG
        check_codebook(study.encoder, signals, f"the {len(operations)} simulated operations")
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    encoder = study.encoder.build(random_state=ctx.seed_for("sm2/encoder"))
    log.info("%s: encoding (LBG, %d levels)", study.name, study.encoder.n_levels)
    symbols = encoder.fit_transform(signals)
    log.info("%s: %d operations -> %d symbols (%s codebook(s) of %s)", study.name,
             len(symbols), sum(len(s) for s in symbols), encoder.n_streams_,
             encoder.n_symbols_)
    return encoder, symbols


def train(study: Sm2Study, encoder, symbols, seed: int):
    """Batch Baum-Welch on all operations, each one sequence, in ``encoder``'s symbols;
    returns the HMM, the score of every operation under the initial model and after
    each iteration (n_iter + 1, n), and the training log-likelihood after k = 0 ..
    n_iter updates (the initial model first)."""
    model = SymbolHMM(encoder, study.hmm.build(encoder.n_symbols_, seed), fit_encoder=False)
    per_iteration = [model.hmm.initialize().score_many(symbols)]  # iteration 0
    log.info("training a %d-state %s HMM, %d iterations", study.hmm.n_states,
             study.hmm.topology, study.hmm.n_iter)
    hmm = study.hmm.fit_symbols(
        model, symbols, init=False,  # starts from the model just scored
        callback=lambda k, fitted: per_iteration.append(fitted.score_many(symbols))).hmm_
    per_iteration = np.array(per_iteration)
    curve = per_iteration.sum(axis=1)
    return hmm, per_iteration, curve


def training_results(study, hmm, curve, per_iteration, best, worst, lengths, ctx):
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
    n_params = hmm.free_parameters()
    ctx.results.add("hmm/free_parameters", n_params,
                    note=f"{lengths.sum()} training symbols, "
                         f"{lengths.sum() / n_params:.2f} per parameter (paper 000 asks for "
                         f"well over 1)")
    ctx.recording.training_curve("hmm/training/loglik", curve)
    for idx, word in ((best, "best"), (worst, "worst")):
        ctx.recording.training_curve(f"hmm/convergence/{word}", per_iteration[:, idx])
    ctx.save_figure(convergence_plot(per_iteration, best, worst, converged, study.SPACE),
                    f"fig7_convergence_{study.SPACE}.png")
