"""Compiled forward-backward kernels (numba), generated for each model's shape.

Why generated: for a handful of states the forward recursion is a chain of dependent
multiply-adds, and its speed is the chain's latency. A loop over states with the state
count known only at run time keeps the vectors in memory and reloads ``A`` every step;
written out with one local variable per state and ``A`` held in registers, the same
recursion runs at the latency of its chain, several times faster (the benchmark's
``kernels`` part, docs/benchmark.md). So the kernels are written out as source text for the model's number of
states and for the transitions that can be non-zero (a Bakis model's zeros are exact and
stay so, so its terms are left out), saved beside the compiled-code cache and compiled
with numba's on-disk cache: each (states, band) pair compiles once per machine.

Numerics (Rabiner's scaling, done lazily):

- The forward and backward vectors are rescaled only when their sum leaves
  ``1e-50 .. 1e50`` (the log of the factor is added then), not every step: a division
  per step would lengthen the chain by half.
- Subnormal numbers are flushed to zero (x86's FTZ/DAZ, set inside the kernels and
  restored after). Without this, a left-right model's states that the mass has left
  decay into subnormals and stay there (a fixed point of subnormal rounding near
  1e-321), and every operation on or producing a subnormal costs about a hundred times
  a normal one: that was most of a long Bakis fit's time before its first iteration
  (docs/notebook/kernels.md). The
  states so dropped weigh less than 1e-250 of the vector's sum. (Off x86 the kernels
  run without it: the same numbers, slower in that case.)
- Posteriors need no stored scales: at each backward step the normalizer
  ``g_t = sum_i alpha_t(i) beta_t(i)`` comes with the step, and gamma and xi are
  divided by it (off the recursion's chain).

Emissions are looked up in the tables inside the loops (no T x N array): scoring holds
O(N) numbers beyond the input; a fit holds the forward vectors, 8 N bytes a symbol
(plus the posteriors when asked for). Expected counts (start, transitions, every
stream's symbols) are summed inside the backward pass, so it reads each forward vector
once. Scoring advances ``LANES`` sequences in one loop, independent chains for the CPU
to overlap. With ``parallel=True`` sequences run on numba's threads in a fixed number of parts
summed in a fixed order, so the numbers do not depend on the thread schedule (they do
differ from the serial kernel's at round-off: the sums run in another order).
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import sys
import tempfile
from functools import cache
from pathlib import Path

import numpy as np
from . import _kernels
from ._fpenv import X86
from .io.atomic import write_text

log = logging.getLogger(__name__)

#: Parts the parallel kernels split the sequences into (fixed, for reproducible sums).
PARTS = 8
#: Sequences scoring advances together (independent chains the CPU overlaps).
LANES = 2


def _tree(terms: list[str]) -> str:
    """A pairwise sum of ``terms`` (shortest chain of dependent additions)."""
    if not terms:
        return "0.0"
    while len(terms) > 1:
        terms = [f"({terms[k]} + {terms[k + 1]})" if k + 1 < len(terms) else terms[k]
                 for k in range(0, len(terms), 2)]
    return terms[0]


def _lines(block: list[str], indent: int) -> str:
    return "".join(" " * indent + line + "\n" for line in block)


def _emissions(N: int, t: str, x: str = "") -> list[str]:
    """e{x}{j} = prod_r B_r[j, sym[t, r]] (paper 001, Eq. 10), one local per state."""
    out = [f"s = sym[{t}, 0]"] + [f"e{x}{j} = Bt[0, s, {j}]" for j in range(N)]
    out += ["for r in range(1, R):", f"    s = sym[{t}, r]"]
    out += [f"    e{x}{j} *= Bt[r, s, {j}]" for j in range(N)]
    return out


def _forward_step(N: int, cols: list[list[int]], x: str, store: bool) -> list[str]:
    """alpha <- (alpha A) * e, lazily rescaled (the log of the factor into ll{x})."""
    out = []
    for j in range(N):
        out.append(f"b{x}{j} = {_tree([f'a{x}{i} * A{i}_{j}' for i in cols[j]])} * e{x}{j}")
    out.append(f"c{x} = {_tree([f'b{x}{j}' for j in range(N)])}")
    out.append(f"if c{x} < LO or c{x} > HI:")
    out.append(f"    if not c{x} > 0.0:")
    out.append(f"        ll{x} = -np.inf")
    out.append("        break")
    out.append(f"    rc{x} = 1.0 / c{x}")
    out += [f"    b{x}{j} *= rc{x}" for j in range(N)]
    out.append(f"    ll{x} += np.log(c{x})")
    out += [f"a{x}{j} = b{x}{j}" for j in range(N)]
    if store:
        out += [f"alpha[t, {j}] = a{j}" for j in range(N)]
    return out


def _forward_start(N: int, t: str, x: str, store: bool) -> list[str]:
    out = _emissions(N, t, x)
    out += [f"a{x}{j} = pi[{j}] * e{x}{j}" for j in range(N)]
    out.append(f"c{x} = {_tree([f'a{x}{j}' for j in range(N)])}")
    out.append(f"ll{x} = np.log(c{x}) if c{x} > 0.0 else -np.inf")
    out.append(f"rc{x} = 1.0 / c{x} if c{x} > 0.0 else 0.0")
    out += [f"a{x}{j} *= rc{x}" for j in range(N)]
    if store:
        out += [f"alpha[{t}, {j}] = a{j}" for j in range(N)]
    return out


def _finish(N: int, x: str) -> list[str]:
    return [f"if ll{x} > -np.inf:",
            f"    ll{x} += np.log({_tree([f'a{x}{j}' for j in range(N)])})"]


def _source(N: int, band: int | None) -> str:
    """The kernels for N states with transitions only in ``band`` (see ``_band``)."""
    cols = [list(range(N)) if band is None else list(range(max(0, j - band), j + 1))
            for j in range(N)]
    rows = [[j for j in range(N) if i in cols[j]] for i in range(N)]
    load_A = [f"A{i}_{j} = A[{i}, {j}]" for j in range(N) for i in cols[j]]
    R_line = ["R = Bt.shape[0]"]
    fwd1 = (R_line + load_A + _forward_start(N, "t0", "", False)
            + ["for t in range(t0 + 1, t1):"]
            + [" " * 4 + ln for ln in _emissions(N, "t", "") + _forward_step(N, cols, "", False)]
            + _finish(N, ""))
    # LANES sequences in one loop: independent chains for the CPU to overlap.
    lanes = [f"_{k}" for k in range(LANES)]
    group = R_line + load_A
    for k, x in enumerate(lanes):
        group += [f"t0{x} = starts[g + {k}]", f"n{x} = lengths[g + {k}]"]
        group += _forward_start(N, f"t0{x}", x, False)
    group += [f"common = min({', '.join(f'n{x}' for x in lanes)})", "k = 1",
              f"while k < common and {' and '.join(f'll{x} > -np.inf' for x in lanes)}:"]
    for x in lanes:
        group += [f"    t = t0{x} + k"] + ["    " + ln for ln in _emissions(N, "t", x)]
    for x in lanes:  # each step in a loop of its own, so its break is its own
        group += ["    while True:"] + ["        " + ln for ln in _forward_step(N, cols, x, False)]
        group += ["        break"]
    group += ["    k += 1"]
    for x in lanes:
        group += [f"if ll{x} > -np.inf:", f"    for t in range(t0{x} + k, t0{x} + n{x}):"]
        group += ["        " + ln for ln in _emissions(N, "t", x) + _forward_step(N, cols, x, False)]
        group += _finish(N, x)
    group += [f"out[g + {k}] = ll{x}" for k, x in enumerate(lanes)]
    fwd_store = (R_line + load_A + _forward_start(N, "t0", "", True)
                 + ["for t in range(t0 + 1, t1):"]
                 + ["    " + ln for ln in _emissions(N, "t", "") + _forward_step(N, cols, "", True)]
                 + _finish(N, ""))
    back = R_line + load_A
    # The last step: beta = 1, gamma = alpha normalized.
    back += [f"p{i} = alpha[t1 - 1, {i}]" for i in range(N)]
    back += [f"g = {_tree([f'p{i}' for i in range(N)])}", "ig = 1.0 / g"]
    back += [f"n{i} = 1.0" for i in range(N)]
    back += ["t = t1 - 1"] + _gamma_lines(N, "t")
    back += ["for t in range(t1 - 1, t0, -1):"]
    step = _emissions(N, "t", "")
    step += [f"w{j} = e{j} * n{j}" for j in range(N)]
    for i in range(N):
        step.append(f"m{i} = {_tree([f'A{i}_{j} * w{j}' for j in rows[i]])}")
    step += [f"p{i} = alpha[t - 1, {i}]" for i in range(N)]
    step += [f"g = {_tree([f'p{i} * m{i}' for i in range(N)])}"]
    step += ["if not g > GMIN:", "    return False", "ig = 1.0 / g"]
    step += [f"q{j} = w{j} * ig" for j in range(N)]
    step += [f"xi[{i}, {j}] += p{i} * q{j}" for i in range(N) for j in rows[i]]
    step += [f"n{i} = m{i}" for i in range(N)]
    step += _gamma_lines(N, "t - 1")
    step += [f"c = {_tree([f'n{i}' for i in range(N)])}",
             "if c < LO or c > HI:", "    rc = 1.0 / c"]
    step += [f"    n{i} *= rc" for i in range(N)]
    back += ["    " + ln for ln in step]
    back += [f"start[{i}] += gam{i}" for i in range(N)]
    back += ["return True"]
    return _TEMPLATE.format(
        N=N, lanes=LANES, fwd1=_lines(fwd1, 4), group=_lines(group, 4),
        fwd_store=_lines(fwd_store, 4),
        back=_lines(back, 4), ftz_import=FTZ[X86][0], ftz_on=FTZ[X86][1],
        ftz_off=FTZ[X86][2])


#: Template lines that switch subnormal flushing on and off (a no-op off x86).
FTZ = {True: ("from hmmskill._fpenv import flush_subnormals, restore_fpenv",
              "fpenv = flush_subnormals()", "restore_fpenv(fpenv)"),
       False: ("", "pass", "pass")}


def _gamma_lines(N: int, t: str) -> list[str]:
    """gamma_t = p * n / g into the counts (and into ``gamma`` when it has rows)."""
    out = [f"gam{i} = p{i} * n{i} * ig" for i in range(N)]
    out += ["for r in range(R):", f"    s = sym[{t}, r]"]
    out += [f"    emit[r, s, {i}] += gam{i}" for i in range(N)]
    out += ["if keep:"] + [f"    gamma[{t}, {i}] = gam{i}" for i in range(N)]
    return out


_TEMPLATE = '''"""Generated by hmmskill._kernels_numba for {N} states; do not edit."""
import numpy as np
from numba import njit, prange
{ftz_import}

LO, HI, GMIN = 1e-50, 1e50, 1e-290


@njit(cache=True)
def forward(sym, Bt, pi, A, t0, t1):
    """log P(O | lambda) of sym[t0:t1], -inf if impossible."""
{fwd1}    return ll


@njit(cache=True)
def forward_group(sym, Bt, pi, A, starts, lengths, g, out):
    """Sequences g .. g + {lanes} - 1 advanced in one loop while all last, then each
    alone; their log-likelihoods into out."""
{group}

@njit(cache=True)
def forward_store(sym, Bt, pi, A, t0, t1, alpha):
    """As ``forward``, keeping the lazily scaled forward vectors in alpha[t0:t1]."""
{fwd_store}    return ll


@njit(cache=True)
def backward(sym, Bt, A, t0, t1, alpha, keep, gamma, xi, emit, start):
    """Backward pass adding the expected counts; False if a step's normalizer
    underflowed (the caller reports the sequence as impossible)."""
{back}

@njit(cache=True)
def _loglik_range(sym, Bt, pi, A, starts, lengths, lo, hi, out):
    {ftz_on}
    k = lo
    while k + {lanes} <= hi:
        forward_group(sym, Bt, pi, A, starts, lengths, k, out)
        k += {lanes}
    for k in range(k, hi):
        out[k] = forward(sym, Bt, pi, A, starts[k], starts[k] + lengths[k])
    {ftz_off}


@njit(cache=True)
def loglik_serial(sym, Bt, pi, A, starts, lengths):
    out = np.empty(starts.size)
    _loglik_range(sym, Bt, pi, A, starts, lengths, 0, starts.size, out)
    return out


@njit(cache=True, parallel=True)
def loglik_parallel(sym, Bt, pi, A, starts, lengths, bounds):
    out = np.empty(starts.size)
    for p in prange(bounds.size - 1):
        _loglik_range(sym, Bt, pi, A, starts, lengths, bounds[p], bounds[p + 1], out)
    return out


@njit(cache=True)
def _posteriors_range(sym, Bt, pi, A, starts, lengths, lo, hi, alpha, keep, gamma,
                      xi, emit, start, loglik):
    {ftz_on}
    for k in range(lo, hi):
        t0, t1 = starts[k], starts[k] + lengths[k]
        loglik[k] = forward_store(sym, Bt, pi, A, t0, t1, alpha)
        if loglik[k] > -np.inf:
            if not backward(sym, Bt, A, t0, t1, alpha, keep, gamma, xi, emit, start):
                loglik[k] = -np.inf
    {ftz_off}


@njit(cache=True, parallel=True)
def posteriors_parallel(sym, Bt, pi, A, starts, lengths, bounds, alpha, keep, gamma,
                        xi, emit, start, loglik):
    for p in prange(bounds.size - 1):
        _posteriors_range(sym, Bt, pi, A, starts, lengths, bounds[p], bounds[p + 1],
                          alpha, keep, gamma, xi[p], emit[p], start[p], loglik)
'''


def _band(trans: np.ndarray) -> int | None:
    """The smallest w with every non-zero A[i, j] in i <= j <= i + w (a left-right
    model's band: Bakis with jumps of 2 has w = 2), or None when some transition goes
    backwards (ergodic).

    A left-right model's zeros are exact and stay so in training, so leaving the terms
    outside the band out changes no number. Only this one number picks the compiled
    kernel, so arbitrary zero patterns do not each compile a kernel of their own.
    """
    i, j = np.nonzero(trans)
    if (j < i).any():
        return None
    return int((j - i).max(initial=0))


def _kernel_dir() -> Path:
    """Where generated sources (and numba's cache of them) live: beside this file's
    ``__pycache__``, or a per-user temporary folder when that is read-only."""
    here = Path(__file__).resolve().parent / "__pycache__" / "generated_kernels"
    try:
        here.mkdir(parents=True, exist_ok=True)
        if os.access(here, os.W_OK):
            return here
    except OSError:
        pass
    there = Path(tempfile.gettempdir()) / f"hmmskill-kernels-{os.getuid()}"
    there.mkdir(parents=True, exist_ok=True)
    return there


#: Most transitions a generated kernel writes out (N^2 for an ergodic model, about
#: (band + 1) N for a left-right one); past it, the generic kernel runs. Where
#: generation stops paying, measured by the benchmark's ``kernels`` part
#: (``docs/benchmark.md`` has the numbers): within this budget a kernel compiles in
#: under a minute, once per machine, and runs about twice the generic one or better;
#: past it the compile time grows faster than the terms, to minutes, for a smaller gain.
GENERATED_MAX_TERMS = 256


def n_terms(N: int, band: int | None) -> int:
    """Transitions a kernel for N states and this band writes out."""
    return N * N if band is None else sum(min(band, j) + 1 for j in range(N))


def load(N: int, band: int | None, directory: Path):
    """Generate (if needed) and import the kernel module for N states and this band,
    its source and numba's cache in ``directory``."""
    source = _source(N, band)
    digest = hashlib.sha1(source.encode()).hexdigest()[:12]
    name = f"hmmskill_kernels_n{N}_{digest}"
    path = directory / f"{name}.py"
    if not path.exists() or path.read_text() != source:
        write_text(path, source)
    if not list((path.parent / "__pycache__").glob(f"{name}.*.nbi")):
        # first use on this machine: numba compiles as the kernels are first called,
        # a pause that grows with the terms written out (see GENERATED_MAX_TERMS)
        log.info("compiling the forward-backward kernels for %d states (%s, %d KB of "
                 "source): once per machine, it can take a while", N,
                 "all transitions" if band is None else f"band {band}",
                 len(source) // 1000)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@cache
def kernels(N: int, band: int | None):
    """The compiled kernel module for N states and this band: generated on first use,
    or the generic one past ``GENERATED_MAX_TERMS``."""
    terms = n_terms(N, band)
    if terms > GENERATED_MAX_TERMS:
        log.info("%d states with %d possible transitions: the generic compiled kernels "
                 "(generated ones stop paying past %d)", N, terms, GENERATED_MAX_TERMS)
        from . import _kernels_generic

        return _kernels_generic
    return load(N, band, _kernel_dir())


def emission_tables(emissions: list[np.ndarray]) -> np.ndarray:
    """The R output matrices as one (R, max M, N) array, a symbol's row contiguous."""
    N = emissions[0].shape[0]
    Bt = np.zeros((len(emissions), max(B.shape[1] for B in emissions), N))
    for r, B in enumerate(emissions):
        Bt[r, :B.shape[1]] = B.T
    return Bt


def _arrays(emissions, symbols, startprob, trans, lengths, module=None):
    lengths = np.asarray(lengths, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    trans = np.ascontiguousarray(trans, dtype=np.float64)
    module = module or kernels(trans.shape[0], _band(trans))
    return module, (np.ascontiguousarray(symbols, dtype=np.int64), emission_tables(emissions),
                    np.ascontiguousarray(startprob, dtype=np.float64), trans, starts, lengths)


def _bounds(n: int) -> np.ndarray:
    """Fixed split of n sequences into at most PARTS contiguous parts."""
    return np.linspace(0, n, min(n, PARTS) + 1).round().astype(np.int64)


def forward_loglik(emissions, symbols, startprob, trans, lengths,
                   parallel: bool = False) -> np.ndarray:
    """Natural-log P(O | lambda) of every sequence, shape (S,), -inf where impossible.

    ``symbols`` is (sum T, R); ``parallel``: sequences on numba's threads.
    """
    module, args = _arrays(emissions, symbols, startprob, trans, lengths)
    if parallel and args[-1].size > 1:
        return module.loglik_parallel(*args, _bounds(args[-1].size))
    return module.loglik_serial(*args)


def posteriors(emissions, symbols, startprob, trans, lengths, parallel: bool = False,
               keep_gamma: bool = True, work: np.ndarray | None = None, module=None):
    """One forward-backward pass: ``(loglik (S,), gamma (sum T, N) or None, xi_sum (N, N),
    start_counts (N,), emit_counts [R arrays (N, M_r)])``, as ``_kernels.posteriors``.

    A sequence the model cannot produce gets -inf and adds nothing to the counts.
    ``work``: a (sum T, N) float64 array for the forward vectors, reused across EM
    iterations (a fresh one costs a page fault per 4 kB, a large share of an
    iteration's time on long sequences: docs/notebook/kernels.md). ``module``: the kernel module to run (default:
    ``kernels`` chooses for the model's size; the benchmark times both kinds).
    """
    module, args = _arrays(emissions, symbols, startprob, trans, lengths, module)
    sym, Bt, _, A, _, lengths = args
    T, N = sym.shape[0], A.shape[0]
    bounds = _bounds(lengths.size) if parallel else np.array([0, lengths.size])
    P = bounds.size - 1
    gamma = np.zeros((T if keep_gamma else 0, N))
    xi, start = np.zeros((P, N, N)), np.zeros((P, N))
    emit = np.zeros((P,) + Bt.shape)
    loglik = np.empty(lengths.size)
    kernel = module.posteriors_parallel if P > 1 else module._posteriors_range
    extra = (bounds,) if P > 1 else (0, lengths.size)
    parts = (xi, emit, start) if P > 1 else (xi[0], emit[0], start[0])
    if work is None or work.shape != (T, N) or work.dtype != np.float64:
        work = np.empty((T, N))
    kernel(*args, *extra, work, keep_gamma, gamma, *parts, loglik)
    failed = ~np.isfinite(loglik)
    if failed.any() and np.isfinite(module.loglik_serial(*args)[failed]).any():
        # A sequence that the forward pass scores but whose backward step normalizer fell
        # under GMIN: the lazily scaled vectors keep 1e-50 of their sum less range than
        # per-step scaling, and a posterior that rests on a state the forward mass has
        # (nearly) left can sink below it (a 7-stream model on floors, measured). The
        # failed sequence has already added part of its counts, so the whole batch is
        # redone with the numpy kernels, which normalize every step.
        return _kernels.posteriors(emissions, symbols, startprob, trans, lengths,
                                   keep_gamma=keep_gamma)
    counts = emit.sum(axis=0)
    return (loglik, gamma if keep_gamma else None, A * xi.sum(axis=0), start.sum(axis=0),
            [counts[r, :B.shape[1]].T.copy() for r, B in enumerate(emissions)])
