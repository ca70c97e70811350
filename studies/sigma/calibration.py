"""How far to trust validate's verdict: the two-sample test's error rate and power.

``python -m studies study=calibration`` draws, from a pool of independent recordings of
one process per family, ``null_comparisons`` random splits into two disjoint sets of
``set_size`` (one process: any "differs" is an error), and ``power_comparisons``
splits whose second set is changed in one standard way (``hmmskill.perturbations``:
tempo, bang-bang, jerk, noise, offset, amplitude; for the drivers also a longer
reaction delay, a change inside the closed loop). Every split is judged at
``alpha`` by the HMM test as validate runs it (``hmm``), the same test on the paper's
encoding (``hmm_paper``), and the non-HMM baselines (``hmmskill.baselines``). Rows
``error_rate/FAMILY/TEST`` and ``power/FAMILY/CHANGE/TEST`` (a share, with its Wilson
interval), and the goals as ``finding/...`` rows.

The families that chose the test's settings (``development``) are reported apart from
those that chose nothing (confirmation). One job per family is the way to sweep it:
``--multirun 'study.families=[reaches],[strokes],...' hydra/launcher=joblib``.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from typing import List

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb
from scipy.stats import binomtest

from hmmskill.baselines import classifier_test, energy_test
from hmmskill.examples import DEMO_RATE
from hmmskill.io.progress import progress
from hmmskill.io.recording import series_view
from hmmskill.perturbations import PERTURBATIONS
from hmmskill.worlds.reaches import ReachGenerator
from hmmskill.worlds.strokes import StrokeGenerator

from .._app.config import EncoderConfig, HMMConfig, require, require_list, require_positive
from .._app.run import RunContext
from .._app.two_sample import TestConfig
from ..driving.settings import DRIVERS, DrivingSettings
from ..toy.world import ToyWorld
from .pools import driver_recordings, example_recordings, toy_recordings

log = logging.getLogger(__name__)
FAMILIES = ("reaches", "strokes", "toy", "examples", *DRIVERS)
#: the family whose comparisons chose the test's streams, codebooks, HMM and split
DEVELOPMENT = ("reaches",)
TESTS = ("hmm", "hmm_paper", "energy", "classifier")
#: the goals the issue sets: the error rate within this band in every family, and
#: this power against every change
ERROR_BAND = (0.02, 0.08)
POWER_GOAL = 0.9
DELAY = "reaction_delay"


@dataclass
class CalibrationStudy(DrivingSettings):
    """Error rate and power of validate's test and its rivals, family by family.

    families: which to run (FAMILIES); set_size recordings a side; pool_size
    recordings per family to draw the splits from; drive_seconds: a driver's
    recording; reaction_delay: seconds added to a driver's, a change of its closed
    loop; baseline_permutations: the baselines' (the classifier refits per
    permutation)."""

    name: str = "calibration"
    test: TestConfig = field(default_factory=TestConfig)
    #: the paper's encoding and left-right HMM, as validate's (``hmm_paper``)
    paper_encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=16))
    paper_hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=30))
    toy: ToyWorld = field(default_factory=ToyWorld)
    families: List[str] = field(default_factory=lambda: list(FAMILIES))
    tests: List[str] = field(default_factory=lambda: list(TESTS))
    alpha: float = 0.05
    set_size: int = 20
    pool_size: int = 100
    null_comparisons: int = 200
    power_comparisons: int = 50
    drive_seconds: float = 12.0
    reaction_delay: float = 0.1
    baseline_permutations: int = 99

    def __post_init__(self):
        super().__post_init__()
        require_list("study.families", self.families, "families", lambda f: f in FAMILIES)
        require_list("study.tests", self.tests, "tests", lambda t: t in TESTS)
        require(0 < self.alpha < 1, "study.alpha", self.alpha, "in (0, 1)")
        require_positive("study", self, "set_size", "null_comparisons",
                         "power_comparisons", "drive_seconds", "reaction_delay",
                         "baseline_permutations")
        require(self.pool_size >= 2 * self.set_size, "study.pool_size", self.pool_size,
                f">= 2 * study.set_size = {2 * self.set_size} (two disjoint sets)")


def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(series_view("calibration", "null comparisons' p-values, sorted "
                                                    "(one process: a line from 0 to 1)"),
                         rrb.TimePanel(timeline="comparison", state="collapsed"),
                         collapse_panels=True)


def run(study: CalibrationStudy, ctx: RunContext) -> None:
    rows = []
    for family in study.families:
        pool, changed, rate = _pool(study, ctx, family)
        rows += _judge(study, ctx, family, pool, changed, rate)
    table = pd.DataFrame(rows)
    table["rejected"] = table["p_value"] <= study.alpha
    _report(study, ctx, table)
    ctx.save_figure(_figure(table, study), "calibration.png")


def _pool(study, ctx, family: str):
    """(pool of recordings, {change: changed pool, paired with it} for changes made
    inside the process, sample rate or None)."""
    n, rng = study.pool_size, np.random.default_rng(ctx.seed_for(f"pool/{family}"))
    if family == "reaches":
        return ReachGenerator().sample(n, rng), {}, ReachGenerator.rate
    if family == "strokes":
        return StrokeGenerator().sample(n, rng), {}, StrokeGenerator.rate
    if family == "toy":  # steps, no clock: a jerk in Hz has no meaning
        return toy_recordings(study.toy, ctx, n, "calibration"), {}, None
    if family == "examples":
        return example_recordings(n, rng), {}, DEMO_RATE
    drives = [driver_recordings(study, ctx, family, n, study.drive_seconds, "calibration",
                                reaction_delay=delay) for delay in (0.0, study.reaction_delay)]
    return drives[0], {DELAY: drives[1]}, 1.0 / study.car.build().control_timestep


def _judge(study, ctx, family, pool, changed, rate) -> list[dict]:
    """Every comparison of the family under every test: one row each."""
    rng = np.random.default_rng(ctx.seed_for(f"draws/{family}"))
    changes = [None] * study.null_comparisons + [
        c for c in [*PERTURBATIONS, *changed] if rate is not None or c != "jerky"
        for _ in range(study.power_comparisons)]
    rows = []
    for i, change in enumerate(progress(changes, desc=f"calibration: {family}",
                                        unit="comparison")):
        order = rng.permutation(len(pool))
        a = [pool[j] for j in order[:study.set_size]]
        b_index = order[study.set_size:2 * study.set_size]
        if change is None:
            b = [pool[j] for j in b_index]
        elif change in changed:
            b = [changed[change][j] for j in b_index]
        else:
            b = [PERTURBATIONS[change](pool[j], rate, rng, a) for j in b_index]
        seed = int(rng.integers(2**31))
        for name in study.tests:
            rows.append({"family": family, "change": change or "none", "test": name,
                         "comparison": i, "p_value": _p_value(study, name, a, b, seed)})
    for name in study.tests:
        null = [r["p_value"] for r in rows if r["test"] == name and r["change"] == "none"]
        ctx.recording.series(f"calibration/{family}/{name}", np.sort(null),
                             timeline="comparison")
    return rows


def _p_value(study, name: str, a, b, seed: int) -> float:
    window = study.test.encoder.window
    if name == "hmm":
        return study.test.run(a, b, seed).p_value
    if name == "hmm_paper":
        return _paper_test(study).run(a, b, seed, study.paper_encoder,
                                      study.paper_hmm).p_value
    with warnings.catch_warnings():  # hyppo warns under 1,000 permutations
        warnings.simplefilter("ignore")
        test = energy_test if name == "energy" else classifier_test
        return test(a, b, window, n_permutations=study.baseline_permutations,
                    random_state=seed).p_value


def _paper_test(study) -> TestConfig:
    return TestConfig(encoding="paper", subsequence=study.test.subsequence,
                      train_fraction=study.test.train_fraction,
                      n_permutations=study.test.n_permutations, n_boot=study.test.n_boot)


def wilson(k: int, n: int) -> tuple[float, float]:
    """The Wilson 95% interval of a share of k in n."""
    ci = binomtest(int(k), int(n)).proportion_ci(method="wilson")
    return float(ci.low), float(ci.high)


def _report(study, ctx: RunContext, table: pd.DataFrame) -> None:
    """Rows: every share with its interval, then the goals as findings."""
    shares = table.groupby(["family", "change", "test"], sort=False)["rejected"].agg(
        ["sum", "count"]).reset_index()
    for row in shares.itertuples():
        key = (f"error_rate/{row.family}/{row.test}" if row.change == "none" else
               f"power/{row.family}/{row.change}/{row.test}")
        low, high = wilson(row.sum, row.count)
        part = "development" if row.family in DEVELOPMENT else "confirmation"
        ctx.results.add(key, row.sum / row.count,
                        note=f"{row.sum} of {row.count} comparisons of {study.set_size} "
                             f"against {study.set_size} called 'differs' at alpha "
                             f"{study.alpha:g}; Wilson 95% [{low:.3f}, {high:.3f}]; {part}")
        ctx.results.add(f"{key}/ci_low", low, note="Wilson 95%")
        ctx.results.add(f"{key}/ci_high", high, note="Wilson 95%")
    for test in study.tests:
        mine = shares[shares["test"] == test]
        null, power = mine[mine["change"] == "none"], mine[mine["change"] != "none"]
        rate = null["sum"] / null["count"]
        ctx.results.add(f"finding/error_rate_in_band/{test}",
                        float(rate.between(*ERROR_BAND).all()),
                        note=f"the error rate within {ERROR_BAND} in every family run "
                             f"({', '.join(f'{f} {r:.3f}' for f, r in zip(null['family'], rate))})")
        share = power["sum"] / power["count"]
        weak = [f"{f}/{c} {s:.2f}" for f, c, s in zip(power["family"], power["change"], share)
                if s < POWER_GOAL]
        ctx.results.add(f"finding/power_at_goal/{test}", float(not weak),
                        note=f"power >= {POWER_GOAL:g} against every change in every family"
                             + (f"; below it: {', '.join(weak)}" if weak else ""))


def _figure(table: pd.DataFrame, study):
    """Each test's rejection rate per change (the first panel: the error rate), one
    panel per family, the goals drawn."""
    families = list(dict.fromkeys(table["family"]))
    fig, axes = plt.subplots(len(families), 1, figsize=(9, 2.6 * len(families)),
                             squeeze=False)
    for ax, family in zip(axes[:, 0], families):
        part = table[table["family"] == family]
        share = part.pivot_table(index="change", columns="test", values="rejected",
                                 sort=False)
        share.plot.bar(ax=ax, width=0.8, legend=ax is axes[0, 0])
        ax.axhline(POWER_GOAL, color="k", lw=0.6, ls="--")
        ax.axhspan(*ERROR_BAND, color="tab:green", alpha=0.2, lw=0)
        ax.set_ylim(0, 1.02)
        ax.set_ylabel("'differs' share")
        ax.set_title(f"{family} ({'development' if family in DEVELOPMENT else 'confirmation'}"
                     f"): 'none' is the error rate (green: the 0.02-0.08 goal)", fontsize=9)
        ax.tick_params(axis="x", rotation=20, labelsize=8)
    if len(families):
        axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig
