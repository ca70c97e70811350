"""How the benchmark measures: the best of repeated calls on the right clock, the
memory a call adds, whether a reference library is installed."""

from __future__ import annotations

import importlib
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .._app.run import RunContext

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install hmmlearn scikit-learn (or pip install -e '.[test]')"

@dataclass(frozen=True)
class Timing:
    """One measured time: ``task`` is what was done (a bar group), ``impl`` who did it."""

    task: str
    impl: str
    seconds: float
    note: str = ""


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


def reference(module: str, ctx: RunContext) -> bool:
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


def peak_rise_bytes(fn: Callable[[], object]) -> int | None:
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
