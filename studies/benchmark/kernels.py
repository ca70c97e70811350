"""Our HMM kernels against hmmlearn's, on the same data from the same parameters, beside
the machine's measured limit; where generated kernels stop paying; scaling in length;
R streams against R one-stream models."""

from __future__ import annotations

import itertools
import logging
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hmmskill import _kernels_generic
from hmmskill import _kernels_numba as kernel_codegen
from hmmskill.hmm import DiscreteHMM
from hmmskill.topology import random_stochastic, start_mask, transition_mask

from .._app.run import RunContext
from .machine import LANES, multiply_add_ns
from .schema import OURS, BenchmarkStudy
from .timing import Timing, peak_rise_bytes, reference

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Params:
    """The parameters every implementation starts its EM step (or scores) from."""

    startprob: np.ndarray
    transmat: np.ndarray
    emissions: list[np.ndarray]

    topology: str

    @classmethod
    def random(cls, n_states: int, sizes: list[int], rng: np.random.Generator,
               topology: str = "ergodic"):
        start = start_mask(n_states, topology)
        return cls(start / start.sum(),
                   random_stochastic(transition_mask(n_states, topology), rng),
                   [rng.dirichlet(np.ones(m), size=n_states) for m in sizes], topology)

    def model(self, backend: str) -> DiscreteHMM:
        sizes = [B.shape[1] for B in self.emissions]
        model = DiscreteHMM(len(self.startprob), sizes if len(sizes) > 1 else sizes[0],
                            self.topology, backend=backend)
        self.set(model)
        return model

    def set(self, model) -> None:
        """Put these parameters into our model or hmmlearn's (one stream)."""
        model.startprob_, model.transmat_ = self.startprob.copy(), self.transmat.copy()
        emissions = [B.copy() for B in self.emissions]
        model.emissionprob_ = emissions if isinstance(model, DiscreteHMM) else emissions[0]


@dataclass(frozen=True)
class _Outcome:
    """What one implementation took, and computed, for a fit and a scoring pass."""

    fit_s: float
    score_s: float
    fit_loglik: float  # total log-likelihood at the start (the first E-step's)
    score_loglik: float  # total log-likelihood of the scoring pass
    params: tuple[np.ndarray, ...]  # pi, A and the first stream's B after the fit


def _sequences(study, n_sequences, length, n_streams, ctx, purpose):
    """Sequences sampled from a random ergodic HMM."""
    rng = ctx.rng(purpose)
    sizes = [study.n_symbols] * n_streams
    truth = _Params.random(study.n_states, sizes, rng).model("numpy")
    return [truth.sample(length, random_state=rng)[0] for _ in range(n_sequences)]


def _start(study, n_streams, topology, ctx, purpose) -> _Params:
    """A random start of the given topology for every implementation to train."""
    return _Params.random(study.n_states, [study.n_symbols] * n_streams, ctx.rng(purpose),
                          topology)


def hmm_benchmarks(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    with_hmmlearn = reference("hmmlearn", ctx)
    limits = multiply_add_ns(study.repeats)
    ctx.results.add("machine/multiply_add_ns", limits[0],
                    note=f"one multiply-add among {LANES} independent ones, compiled "
                         "(throughput); best of repeats, CPU time")
    ctx.results.add("machine/dependent_op_ns", limits[1],
                    note="one multiply or add that needs the previous result (latency)")
    timings = scaling(study, ctx)
    cases = (("hmm_batch", study.n_sequences, study.sequence_length),
             ("hmm_long", 1, study.long_length))
    for case, n_sequences, length in cases:
        seqs = _sequences(study, n_sequences, length, 1, ctx, f"bench/{case}")
        for topology in study.topologies:
            start = _start(study, 1, topology, ctx, f"bench/{case}/{topology}")
            log.info("benchmark %s %s: %d sequence(s) of %d symbols, %d states, %d symbols",
                     case, topology, n_sequences, length, study.n_states, study.n_symbols)
            outcomes = {impl: _run_ours(seqs, start, study, impl,
                                        study.em_iterations) for impl in OURS}
            if with_hmmlearn:
                outcomes["hmmlearn"] = _run_hmmlearn(seqs, start, study,
                                                     study.em_iterations)
            timings += _compare(f"{case}/{topology}", outcomes, study, n_sequences * length,
                                _limit_ns(start.transmat, n_sequences, limits), ctx)
            _fixed_cost(f"{case}/{topology}", seqs, study, topology, ctx)
    return timings + streams(study, ctx)


def kernel_sizes(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """Where generated kernels stop paying: for every state count and topology, the
    generated kernel's generation and compile time (in a fresh folder, wall clock) and
    the nanoseconds per symbol and state of one forward-backward pass, generated against
    the generic kernels (CPU time), and which of the two the library picks."""
    seqs = _sequences(study, study.n_sequences, study.sequence_length, 1, ctx,
                      "bench/kernels")
    flat, lengths = np.concatenate(seqs)[:, None], np.array([len(s) for s in seqs])
    timings = []
    with tempfile.TemporaryDirectory(prefix="hmmskill-kernels-") as folder:
        for topology, N in itertools.product(study.topologies, study.kernel_states):
            start = _Params.random(N, [study.n_symbols], ctx.rng(f"bench/kernels/{N}"),
                                   topology)
            band = kernel_codegen._band(start.transmat)
            terms, key = kernel_codegen.n_terms(N, band), f"kernels/{topology}/n{N}"
            chosen = terms <= kernel_codegen.GENERATED_MAX_TERMS
            ctx.results.add(f"{key}/terms", terms, note="transitions written out")
            ctx.results.add(f"{key}/generated_chosen", int(chosen),
                            note=f"1: generated (<= {kernel_codegen.GENERATED_MAX_TERMS} "
                                 "terms), 0: generic")

            def one_pass(module):
                return lambda: kernel_codegen.posteriors(
                    start.emissions, flat, start.startprob, start.transmat, lengths,
                    keep_gamma=False, module=module)

            per = 1e9 / (flat.shape[0] * N)
            generic_s, generic = study.timed(one_pass(_kernels_generic))
            ctx.results.add(f"{key}/generic_ns", generic_s * per,
                            note="per symbol and state, one forward-backward pass")
            if terms > 4 * kernel_codegen.GENERATED_MAX_TERMS:
                log.info("benchmark kernels %s: %d terms, not generated (past 4x the "
                         "budget, compiling would take many minutes)", key, terms)
                continue
            log.info("benchmark kernels %s: generating and compiling %d terms", key, terms)
            started = time.perf_counter()
            module = kernel_codegen.load(N, band, Path(folder))
            one_pass(module)()
            compile_s = time.perf_counter() - started
            generated_s, generated = study.timed(one_pass(module),
                                                  warmup=False)
            ctx.results.add(f"{key}/compile_seconds", compile_s,
                            note="generation, compilation and the first pass, wall clock")
            ctx.results.add(f"{key}/generated_ns", generated_s * per,
                            note="per symbol and state, one forward-backward pass")
            ctx.results.add(f"{key}/generated_speedup", generic_s / generated_s,
                            note="generic time / generated time")
            ctx.results.add(f"{key}/loglik_rel_diff",
                            float(np.max(np.abs(generated[0] - generic[0])
                                         / np.abs(generic[0]))),
                            note="generated against generic, largest per sequence")
            timings.append(Timing(f"kernels/{topology}/n{N}", "generated", generated_s))
            timings.append(Timing(f"kernels/{topology}/n{N}", "generic", generic_s))
    return timings


def _fixed_cost(case: str, seqs, study: BenchmarkStudy, topology: str,
                ctx: RunContext) -> None:
    """What a fit costs beyond its iterations, in iterations: from the default start
    (the paper's: uniform B, Bakis pi = (1, 0, ...)), ``fixed = t(1) - (t(3) - t(1)) / 2``
    for fits of 1 and 3 iterations (input checks, initialization, conversions, and
    whatever the first iteration costs more than the others). Target: below 1."""
    def fit(n_iter):
        model = DiscreteHMM(study.n_states, study.n_symbols, topology,
                            random_state=ctx.seed_for(f"bench/{case}/fixed"), tol=None)
        return study.timed(lambda: model.fit(seqs, n_iter=n_iter))[0]

    one, three = fit(1), fit(3)
    per_iteration = (three - one) / 2
    ctx.results.add(f"{case}/fit/fixed_cost_iterations_numba",
                    (one - per_iteration) / per_iteration,
                    note=f"(t(1 iteration) - one iteration) / one iteration, numba, default "
                         f"initialization; one iteration {per_iteration * 1e3:.2f} ms "
                         "(target < 1)")


def _clock(impl: str):
    return time.perf_counter if impl == "numba_parallel" else time.process_time


def _run_ours(seqs, start: _Params, study: BenchmarkStudy, impl: str, n_iter: int
              ) -> _Outcome:
    model = start.model(impl)

    def fit():
        start.set(model)
        return model.fit(seqs, n_iter=n_iter, tol=None, floor=0.0, init=False)

    fit_s, fitted = study.timed(fit, clock=_clock(impl))
    params = (fitted.startprob_, fitted.transmat_, fitted.emissionprob_[0])
    start.set(model)
    score_s, loglik = study.timed(lambda: model.score_many(seqs), clock=_clock(impl))
    return _Outcome(fit_s, score_s, float(fitted.history_[0]), float(np.sum(loglik)), params)


def _run_hmmlearn(seqs, start: _Params, study: BenchmarkStudy, n_iter: int) -> _Outcome:
    """hmmlearn's CategoricalHMM from the same parameters, as PITFALLS says (no
    initialization, no stopping before ``n_iter``)."""
    from hmmlearn.hmm import CategoricalHMM

    X = np.concatenate(seqs)[:, None]
    lengths = [len(s) for s in seqs]
    model = CategoricalHMM(len(start.startprob), n_features=start.emissions[0].shape[1],
                           init_params="", params="ste", implementation="scaling",
                           n_iter=n_iter, tol=-np.inf)

    def fit():
        start.set(model)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a run of n_iter never "converges"
            return model.fit(X, lengths)

    fit_s, fitted = study.timed(fit)
    params = (fitted.startprob_, fitted.transmat_, fitted.emissionprob_)
    fit_loglik = float(fitted.monitor_.history[0])
    start.set(model)
    score_s, loglik = study.timed(lambda: model.score(X, lengths))
    return _Outcome(fit_s, score_s, fit_loglik, float(loglik), params)


def _limit_ns(trans: np.ndarray, n_sequences: int, limits: tuple[float, float]):
    """The machine's limit, ns per symbol, for scoring and for one EM iteration.

    A forward step costs a multiply-add per transition that can be non-zero (the
    kernels leave out a Bakis model's zeros) and a chain of 2 + ceil(log2(k)) dependent
    operations (k terms a column: a multiply, a pairwise sum, the emission's multiply).
    Scoring advances two sequences at once when there are two, so two chains overlap.
    An EM iteration runs the forward chain and a backward chain as long, and about
    three times the multiply-adds (forward, backward, transition counts). The limit is
    the larger of the latency and the throughput bound.
    """
    throughput, latency = limits
    nonzero = int(np.count_nonzero(trans))
    terms = int(np.count_nonzero(trans, axis=0).max())
    depth = 2 + int(np.ceil(np.log2(terms)))
    chains = 2 if n_sequences > 1 else 1
    return {"score": max(depth * latency / chains, nonzero * throughput),
            "fit": max(2 * depth * latency, 3 * nonzero * throughput)}


def _compare(case: str, outcomes: dict[str, _Outcome], study: BenchmarkStudy,
             n_symbols: int, limit_ns: dict[str, float], ctx: RunContext) -> list[Timing]:
    """Timings of every implementation; speed, cost per symbol and state, share of the
    machine's limit, and agreement of ours against hmmlearn."""
    n_iter, N = study.em_iterations, study.n_states
    notes = {"fit": f"{n_iter} Baum-Welch iterations (input checks, E-steps, M-steps) "
                    "from the same parameters, no floor",
             "score": "log-likelihood of every sequence (forward pass)"}
    per = {"fit": n_symbols * N * n_iter, "score": n_symbols * N}
    timings = []
    for impl, out in outcomes.items():
        log.info("benchmark %s %s: fit %.4f s, score %.4f s", case, impl, out.fit_s,
                 out.score_s)
        clock = "wall clock" if impl == "numba_parallel" else "CPU time"
        for task, seconds in (("fit", out.fit_s), ("score", out.score_s)):
            timings.append(Timing(f"{case}/{task}", impl, seconds,
                                  f"{notes[task]}; best of {study.repeats} or more calls "
                                  f"(0.2 s in all) after a warm-up call, {clock}"))
            ctx.results.add(f"{case}/{task}/ns_per_symbol_state_{impl}",
                            seconds * 1e9 / per[task],
                            note=f"time / (symbols x {N} states"
                                 + (f" x {n_iter} iterations)" if task == "fit" else ")"))
    for task, seconds in (("fit", outcomes["numba"].fit_s), ("score", outcomes["numba"].score_s)):
        per_symbol = seconds * 1e9 / (per[task] / N)
        ctx.results.add(f"{case}/{task}/limit_share_numba", limit_ns[task] / per_symbol,
                        note=f"the machine's limit ({limit_ns[task]:.2f} ns a symbol"
                             + (" an iteration" if task == "fit" else "")
                             + ", see _limit_ns) / our numba time a symbol "
                               f"({per_symbol:.2f} ns)")
    ref = outcomes.get("hmmlearn")
    if ref is None:
        return timings
    for impl in OURS:
        out = outcomes[impl]
        for task, theirs, mine in (("fit", ref.fit_s, out.fit_s),
                                   ("score", ref.score_s, out.score_s)):
            ctx.results.add(f"{case}/{task}/speedup_{impl}", theirs / mine,
                            note=f"hmmlearn CategoricalHMM(implementation='scaling') time / "
                                 f"our {impl} time (target >= 3, aim 5)")
            log.info("benchmark %s %s: %s is %.2fx as fast as hmmlearn", case, task, impl,
                     theirs / mine)
        for task, theirs, mine in (("fit", ref.fit_loglik, out.fit_loglik),
                                   ("score", ref.score_loglik, out.score_loglik)):
            rel = abs(mine - theirs) / abs(theirs)
            ctx.results.add(f"{case}/loglik_rel_diff/{task}_{impl}", rel,
                            note=f"|ours - hmmlearn| / |hmmlearn| of the total log-likelihood "
                                 f"({theirs:.6f}), {'start of the fit' if task == 'fit' else task}")
        diff = max(float(np.max(np.abs(a - b))) for a, b in zip(out.params, ref.params))
        ctx.results.add(f"{case}/fit_params_max_abs_diff/{impl}", diff,
                        note=f"largest |ours - hmmlearn| over pi, A and B after {n_iter} "
                             "iterations")
        log.info("benchmark %s %s: parameters after the fit differ by at most %.2e", case,
                 impl, diff)
    return timings


def scaling(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """Scoring one sequence of each of ``scaling_lengths``: ns a symbol (flat if time is
    linear) and the memory a call adds. Run first, while the process's peak is low, so
    that the bound on the added memory is tight."""
    rng = ctx.rng("bench/scaling")
    model = _Params.random(study.n_states, [study.n_symbols], rng).model("numba")
    model.score(rng.integers(0, study.n_symbols, 10))  # compile or load before measuring
    timings, per_symbol = [], []
    for length in study.scaling_lengths:
        symbols = rng.integers(0, study.n_symbols, length)
        rise = peak_rise_bytes(lambda s=symbols: model.score(s))
        if rise is not None:
            ctx.results.add(f"scaling/score_{length}/memory_added_mb", rise / 1e6,
                            note=f"at most this much memory added by one scoring call; the "
                                 f"input is {symbols.nbytes / 1e6:.0f} MB, a (T, N) array "
                                 f"would be {length * study.n_states * 8 / 1e6:.0f} MB")
        seconds, _ = study.timed(lambda s=symbols: model.score(s), min(study.repeats, 3))
        per_symbol.append(seconds * 1e9 / length)
        ctx.results.add(f"scaling/score_{length}/ns_per_symbol", per_symbol[-1],
                        note=f"numba, one sequence of {length} random symbols, ergodic, "
                             "CPU time")
        timings.append(Timing(f"scaling/score_{length}", "numba", seconds,
                              "one sequence, CPU time"))
    ctx.results.add("scaling/ns_per_symbol_ratio", per_symbol[-1] / per_symbol[0],
                    note=f"ns a symbol at {study.scaling_lengths[-1]} / at "
                         f"{study.scaling_lengths[0]} symbols (1: linear time)")
    return timings


def streams(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """An R-stream HMM (paper 001, Eq. 10) against R times a one-stream HMM."""
    R = study.n_streams
    seqs = _sequences(study, study.n_sequences, study.sequence_length, R, ctx,
                      "bench/streams")
    start = _start(study, R, study.topologies[-1], ctx, "bench/streams/start")
    one = _Params(start.startprob, start.transmat, start.emissions[:1], start.topology)
    first = [s[:, 0] for s in seqs]
    log.info("benchmark hmm_streams: %d streams of %d symbols, %d x %d", R, study.n_symbols,
             study.n_sequences, study.sequence_length)
    note = (f"{R} streams of {study.n_symbols} symbols, {study.n_sequences} sequences of "
            f"{study.sequence_length}, {start.topology}; best of {study.repeats}")
    timings = []
    for impl in OURS:
        multi = _run_ours(seqs, start, study, impl, study.em_iterations)
        single = _run_ours(first, one, study, impl, study.em_iterations)
        log.info("benchmark hmm_streams %s: fit %.4f s (one stream %.4f s), score "
                 "%.4f s (one stream %.4f s)", impl, multi.fit_s, single.fit_s,
                 multi.score_s, single.score_s)
        for task, multi_s, single_s in (("fit", multi.fit_s, single.fit_s),
                                        ("score", multi.score_s, single.score_s)):
            timings += [Timing(f"hmm_streams/{task}", impl, multi_s, note),
                        Timing(f"hmm_streams/{task}", f"{impl}_1stream_x{R}", R * single_s,
                               f"{R} times the time of stream 0 alone")]
            ctx.results.add(f"hmm_streams/{task}/ratio_{impl}", R * single_s / multi_s,
                            note=f"{R} x one-stream time / {R}-stream time, {impl}: "
                                 "what one multi-stream HMM saves over R separate ones")
    return timings
