"""The machine's own limits for floating-point work, timed in the benchmark's run.

Two compiled loops give the yardsticks the kernels are compared with: how long one
multiply-add takes when there are many independent ones (throughput: what a batch of
arithmetic could reach) and how long one takes when each needs the previous result
(latency: what a recursion over time, one step after the other, could reach).
"""

from __future__ import annotations

import time

import numpy as np
from numba import njit

#: Independent accumulators in the throughput loop: enough to fill the vector units'
#: pipelines (two FMA ports x four-cycle latency x eight doubles a vector, with room).
LANES = 64


@njit(cache=True)
def _independent(acc, n):
    for _ in range(n):
        for k in range(LANES):
            acc[k] = acc[k] * 0.9999999 + 1e-9
    return acc.sum()


@njit(cache=True)
def _dependent(x, n):
    for _ in range(n):
        x = x * 0.9999999 + 1e-9
    return x


def _best(fn, *args, repeats: int) -> float:
    fn(*args)  # compile, or load from the cache
    best = np.inf
    for _ in range(repeats):
        started = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - started)
    return best


def multiply_add_ns(repeats: int = 5, steps: int = 200_000) -> tuple[float, float]:
    """(ns per multiply-add with LANES independent chains, ns per dependent operation).

    The dependent loop is a multiply then an add on each step (2 operations; numba does
    not fuse them without fastmath, and the kernels do not either), so its time per
    step over 2 is the latency of one operation. CPU time, best of ``repeats``.
    """
    throughput = _best(_independent, np.ones(LANES), steps, repeats=repeats)
    latency = _best(_dependent, 1.0, steps * 20, repeats=repeats)
    return throughput * 1e9 / (steps * LANES), latency * 1e9 / (steps * 20 * 2)
