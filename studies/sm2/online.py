"""The online update: operations fed one by one to `partial_fit`, ranking against batch."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from scipy.stats import spearmanr

from .schema import Sm2Study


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


def online(study, n_symbols, symbols, batch_scores, ctx):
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
    ctx.recording.bars("online/spearman", rho, abscissa=seen)
    fig, ax = plt.subplots(figsize=(6, 3.4))
    ax.plot(seen, rho, "o-")
    ax.set_xlabel("operations fed to the online update")
    ax.set_ylabel("Spearman rho with the batch ranking")
    ax.set_ylim(min(0.0, min(rho)) - 0.05, 1.05)
    ax.set_title(f"Online update ({study.SPACE}): ranking of all {len(symbols)} operations")
    ctx.save_figure(fig, "online_convergence.png")

