"""The ranking of the operations by their score, against the simulated quality labels."""

from __future__ import annotations

import numpy as np
import pandas as pd

from hmmskill.io.atomic import atomic_path
from hmmskill.io.figures import ranking_plot
from hmmskill.length_control import residual_auc, stratified_auc
from hmmskill.metrics import roc_auc
from hmmskill.monitor import alarm_starts


def ranking_results(study, scores, qualities, lengths, best, worst, ctx):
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
    _length_controlled(study, scores["total"], qualities, lengths, ctx)
    ctx.recording.bars(f"scores/{study.rank_by}", scores[study.rank_by], abscissa=numbers)
    fig = ranking_plot(scores[study.rank_by],
                       f"Figure {study.FIGURE} counterpart ({study.SPACE}): "
                       f"score of every trajectory",
                       "log P(O | lambda)" + (" per symbol" if study.rank_by == "per_symbol"
                                              else ""), labels=qualities)
    ctx.save_figure(fig, f"fig{study.FIGURE}_scores_{study.SPACE}.png")


def write_scores(study, operations, scores, lengths, flags, ctx):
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



def _length_controlled(study, total, qualities, lengths, ctx):
    """How well the paper's total score separates smooth operations with length held."""
    smooth = qualities == "smooth"
    if smooth.all() or not smooth.any():
        ctx.results.add("auc/length_controlled", float("nan"), note="a class is missing")
        return
    auc, pairs = stratified_auc(total, smooth, lengths, study.length_strata)
    ctx.results.add("auc/length_controlled", auc,
                    note=f"AUC of the total score within {study.length_strata} strata of "
                         f"similar length (equal-count bins of the symbol count): "
                         f"{pairs} smooth-other pairs share a stratum, of "
                         f"{smooth.sum() * (~smooth).sum()}")
    for versus in ("rest", "sluggish", "mistaken"):
        sel = smooth | (qualities == versus) if versus != "rest" else np.ones_like(smooth)
        quantity = "auc/length_controlled/residual" + ("" if versus == "rest"
                                                        else f"/vs_{versus}")
        if smooth[sel].all():
            ctx.results.add(quantity, float("nan"), note="a class is missing")
            continue
        ctx.results.add(quantity, residual_auc(total[sel], smooth[sel], lengths[sel]),
                        note="AUC of the total score's residual after a least-squares line "
                             "on the symbol count" + ("" if versus == "rest" else
                                                      f" (smooth against {versus})"))
