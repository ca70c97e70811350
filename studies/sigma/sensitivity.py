"""How far to trust sigma: its answer against the choices paper 000 leaves open.

One choice at a time is moved around the paper's setting (the driving study's and the
toy study's): the HMM's states, the codebook's levels, the spectral window, the
subsequence length, the share of each recording that trains the HMMs, and the HMM's
random start. For each setting, on the driving world (the cached source drives, the
learned models' test drives, and each driver's fresh drive on that test road: the
held-out noise floor) and on the toy (the system, fresh runs of it, models 1-3): sigma
of every set under every source's HMM with its bootstrap interval (the data's spread),
the symmetric sigma of the chosen pairs, and the HMM's free parameters against its
training symbols (paper 000's budget). The spread over random starts is the training's.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import List, Optional

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from hmmskill.pipeline import cut
from hmmskill.similarity import (
    bootstrap_similarity,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.worlds import difference as toy

from .._app.config import (
    EncoderConfig,
    HMMConfig,
    block_text,
    check_block,
    check_codebook,
    require_list,
    require_positive,
)
from .._app.run import InputError, RunContext
from .._app.symbols import encode, train_hmm
from ..driving.drives import reference_drive, source_drive
from ..driving.models import driving_findings, train_model
from ..driving.settings import DRIVERS, DrivingSettings
from ..toy.world import ToyWorld, as_runs, toy_inputs

log = logging.getLogger(__name__)
CHOICES = ("n_states", "n_levels", "window", "subsequence", "training_fraction", "init")
TOY_MODELS = ("model1", "model2", "model3")


@dataclass
class SensitivityStudy(DrivingSettings):
    name: str = "sensitivity"
    n_boot: int = 1000
    bootstrap_block: Optional[int] = None
    n_states_grid: List[int] = field(default_factory=lambda: [3, 5, 8])
    n_levels_grid: List[int] = field(default_factory=lambda: [16, 32, 64, 128])
    window_grid: List[int] = field(default_factory=lambda: [8, 16, 32])
    subsequence_grid: List[int] = field(default_factory=lambda: [50, 100, 200, 0])
    toy_subsequence_grid: List[int] = field(default_factory=lambda: [20, 40, 80, 0])
    training_fraction_grid: List[float] = field(default_factory=lambda: [0.25, 0.5, 1.0])
    n_inits: int = 5
    learned_models: bool = True
    toy: ToyWorld = field(default_factory=ToyWorld)

    def __post_init__(self):
        super().__post_init__()
        require_positive("study", self, "n_boot", "n_inits")
        check_block("study.bootstrap_block", self.bootstrap_block)
        for key in ("n_states_grid", "n_levels_grid", "window_grid"):
            require_list(f"study.{key}", getattr(self, key), "ints >= 2", lambda v: v >= 2)
        for key in ("subsequence_grid", "toy_subsequence_grid"):
            require_list(f"study.{key}", getattr(self, key),
                         "lengths >= 0 (0: each recording whole)", lambda v: v >= 0)
        require_list("study.training_fraction_grid", self.training_fraction_grid,
                     "fractions in (0, 1]", lambda v: 0 < v <= 1)




@dataclass
class World:
    """Trajectory sets, the sources whose HMMs give sigma, the symmetric pairs, the
    paper's encoder and HMM, and the subsequence lengths to try."""

    name: str
    sets: dict
    sources: tuple
    pairs: tuple
    encoder: EncoderConfig
    hmm: HMMConfig
    subsequence: int
    subsequence_grid: list
    hmm_seed: Callable[[str], str]  # a set's name -> its HMM's seed purpose, as its study's

    @property
    def base(self) -> dict:
        """The paper's setting of every choice."""
        return {"n_states": self.hmm.n_states, "n_levels": self.encoder.n_levels,
                "window": self.encoder.window, "subsequence": self.subsequence,
                "training_fraction": 1.0, "init": 0}


def blueprint(study=None) -> rrb.Blueprint:
    # every series here is over iterations: the time panel selects that timeline
    return rrb.Blueprint(rrb.TimeSeriesView(
        origin="hmm/training", name="HMM training at the paper's setting (log P per iteration)",
        plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom)),
        rrb.TimePanel(timeline="iteration", state="collapsed"), collapse_panels=True)


def run(study: SensitivityStudy, ctx: RunContext) -> None:
    records = []
    toy_world = _toy_world(study, ctx)  # first: its grids are checked in a second
    for world in (_driving_world(study, ctx), toy_world):
        memo = {}
        for choice in CHOICES:
            for value in _grid(study, world, choice):
                setting = {**world.base, choice: value}
                key = tuple(sorted(setting.items()))
                if key not in memo:
                    memo[key] = _evaluate(study, world, setting, ctx)
                label = "whole" if choice == "subsequence" and value == 0 else f"{value:g}"
                records += [{**r, "world": world.name, "choice": choice, "value": value,
                             "label": label, "paper": value == world.base[choice]}
                            for r in memo[key]]
        log.info("sensitivity: %s done, %d settings", world.name, len(memo))
    table = pd.DataFrame(records)
    _report(study, table, ctx)
    for choice in CHOICES:
        ctx.save_figure(_figure(table, choice), f"sensitivity_{choice}.png")


def _grid(study, world: World, choice: str) -> list:
    if choice == "init":
        return list(range(study.n_inits))
    if choice == "subsequence":
        return world.subsequence_grid
    return list(getattr(study, f"{choice}_grid"))


def check_grids(study: SensitivityStudy, encoder: EncoderConfig, sources: list,
                what: str) -> None:
    """Every codebook size and window of the grids can be learned from ``sources`` (the
    data the encoder fits on): checked as soon as they exist, before any training."""
    try:
        for levels in study.n_levels_grid:
            check_codebook(replace(encoder, n_levels=levels), sources, what,
                           levels_key="study.n_levels_grid")
        for window in study.window_grid:
            check_codebook(replace(encoder, window=window), sources, what,
                           window_key="study.window_grid")
    except ValueError as exc:
        raise InputError(str(exc)) from exc


def _driving_world(study: SensitivityStudy, ctx: RunContext) -> World:
    sets = {name: [source_drive(study, name, ctx).commands] for name in DRIVERS}
    check_grids(study, study.encoder, [sets[name][0] for name in DRIVERS],
                "the drivers' source drives")
    for name in DRIVERS:
        sets[f"{name}_fresh"] = [reference_drive(study, name, ctx).commands]
        if study.learned_models:
            sets[f"{name}_model"] = [train_model(study, name, ctx).test.commands]
    pairs = [("oliver", "stan")] + [(n, f"{n}_fresh") for n in DRIVERS]
    if study.learned_models:
        pairs += [(n, f"{n}_model") for n in DRIVERS] + [("oliver_model", "stan_model")]
    return World("driving", sets, DRIVERS, tuple(pairs), study.encoder, study.hmm,
                 study.subsequence, list(study.subsequence_grid), lambda name: f"hmm/{name}")


def _toy_world(study: SensitivityStudy, ctx: RunContext) -> World:
    world = study.toy
    sets = {name: as_runs(toy.simulate(toy.COEFFICIENTS[name.removesuffix("_fresh")],
                                       toy_inputs(world, ctx, name)))
            for name in ("system", "system_fresh", *TOY_MODELS)}
    check_grids(study, world.encoder, list(sets["system"]), "the toy system's runs")
    pairs = tuple(("system", name) for name in ("system_fresh", *TOY_MODELS))
    return World("toy", sets, ("system",), pairs, world.encoder, world.hmm,
                 world.subsequence, list(study.toy_subsequence_grid), lambda name: "hmm")


def _evaluate(study, world: World, s: dict, ctx: RunContext) -> list[dict]:
    """Every sigma (with its interval), symmetric sigma and budget at setting ``s``."""
    encoder_cfg = replace(world.encoder, n_levels=s["n_levels"], window=s["window"])
    hmm_cfg = replace(world.hmm, n_states=s["n_states"])
    encoder, symbols = encode(encoder_cfg, world.sets, world.sources,
                              ctx.seed_for("encoder"))
    pieces = {name: cut(seqs, s["subsequence"]) for name, seqs in symbols.items()}
    train = {name: p[:max(1, round(len(p) * s["training_fraction"]))]
             for name, p in pieces.items()}
    needed = sorted(set(world.sources) | {n for pair in world.pairs for n in pair})
    hmms = {}
    for name in needed:
        purpose = world.hmm_seed(name) + (f"/init{s['init']}" if s["init"] else "")
        # the training share of the pieces, already cut: each kept whole
        hmms[name] = train_hmm(hmm_cfg, encoder, train[name], ctx.seed_for(purpose),
                               what=f"of {name}").hmm_
        if s == world.base:
            ctx.recording.series(f"hmm/training/{world.name}/{name}", hmms[name].history_,
                                 timeline="iteration")
    rows = []
    for u in world.sources:
        for v in (v for v in world.sets if v != u):  # the diagonal is 1 by definition
            compared = pieces[v]
            low, high, _ = bootstrap_similarity(hmms[u], train[u], compared,
                                                n_boot=study.n_boot,
                                                block=study.bootstrap_block,
                                                random_state=ctx.seed_for(f"boot/{v}/{u}"))
            rows.append({"kind": "sigma", "cell": f"{world.name}/{v}/{u}",
                         "sigma": stochastic_similarity(hmms[u], train[u], compared),
                         "low": low, "high": high})
        n_train = sum(len(p) for p in train[u])
        rows.append({"kind": "budget", "cell": f"{world.name}/{u}",
                     "sigma": n_train / hmms[u].free_parameters(), "low": np.nan,
                     "high": np.nan, "pieces": len(train[u])})
    for a, b in world.pairs:
        rows.append({"kind": "symmetric", "cell": f"{world.name}/{a}/{b}",
                     "sigma": symmetric_similarity(hmms[a], hmms[b], train[a], train[b]),
                     "low": np.nan, "high": np.nan})
    return rows


def _findings(group: pd.DataFrame) -> dict[str, bool]:
    """The paper's findings at one setting (driving: Table 2's; toy: section 2.1's order),
    and whether each model is told apart from a fresh run of its source."""
    sigma, symmetric = (group[group.kind == kind] for kind in ("sigma", "symmetric"))
    cells = {tuple(c.split("/")[1:]): r for c, r in zip(sigma.cell, sigma.itertuples())}
    if sigma.world.iloc[0] == "driving":
        found = driving_findings(pd.Series({k: r.sigma for k, r in cells.items()}).unstack())
        for name in DRIVERS:
            if (f"{name}_model", name) in cells:
                found[f"{name}_model_below_fresh_interval"] = bool(
                    cells[(f"{name}_model", name)].sigma < cells[(f"{name}_fresh", name)].low)
        return found
    s = {v: cells[(v, "system")].sigma for v in TOY_MODELS}
    sym = {c.split("/")[2]: v for c, v in zip(symmetric.cell, symmetric.sigma)}
    return {"toy_order_model2>model3>model1": s["model2"] > s["model3"] > s["model1"],
            "toy_model1_lowest": s["model1"] < min(s["model2"], s["model3"]),
            "toy_symmetric_order_model2>model3>model1":
                sym["model2"] > sym["model3"] > sym["model1"],
            "toy_model3_below_fresh_interval":
                s["model3"] < cells[("system_fresh", "system")].low}


def _report(study, table: pd.DataFrame, ctx: RunContext) -> None:
    for row in table.itertuples():
        kind = "" if row.kind == "sigma" else f"{row.kind}/"
        note = (f"95% bootstrap CI [{row.low:.3f}, {row.high:.3f}] (subsequences "
                f"resampled in blocks of {block_text(study.bootstrap_block)}, HMM fixed)"
                if row.kind == "sigma" else
                "training symbols per free HMM parameter (paper 000: well above 1) over "
                f"{int(row.pieces)} training sequences" if row.kind == "budget" else
                "sqrt(P_VU P_UV / (P_UU P_VV)), an HMM trained on each side")
        ctx.results.add(f"sensitivity/{row.choice}/{row.label}/{kind}{row.cell}",
                        float(row.sigma), note=note)
    for (world, choice), group in table.groupby(["world", "choice"], sort=False):
        per_value = {label: _findings(g) for label, g in group.groupby("label", sort=False)}
        names = next(iter(per_value.values()))
        for finding in names:
            holds = [label for label, f in per_value.items() if f[finding]]
            ctx.results.add(f"finding/{choice}/{finding}", ",".join(holds) or "none",
                            note=f"the settings of {choice} at which it holds: "
                                 f"{len(holds)} of {len(per_value)}")
    inits = table[(table.choice == "init") & (table.kind == "sigma")]
    base = inits[inits.value == 0]
    for cell, group in inits.groupby("cell", sort=False):
        at_base = base[base.cell == cell].iloc[0]
        training, data = np.ptp(group.sigma), at_base.high - at_base.low
        ctx.results.add(f"spread/{cell}/training", float(training),
                        note=f"max - min of sigma over {len(group)} random starts of the "
                             "HMMs, the paper's setting otherwise")
        ctx.results.add(f"spread/{cell}/data", float(data),
                        note="width of the 95% bootstrap interval at the paper's setting "
                             f"(training spread / data spread = "
                             f"{training / data if data > 0 else np.inf:.2f})")


def _figure(table: pd.DataFrame, choice: str):
    worlds = list(dict.fromkeys(table.world))
    fig, axes = plt.subplots(1, len(worlds), figsize=(6 * len(worlds), 4.2), squeeze=False)
    for ax, world in zip(axes[0], worlds):
        g = table[(table.world == world) & (table.choice == choice) & (table.kind == "sigma")]
        labels = list(dict.fromkeys(g.label))
        pos = {v: i for i, v in enumerate(labels)}
        cells = list(dict.fromkeys(g.cell))
        for k, cell in enumerate(cells):
            c = g[g.cell == cell]
            x = np.array([pos[v] for v in c.label]) + 0.03 * (k - len(cells) / 2)
            ax.errorbar(x, c.sigma, yerr=[c.sigma - c.low, c.high - c.sigma], fmt="o-",
                        ms=3, lw=0.8, capsize=2, label="/".join(cell.split("/")[1:]))
        for v in dict.fromkeys(g.label[g.paper]):
            ax.axvline(pos[v], color="k", ls=":", lw=1, label="paper's setting")
        ax.set_xticks(range(len(labels)), labels)
        ax.set_yscale("log")  # sigma > 0; its cross terms span decades
        ax.set_xlabel(choice)
        ax.set_ylabel("sigma (95% bootstrap interval)")
        ax.set_title(f"{world}: sigma against {choice}")
        ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig

