"""The held-out protocol: operations in folds stratified by quality; per fold k a skill
model (encoder and HMM) fitted on the other folds, less the calibration set (the smooth
operations of fold k + 1) on which every threshold is set: a threshold set on
operations the model was fitted on would be set on scores better than any new
operation's (measured: several times the budgeted false alarms on held-out ones)."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np

from hmmskill.correction import Reference
from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.pipeline import SymbolHMM

from .._app.run import InputError
from .schema import SIGNALS, Sm2Study

log = logging.getLogger(__name__)

#: The quality of the operations a threshold is calibrated on: what a good operator's
#: calibration session records. The one place the monitor sees a quality label.
CALIBRATION = "smooth"


def stratified_folds(qualities, n_folds: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Indices of the held-out operations of each fold: each quality shuffled and dealt
    round the folds in turn, so every fold holds its share of each (sorted indices)."""
    qualities = np.asarray(qualities)
    folds = [[] for _ in range(n_folds)]
    dealt = 0
    for quality in dict.fromkeys(qualities.tolist()):
        for index in rng.permutation(np.flatnonzero(qualities == quality)):
            folds[dealt % n_folds].append(int(index))
            dealt += 1
    return [np.array(sorted(f), dtype=int) for f in folds]


@dataclasses.dataclass
class FoldModel:
    """One fold's skill model: `encoder` and `hmm` fitted on `train` (operation indices),
    thresholds to be set on `calibration` (smooth operations of the training folds,
    not in `train`), scored on `test`."""

    test: np.ndarray
    train: np.ndarray
    calibration: np.ndarray
    encoder: SymbolEncoder
    hmm: DiscreteHMM

    def symbols(self, signals) -> list[np.ndarray]:
        return self.encoder.transform(signals)

    def calibration_minutes(self, operations) -> float:
        """The calibration operations' total duration in minutes (the alarm budget's)."""
        return sum(operations[i].duration for i in self.calibration) / 60

    def reference(self, operations, space: str, rank_by: str) -> Reference:
        """The most likely training operation under this fold's HMM, as the reference
        performance a corrector plays (its commands, states and tool heights)."""
        signals = [SIGNALS[space](operations[i]) for i in self.train]
        symbols = self.symbols(signals)
        totals = self.hmm.score_many(symbols)
        ranked = totals if rank_by == "total" else totals / [len(s) for s in symbols]
        best = int(np.argmax(ranked))
        chosen = operations[self.train[best]]
        return Reference.from_performance(self.hmm, symbols[best], chosen.commands(),
                                          chosen.z, self.encoder.window,
                                          self.encoder.effective_hop)


def fit_folds(study: Sm2Study, operations, spectrum: str, n_levels: int, encoder_seed: int,
              hmm_seed: int, folds: list[np.ndarray]) -> list[FoldModel]:
    """A skill model per fold with the study's encoder and HMM settings, the encoder's
    window feature and codebook size set to ``spectrum`` and ``n_levels``; fitted on
    the training folds only."""
    signals = [SIGNALS[study.SPACE](op) for op in operations]
    qualities = np.array([op.quality for op in operations])
    encoder_cfg = dataclasses.replace(study.encoder, spectrum=spectrum, n_levels=n_levels)
    models = []
    for k, test in enumerate(folds):
        beside = folds[(k + 1) % len(folds)]
        calibration = beside[qualities[beside] == CALIBRATION]
        train = np.setdiff1d(np.arange(len(operations)), np.concatenate([test, calibration]))
        if not len(calibration):
            raise InputError(f"fold {(k + 1) % len(folds) + 1} of study.monitor.folds="
                             f"{len(folds)} holds no {CALIBRATION} operation to calibrate "
                             f"fold {k + 1}'s thresholds on; raise study.n_operations or the "
                             f"smooth share of study.quality_mix, or lower the folds")
        model = study.hmm.fit(SymbolHMM(encoder_cfg.build(random_state=encoder_seed),
                                        study.hmm.build(None, hmm_seed)),
                              [signals[i] for i in train],
                              what=f"fold {k + 1}/{len(folds)} ({spectrum}, {n_levels})")
        models.append(FoldModel(test, train, calibration, model.encoder_, model.hmm_))
    log.info("%s: %d fold models (%s, %d levels), %d-%d held-out operations each",
             study.name, len(models), spectrum, n_levels, min(map(len, folds)),
             max(map(len, folds)))
    return models
