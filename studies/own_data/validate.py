"""Paper 000 on a user's own files: sigma of every comparison set against a source set.

``python -m studies study=validate data.source='demos/*.csv'
+data.compare.policy='rollouts/*.csv' [+data.compare.NAME=SPEC ...]``

The encoder (normalizer, spectra, codebook) and a left-right HMM are fitted on the
source; every set, the source included, gets sigma (Eq. 7) with a bootstrap interval;
a set with enough symbols for an HMM of its own also gets the symmetric form and a
column in the similarity heatmap. Every set is read and checked before any fitting.

The data settings and loading are shared with ``study=rank`` (``data.py``).
"""

from __future__ import annotations

import hashlib
import logging
from dataclasses import dataclass, field
from typing import Any, Dict

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from hmmskill.io.figures import similarity_heatmap
from hmmskill.io.progress import progress
from hmmskill.io.recording import bar_view, series_view
from hmmskill.pipeline import SymbolHMM
from hmmskill.similarity import (
    bootstrap_similarity,
    bootstrap_symmetric_similarity,
    similarity_matrix,
    stochastic_similarity,
    symmetric_similarity,
)

from .._app.config import (
    EncoderConfig,
    HMMConfig,
    check_model,
    require,
    require_positive,
)
from .._app.run import RunContext
from .._app.symbols import encode, train_hmm
from .data import (
    FLOOR_ZERO,
    SOURCE,
    DataConfig,
    _require_spec,
    budget_note,
    check_source,
    entity_name,
    load_sets,
    record_trajectory,
    write_table,
)
from .verdict import VERDICT_RULE, judge

log = logging.getLogger(__name__)
#: set names that results.csv uses for rows of its own
RESERVED = (SOURCE, "source_heldout")


@dataclass
class CompareData(DataConfig):
    """The source set and any number of named comparison sets (name -> spec)."""

    compare: Dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        super().__post_init__()
        entities: dict[str, str] = {}
        for name, spec in self.compare.items():
            require(name not in RESERVED and name.strip() != "" and "/" not in name,
                    "data.compare", name,
                    f"keyed by names other than {' and '.join(map(repr, RESERVED))} "
                    "(rows of their own in results.csv), without '/'")
            _require_spec(f"data.compare.{name}", spec)
            other = entities.setdefault(entity_name(name), name)
            require(other == name, "data.compare", name,
                    f"keyed by names that stay distinct in the recording's entity paths: "
                    f"{other!r} and {name!r} both become {entity_name(name)!r}; rename one")


@dataclass
class ValidateStudy:
    """Sigma (paper 000, Eq. 7) of user-given trajectory sets against a source set."""

    name: str = "validate"
    data: CompareData = field(default_factory=CompareData)
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(
        spectrum="power", fft_mode="onesided", n_levels=16))
    hmm: HMMConfig = field(default_factory=lambda: HMMConfig(n_iter=30))
    subsequence: int = 40   # symbols per HMM sequence; 0 (pipeline.WHOLE): whole trajectories
    n_boot: int = 1000
    confidence: float = 0.95
    symbols_per_parameter: float = 10.0
    heldout: bool = True
    record_trajectories: int = 5

    def __post_init__(self):
        check_model(self)
        require_positive("study", self, "n_boot", "symbols_per_parameter")
        require(self.subsequence >= 0, "study.subsequence", self.subsequence,
                ">= 1, or 0 for whole trajectories")
        require(0 < self.confidence < 1, "study.confidence", self.confidence, "in (0, 1)")
        require(self.record_trajectories >= 0, "study.record_trajectories",
                self.record_trajectories, ">= 0")


VALUE_COLUMN = "value"  # a user's own data: nothing is reproduced


def blueprint(study: ValidateStudy | None = None) -> rrb.Blueprint:
    """A tab per set (its trajectories over their window scores), the training below;
    without the study's settings, one tab for every set."""
    names = [None] if study is None else [SOURCE, *study.data.compare]

    def tab(name):
        part = "" if name is None else f"/{entity_name(name)}"
        return rrb.Vertical(
            series_view(f"data{part}", "trajectories"),
            series_view(f"hmm/window_loglik{part}", "log P(window | earlier windows)"),
            name=name or "every set")

    return rrb.Blueprint(rrb.Vertical(
        rrb.Tabs(*[tab(name) for name in names]),
        bar_view(origin="hmm/training/loglik",
                         name="HMM training: rise in log P per iteration"),
        row_shares=[4, 1],
    ), rrb.TimePanel(timeline="sample", state="collapsed"), collapse_panels=True)


def run(study: ValidateStudy, ctx: RunContext) -> None:
    sets, study.encoder.window = load_sets(
        study.data, {SOURCE: study.data.source, **study.data.compare}, study.encoder.window)
    check_source(study.encoder, sets[SOURCE], "data.source")
    encoder, symbols = encode(study.encoder, {name: [t.data for t in trajectories]
                                              for name, trajectories in sets.items()},
                              (SOURCE,), ctx.seed_for("encoder"))
    counts = {name: sum(len(s) for s in seqs) for name, seqs in symbols.items()}

    def train(seqs, stream: str, what: str) -> SymbolHMM:
        # every window counts: a trajectory's last, shorter piece is kept (min_length 1)
        return train_hmm(study.hmm, encoder, seqs, ctx.seed_for(stream), study.subsequence,
                         min_length=1, what=what)

    source = train(symbols[SOURCE], "hmm", "of the source")
    hmm = source.hmm_
    notes = {name: budget_note(hmm, counts[name], f"an HMM trained on set {name!r}",
                               study.symbols_per_parameter) for name in sets}
    if study.hmm.floor == 0:
        notes = {name: "; ".join(filter(None, [note, FLOOR_ZERO]))
                 for name, note in notes.items()}
    flat = {name: source.cut(seqs) for name, seqs in symbols.items()}
    files = {name: source.origins(seqs) for name, seqs in symbols.items()}
    ctx.recording.training_curve("hmm/training/loglik", hmm.history_)
    ctx.results.add("hmm/free_parameters", hmm.free_parameters(),
                    note=f"{study.hmm.n_states}-state {study.hmm.topology}, alphabet "
                         f"{encoder.n_symbols_}; source: {counts[SOURCE]} symbols in "
                         f"{len(flat[SOURCE])} sequences")

    # Random streams are named by a set's content, never by the name a user gave it:
    # renaming a set must not change its numbers.
    content = {name: SOURCE if name == SOURCE else content_digest(flat[name])
               for name in sets}
    sigmas = _sigmas(study, ctx, hmm, flat, files, notes, counts, sets, content)
    hmms, symmetric = {SOURCE: hmm}, {}
    for name in study.data.compare:
        if notes[name]:
            log.warning("symmetric sigma of %r not computed: too few symbols for its own "
                        "HMM", name)
            continue
        hmms[name] = own = train(symbols[name], f"hmm/{content[name]}", f"of {name}").hmm_
        symmetric[name] = _symmetric(study, ctx, (hmm, own), (flat[SOURCE], flat[name]),
                                     (files[SOURCE], files[name]), name,
                                     f"boot/symmetric/{content[name]}")
    floor = _heldout(study, ctx, train, symbols[SOURCE]) if study.heldout else {}
    verdicts = {name: judge(sigmas[name], symmetric.get(name), floor)
                for name in study.data.compare}
    for name, (_, sentence) in verdicts.items():
        ctx.results.add(f"verdict/{name}", sentence, note=VERDICT_RULE)
        log.info("%s: %s", name, sentence)
    table = similarity_matrix(hmms, flat)
    ctx.save_figure(similarity_heatmap(table, "sigma: rows compared, columns the HMM's "
                                              "training set"), "sigma_heatmap.png")
    ctx.save_figure(_sigma_bars(sigmas, symmetric, floor, verdicts, study.confidence),
                    "sigma_bars.png")
    _per_trajectory(study, ctx, source, sets, symbols, encoder.effective_hop)


def content_digest(sequences: list[np.ndarray]) -> str:
    """A short hash of symbol sequences (their values and where each one ends)."""
    digest = hashlib.sha256()
    for s in sequences:
        digest.update(np.int64(len(s)).tobytes())
        digest.update(np.ascontiguousarray(s, dtype=np.int64).tobytes())
    return digest.hexdigest()[:16]


def _sigmas(study, ctx, hmm, flat, files, notes, counts, sets, content) -> dict[str, tuple]:
    """Sigma of every set with its bootstrap interval; ``files`` labels the trajectory
    that each piece of ``flat`` came from: a trajectory's pieces are dependent, so whole
    trajectories are resampled."""
    sigmas = {}
    for name, seqs in progress(flat.items(), desc="sigma and its bootstrap",
                               total=len(flat), unit="set"):
        low, high, _ = bootstrap_similarity(
            hmm, flat[SOURCE], seqs, n_boot=study.n_boot, confidence=study.confidence,
            random_state=ctx.seed_for(f"boot/{content[name]}"),
            source_groups=files[SOURCE], other_groups=files[name])
        sigma = stochastic_similarity(hmm, flat[SOURCE], seqs)
        sigmas[name] = (sigma, low, high)
        pct = f"{100 * study.confidence:g}%"
        note = (f"{pct} bootstrap CI [{low:.3f}, {high:.3f}] (whole trajectories "
                f"resampled); {len(sets[name])} trajectories, {counts[name]} symbols")
        ctx.results.add(f"sigma/{name}", sigma, note="; ".join(filter(None, [
            "1 by definition (in-sample)" if name == SOURCE else "", note, notes[name]])))
        ctx.results.add(f"sigma/{name}/ci_low", low, note=f"{pct} bootstrap")
        ctx.results.add(f"sigma/{name}/ci_high", high, note=f"{pct} bootstrap")
        ctx.results.add(f"symbols/{name}", counts[name])
        log.info("sigma %s = %.3f [%.3f, %.3f]", name, sigma, low, high)
    return sigmas


def _symmetric(study, ctx, hmms, flats, groups, name: str, stream: str) -> tuple:
    """The symmetric form of ``name`` against the source, with its bootstrap interval
    (whole trajectories resampled, both HMMs fixed): results rows, and (value, low,
    high)."""
    value = symmetric_similarity(*hmms, *flats)
    low, high, _ = bootstrap_symmetric_similarity(
        *hmms, *flats, n_boot=study.n_boot, confidence=study.confidence,
        random_state=ctx.seed_for(stream), groups_u=groups[0], groups_v=groups[1])
    pct = f"{100 * study.confidence:g}% bootstrap"
    ctx.results.add(f"symmetric/{name}", value,
                    note="sqrt(P_VU P_UV / (P_UU P_VV)) with an HMM trained on each side "
                         f"(the authors' later journal form); {pct} CI [{low:.3f}, "
                         f"{high:.3f}]")
    ctx.results.add(f"symmetric/{name}/ci_low", low, note=pct)
    ctx.results.add(f"symmetric/{name}/ci_high", high, note=pct)
    return value, low, high


def _heldout(study, ctx, train_on, source_symbols) -> dict[str, tuple]:
    """Both forms of sigma of half the source files against the other half, with their
    intervals: what a comparison exactly as alike as the source's own trajectories
    scores (the noise floor). ``train_on(symbols, stream, what)`` is the study's HMM
    training. Returns {"sigma": (value, low, high), "symmetric": ...}, empty if the
    source has one trajectory."""
    if len(source_symbols) < 2:
        log.warning("sigma/source_heldout not computed: the source has one trajectory")
        return {}
    # The other half's HMM, for the symmetric form, is trained on half the source as the
    # one-sided floor's is (a warning, not a skip, where half is short of the budget:
    # the floor is then, if anything, lower).
    halves = (source_symbols[0::2], source_symbols[1::2])
    whats = ("of half the source", "of the other half of the source")
    models = [train_on(symbols, stream, what) for symbols, stream, what in
              zip(halves, ("hmm/heldout", "hmm/heldout_other"), whats)]
    note, _ = (budget_note(m.hmm_, sum(map(len, m.pieces_)), f"HMM {what}",
                           study.symbols_per_parameter) for m, what in zip(models, whats))
    (half, other), (train, test) = (m.hmm_ for m in models), (m.pieces_ for m in models)
    train_files, test_files = (m.origins(h) for m, h in zip(models, halves))
    sigma = stochastic_similarity(half, train, test)
    low, high, _ = bootstrap_similarity(
        half, train, test, n_boot=study.n_boot, confidence=study.confidence,
        random_state=ctx.seed_for("boot/heldout"), source_groups=train_files,
        other_groups=test_files)
    pct = f"{100 * study.confidence:g}% bootstrap"
    ctx.results.add("sigma/source_heldout", sigma,
                    note="; ".join(filter(None, [
                        "HMM trained on the 1st, 3rd, ... source files, the others "
                        "compared: the noise floor of sigma for this source; "
                        f"{pct} CI [{low:.3f}, {high:.3f}]", note])))
    ctx.results.add("sigma/source_heldout/ci_low", low, note=pct)
    ctx.results.add("sigma/source_heldout/ci_high", high, note=pct)
    floor = {"sigma": (sigma, low, high)}
    floor["symmetric"] = _symmetric(study, ctx, (half, other), (train, test),
                                    (train_files, test_files), "source_heldout",
                                    "boot/symmetric/heldout")
    return floor


def _sigma_bars(sigmas: dict[str, tuple], symmetric: dict[str, tuple],
                floor: dict[str, tuple], verdicts: dict[str, tuple], confidence: float):
    """Both forms of sigma per set with their intervals, the source's held-out level of
    each as a band, and each set's verdict under its name."""
    names = list(sigmas)
    fig, ax = plt.subplots(figsize=(1.5 * len(names) + 3.0, 3.8))
    x = np.arange(len(names))
    forms = (("one-sided sigma", sigmas, "sigma", "tab:blue", -0.2),
             ("symmetric sigma", symmetric, "symmetric", "tab:orange", 0.2))
    for label, values, form, colour, shift in forms:
        shown = [i for i, n in enumerate(names) if n in values]
        v = np.array([values[names[i]] for i in shown]).reshape(-1, 3)
        ax.bar(x[shown] + shift, v[:, 0], 0.38, yerr=np.abs(v[:, 1:] - v[:, :1]).T,
               capsize=3, color=colour, label=label)
        band = floor.get(form)
        if band is not None:
            ax.axhspan(band[1], band[2], color=colour, alpha=0.15, lw=0,
                       label=f"source held-out, {label.split()[0]}")
    ax.axhline(1.0, color="k", lw=0.6)
    short = {n: label for n, (label, _) in verdicts.items()}
    ax.set_xticks(x, [f"{n}\n{short.get(n, '(the source)')}" for n in names], fontsize=8)
    ax.set_ylabel(f"sigma, {100 * confidence:g}% bootstrap CI")
    ax.set_title("similarity to the source: both forms, and the source's own level")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    return fig


def _per_trajectory(study, ctx, source: SymbolHMM, sets, symbols, hop) -> None:
    """Each trajectory's score and sigma (``scores.csv``); recorded with its windows."""
    hmm = source.hmm_
    source_log = hmm.score_many(source.pieces_).sum() / sum(map(len, source.pieces_))
    rows = []
    for name, trajectories in sets.items():
        for i, (trajectory, seq) in enumerate(zip(trajectories, symbols[name])):
            scores = np.concatenate([hmm.log_increments(p) for p in source.cut([seq])])
            n = len(scores)
            rows.append({"set": name, "trajectory": trajectory.name,
                         "path": str(trajectory.path), "samples": len(trajectory),
                         "symbols": n, "loglik": scores.sum(),
                         "loglik_per_symbol": scores.sum() / n,
                         "sigma": np.exp(scores.sum() / n - source_log)})
            if i < study.record_trajectories:
                entity = f"{entity_name(name)}/{entity_name(trajectory.name)}"
                record_trajectory(ctx, entity, trajectory, scores, hop,
                                  study.encoder.window)
    write_table(ctx, pd.DataFrame(rows), "scores.csv")
