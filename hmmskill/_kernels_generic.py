"""Compiled forward-backward kernels for any number of states: loops over the states.

``_kernels_numba`` writes the recursion out for each state count, which makes a few
states run at the latency of their chain but costs a compilation per state count that
grows with the N^2 terms written out (minutes for hundreds of states). Past
``_kernels_numba.GENERATED_MAX_STATES`` this one module takes over: it compiles once per
machine for every N, and at that size the step is throughput-bound, so loops lose
little. Same functions, arguments and numerics as the generated module (lazy scaling,
subnormals flushed, counts summed in the backward pass). Each row's loops visit only its
span of non-zero transitions, so a left-right model costs its band, not N^2, and its
zeros stay exact zeros. The
sums run in another order, so results differ from the generated kernels' at round-off.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from ._fpenv import flush_subnormals, restore_fpenv

LO, HI, GMIN = 1e-50, 1e50, 1e-290


@njit(cache=True)
def _reach(A):
    """Each row's first and one-past-last non-zero column: the terms the loops visit.
    A left-right model's zeros are exact, so its band is all a step touches."""
    N = A.shape[0]
    lo, hi = np.zeros(N, np.int64), np.zeros(N, np.int64)
    for i in range(N):
        j = 0
        while j < N and A[i, j] == 0.0:
            j += 1
        lo[i] = j
        k = N
        while k > j and A[i, k - 1] == 0.0:
            k -= 1
        hi[i] = k
    return lo, hi


@njit(cache=True)
def _emit(sym, Bt, t, e):
    """e[j] = prod_r B_r[j, sym[t, r]] (paper 001, Eq. 10)."""
    N = e.size
    s = sym[t, 0]
    for j in range(N):
        e[j] = Bt[0, s, j]
    for r in range(1, Bt.shape[0]):
        s = sym[t, r]
        for j in range(N):
            e[j] *= Bt[r, s, j]


@njit(cache=True)
def _forward(sym, Bt, pi, A, lo, hi, t0, t1, alpha, store):
    """log P(O | lambda) of sym[t0:t1], -inf if impossible; the lazily scaled forward
    vectors into alpha[t0:t1] when ``store``."""
    N = A.shape[0]
    e, a, b = np.empty(N), np.empty(N), np.empty(N)
    _emit(sym, Bt, t0, e)
    c = 0.0
    for j in range(N):
        a[j] = pi[j] * e[j]
        c += a[j]
    if not c > 0.0:
        return -np.inf
    ll = np.log(c)
    rc = 1.0 / c
    for j in range(N):
        a[j] *= rc
        if store:
            alpha[t0, j] = a[j]
    for t in range(t0 + 1, t1):
        _emit(sym, Bt, t, e)
        for j in range(N):
            b[j] = 0.0
        for i in range(N):
            ai = a[i]
            for j in range(lo[i], hi[i]):
                b[j] += ai * A[i, j]
        c = 0.0
        for j in range(N):
            b[j] *= e[j]
            c += b[j]
        rc = 1.0
        if c < LO or c > HI:
            if not c > 0.0:
                return -np.inf
            rc = 1.0 / c
            ll += np.log(c)
        for j in range(N):
            a[j] = b[j] * rc
            if store:
                alpha[t, j] = a[j]
    c = 0.0
    for j in range(N):
        c += a[j]
    return ll + np.log(c)


@njit(cache=True)
def _gamma(sym, alpha, n, ig, t, keep, gamma, emit, gam):
    """gamma_t = alpha_t * n / g into the counts (and into ``gamma`` when it has rows)."""
    N = n.size
    for i in range(N):
        gam[i] = alpha[t, i] * n[i] * ig
    for r in range(emit.shape[0]):
        s = sym[t, r]
        for i in range(N):
            emit[r, s, i] += gam[i]
    if keep:
        for i in range(N):
            gamma[t, i] = gam[i]


@njit(cache=True)
def _backward(sym, Bt, A, lo, hi, t0, t1, alpha, keep, gamma, xi, emit, start):
    """Backward pass adding the expected counts; False if a step's normalizer
    underflowed (the caller reports the sequence as impossible)."""
    N = A.shape[0]
    e, w, n, gam = np.empty(N), np.empty(N), np.ones(N), np.empty(N)
    g = 0.0
    for i in range(N):
        g += alpha[t1 - 1, i]
    _gamma(sym, alpha, n, 1.0 / g, t1 - 1, keep, gamma, emit, gam)
    for t in range(t1 - 1, t0, -1):
        _emit(sym, Bt, t, e)
        for j in range(N):
            w[j] = e[j] * n[j]
        g = 0.0
        for i in range(N):
            s = 0.0
            for j in range(lo[i], hi[i]):
                s += A[i, j] * w[j]
            n[i] = s
            g += alpha[t - 1, i] * s
        if not g > GMIN:
            return False
        ig = 1.0 / g
        for i in range(N):
            pi_ = alpha[t - 1, i] * ig
            for j in range(lo[i], hi[i]):
                xi[i, j] += pi_ * w[j]
        _gamma(sym, alpha, n, ig, t - 1, keep, gamma, emit, gam)
        c = 0.0
        for i in range(N):
            c += n[i]
        if c < LO or c > HI:
            rc = 1.0 / c
            for i in range(N):
                n[i] *= rc
    for i in range(N):
        start[i] += gam[i]
    return True


@njit(cache=True)
def _loglik_range(sym, Bt, pi, A, starts, lengths, lo, hi, out):
    fpenv = flush_subnormals()
    none = np.empty((0, A.shape[0]))
    row_lo, row_hi = _reach(A)
    for k in range(lo, hi):
        out[k] = _forward(sym, Bt, pi, A, row_lo, row_hi, starts[k], starts[k] + lengths[k],
                          none, False)
    restore_fpenv(fpenv)


# The entry points below repeat the generated modules' (``_kernels_numba._TEMPLATE``)
# on purpose: ``_kernels_numba`` calls either kind of module by these names, and numba
# compiles each module's loops against its own ``_forward`` and ``_backward``.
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
    fpenv = flush_subnormals()
    row_lo, row_hi = _reach(A)
    for k in range(lo, hi):
        t0, t1 = starts[k], starts[k] + lengths[k]
        loglik[k] = _forward(sym, Bt, pi, A, row_lo, row_hi, t0, t1, alpha, True)
        if loglik[k] > -np.inf:
            if not _backward(sym, Bt, A, row_lo, row_hi, t0, t1, alpha, keep, gamma, xi,
                             emit, start):
                loglik[k] = -np.inf
    restore_fpenv(fpenv)


@njit(cache=True, parallel=True)
def posteriors_parallel(sym, Bt, pi, A, starts, lengths, bounds, alpha, keep, gamma,
                        xi, emit, start, loglik):
    for p in prange(bounds.size - 1):
        _posteriors_range(sym, Bt, pi, A, starts, lengths, bounds[p], bounds[p + 1],
                          alpha, keep, gamma, xi[p], emit[p], start[p], loglik)
