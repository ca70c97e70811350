"""Does sigma see what simpler measures miss? Measures against a known truth.

Each family is a source and processes moved away from it in known, graded steps
(``hmmskill.worlds.graded``): the toy system with ``a1`` drifting, output noise added,
and a delay in the loop; each synthetic driver with a longer reaction delay, a lower
steering gain, a shorter preview. Level 0 is the source itself, run again (its
measures are the noise floor). On the same trajectories six measures compare each level
with the source: sigma (Eq. 7), the symmetric sigma, the per-symbol log-likelihood under
the source's HMM, the symmetrized Juang-Rabiner distance between the HMMs, the
Jensen-Shannon distance of the symbol histograms (no temporal order), and the paired RMS
error against the source run on the same input (the static error paper 000 argues
against; 0 at level 0 by construction). Each measure's Spearman correlation with the
level says how well it follows the truth; each is also used as a classifier naming
which level produced a held-out recording (toy: fresh runs; drivers: pieces of the
second half of each level's drive, the first half standing for the level). The learned
models of the driving study are scored the same way against their drivers, and so is
each driver unchanged on the same road with other motor noise (a rerun): the floor of
the paired RMS, which is 0 at level 0 only because that run repeats the noise too.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Dict, List

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.io.recording import series_view
from hmmskill.measures import (
    agreement_with_level,
    histogram_distance,
    juang_rabiner_distance,
    log_likelihood_per_symbol,
    nearest_source_accuracy,
    nearest_sources,
    paired_rms,
    sample_sequences,
)
from hmmskill.similarity import stochastic_similarity, symmetric_similarity
from hmmskill.worlds import difference
from hmmskill.worlds.graded import DRIVER_FAMILIES, TOY_FAMILIES, toy_variant

from .._app.config import HMMConfig, require, require_list, require_positive
from .._app.run import RunContext
from .._app.symbols import encode, train_hmm
from ..driving.drives import source_drive
from ..driving.models import train_model
from ..driving.settings import DRIVERS, DrivingSettings
from ..toy.world import ToyWorld, as_runs, toy_inputs
from .data import graded_drive

log = logging.getLogger(__name__)

#: +1: a distance (grows as the process moves away); -1: a similarity
ORIENTATION = {"sigma": -1, "symmetric": -1, "loglik": -1, "juang_rabiner": 1,
               "jensen_shannon": 1, "rms": 1}
NEGATED = " (negated: a similarity)"
#: measures that need no paired run, so can name the source of a held-out recording
CLASSIFIERS = ("sigma", "symmetric", "loglik", "juang_rabiner", "jensen_shannon")
UNCHANGED = {"reaction_delay": 0.0, "steering_gain": 1.0, "preview": 1.0}


#: (group, family, check, what the check needs) of each level, on the value as typed
LEVEL_CHECKS = (
    ("toy_levels", "a1_drift", lambda v: True, "finite numbers"),
    ("toy_levels", "output_noise", lambda v: v >= 0, "standard deviations >= 0"),
    ("toy_levels", "loop_delay", lambda v: v >= 0 and v == int(v),
     "whole numbers of steps >= 0"),
    ("driver_levels", "reaction_delay", lambda v: v >= 0, "added seconds >= 0"),
    ("driver_levels", "steering_gain", lambda v: v > 0, "factors > 0"),
    ("driver_levels", "preview", lambda v: v > 0, "factors > 0"),
)


@dataclass
class MeasuresStudy(DrivingSettings):
    name: str = "measures"
    toy: ToyWorld = field(default_factory=ToyWorld)
    toy_levels: Dict[str, List[float]] = field(default_factory=lambda: {
        "a1_drift": [0.0, 0.01, 0.02, 0.03, 0.04, 0.05],
        "output_noise": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
        "loop_delay": [0, 1, 2, 3, 4, 5]})
    driver_levels: Dict[str, List[float]] = field(default_factory=lambda: {
        "reaction_delay": [0.0, 0.1, 0.2, 0.3, 0.4, 0.5],
        "steering_gain": [1.0, 0.9, 0.8, 0.7, 0.6, 0.5],
        "preview": [1.0, 0.9, 0.8, 0.7, 0.6, 0.5]})
    graded_drivers: List[str] = field(default_factory=lambda: list(DRIVERS))
    learned_models: bool = True
    toy_heldout_runs: int = 10
    heldout_pieces: int = 4      # the second half of a graded drive, in this many recordings
    jr_sequences: int = 50

    def __post_init__(self):
        super().__post_init__()
        require_positive("study", self, "toy_heldout_runs", "heldout_pieces", "jr_sequences")
        piece = self.n_steps // 2 // self.heldout_pieces  # the late half of a graded drive
        require(piece >= self.encoder.window, "study.heldout_pieces", self.heldout_pieces,
                f"at most {self.n_steps // 2 // self.encoder.window} (pieces of the "
                f"{self.n_steps // 2} late steps of a graded drive, each at least "
                f"study.encoder.window = {self.encoder.window} steps)")
        for key, families, unchanged in (("toy_levels", TOY_FAMILIES, {}),
                                         ("driver_levels", DRIVER_FAMILIES, UNCHANGED)):
            for family, levels in getattr(self, key).items():
                require(family in families, f"study.{key}", family, f"one of {families}")
                require(not levels or len(levels) >= 3 and levels[0] == unchanged.get(family, 0)
                        and len(set(levels)) == len(levels), f"study.{key}.{family}", levels,
                        f">= 3 distinct levels, the first {unchanged.get(family, 0)} "
                        "(the source unchanged), or none (the family is skipped)")
        for key, family, ok, what in LEVEL_CHECKS:
            levels = getattr(self, key).get(family, [])
            bad = [v for v in levels if not (math.isfinite(v) and ok(v))]
            require(not bad, f"study.{key}.{family}", levels,
                    f"{what} (not {bad[0]!r})" if bad else what)
        require_list("study.graded_drivers", self.graded_drivers, "drivers")
        require(set(self.graded_drivers) <= set(DRIVERS), "study.graded_drivers",
                self.graded_drivers, f"a subset of {DRIVERS}")




@dataclass
class Side:
    """One process as the measures see it: symbols, subsequences, HMM, sampled sequences."""

    symbols: list
    pieces: list
    hmm: DiscreteHMM
    samples: list


@dataclass
class Scorer:
    """Trajectories to a Side, and the measures between two Sides, at one setting."""

    encoder: SymbolEncoder
    hmm: HMMConfig
    subsequence: int
    jr_sequences: int
    ctx: RunContext

    def side(self, trajectories: list[np.ndarray], purpose: str,
             hmm_seed: str | None = None) -> Side:
        """``hmm_seed`` names the HMM's seed as another study does, to share its HMM."""
        symbols = self.encoder.transform(trajectories)
        model = train_hmm(self.hmm, self.encoder, symbols,
                          self.ctx.seed_for(hmm_seed or f"measures/hmm/{purpose}"),
                          self.subsequence)
        samples = sample_sequences(model.hmm_, self.jr_sequences, self.subsequence,
                                   self.ctx.seed_for(f"measures/samples/{purpose}"))
        return Side(symbols, model.pieces_, model.hmm_, samples)

    def measures(self, u: Side, v: Side) -> dict[str, float]:
        """Every HMM and histogram measure of ``v`` against the source ``u``."""
        return {"sigma": stochastic_similarity(u.hmm, u.pieces, v.pieces),
                "symmetric": symmetric_similarity(u.hmm, v.hmm, u.pieces, v.pieces),
                "loglik": log_likelihood_per_symbol(u.hmm, v.pieces),
                "juang_rabiner": juang_rabiner_distance(u.hmm, v.hmm, u.samples, v.samples),
                "jensen_shannon": histogram_distance(u.symbols, v.symbols,
                                                     self.encoder.n_symbols_)}


@dataclass
class Family:
    """A source's graded variants: per level, the compared trajectories, the paired RMS
    against the source, held-out recordings (each a list of trajectories), and the
    trajectories that stand for the level when a recording is classified (None: the
    compared ones)."""

    name: str
    levels: list
    compared: list
    rms: list
    heldout: list
    classes: list | None = None

    @property
    def degradation(self) -> np.ndarray:
        return np.abs(np.asarray(self.levels, dtype=float) - self.levels[0])


def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(series_view("measures", "each measure against the level"),
                         rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def run(study: MeasuresStudy, ctx: RunContext) -> None:
    rows, accuracy, others = [], {}, []
    for scorer, source, families, extras in _worlds(study, ctx):
        for fam in families:
            sides = []
            for k, trajectories in enumerate(fam.compared):
                sides.append(scorer.side(trajectories, f"{fam.name}/{k}"))
                values = {**scorer.measures(source, sides[-1]), "rms": fam.rms[k]}
                rows += [{"family": fam.name, "k": k, "level": fam.levels[k],
                          "degradation": fam.degradation[k], "measure": m, "value": v}
                         for m, v in values.items()]
            if fam.classes is not None:
                sides = [scorer.side(c, f"{fam.name}/{k}/class")
                         for k, c in enumerate(fam.classes)]
            accuracy[fam.name] = _classify(scorer, fam, sides)
            log.info("measures: %s done", fam.name)
        for name, (trajectories, rms) in extras.items():
            values = {**scorer.measures(source, scorer.side(trajectories, name)), "rms": rms}
            others += [{"name": name, "measure": m, "value": v} for m, v in values.items()]
    table = pd.DataFrame(rows)
    _report(table, accuracy, pd.DataFrame(others), ctx)
    for family, group in table.groupby("family", sort=False):
        ctx.save_figure(_figure(family, group), f"measures_{family.replace('/', '_')}.png")


def _worlds(study: MeasuresStudy, ctx: RunContext):
    """(scorer, source side, families, other drives) for the toy and each driver."""
    yield _toy(study, ctx)
    sources = {name: source_drive(study, name, ctx) for name in DRIVERS}
    encoder, _ = encode(study.encoder, {n: [d.commands] for n, d in sources.items()},
                        DRIVERS, ctx.seed_for("encoder"))  # the driving study's codebook
    scorer = Scorer(encoder, study.hmm, study.subsequence, study.jr_sequences, ctx)
    for name in study.graded_drivers:
        source = scorer.side([sources[name].commands], f"{name}/source", f"hmm/{name}")
        families = []
        for family, levels in study.driver_levels.items():
            if not levels:
                continue
            test = [graded_drive(study, ctx, name, family, v).commands
                    for v in levels]
            halves = [np.array_split(t, 2) for t in test]  # classify: learn, then name
            families.append(Family(
                f"{name}/{family}", list(levels), [[t] for t in test],
                [paired_rms(t, test[0]) for t in test],
                [[[piece] for piece in np.array_split(late, study.heldout_pieces)]
                 for _, late in halves], [[early] for early, _ in halves]))
        rerun = graded_drive(study, ctx, name, "reaction_delay", 0.0, rerun=True).commands
        extras = {f"{name}_rerun": ([rerun], paired_rms(rerun, test[0]))}
        if study.learned_models:
            model = train_model(study, name, ctx)
            extras[f"{name}_model"] = ([model.test.commands],
                                       paired_rms(model.test.commands,
                                                  model.reference.commands))
        yield scorer, source, families, extras


def _toy(study: MeasuresStudy, ctx: RunContext):
    world = study.toy
    x_source = toy_inputs(world, ctx, "system")  # study=toy's source runs
    y_source = difference.simulate(difference.COEFFICIENTS["system"], x_source)
    encoder, _ = encode(world.encoder, {"system": as_runs(y_source)}, ("system",),
                        ctx.seed_for("encoder"))
    scorer = Scorer(encoder, world.hmm, world.subsequence, study.jr_sequences, ctx)
    source = scorer.side(as_runs(y_source), "toy/source", "hmm")
    families = [_toy_family(study, ctx, family, levels, x_source, y_source)
                for family, levels in study.toy_levels.items() if levels]
    return scorer, source, families, {}


def _toy_family(study: MeasuresStudy, ctx: RunContext, family: str, levels: list,
                x_source: np.ndarray, y_source: np.ndarray) -> Family:
    """Per level: fresh runs, runs on the source's inputs (for RMS), held-out runs."""
    scale = y_source.std() if family == "output_noise" else 1.0  # noise: in y's spread

    def variant(k, what, x=None, n_runs=None):
        purpose = f"measures/{family}/{k}/{what}"
        x = toy_inputs(study.toy, ctx, purpose, n_runs) if x is None else x
        return toy_variant(family, levels[k] * scale, x, ctx.rng(f"noise/{purpose}"))

    ks = range(len(levels))
    return Family(
        f"toy/{family}", list(levels), [as_runs(variant(k, "compared")) for k in ks],
        [paired_rms(variant(k, "paired", x_source).T, y_source.T) for k in ks],
        [[[run] for run in as_runs(variant(k, "heldout", n_runs=study.toy_heldout_runs))]
         for k in ks])


def _classify(scorer: Scorer, fam: Family,
              classes: list[Side]) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Each classifier's accuracy at naming the level of every held-out recording, the
    level it named for each, and each one's true level."""
    truth, scores = [], {m: [] for m in CLASSIFIERS}
    for k, recordings in enumerate(fam.heldout):
        for i, recording in enumerate(recordings):
            side = scorer.side(recording, f"{fam.name}/{k}/heldout/{i}")
            against = [scorer.measures(c, side) for c in classes]
            for m in CLASSIFIERS:
                scores[m].append([a[m] for a in against])
            truth.append(k)
    return {m: (nearest_source_accuracy(np.array(scores[m]), truth, ORIENTATION[m] < 0),
                nearest_sources(np.array(scores[m]), ORIENTATION[m] < 0), np.array(truth))
            for m in CLASSIFIERS}


def _indices(levels) -> str:
    return "[" + " ".join(str(int(k)) for k in levels) + "]"


def _report(table: pd.DataFrame, accuracy: dict, others: pd.DataFrame,
            ctx: RunContext) -> None:
    for row in table.itertuples():
        ctx.results.add(f"measure/{row.family}/{row.level:g}/{row.measure}", row.value)
        ctx.recording.series(f"measures/{row.family}/{row.measure}", [row.value],
                             steps=[row.k])
    summary = {m: {"rho": [], "monotone": [], "accuracy": []} for m in ORIENTATION}
    for (family, measure), g in table.groupby(["family", "measure"], sort=False):
        g = g.sort_values("k")
        rho, monotone = agreement_with_level(g.degradation, ORIENTATION[measure] * g.value)
        summary[measure]["rho"].append(rho)
        summary[measure]["monotone"].append(monotone)
        ctx.results.add(f"spearman/{measure}/{family}", rho,
                        note=f"with the degradation over {len(g)} levels, oriented as a "
                             f"distance{NEGATED if ORIENTATION[measure] < 0 else ''}; "
                             f"{'monotone' if monotone else 'NOT monotone'}; level 0 (the "
                             f"source again, the noise floor): {g.value.iloc[0]:.4g}")
        ctx.results.add(f"monotone/{measure}/{family}", int(monotone),
                        note="1: strictly further from the source at every step")
    for family, acc in accuracy.items():
        chance = 1 / table[table.family == family].k.nunique()
        for measure, (value, named, truth) in acc.items():
            summary[measure]["accuracy"].append(value)
            ctx.results.add(f"accuracy/{measure}/{family}", value,
                            note=f"naming which level produced a held-out recording "
                                 f"(nearest by this measure); chance {chance:.2f}; "
                                 f"levels named {_indices(named)} of true {_indices(truth)}")
    for measure, s in summary.items():
        n = len(s["rho"])
        ctx.results.add(f"spearman/{measure}/mean", float(np.mean(s["rho"])),
                        note=f"mean over {n} families; monotone in {sum(s['monotone'])} "
                             f"of {n}")
        if s["accuracy"]:
            ctx.results.add(f"accuracy/{measure}/mean", float(np.mean(s["accuracy"])),
                            note=f"mean over {len(s['accuracy'])} families")
    what = {"model": "the driving study's learned model, on the same road",
            "rerun": "the driver unchanged on the same road, other motor noise"}
    for row in others.itertuples():
        driver, _, kind = row.name.partition("_")
        floor = table[(table.measure == row.measure) & (table.k == 0)
                      & table.family.str.startswith(f"{driver}/")]
        ctx.results.add(f"compare/{row.name}/{row.measure}", row.value,
                        note=f"{what[kind]}, against {driver}'s source; the level-0 drive "
                             "of each family scores " + ", ".join(f"{v:.4g}" for v in floor.value))


def _figure(family: str, group: pd.DataFrame):
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for measure, g in group.groupby("measure", sort=False):
        g = g.sort_values("k")
        v = ORIENTATION[measure] * g.value.to_numpy()
        span = np.ptp(v)
        ax.plot(g.degradation, (v - v.min()) / span if span > 0 else v * 0, "o-", ms=3,
                label=measure)
    ax.set_xlabel(f"{family}: change from the source (level 0: the source again)")
    ax.set_ylabel("measure as a distance, scaled to [0, 1]")
    ax.set_title(f"{family}: each measure against the known degradation")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
