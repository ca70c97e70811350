"""Paper 000 on a user's own files: sigma of every comparison set against a source set.

``python -m studies study=validate data.source='demos/*.csv'
+data.compare.policy='rollouts/*.csv' [+data.compare.NAME=SPEC ...]``

Each compared set gets a verdict from a two-sample test (``hmmskill.two_sample``):
"same process as the source?", whole recordings permuted between the sets, its HMMs
fitted on other recordings than it scores, at level ``data.alpha``, with a p-value
and a held-out effect size. Beside it, what the test could not see on this source:
its power against standard changes (tempo, bang-bang, jerk, noise, offset,
amplitude) of held-out source recordings. The paper's own numbers stay: the encoder
(normalizer, spectra, codebook) and a left-right HMM fitted on the source, and every
set's sigma (Eq. 7) with a bootstrap interval, and the symmetric form where a set
has enough symbols for an HMM of its own. Every set is read and checked before any
fitting.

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
from hmmskill.two_sample import MIN_RECORDINGS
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
from .._app.run import InputError, RunContext
from .._app.symbols import encode, train_hmm
from .._app.two_sample import POWER_HALF, POWER_REPEATS, TestConfig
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
from .verdict import VERDICT_RULE, judge, too_few

log = logging.getLogger(__name__)
#: set names that results.csv uses for rows of its own
RESERVED = (SOURCE,)


@dataclass
class CompareData(DataConfig):
    """The source set and any number of named comparison sets (name -> spec); ``alpha``:
    the level of the test whose answer is each set's verdict."""

    compare: Dict[str, Any] = field(default_factory=dict)
    alpha: float = 0.05

    def __post_init__(self):
        super().__post_init__()
        require(0 < self.alpha < 1, "data.alpha", self.alpha, "in (0, 1)")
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
    test: TestConfig = field(default_factory=TestConfig)
    power_repeats: int = POWER_REPEATS  # rounds of the test's power on the source (0: none)
    power_half: int = POWER_HALF  # at most this many source recordings a half, in those
    record_trajectories: int = 5

    def __post_init__(self):
        check_model(self)
        require_positive("study", self, "n_boot", "symbols_per_parameter")
        require(self.power_repeats >= 0, "study.power_repeats", self.power_repeats,
                ">= 0 (0: the test's power on the source is not measured)")
        require(self.power_half >= MIN_RECORDINGS, "study.power_half", self.power_half,
                f">= {MIN_RECORDINGS} (the test's fewest recordings a set)")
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
    test_encoder = study.test.encoder
    sets, window = load_sets(study.data, {SOURCE: study.data.source, **study.data.compare},
                             max(study.encoder.window, test_encoder.window))
    if study.data.window_seconds is not None:  # both encodings take the window given,
        scale = window / test_encoder.window  # the test's longer ones in proportion
        test_encoder.windows = {f: max(window, round(w * scale))
                                for f, w in test_encoder.windows.items()}
        study.encoder.window = test_encoder.window = window
    _check_long_enough(sets, study.test.longest_window(study.encoder))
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
    tests, verdicts = _tests(study, ctx, sets, content)
    table = similarity_matrix(hmms, flat)
    ctx.save_figure(similarity_heatmap(table, "sigma (Eq. 7, in-sample): rows compared, "
                                              "columns the HMM's training set"),
                    "sigma_heatmap.png")
    ctx.save_figure(_test_figure(tests, sigmas, verdicts, study), "verdicts.png")
    _per_trajectory(study, ctx, source, sets, symbols, encoder.effective_hop)


def _check_long_enough(sets, window: int) -> None:
    """Every recording holds one window of the test's longest (its speed's)."""
    for name, trajectories in sets.items():
        short = [t for t in trajectories if len(t) < window]
        if short:
            raise InputError(f"{short[0].path}: has {len(short[0])} rows, shorter than the "
                             f"two-sample test's longest window ({window} samples: "
                             f"study.test.encoder.windows); lower it, or leave such files "
                             "out")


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


def _tests(study, ctx, sets, content) -> tuple[dict, dict]:
    """Every compared set's two-sample test against the source and its verdict, with
    the test's power on the source beside them: results rows, and ({name: result},
    {name: (label, sentence)})."""
    source = [t.data for t in sets[SOURCE]]
    power = _power(study, ctx, source, sets[SOURCE][0].sample_rate)
    columns = _stream_words(list(sets[SOURCE][0].columns))
    blind = {change: (row.description, row.power) for change, row in power.iterrows()
             if change != "none"}
    tests, verdicts = {}, {}
    for name in progress(study.data.compare, desc="two-sample tests", unit="set"):
        other = [t.data for t in sets[name]]
        if len(other) < MIN_RECORDINGS:
            verdicts[name] = too_few(len(other))
        else:
            tests[name] = result = study.test.run(
                source, other, ctx.seed_for(f"test/{content[name]}"), study.encoder,
                study.hmm, confidence=study.confidence)
            _test_rows(ctx, name, result, columns, study.confidence)
            verdicts[name] = judge(result, study.data.alpha, blind, columns, _halves(
                len(source), study.power_half))
        ctx.results.add(f"verdict/{name}", verdicts[name][1], note=VERDICT_RULE)
        log.info("%s: %s", name, verdicts[name][1])
    return tests, verdicts


def _stream_words(columns: list[str]):
    """A stream's name as the report words it: ``level/0`` -> ``level of x``."""
    def word(stream: str) -> str:
        feature, _, column = stream.partition("/")
        return f"{feature} of {columns[int(column)]}" if column else feature
    return word


def _half_sizes(n: int, most: int) -> tuple[int, int]:
    """The sizes the test's power on a source of ``n`` recordings was measured at."""
    return min(n // 2, most), min(n - n // 2, most)


def _halves(n: int, most: int) -> str:
    return "{} against {}".format(*_half_sizes(n, most))


def _power(study, ctx, source: list, rate) -> pd.DataFrame:
    """The test's power against each standard change of held-out source recordings, and
    its error rate on them unchanged: rows ``power/CHANGE`` and ``power/none``."""
    if study.power_repeats == 0 or len(source) < 2 * MIN_RECORDINGS:
        if study.power_repeats:
            log.warning("the test's power on the source not measured: it needs %d source "
                        "recordings (two halves of %d), got %d", 2 * MIN_RECORDINGS,
                        MIN_RECORDINGS, len(source))
        return pd.DataFrame(columns=["description", "rejected", "power"])
    with progress(desc="the test's power on the source", total=1, unit="run") as bar:
        power = study.test.power(source, ctx.seed_for("power"), rate, study.encoder,
                                 study.hmm, study.data.alpha, study.power_repeats,
                                 study.power_half)
        bar.update()
    half, other = _half_sizes(len(source), study.power_half)
    for change, row in power.iterrows():
        ctx.results.add(f"power/{change}", row.power,
                        note=f"{row.description}: 'differs' at alpha {study.data.alpha:g} "
                             f"in {row.rejected} of {study.power_repeats} tests of {half} "
                             f"source recordings against {other} others"
                             + ("" if change == "none" else ", changed"))
    return power


def _test_rows(ctx, name: str, result, columns, confidence: float) -> None:
    """The test's p-value, its effect sizes with their intervals, and each stream's own
    p-value (where the sets differ; uncorrected)."""
    pct = f"{100 * confidence:g}% bootstrap over whole test recordings"
    tested = result.scores[result.scores["part"] == "test"]
    ctx.results.add(f"p_value/{name}", result.p_value,
                    note=f"two-sample test, {result.n_permutations} permutations of "
                         f"{len(tested)} held-out recordings (the other "
                         f"{len(result.scores) - len(tested)} fitted the HMMs)")
    for key, (value, low, high), what in (
            ("effect", result.symmetric, "held-out symmetric sigma, every stream"),
            ("heldout_sigma", result.sigma, "held-out sigma (Eq. 7), every stream")):
        ctx.results.add(f"{key}/{name}", value, note=f"{what}; {pct} [{low:.3f}, "
                                                     f"{high:.3f}]")
        ctx.results.add(f"{key}/{name}/ci_low", low, note=pct)
        ctx.results.add(f"{key}/{name}/ci_high", high, note=pct)
    ctx.results.add(f"effect/{name}/null_low", result.null_symmetric[0],
                    note="the held-out symmetric sigma's central range over the "
                         "permutations: what one process gives at these set sizes")
    ctx.results.add(f"effect/{name}/null_high", result.null_symmetric[1])
    for stream, row in result.streams.iterrows():
        ctx.results.add(f"p_value/{name}/{stream}", row.p_value,
                        note=f"{columns(stream)}: this stream alone (uncorrected)")


def _test_figure(tests: dict, sigmas: dict, verdicts: dict, study):
    """Each set's held-out symmetric sigma with its interval over its own null range
    (a band per set, so that none blends into another), its p-value and verdict under
    its name, and the paper's in-sample sigma (Eq. 7) beside it."""
    names = list(verdicts)
    fig, ax = plt.subplots(figsize=(1.7 * len(names) + 3.0, 4.0))
    for i, name in enumerate(names):
        if name in tests:
            result = tests[name]
            low, high = result.null_symmetric
            ax.fill_between([i - 0.35, i + 0.35], low, high, color="0.85", lw=0,
                            label="one process: the permutations' range" if i == 0 else None)
            value, lo, hi = result.symmetric
            ax.errorbar(i - 0.1, value, [[value - lo], [hi - value]], fmt="o",
                        color="tab:blue", capsize=4,
                        label="held-out symmetric sigma (the test's effect)" if i == 0 else None)
        value, lo, hi = sigmas[name]
        ax.errorbar(i + 0.1, value, [[value - lo], [hi - value]], fmt="s", mfc="none",
                    color="tab:orange", capsize=3,
                    label="sigma, Eq. 7 (paper, in-sample)" if i == 0 else None)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.set_yscale("log")
    ax.set_xticks(range(len(names)), [
        f"{n}\n{verdicts[n][0]}" + (f"\np = {tests[n].p_value:.3g}" if n in tests else "")
        for n in names], fontsize=8)
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.set_ylabel(f"sigma ({100 * study.confidence:g}% interval), log scale")
    ax.set_title(f"each set against the source: the test at alpha {study.data.alpha:g}")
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
