"""The cost of validate's two-sample test: ``similarity_test`` of one compared set, and
``power_on_source`` (the test's power on the source, validate's default rounds and
half size), at the sizes of ``two_sample_sizes``: recordings a set and rows each, of
the development generator's 2-D reaches. Wall-clock time (the test runs on one thread
but is timed as a user waits for it) and the peak memory it adds."""

from __future__ import annotations

import time

import numpy as np

from hmmskill.worlds.reaches import ReachGenerator

from .._app.run import RunContext
from .._app.two_sample import POWER_HALF, POWER_REPEATS, TestConfig
from .schema import BenchmarkStudy
from .timing import Timing, peak_rise_bytes



def two_sample_benchmark(study: BenchmarkStudy, ctx: RunContext) -> list[Timing]:
    test = TestConfig()
    timings = []
    for n, rows in study.two_sample_sizes:
        rng = np.random.default_rng(ctx.seed_for(f"two_sample/{n}x{rows}"))
        sets = [ReachGenerator(rows=(rows, rows)).sample(n, rng) for _ in range(2)]
        task = f"two_sample/{n}_vs_{n}_x{rows}"
        test.run(sets[0][:4], sets[1][:4], 0)  # numba's compile or cache load, once
        started = time.perf_counter()
        peak = peak_rise_bytes(lambda: test.run(sets[0], sets[1], 0))
        seconds = time.perf_counter() - started
        timings.append(Timing(task, "similarity_test", seconds,
                              note=f"{n} against {n} recordings of {rows} rows, "
                                   f"{test.n_permutations} permutations; peak memory "
                                   f"added {peak / 2**20:.0f} MiB"))
        ctx.results.add(f"{task}/similarity_test_peak_mib", peak / 2**20,
                        note="the process's peak resident set less before the call")
        started = time.perf_counter()
        test.power(sets[0], 0, ReachGenerator.rate)
        timings.append(Timing(task, "power_on_source", time.perf_counter() - started,
                              note=f"{POWER_REPEATS} rounds of 8 tests, halves of at most "
                                   f"{POWER_HALF} recordings"))
    return timings
