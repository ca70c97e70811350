"""Paper 000, section 5: does sigma pick the model that drives most like the person?

The paper proposes that sigma "can aid in the selection of the best model architecture
and most relevant input representation". Here a grid of cascade architectures
(previous states x hidden units) is trained per subject on the same demonstrations.
Before deployment each drives the subject's validation roads (under the
demonstrations' perturbations, as in ``study=driving``), and is judged by what a
modeller could compute then:

- sigma, one-sided and symmetric, of its validation drives against the subject's own
  drives of the same roads (``sigma``, ``symmetric``);
- the offline metrics of imitation learning on the subject's validation drives, rows
  never trained on (``hmmskill.offline``: MSE, MAE, thresholded relative error,
  quantized classification error), and the one-step RMS on the rows it was fitted on
  (``train_rms``, jittered previous commands included);
- the two-sample test of ``study=validate`` (``hmmskill.two_sample``) of its validation
  drives against the subject's: its effect, the held-out symmetric sigma over the
  test's symbol streams (``test_effect``), and its statistic, the largest standardized
  stream gap (``test_statistic``). The test needs ``MIN_RECORDINGS`` recordings a set,
  more than the study's validation roads: each road's drive is cut into
  ``test_pieces`` consecutive pieces (1: whole roads, once there are enough of them).
  Pieces of one road are not independent recordings: the test's p-value
  (``candidate/<label>/test_p_value``) is then not exact, and its held-out pieces
  share roads with the pieces its HMMs were fitted on.

Then it is deployed: it drives a new test road, and its closed-loop fidelity to the
subject there is the mean, over delta, P and their step differences, of the
Wasserstein-1 distance between the two distributions, each over the subject's spread
(0: the same distributions). The Spearman correlation of each measure with fidelity
says which measure would have chosen well. Sigma of the test drive itself
(``sigma_test``, ``symmetric_test``) is reported beside them as an in-sample
association: it comes from the drive that fidelity is measured on.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import List

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb
from scipy.stats import spearmanr, wasserstein_distance

from hmmskill.io.recording import series_view
from hmmskill.offline import offline_errors
from hmmskill.pipeline import cut
from hmmskill.similarity import (
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.two_sample import MIN_RECORDINGS

from .._app.config import require, require_list
from .._app.run import RunContext
from .._app.two_sample import TestConfig
from .drives import source_drive, validation_references
from .models import train_model
from .settings import DRIVERS, DrivingSettings
from .symbols import command_symbols, validating_hmm

log = logging.getLogger(__name__)

#: measure: (orientation, so that larger means "judged better"; known before deployment)
MEASURES = {"sigma": (1, True), "symmetric": (1, True), "mse": (-1, True),
            "mae": (-1, True), "thresholded_relative_error": (-1, True),
            "quantized_error": (-1, True), "train_rms": (-1, True),
            "test_effect": (1, True), "test_statistic": (-1, True),
            "sigma_test": (1, False), "symmetric_test": (1, False)}
#: the two-sample test's measures: ``best_measure`` compares the others (as before they
#: existed), ``best_measure/with_test`` every measure known before deployment
TEST_MEASURES = ("test_effect", "test_statistic")
#: a pick counts as good when its fidelity ranks this high or better among the grid
TOP_PICKS = 3


@dataclass
class OfflineMetricsConfig:
    """The two constants of ``hmmskill.offline.offline_errors`` (set, not tuned)."""

    threshold: float = 0.1   # an error counts when above 0.1 of the command's size
    width: float = 0.25      # classes: bins of a quarter of the command's spread


@dataclass
class ModelSelectionStudy(DrivingSettings):
    name: str = "model_selection"
    model_candidates: int = 1  # one network per architecture: the grid is the choice
    prev_states_grid: List[int] = field(default_factory=lambda: [1, 2, 5, 10])
    hidden_units_grid: List[int] = field(default_factory=lambda: [5, 10, 20, 30])
    offline: OfflineMetricsConfig = field(default_factory=OfflineMetricsConfig)
    #: validate's two-sample test, its settings validate's defaults
    test: TestConfig = field(default_factory=TestConfig)
    #: consecutive pieces each validation road's drive is cut into as the test's
    #: recordings (1: whole roads, independent, if there are MIN_RECORDINGS of them)
    test_pieces: int = 4

    def __post_init__(self):
        super().__post_init__()
        require(self.test_pieces >= 1, "study.test_pieces", self.test_pieces, ">= 1")
        require(self.validation_roads * self.test_pieces >= MIN_RECORDINGS,
                "study.test_pieces", self.test_pieces,
                f"enough pieces for {MIN_RECORDINGS} recordings from "
                f"{self.validation_roads} validation road(s)")
        piece = self.steps(self.validation_minutes) // self.test_pieces
        longest = self.test.longest_window(self.encoder)
        require(piece >= longest, "study.test_pieces", self.test_pieces,
                f"pieces of at least the test's longest window, {longest} steps (they "
                f"are {piece} of study.validation_minutes = {self.validation_minutes:g})")
        require_list("study.prev_states_grid", self.prev_states_grid, "sizes >= 0",
                     lambda v: v >= 0)
        require_list("study.hidden_units_grid", self.hidden_units_grid, "sizes >= 1",
                     lambda v: v >= 1)
        for key in ("threshold", "width"):
            require(getattr(self.offline, key) > 0, f"study.offline.{key}",
                    getattr(self.offline, key), "> 0")




def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(series_view("selection", "candidates"),
                         rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def fidelity_distance(model, reference) -> float:
    """Mean over delta, P, diff(delta), diff(P) of W1(model, reference) / std(reference)."""
    signals = lambda d: (d.delta, d.pedal, np.diff(d.delta), np.diff(d.pedal))  # noqa: E731
    return float(np.mean([wasserstein_distance(m, r) / (np.std(r) + 1e-12)
                          for m, r in zip(signals(model), signals(reference))]))


def road_recordings(roads, pieces: int) -> list[np.ndarray]:
    """Each road's (t, 2) commands cut into ``pieces`` consecutive pieces, road by road:
    the two-sample test's recordings. Pieces of one road are not independent."""
    recordings = [piece for road in roads for piece in np.array_split(road, pieces)]
    if len(recordings) < MIN_RECORDINGS:
        raise ValueError(f"{len(recordings)} recording(s) from {len(roads)} road(s) in "
                         f"{pieces} piece(s): the test needs {MIN_RECORDINGS}")
    return recordings


def run(study: ModelSelectionStudy, ctx: RunContext) -> None:
    sources = {name: source_drive(study, name, ctx) for name in DRIVERS}
    rows, tests, validations = [], {}, {}
    for name in DRIVERS:
        spread = sources[name].commands.std(0)
        for prev in study.prev_states_grid:
            for units in study.hidden_units_grid:
                model = train_model(study, name, ctx, hidden_units=units, prev_states=prev)
                label = f"{name}/s{prev}_h{units}"
                tests[label] = model.test
                validations[label] = model.arrays["validation_labels"]
                offline = offline_errors(model.arrays["held_out_labels"],
                                         model.arrays["held_out_predictions"], spread,
                                         study.offline.threshold, study.offline.width)
                rows.append({"driver": name, "label": label, "prev_states": prev,
                             "hidden_units": units, "speed_ratio": model.speed_ratio,
                             "departures": model.test.off_road_events,
                             "train_rms": float(np.mean(model.arrays["train_rms"] / spread)),
                             **offline,
                             "fidelity": fidelity_distance(model.test, model.reference)})
    for name in DRIVERS:  # the subjects on their validation roads, as the models drove them
        validations[name] = np.array([r.labels for r in validation_references(study, name,
                                                                              ctx)])
    encoder, symbols, pieces = command_symbols(study, {**sources, **tests}, ctx)
    road_symbols = {label: encoder.transform(list(commands))
                    for label, commands in validations.items()}
    on_roads = {label: cut(s, study.subsequence) for label, s in road_symbols.items()}
    hmms = {name: validating_hmm(study, encoder, [symbols[name]], name, ctx)
            for name in DRIVERS}
    road_hmms = {name: validating_hmm(study, encoder, road_symbols[name],
                                      f"{name}_validation", ctx) for name in DRIVERS}
    for row in rows:
        own, label = row["driver"], row["label"]
        row["sigma_test"] = stochastic_similarity(hmms[own], pieces[own], pieces[label])
        row["symmetric_test"] = symmetric_similarity(
            hmms[own], validating_hmm(study, encoder, [symbols[label]], label, ctx),
            pieces[own], pieces[label])
        row["sigma"] = stochastic_similarity(road_hmms[own], on_roads[own], on_roads[label])
        row["symmetric"] = symmetric_similarity(
            road_hmms[own], validating_hmm(study, encoder, road_symbols[label],
                                           f"{label}_validation", ctx),
            on_roads[own], on_roads[label])
        result = study.test.run(road_recordings(validations[own], study.test_pieces),
                                road_recordings(validations[label], study.test_pieces),
                                ctx.seed_for(f"test/{label}"))
        row["test_effect"] = result.symmetric[0]
        row["test_statistic"] = float(result.streams["z"].max())  # what its p-value ranks
        row["test_p_value"] = result.p_value
    table = pd.DataFrame(rows)
    rho = agreement(table)
    _report(table, rho, ctx)
    ctx.save_figure(_figure(table, rho), "model_selection.png")


def agreement(table: pd.DataFrame) -> pd.DataFrame:
    """Spearman of each measure (oriented by MEASURES) with -fidelity: drivers x measures."""
    return pd.DataFrame({measure: {name: spearmanr(sign * g[measure], -g["fidelity"]).statistic
                                   for name, g in table.groupby("driver")}
                         for measure, (sign, _) in MEASURES.items()})


def pick_ranks(table: pd.DataFrame) -> pd.DataFrame:
    """The fidelity rank (1: most faithful) of the architecture each measure picks."""
    ranks = {}
    for name, group in table.groupby("driver"):
        rank = group["fidelity"].rank(method="min")
        ranks[name] = {measure: int(rank[(sign * group[measure]).idxmax()])
                       for measure, (sign, _) in MEASURES.items()}
    return pd.DataFrame(ranks).T


def _report(table: pd.DataFrame, rho: pd.DataFrame, ctx: RunContext) -> None:
    for row in table.itertuples():
        for column in (*MEASURES, "fidelity", "speed_ratio", "departures",
                       "test_p_value"):
            ctx.results.add(f"candidate/{row.label}/{column}", float(getattr(row, column)))
    ranks = pick_ranks(table)
    for name, group in table.groupby("driver"):
        best = group.loc[group["fidelity"].idxmin(), "label"]
        ctx.results.add(f"pick/{name}/fidelity", best,
                        note="the architecture whose drive is closest to the driver's")
        for measure, (sign, before) in MEASURES.items():
            when = ("known before deployment" if before else
                    "from the test drive itself: an in-sample association")
            ctx.results.add(f"spearman/{name}/{measure}", float(rho.loc[name, measure]),
                            note=f"Spearman of {measure} (larger judged better"
                                 f"{', so negated' if sign < 0 else ''}) with closed-loop "
                                 f"fidelity over {len(group)} architectures; 1: same "
                                 f"order; {when}")
            pick = (sign * group[measure]).idxmax()
            ctx.results.add(f"pick/{name}/{measure}", group.loc[pick, "label"],
                            note=f"fidelity rank {ranks.loc[name, measure]} of {len(group)}")
            ctx.results.add(f"pick_rank/{name}/{measure}", int(ranks.loc[name, measure]),
                            note=f"fidelity rank of {measure}'s pick, of {len(group)}")
            # the counts the README gives for every measure, k of n over a sweep's grids
            ctx.results.add(f"finding/{measure}/pick_in_top_{TOP_PICKS}/{name}",
                            int(ranks.loc[name, measure] <= TOP_PICKS))
            ctx.results.add(f"finding/{measure}/orders_positively/{name}",
                            int(rho.loc[name, measure] > 0),
                            note="1: a positive Spearman with fidelity")
        ctx.results.add(f"finding/sigma_pick_in_top_{TOP_PICKS}/{name}",
                        int(ranks.loc[name, "sigma"] <= TOP_PICKS),
                        note=f"sigma of the validation drives picks one of the "
                             f"{TOP_PICKS} most faithful of {len(group)} architectures")
    for measure in MEASURES:
        ctx.results.add(f"spearman/{measure}", float(rho[measure].mean()),
                        note="mean over the two drivers of spearman/<driver>/" + measure)
    known = [m for m, (_, before) in MEASURES.items() if before]
    _best(ctx, "best_measure", rho[[m for m in known if m not in TEST_MEASURES]].mean(),
          "of the measures known before deployment")
    _best(ctx, "best_measure/with_test", rho[known].mean(),
          "of the measures known before deployment, the two-sample test's included")


def _best(ctx: RunContext, quantity: str, means: pd.Series, which: str) -> None:
    tied = [m for m in means.index if m != means.idxmax() and means[m] == means.max()]
    ctx.results.add(quantity, str(means.idxmax()),
                    note=f"{which}, the largest mean Spearman with fidelity "
                         f"({means.max():+.2f}"
                         + (f"; tied with {', '.join(tied)}" if tied else "") + ")")


#: scatter panels beside the Spearman bars: the paper's measure, the test's effect and
#: the field's usual ones
SCATTERED = ("sigma", "symmetric", "test_effect", "mse", "train_rms")
AXIS_LABELS = {"sigma": "sigma of the validation drives (larger: judged closer)",
               "symmetric": "symmetric sigma of the validation drives",
               "test_effect": "the two-sample test's held-out symmetric sigma",
               "mse": "MSE on the driver's validation drives (held out)",
               "train_rms": "training RMS (on the rows it was fitted on)"}


def _figure(table: pd.DataFrame, rho: pd.DataFrame):
    fig, axes = plt.subplots(len(DRIVERS), 1 + len(SCATTERED),
                             figsize=(4.5 + 3.2 * len(SCATTERED), 7.5), squeeze=False,
                             gridspec_kw={"width_ratios": [1.6] + [1] * len(SCATTERED)})
    ranks = pick_ranks(table)
    for i, (name, group) in enumerate(table.groupby("driver")):
        ax = axes[i, 0]
        values = rho.loc[name, list(MEASURES)]
        colours = ["tab:blue" if MEASURES[m][1] else "tab:grey" for m in MEASURES]
        ax.barh(range(len(MEASURES)), values, color=colours)
        ax.set_yticks(range(len(MEASURES)),
                      [f"{m} (pick: rank {ranks.loc[name, m]})" for m in MEASURES],
                      fontsize=8)
        ax.invert_yaxis()
        ax.axvline(0, color="black", lw=0.8)
        ax.set_xlim(-1, 1)
        ax.set_xlabel("Spearman with fidelity (grey: from the test drive)")
        ax.set_title(f"{name}: {len(group)} architectures", fontsize=10)
        for j, measure in enumerate(SCATTERED, start=1):
            ax = axes[i, j]
            ax.scatter(group[measure], group["fidelity"], c=group["prev_states"],
                       s=12 + 2 * group["hidden_units"], cmap="viridis")
            ax.set_title(f"{measure} ({rho.loc[name, measure]:+.2f})", fontsize=10)
            ax.set_xlabel(AXIS_LABELS[measure], fontsize=8)
            if j == 1:
                ax.set_ylabel("fidelity distance on the test road\n(0: drives like the "
                              "driver)", fontsize=8)
    fig.suptitle("Model selection before deployment: each measure against the test "
                 "drive's fidelity (colour: previous states; size: hidden units)")
    fig.tight_layout()
    return fig
