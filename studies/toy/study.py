"""Paper 000, section 2.1: static RMS error misleads; stochastic similarity does not.

Table 1 (row 1 corrected, as READING.md explains), the RMS error of the three learned
models on it, Figure 1 (the system and the models driven by Eq. 5), and what the paper
argues but does not measure: sigma of each model's output under a stochastic input with
the same statistics as the source's, against an HMM trained on the true system's output.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import ClassVar, Optional

import matplotlib.pyplot as plt
import numpy as np
import rerun.blueprint as rrb

from hmmskill.io.progress import progress
from hmmskill.io.recording import bar_view, series_view
from hmmskill.monitor import subsequence_scores
from hmmskill.similarity import (
    default_block,
    expanded_interval,
    bootstrap_similarity,
    bootstrap_symmetric_similarity,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.worlds import difference as toy

from .._app.config import (
    block_text,
    check_block,
    require,
    require_positive,
)
from .._app.run import RunContext
from .._app.symbols import encode, train_hmm
from .world import ToyWorld, as_runs, toy_inputs

log = logging.getLogger(__name__)
MODELS = ("model1", "model2", "model3")


@dataclass
class ToyStudy(ToyWorld):
    """Paper 000 section 2.1: Table 1, Figure 1, and sigma under a stochastic input.

    fig1_steps: Figure 1's axis. n_boot, bootstrap_block: sigma's bootstrap (subsequences
    per block; None: round(n^(1/3)), 1: independent). coverage_runs: replications of the
    whole toy for the intervals' coverage (0: off), the first coverage_development of
    them to choose bootstrap_block, the rest held out; coverage_fresh_runs: fresh runs a
    side for the sigma the interval estimates; coverage_train_fraction: the share of the
    source's runs that train the cross-fitted codebook and HMM, whose other runs make
    the source's term of Eq. 7 out of sample.
    """

    PREFIX: ClassVar[str] = "study"

    name: str = "toy"
    fig1_steps: int = 300
    n_boot: int = 1000
    bootstrap_block: Optional[int] = None
    coverage_runs: int = 0
    coverage_development: int = 0
    coverage_fresh_runs: int = 200
    coverage_train_fraction: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        require_positive("study", self, "fig1_steps", "n_boot", "coverage_fresh_runs")
        check_block("study.bootstrap_block", self.bootstrap_block)
        require(self.coverage_runs >= 0, "study.coverage_runs", self.coverage_runs,
                ">= 0 (0: no coverage measurement)")
        require(0 <= self.coverage_development <= self.coverage_runs,
                "study.coverage_development", self.coverage_development,
                f"in [0, study.coverage_runs={self.coverage_runs}]")
        require(0 < self.coverage_train_fraction < 1
                and 1 <= n_train_runs(self.n_runs, self.coverage_train_fraction)
                < self.n_runs, "study.coverage_train_fraction", self.coverage_train_fraction,
                f"in (0, 1), leaving at least one of study.n_runs={self.n_runs} runs to "
                "train on and one to hold out")


def blueprint(study=None) -> rrb.Blueprint:
    """Figure 1, the stochastic run with the diverging model 1 in a view of its own (on
    one axis it flattens every other series to a line), the scores and the training."""
    return rrb.Blueprint(rrb.Vertical(
        series_view("signals/fig1", "Figure 1: Eq. 5 input"),
        rrb.Horizontal(
            series_view("signals/stochastic", "stochastic input, run 0",
                        contents=["+ $origin/**", "- $origin/model1"]),
            series_view("signals/stochastic/model1", "model 1 on it: diverges (its own axis)"),
            column_shares=[3, 2]),
        rrb.Horizontal(bar_view(origin="hmm/training/loglik",
                                        name="HMM training: rise in log P per iteration"),
                       series_view("hmm/window_loglik", "log P per window, run 0")),
    ), rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def run(study: ToyStudy, ctx: RunContext) -> None:
    _table1(ctx)
    _figure1(study, ctx)
    _stochastic_similarity(study, ctx)
    if study.coverage_runs:
        _coverage(study, ctx)


def _table1(ctx: RunContext) -> None:
    table = toy.table1(corrected=True)
    printed = toy.table1(corrected=False)
    residual_printed = toy.one_step(toy.COEFFICIENTS["system"], printed[:1]) - printed[0, 3]
    ctx.results.add("table1/row1/x", toy.ROW1_X_CORRECTED, paper=printed[0, 2],
                    note=f"read as 0.25: the printed 0.4 misses Eq. 1 by "
                         f"{residual_printed[0]:+.3f}, 0.25 satisfies it; rows 2-6 as printed")
    for name in MODELS:
        coefficients = toy.COEFFICIENTS[name]
        ctx.results.add(
            f"rms/{name}", toy.rms_error(coefficients, table), paper="the same for all three",
            note=f"a1={coefficients[0]}, a2={coefficients[1]} on corrected Table 1; close "
                 f"but not equal (on the printed table: "
                 f"{toy.rms_error(coefficients, printed):.4f})")


def _figure1(study: ToyStudy, ctx: RunContext) -> None:
    x = toy.sine_input(study.fig1_steps)
    k = np.arange(1, study.fig1_steps + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    styles = {"system": "k-", "model1": "r--", "model2": "b-.", "model3": "g:"}
    ctx.recording.series("signals/fig1/x", x)
    for name, coefficients in toy.COEFFICIENTS.items():
        y = toy.simulate(coefficients, x)
        ax.plot(k, y, styles[name], label=f"{name}: y(k+1) = {coefficients[0]} y(k) + "
                                          f"{coefficients[1]} y(k-1) + x(k)")
        ctx.recording.series(f"signals/fig1/{name}", y, steps=k)
        ctx.results.add(f"fig1/{name}/y_final", float(y[-1]),
                        note="model1 diverges (a1 + a2 = 1.01 > 1)" if name == "model1"
                        else "")
    ax.set_xlabel("k")
    ax.set_ylabel("y(k)")
    ax.set_title("Figure 1: system and learned models, x(k) = 0.1 sin(2 pi k / 100)")
    ax.legend(fontsize=7)
    ctx.save_figure(fig, "fig1_trajectories.png")


def _stochastic_similarity(study: ToyStudy, ctx: RunContext) -> None:
    outputs = {}
    for name in ("system", "system_fresh", *MODELS):
        x = toy_inputs(study, ctx, name)
        outputs[name] = toy.simulate(toy.COEFFICIENTS[name.removesuffix("_fresh")], x)
        if name == "system":
            ctx.recording.series("signals/stochastic/x", x[0])
        ctx.recording.series(f"signals/stochastic/{name}", outputs[name][0])

    encoder, symbols = encode(study.encoder, {k: as_runs(y) for k, y in outputs.items()},
                              ("system",), ctx.seed_for("encoder"))
    system = train_hmm(study.hmm, encoder, symbols["system"], ctx.seed_for("hmm"),
                       study.subsequence, what="of the system")
    hmm, pieces = system.hmm_, {name: system.cut(seqs) for name, seqs in symbols.items()}
    log.info("toy: %d training subsequences of %d symbols", len(pieces["system"]),
             study.subsequence)
    ctx.recording.training_curve("hmm/training/loglik", hmm.history_)

    paper_order = {"model1": "near 0 (diverges)", "model2": "close to 1",
                   "model3": "lower than model2"}
    sigmas = {}
    for name in progress(("system_fresh", *MODELS), desc="sigma and its bootstrap",
                         unit="process"):
        sigma = stochastic_similarity(hmm, pieces["system"], pieces[name])
        low, high, _ = bootstrap_similarity(hmm, pieces["system"], pieces[name],
                                            n_boot=study.n_boot, block=study.bootstrap_block,
                                            random_state=ctx.seed_for(f"boot/{name}"))
        sigmas[name] = (sigma, low, high)
        ctx.results.add(f"sigma/{name}", sigma, paper=paper_order.get(name, ""),
                        note=f"95% bootstrap CI [{low:.3f}, {high:.3f}] (blocks of "
                             f"{block_text(study.bootstrap_block)} subsequences)" +
                             ("; fresh runs of the true system: the method's noise floor"
                              if name == "system_fresh" else ""))
        ctx.results.add(f"sigma/{name}/ci_low", low, note="95% bootstrap")
        ctx.results.add(f"sigma/{name}/ci_high", high, note="95% bootstrap")
        window_loglik, centres = subsequence_scores(hmm, symbols[name][0], study.subsequence,
                                                    encoder.effective_hop, study.encoder.window)
        ctx.recording.series(f"hmm/window_loglik/{name}", window_loglik, steps=centres)
    ordered = sigmas["model2"][0] > sigmas["model3"][0] > sigmas["model1"][0]
    ctx.results.add("sigma/order_model2>model3>model1", int(ordered),
                    paper="expected (section 2.1)",
                    note="1 if the expected ordering came out; a model whose output is a "
                         "damped copy of the source's (model3: gain 33 instead of 100) "
                         "concentrates on the source's most probable symbols, so the "
                         "one-sided Eq. 7 can exceed 1 for it")
    symmetric = {}
    for name in ("system_fresh", *MODELS):
        own = train_hmm(study.hmm, encoder, symbols[name], ctx.seed_for("hmm"),
                        study.subsequence, what=f"of {name}").hmm_
        value = symmetric_similarity(hmm, own, pieces["system"], pieces[name])
        low, high, _ = bootstrap_symmetric_similarity(
            hmm, own, pieces["system"], pieces[name], n_boot=study.n_boot,
            block=study.bootstrap_block, random_state=ctx.seed_for(f"boot/symmetric/{name}"))
        symmetric[name] = (value, low, high)
        ctx.results.add(f"symmetric/{name}", value,
                        note="sqrt(P_VU P_UV / (P_UU P_VV)), an HMM trained on each side "
                             "(the authors' later journal form): about 1 for alike processes, "
                             "lower when each HMM prefers its own data; 95% bootstrap CI "
                             f"[{low:.3f}, {high:.3f}]")
        ctx.results.add(f"symmetric/{name}/ci_low", low, note="95% bootstrap")
        ctx.results.add(f"symmetric/{name}/ci_high", high, note="95% bootstrap")
    ordered = symmetric["model2"][0] > symmetric["model3"][0] > symmetric["model1"][0]
    ctx.results.add("symmetric/order_model2>model3>model1", int(ordered),
                    paper="expected (section 2.1)", note="1 if the expected ordering came out")
    ctx.results.add("symbols/system", sum(len(s) for s in symbols["system"]),
                    note=f"{study.n_runs} runs x {study.run_steps} steps, window "
                         f"{study.encoder.window}")
    _sigma_figure(sigmas, symmetric, ctx)


def _sigma_figure(sigmas: dict[str, tuple], symmetric: dict[str, tuple],
                  ctx: RunContext) -> None:
    """Both forms per process, (value, low, high) each, with their 95% intervals."""
    fig, ax = plt.subplots(figsize=(6, 3.4))
    names = list(sigmas)
    pos = np.arange(len(names))
    for values, shift, label in ((sigmas, -0.2, "Eq. 7 (one HMM)"),
                                 (symmetric, 0.2, "symmetric (two HMMs)")):
        v = np.array([values[n] for n in names])
        ax.bar(pos + shift, v[:, 0], 0.4, yerr=np.abs(v[:, 1:] - v[:, :1]).T, capsize=3,
               label=label)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_xticks(pos, names)
    ax.set_ylabel("similarity to the true system\n(95% bootstrap CI)")
    ax.set_title("Stochastic similarity under a random input (the paper's argument)")
    ax.legend(fontsize=8)
    ctx.save_figure(fig, "fig1b_sigma.png")


# ------------------------------------------------------------------ coverage
METHODS = ("independent", "block", "recording")


def _coverage(study: ToyStudy, ctx: RunContext) -> None:
    """How often one run's 95% interval of sigma contains the sigma it estimates.

    Each of ``coverage_runs`` replications draws the whole toy anew (source, compared
    runs, codebook, HMM). The sigma estimated is the fixed-HMM population value
    ``exp(l_V - l_U)``, where ``l_X`` is the pooled log of Eq. 6 of paper 000 under the
    replication's HMM on ``coverage_fresh_runs`` fresh runs of X, cut into pieces like
    the data: what the interval would shrink to with endless data on both sides and
    the training as it was (the bootstrap keeps the HMM fixed). For ``system_fresh`` it
    is 1. The first ``coverage_development`` replications chose the default block; the
    rest are held out.

    Each replication measures two estimates of it, each against its own HMM's
    population sigma: ``in_sample``, Eq. 7 as the paper takes it, the source's term on
    the very pieces that trained the HMM (which the training fitted, so that term is too
    high and sigma too low; rows ``coverage/<set>/<method>/<half>``), and
    ``held_out_source``, cross-fitted: the codebook and HMM trained on
    ``coverage_train_fraction`` of the source's runs and the source's term on the others
    (``split_runs``; rows ``coverage/<set>/<method>/held_out_source/<half>``).
    """
    hits = {}
    for r in progress(range(study.coverage_runs), desc="interval coverage", unit="run"):
        for key, covered in _coverage_replicate(study, ctx, r).items():
            hits.setdefault(key, []).append(covered)
    n_train = n_train_runs(study.n_runs, study.coverage_train_fraction)
    for (term, name, method), covered in hits.items():
        covered = np.asarray(covered, dtype=float)
        row = f"coverage/{name}/{method}" + ("" if term == "in_sample" else f"/{term}")
        source = "" if term == "in_sample" else (
            f"; the source's term on {study.n_runs - n_train} of its {study.n_runs} runs, "
            f"held out of the codebook's and HMM's training on the other {n_train}")
        for half, part in (("development", covered[:study.coverage_development]),
                           ("held_out", covered[study.coverage_development:])):
            ctx.results.add(f"{row}/{half}",
                            float(part.mean()) if len(part) else float("nan"),
                            paper="0.95 (nominal)",
                            note=f"share of {len(part)} runs whose 95% interval "
                                 f"({_method_text(study, method)}) holds the fixed-HMM "
                                 f"sigma of {study.coverage_fresh_runs} fresh runs a side"
                                 + source)


def _coverage_replicate(study: ToyStudy, ctx: RunContext, r: int) -> dict:
    """Replication ``r``: {(source term, compared, method): whether its interval holds
    the sigma}, the in-sample source term's first."""
    prefix = f"coverage/{r}"
    runs = {name: toy_inputs(study, ctx, f"{prefix}/{name}")
            for name in ("system", "system_fresh", *MODELS)}
    runs |= {f"endless/{name}": toy_inputs(study, ctx, f"{prefix}/endless/{name}",
                                           study.coverage_fresh_runs)
             for name in ("system", *MODELS)}
    runs = {name: as_runs(toy.simulate(toy.COEFFICIENTS[_process(name)], x))
            for name, x in runs.items()}
    train, held_out = split_runs(study.n_runs, study.coverage_train_fraction,
                                 ctx.seed_for(f"{prefix}/held_out_source/split"))
    source = runs.pop("system")
    compared = runs
    fits = {"in_sample": ({"system": source} | compared, "system", "system"),
            "held_out_source": ({"system/train": [source[i] for i in train],
                                 "system/held_out": [source[i] for i in held_out]} | compared,
                                "system/train", "system/held_out")}
    covered = {}
    for term, (sets, trained_on, scored_on) in fits.items():
        # the same codebook and HMM starts for both, so that they differ by their data
        encoder, symbols = encode(study.encoder, sets, (trained_on,),
                                  ctx.seed_for(f"{prefix}/encoder"))
        system = train_hmm(study.hmm, encoder, symbols[trained_on],
                           ctx.seed_for(f"{prefix}/hmm"), study.subsequence)
        boot = f"{prefix}/boot" if term == "in_sample" else f"{prefix}/{term}/boot"
        covered |= {(term, *key): hit for key, hit in
                    _covers(study, ctx, system, symbols, scored_on, boot,
                            expanded=term != "in_sample").items()}
    return covered


def _covers(study: ToyStudy, ctx: RunContext, system, symbols: dict, source: str,
            boot: str, expanded: bool = False) -> dict:
    """{(compared, method): whether the interval of sigma, with ``symbols[source]``'s
    pieces as the source's term, holds the fixed-HMM sigma of ``system``'s HMM};
    ``boot`` names the bootstrap's seed streams. ``expanded``: also each interval
    expanded for its few units (``similarity.expanded_interval``, the same replicates),
    as method ``<method>/expanded``."""
    hmm = system.hmm_
    pieces = {name: system.cut(seqs) for name, seqs in symbols.items()}
    groups = {name: system.origins(seqs) for name, seqs in symbols.items()}
    covered = {}
    for name in ("system_fresh", *MODELS):
        target = 1.0 if name == "system_fresh" else stochastic_similarity(
            hmm, pieces["endless/system"], pieces[f"endless/{name}"])
        for method in METHODS:
            low, high, replicates = bootstrap_similarity(
                hmm, pieces[source], pieces[name], n_boot=study.n_boot,
                random_state=ctx.seed_for(f"{boot}/{name}"),
                **_method_arguments(study, method, groups[source], groups[name]))
            covered[(name, method)] = low <= target <= high
            if expanded:
                units = min(_units(study, method, pieces[n], groups[n])
                            for n in (source, name))
                low, high = expanded_interval(replicates, 0.95, units)
                covered[(name, f"{method}/expanded")] = low <= target <= high
    return covered


def _units(study: ToyStudy, method: str, pieces: list, groups: np.ndarray) -> int:
    """How many units a set's bootstrap resamples: pieces, blocks of them, or runs."""
    if method == "recording":
        return len(np.unique(groups))
    block = 1 if method == "independent" else (
        study.bootstrap_block or default_block(len(pieces)))
    return -(-len(pieces) // block)


def n_train_runs(n_runs: int, train_fraction: float) -> int:
    """How many of the source's ``n_runs`` runs train the cross-fitted codebook and HMM."""
    return int(round(n_runs * train_fraction))


def split_runs(n_runs: int, train_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The source's runs that train (``n_train_runs`` of them, drawn at random from
    ``seed``) and those held out to score the source's term of Eq. 7, each sorted.

    Whole runs, not pieces: consecutive pieces of a run are dependent, so a held-out
    piece beside a training piece of its run would not be out of sample."""
    order = np.random.default_rng(seed).permutation(n_runs)
    n_train = n_train_runs(n_runs, train_fraction)
    return np.sort(order[:n_train]), np.sort(order[n_train:])


def _process(name: str) -> str:
    """The system or model whose coefficients made the named set."""
    return name.removeprefix("endless/").removesuffix("_fresh")


def _method_arguments(study: ToyStudy, method: str, source_groups, other_groups) -> dict:
    """bootstrap_similarity's resampling arguments of each interval whose coverage is
    measured: pieces independent, in the study's blocks, or whole runs."""
    return {"independent": {"block": 1},
            "block": {"block": study.bootstrap_block},
            "recording": {"source_groups": source_groups, "other_groups": other_groups},
            }[method]


def _method_text(study: ToyStudy, method: str) -> str:
    method, _, expanded = method.partition("/")
    return {"independent": "subsequences independent",
            "block": f"blocks of {block_text(study.bootstrap_block)} subsequences",
            "recording": "whole runs resampled"}[method] + (
        ", expanded for its few units" if expanded else "")
