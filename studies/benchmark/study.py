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
The ``two_sample`` part times validate's test at the issue's two sizes.
``parts`` picks which of the five groups run (``[lbg]``: the LBG comparison alone).

Every time is the best of ``repeats`` calls, or of as many as add up to 0.2 s for short
ones, after one warm-up call (numba's compile or cache load excluded), in CPU time for
everything on one thread, so that other processes on a shared machine slow the
comparison less; ``numba_parallel``, on several threads, is timed by the wall clock.
hmmlearn and scikit-learn are optional: when one is missing, only our own timings are
written and the results say how to install it.

Modules: ``schema`` (the settings), ``timing`` (how a time is measured), ``kernels``,
``lbg`` and ``simulators`` (the parts), ``figure``, ``machine`` (the machine's limit);
this one runs the parts ``study.parts`` names.
"""

from __future__ import annotations

import os

import rerun.blueprint as rrb

from hmmskill.io.recording import series_view

from .._app.run import RunContext
from .figure import times_figure
from .kernels import hmm_benchmarks, kernel_sizes
from .lbg import lbg_benchmark
from .schema import BenchmarkStudy
from .simulators import SIMULATOR_BENCHMARKS
from .two_sample import two_sample_benchmark


def blueprint(study=None) -> rrb.Blueprint:
    return rrb.Blueprint(series_view("benchmark", "median seconds"),
                         rrb.TimePanel(timeline="step", state="collapsed"), collapse_panels=True)


def run(study: BenchmarkStudy, ctx: RunContext) -> None:
    ctx.results.add("load_average_1min", os.getloadavg()[0],
                    note=f"at the start, on {os.cpu_count()} cores: other processes slow "
                         "the wall-clock timings (numba_parallel, the simulators) most")
    timings = hmm_benchmarks(study, ctx) if "hmm" in study.parts else []
    if "kernels" in study.parts:
        timings += kernel_sizes(study, ctx)
    if "lbg" in study.parts:
        timings += lbg_benchmark(study, ctx)
    for bench in SIMULATOR_BENCHMARKS if "simulators" in study.parts else ():
        timings += bench(study, ctx)
    if "two_sample" in study.parts:
        timings += two_sample_benchmark(study, ctx)
    ctx.results.add("load_average_1min_end", os.getloadavg()[0], note="at the end")
    for t in timings:
        ctx.results.add(f"{t.task}/{t.impl}_s", t.seconds, note=t.note)
        ctx.recording.series(f"benchmark/{t.task}/{t.impl}", [t.seconds])
    times_figure(timings, ctx)
