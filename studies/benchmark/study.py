"""Speed, side by side in one run: our HMM kernels, LBG and the simulators.

Our HMM kernels (numba on one thread and on numba's threads, numpy) against hmmlearn's
``CategoricalHMM`` with the scaling implementation, on the same data from the same
parameters, in eight cases: Baum-Welch training (``em_iterations`` iterations) and
scoring, for many short sequences and for one long one, ergodic and Bakis; plus the
agreement of the log-likelihoods and of the trained parameters. Each case also gives
nanoseconds per symbol and state and the share of the machine's limit, measured in the
same run (``machine.multiply_add_ns``). Scoring of one sequence of 1e5, 1e6 and 1e7
symbols shows whether time grows linearly and memory not beyond the input. An R-stream
HMM (seven in paper 001's joint space) against R one-stream HMMs. LBG, with its default
settings and refined (``lbg_shift_rounds`` rounds of codeword shifts, then Lloyd to
``lbg_final_tol``), against scikit-learn's ``KMeans`` on one thread each, on vectors
with structure (short-time spectra of a switching AR process). The simulators add their
own timings through ``SIMULATOR_BENCHMARKS``. The ``kernels`` part shows where the
generated kernels stop paying: for every state count in ``kernel_states``, their
generation and compile time and their speed against the generic compiled kernels.
``parts`` picks which of the four groups run (``[lbg]``: the LBG comparison alone).

Every time is the best of ``repeats`` calls, or of as many as add up to 0.2 s for short
ones, after one warm-up call (numba's compile or cache load excluded), in CPU time for
everything on one thread, so that other processes on a shared machine slow the
comparison less; ``numba_parallel``, on several threads, is timed by the wall clock.
hmmlearn and scikit-learn are optional: when one is missing, only our own timings are
written and the results say how to install it.
"""

from __future__ import annotations

import importlib
import itertools
import logging
import os
import tempfile
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import rerun.blueprint as rrb
from scipy.signal import lfilter

from hmmskill import _kernels_generic
from hmmskill import _kernels_numba as kernel_codegen
from hmmskill._estimator import is_int
from hmmskill.hmm import DiscreteHMM
from hmmskill.io.recording import series_view
from hmmskill.spectra import short_time_spectra
from hmmskill.topology import TOPOLOGIES, random_stochastic, start_mask, transition_mask
from hmmskill.vq import LBG, nearest

from .._app.config import require, require_positive
from .._app.run import RunContext
from .machine import LANES, multiply_add_ns

log = logging.getLogger(__name__)
INSTALL_HINT = "pip install hmmlearn scikit-learn (or pip install -e '.[test]')"
#: Our implementations: the DiscreteHMM backends. ``numba_parallel`` shows what numba's
#: threads bring, or cost on a busy machine.
OURS = ("numba", "numba_parallel", "numpy")
REFERENCES = ("hmmlearn", "kmeans")
#: The groups of timings, in the order they run: ``study.parts`` picks from these.
PARTS = ("hmm", "kernels", "lbg", "simulators")


@dataclass
class BenchmarkStudy:
    """Speed of the kernels, LBG and the simulators, side by side with references."""

    name: str = "benchmark"
    n_states: int = 5
    kernel_states: list[int] = field(default_factory=lambda: [5, 10, 16, 20, 30, 40, 80])
    topologies: list[str] = field(default_factory=lambda: ["ergodic", "bakis"])
    em_iterations: int = 10
    scaling_lengths: list[int] = field(default_factory=lambda: [100_000, 1_000_000,
                                                                10_000_000])
    sim_drive_minutes: float = 10.0
    sim_operations: int = 10
    n_symbols: int = 256
    n_sequences: int = 100
    sequence_length: int = 400
    long_length: int = 100_000
    n_streams: int = 7
    repeats: int = 5
    min_seconds: float = 0.2  # a timing repeats short calls until they add up to this
    lbg_vectors: int = 35_000
    lbg_dims: int = 16
    lbg_levels: int = 256
    lbg_repeats: int = 3
    lbg_shift_rounds: int = 3
    lbg_final_tol: float = 1e-4
    parts: list[str] = field(default_factory=lambda: list(PARTS))

    def __post_init__(self):
        require_positive("study", self, "n_states", "n_symbols", "n_sequences",
                         "sequence_length", "long_length", "n_streams", "repeats",
                         "lbg_vectors", "lbg_dims", "lbg_levels", "lbg_repeats",
                         "sim_drive_minutes", "sim_operations", "em_iterations")
        require(len(self.topologies) > 0 and set(self.topologies) <= set(TOPOLOGIES),
                "study.topologies", self.topologies, f"a non-empty list from {TOPOLOGIES}")
        require(len(self.kernel_states) > 0 and all(is_int(n) and n >= 1
                                                    for n in self.kernel_states),
                "study.kernel_states", self.kernel_states, "a non-empty list of ints >= 1")
        require(all(n >= 2 for n in self.scaling_lengths), "study.scaling_lengths",
                self.scaling_lengths, "lengths >= 2")
        require(self.sequence_length >= 2, "study.sequence_length", self.sequence_length,
                ">= 2 (a sequence needs a transition)")
        require(self.lbg_dims >= 2, "study.lbg_dims", self.lbg_dims,
                ">= 2 (the spectra's window length)")
        require(self.lbg_levels <= self.lbg_vectors, "study.lbg_levels", self.lbg_levels,
                f"<= lbg_vectors ({self.lbg_vectors})")
        require(self.lbg_final_tol >= 0, "study.lbg_final_tol", self.lbg_final_tol, ">= 0")
        require(self.lbg_shift_rounds >= 0, "study.lbg_shift_rounds", self.lbg_shift_rounds,
                ">= 0")
        require(len(self.parts) > 0 and set(self.parts) <= set(PARTS), "study.parts",
                self.parts, f"a non-empty list from {PARTS}")
        require(self.min_seconds >= 0, "study.min_seconds", self.min_seconds, ">= 0")

    def timed(self, fn: Callable[[], object], repeats: int | None = None, **kwargs):
        """``best_seconds`` of ``fn`` with this study's ``repeats`` and ``min_seconds``."""
        return best_seconds(fn, self.repeats if repeats is None else repeats,
                            min_total=self.min_seconds, **kwargs)




@dataclass(frozen=True)
class Timing:
    """One measured time: ``task`` is what was done (a bar group), ``impl`` who did it."""

    task: str
    impl: str
    seconds: float
    note: str = ""


def _driving_speed(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """The driving simulator against the clock: one drive in the dm_control loop (Python
    per step, the reference) and in the compiled loop (the same drive, bitwise), one
    core each; then one car per core driven at once on threads (the compiled loop
    releases the GIL), as car-seconds simulated per second."""
    from concurrent.futures import ThreadPoolExecutor

    from hmmskill.worlds.driving import Road, RoadSpec, drive, make_driver

    n_steps = int(round(study.sim_drive_minutes * 60 * 50))
    road = Road.random(RoadSpec(), ctx.seed_for("bench/road"))
    seed = ctx.seed_for("bench/drive")
    drive(road, make_driver("stan"), 50, seed, engine="compiled")  # load or compile it
    logs = {engine: drive(road, make_driver("stan"), n_steps, seed, engine=engine)
            for engine in ("dm_control", "compiled")}
    timings = []
    for engine, log_ in logs.items():
        simulated = len(log_) / 50.0
        ctx.results.add(f"sim/driving/{engine}/realtime_factor", simulated / log_.wall_time,
                        note=f"{simulated / 60:.1f} min of driving (MuJoCo car, driver stan, "
                             f"road queries) in {log_.wall_time:.2f} s on one core")
        ctx.results.add(f"sim/driving/{engine}/step_us_per_step",
                        log_.wall_time / len(log_) * 1e6,
                        note="per 20 ms control step (driver, task, physics), one core")
        timings.append(Timing("sim/driving", engine, log_.wall_time,
                              f"{len(log_)} control steps at 50 Hz, 4 physics substeps each"))
    ctx.results.add("sim/driving/compiled_speedup",
                    logs["dm_control"].wall_time / logs["compiled"].wall_time,
                    note="the dm_control loop's time over the compiled loop's, same drive")
    n_cars = os.cpu_count() or 1
    roads = [Road.random(RoadSpec(), ctx.seed_for(f"bench/road{i}")) for i in range(n_cars)]
    started = time.perf_counter()
    with ThreadPoolExecutor(n_cars) as pool:
        batch = list(pool.map(lambda r: drive(r, make_driver("stan"), n_steps, seed), roads))
    wall = time.perf_counter() - started
    ctx.results.add("sim/driving/batched/car_seconds_per_second",
                    sum(len(log_) for log_ in batch) / 50.0 / wall,
                    note=f"{n_cars} cars on {n_cars} threads at once, compiled loop")
    timings.append(Timing("sim/driving_batched", f"{n_cars}_threads", wall,
                          f"{n_cars} drives of {n_steps} steps at once"))
    return timings + _driving_step_parts(len(logs["dm_control"]), logs["dm_control"].wall_time,
                                         ctx)


def _driving_step_parts(n_steps: int, whole: float, ctx: RunContext) -> list[Timing]:
    """Where a control step of the dm_control loop goes: the car's physics (the Python
    tyre model and MuJoCo's ``mj_step``, 4 substeps) and MuJoCo alone, each timed for
    ``n_steps`` steps from a car rolling at 15 m/s with a fixed command; the rest of the
    drive's time is the task's and the driver's Python (observations, road look-ups,
    preview)."""
    import mujoco

    from hmmskill.worlds.driving.car import CarPhysics, CarSpec

    car = CarSpec()

    def rolling():
        physics = CarPhysics.from_spec(car)
        physics.set_state(0.0, 0.0, 0.0, 15.0)
        physics.set_command(0.01, 500.0)
        return physics

    physics = rolling()
    started = time.perf_counter()
    for _ in range(n_steps):
        physics.step(car.n_sub_steps)
    with_tyres = time.perf_counter() - started
    physics = rolling()
    model, data = physics.model.ptr, physics.data.ptr
    started = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data, car.n_sub_steps)
    bare = time.perf_counter() - started
    for part, seconds in (("physics", with_tyres), ("mj_step", bare)):
        ctx.results.add(f"sim/driving/{part}_us_per_step", seconds / n_steps * 1e6,
                        note="per 20 ms control step, one core: " + {
                            "physics": "tyre model in Python + MuJoCo, 4 substeps",
                            "mj_step": "MuJoCo alone, 4 substeps"}[part])
    ctx.results.add("sim/driving/dm_control/python_share", 1 - bare / whole,
                    note=f"of the dm_control loop's time, outside MuJoCo: tyre model "
                         f"{(with_tyres - bare) / whole:.0%}, driver and task "
                         f"{(whole - with_tyres) / whole:.0%}")
    return [Timing("sim/driving_physics", "python_tyres", with_tyres,
                   f"{n_steps} steps of the car's physics alone"),
            Timing("sim/driving_physics", "mj_step", bare,
                   f"{n_steps} steps of MuJoCo alone")]


def _sm2_speed(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """Simulated teleoperated ORU exchanges against the clock, the arm stepped by
    dm_control's ``env.step`` (the reference) and by the compiled control steps (the
    same operations, bitwise), one after the other."""
    from hmmskill.worlds.sm2 import OperatorParams
    from hmmskill.worlds.sm2.record import record_operation, record_operations

    seed = ctx.seed_for("bench/sm2")
    record_operation(0, OperatorParams(), seed)  # load or compile the compiled steps
    timings, seconds = [], {}
    for engine in ("dm_control", "compiled"):
        started = time.perf_counter()
        operations = record_operations(study.sim_operations, OperatorParams(), seed,
                                       engine=engine)
        seconds[engine] = time.perf_counter() - started
        simulated = sum(op.duration for op in operations)
        ctx.results.add(f"sim/sm2/{engine}/realtime_factor", simulated / seconds[engine],
                        note=f"{len(operations)} operations, {simulated:.0f} s of operation "
                             f"in {seconds[engine]:.2f} s (7-DOF arm, IK, operator, 400 Hz "
                             f"physics)")
        timings.append(Timing("sim/sm2", engine, seconds[engine],
                              f"{len(operations)} operations at 40 Hz"))
    ctx.results.add("sim/sm2/compiled_speedup", seconds["dm_control"] / seconds["compiled"],
                    note="env.step's time over the compiled control steps', same operations")
    return timings


#: Simulator timings, run after the rest: functions ``(study, ctx) -> list[Timing]``.
SIMULATOR_BENCHMARKS: tuple[Callable[[BenchmarkStudy, RunContext], list[Timing]], ...] = (
    _driving_speed, _sm2_speed)


def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(series_view("benchmark", "median seconds"),
                         rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def run(study: BenchmarkStudy, ctx: RunContext) -> None:
    ctx.results.add("load_average_1min", os.getloadavg()[0],
                    note=f"at the start, on {os.cpu_count()} cores: other processes slow "
                         "the wall-clock timings (numba_parallel, the simulators) most")
    timings = _hmm_benchmarks(study, ctx) if "hmm" in study.parts else []
    if "kernels" in study.parts:
        timings += _kernel_sizes(study, ctx)
    if "lbg" in study.parts:
        timings += _lbg_benchmark(study, ctx)
    for bench in SIMULATOR_BENCHMARKS if "simulators" in study.parts else ():
        timings += bench(study, ctx)
    ctx.results.add("load_average_1min_end", os.getloadavg()[0], note="at the end")
    for t in timings:
        ctx.results.add(f"{t.task}/{t.impl}_s", t.seconds, note=t.note)
        ctx.recording.series(f"benchmark/{t.task}/{t.impl}", [t.seconds])
    _times_figure(timings, ctx)


def best_seconds(fn: Callable[[], object], repeats: int, warmup: bool = True,
                 clock: Callable[[], float] = time.process_time, min_total: float = 0.2):
    """(least time of at least ``repeats`` calls on ``clock``, the last call's result).

    Short calls are repeated until they add up to ``min_total`` seconds (at most 1000
    calls), as ``timeit`` does, so that a sub-millisecond minimum is not one lucky or
    unlucky call. The warm-up call takes numba's compile (or cache load) out of the
    timings. CPU time (the default) for code on one thread: time the process spent
    waiting for a core while other processes ran does not count;
    ``time.perf_counter`` for threaded code.
    """
    if warmup:
        fn()
    best, total, calls, result = np.inf, 0.0, 0, None
    while calls < repeats or (total < min_total and calls < 1000):
        started = clock()
        result = fn()
        elapsed = clock() - started
        best, total, calls = min(best, elapsed), total + elapsed, calls + 1
    return float(best), result


def _reference(module: str, ctx: RunContext) -> bool:
    """Whether a reference is installed; a results row gives its version or how to install."""
    try:
        version = importlib.import_module(module).__version__
    except ImportError:
        log.warning("benchmark: %s is not installed, its comparison is skipped: %s",
                    module, INSTALL_HINT)
        ctx.results.add(f"reference/{module}", "missing",
                        note=f"comparison skipped; {INSTALL_HINT}")
        return False
    ctx.results.add(f"reference/{module}", version, note="version compared with")
    return True


# ---------------------------------------------------------------------- HMM kernels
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


def _hmm_benchmarks(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    with_hmmlearn = _reference("hmmlearn", ctx)
    limits = multiply_add_ns(study.repeats)
    ctx.results.add("machine/multiply_add_ns", limits[0],
                    note=f"one multiply-add among {LANES} independent ones, compiled "
                         "(throughput); best of repeats, CPU time")
    ctx.results.add("machine/dependent_op_ns", limits[1],
                    note="one multiply or add that needs the previous result (latency)")
    timings = _scaling(study, ctx)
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
    return timings + _streams(study, ctx)


def _kernel_sizes(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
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


def _peak_rise_bytes(fn: Callable[[], object]) -> int | None:
    """An upper bound on the memory ``fn`` adds at its peak: the process's peak resident
    set after the call less the resident set before it (None off Linux).

    The peak is the kernel's ``VmHWM``, this process's own. (``getrusage``'s
    ``ru_maxrss`` is not: Linux carries it over fork and exec, so a benchmark started
    from a large process, a test worker or a launcher, would read that one's peak.)"""
    try:
        with open("/proc/self/statm") as fh:
            before = int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        return None
    fn()
    return max(0, _peak_resident_bytes() - before)


def _peak_resident_bytes() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024  # kB
    raise OSError("no VmHWM in /proc/self/status")


def _scaling(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """Scoring one sequence of each of ``scaling_lengths``: ns a symbol (flat if time is
    linear) and the memory a call adds. Run first, while the process's peak is low, so
    that the bound on the added memory is tight."""
    rng = ctx.rng("bench/scaling")
    model = _Params.random(study.n_states, [study.n_symbols], rng).model("numba")
    model.score(rng.integers(0, study.n_symbols, 10))  # compile or load before measuring
    timings, per_symbol = [], []
    for length in study.scaling_lengths:
        symbols = rng.integers(0, study.n_symbols, length)
        rise = _peak_rise_bytes(lambda s=symbols: model.score(s))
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


def _streams(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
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


# ---------------------------------------------------------------------- LBG
def structured_vectors(n: int, dims: int, rng: np.random.Generator) -> np.ndarray:
    """n short-time amplitude spectra (dims bins) of a switching AR(2) process.

    Segments of 100-2000 samples, each from one of six resonances (pole radius
    0.85-0.98 at six frequencies), so the vectors cluster as a real signal's do.
    """
    hop = dims // 2
    total = (n - 1) * hop + dims
    angles = np.linspace(0.1, 0.9, 6) * np.pi
    radii = rng.uniform(0.85, 0.98, size=6)
    parts, length = [], 0
    while length < total:
        k = rng.integers(6)
        seg = int(rng.integers(100, 2000))
        a = [1.0, -2 * radii[k] * np.cos(angles[k]), radii[k] ** 2]
        parts.append(lfilter([1.0], a, rng.standard_normal(seg)))
        length += seg
    x = np.concatenate(parts)[:total, None]
    spectra = short_time_spectra(x, window=dims, hop=hop, spectrum="amplitude",
                                 fft_mode="twosided")
    return spectra.reshape(n, dims)


def _lbg_benchmark(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    """LBG with its defaults and refined (shifts, final_tol), each against one KMeans fit."""
    with_sklearn = _reference("sklearn", ctx)
    X = structured_vectors(study.lbg_vectors, study.lbg_dims, ctx.rng("bench/lbg_data"))
    task = f"lbg/{study.lbg_levels}_levels"
    note = (f"{study.lbg_vectors} vectors of {study.lbg_dims} dims (spectra of a switching "
            f"AR(2) process); best of {study.lbg_repeats} fits, CPU time, one thread each")
    seed = ctx.seed_for("bench/lbg")
    refined = {"shift_rounds": study.lbg_shift_rounds, "final_tol": study.lbg_final_tol}
    variants = {"lbg": ("default settings", {}),
                "lbg_refined": (", ".join(f"{k}={v:g}" for k, v in refined.items()), refined)}
    LBG(4, **refined).fit(X[:64])  # loads the refinement's compiled kernels, untimed
    timings, fitted = [], {}
    for impl, (label, options) in variants.items():
        seconds, lbg = study.timed(
            lambda kw=options: LBG(study.lbg_levels, random_state=seed, **kw).fit(X),
            study.lbg_repeats, warmup=False)
        fitted[impl] = (seconds, float(nearest(X, lbg.codebook_)[1].mean()))
        ctx.results.add(f"{task}/{impl}_distortion", fitted[impl][1],
                        note=f"LBG, {label}: mean squared distance to the nearest codeword")
        ctx.results.add(f"{task}/{impl}_lloyd_iterations", lbg.n_iter_,
                        note=f"LBG, {label}: Lloyd iterations over all stages")
        log.info("benchmark LBG (%s): %.3f s, %d iterations, distortion %.5g", label,
                 seconds, lbg.n_iter_, fitted[impl][1])
        timings.append(Timing(task, impl, seconds, f"LBG, {label}; {note}"))
    if not with_sklearn:
        return timings
    from sklearn.cluster import KMeans

    km_s, km = study.timed(
        lambda: KMeans(study.lbg_levels, n_init=1, random_state=seed).fit(X),
        study.lbg_repeats, warmup=False)
    km_d = float(nearest(X, km.cluster_centers_)[1].mean())
    ctx.results.add(f"{task}/kmeans_distortion", km_d, note="mean squared distance to the "
                    "nearest centre, KMeans(n_init=1), k-means++ initialization")
    ctx.results.add(f"{task}/kmeans_iterations", km.n_iter_, note="KMeans's Lloyd iterations")
    for impl, (label, _) in variants.items():
        prefix = "" if impl == "lbg" else "refined_"
        seconds, distortion = fitted[impl]
        ctx.results.add(f"{task}/{prefix}distortion_ratio", distortion / km_d,
                        note=f"LBG ({label}) distortion / KMeans distortion (at most 1: "
                             "LBG's codebook is as good or better)")
        ctx.results.add(f"{task}/{prefix}speedup", km_s / seconds,
                        note=f"KMeans time / LBG ({label}) time, one thread each (at "
                             "least 1: LBG is as fast or faster)")
        log.info("benchmark LBG (%s) against KMeans (%.3f s, distortion %.5g): distortion "
                 "ratio %.4f, speed-up %.2f", label, km_s, km_d, distortion / km_d,
                 km_s / seconds)
    return timings + [Timing(task, "kmeans", km_s, note)]


# ---------------------------------------------------------------------- figure
def _times_figure(timings: list[Timing], ctx: RunContext) -> None:
    """Grouped bars, log seconds: a group per task, a colour per implementation.

    The references are grey; R times a one-stream time is hatched in its backend's colour.
    """
    tasks = list(dict.fromkeys(t.task for t in timings))
    bases = list(dict.fromkeys(_base(t.impl) for t in timings if t.impl not in REFERENCES))
    colours = dict(zip(bases, plt.get_cmap("tab10").colors * (1 + len(bases) // 10)))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(tasks)), 4.2))
    labelled = set()
    for g, task in enumerate(tasks):
        group = [t for t in timings if t.task == task]
        width = 0.8 / len(group)
        for k, t in enumerate(group):
            ax.bar(g - 0.4 + width * (k + 0.5), t.seconds, width,
                   color="0.45" if t.impl in REFERENCES else colours[_base(t.impl)],
                   hatch="//" if t.impl != _base(t.impl) else None, edgecolor="white",
                   label=None if t.impl in labelled else t.impl)
            labelled.add(t.impl)
    ax.set_yscale("log")
    ax.set_xticks(range(len(tasks)), tasks, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("median seconds")
    ax.set_title("Benchmark: ours against hmmlearn and scikit-learn (grey)")
    ax.legend(fontsize=7, ncol=2)
    ctx.save_figure(fig, "benchmark_times.png")


def _base(impl: str) -> str:
    """The implementation behind a derived timing ("numba_1stream_x7" -> "numba")."""
    return impl.split("_1stream_x")[0]
