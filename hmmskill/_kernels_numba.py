"""Compiled forward-backward kernels (numba), one sequence per thread.

The same contract as the array kernels in ``_kernels`` (flat emission likelihoods ``E``
plus a ``Batch``), but each sequence is a plain scaled loop over time (Rabiner's
scaling), compiled; with ``parallel=True`` sequences run on numba's threads (a single
sequence runs without the thread pool, which it could not use). Serial is the default:
on a machine whose cores are busy (a sweep running jobs side by side, say) waking the
thread pool costs more than it saves; the benchmark study measures both. Per-sequence results are
written to separate slots and summed afterwards in a fixed order, so the numbers do not
depend on the thread schedule. Compiled code is cached next to this file after the
first call.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


def _starts(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


# Beyond these bounds a running product of scales may leave the normal range.
_PRODUCT_BOUND = 1e150


@njit(cache=True)
def _sum_logs(scale, t0, t1):
    """``sum(log(scale[t0:t1]))``, taking a log only once per hundreds of steps.

    The scales are multiplied into a running product whose log is taken when it nears
    the ends of the float range (a scale that is itself extreme is logged alone), so
    neither factor leaves 1e-150..1e150 and the product never under- or overflows.
    One log per step cost the forward pass about a tenth of its time.
    """
    ll, prod = 0.0, 1.0
    for t in range(t0, t1):
        c = scale[t]
        if c < 1.0 / _PRODUCT_BOUND or c > _PRODUCT_BOUND:
            ll += np.log(c)
            continue
        prod *= c
        if prod < 1.0 / _PRODUCT_BOUND or prod > _PRODUCT_BOUND:
            ll += np.log(prod)
            prod = 1.0
    return ll + np.log(prod)


@njit(cache=True, inline="always")
def _forward_start(E, t0, pi, a):
    """Normalized forward vector at t0 into ``a``; returns log of the scale (-inf if 0)."""
    c = 0.0
    for i in range(pi.size):
        a[i] = pi[i] * E[t0, i]
        c += a[i]
    if c <= 0.0:
        return -np.inf
    r = 1.0 / c
    for i in range(pi.size):
        a[i] *= r
    return np.log(c)


@njit(cache=True, inline="always")
def _forward_step(E, t, A, band, a, b):
    """One forward step from ``a`` into ``b`` (unnormalized); returns the sum of ``b``."""
    c = 0.0
    for j in range(a.size):
        acc = 0.0
        for i in range(band[0, j], band[1, j]):
            acc += a[i] * A[i, j]
        b[j] = acc * E[t, j]
        c += b[j]
    return c


@njit(cache=True, inline="always")
def _forward_carry(a, b, c, ll):
    """Move ``b`` into ``a``, rescaling only when its sum ``c`` leaves the safe range."""
    if c < 1.0 / _PRODUCT_BOUND or c > _PRODUCT_BOUND:
        r = 1.0 / c
        for j in range(a.size):
            a[j] = b[j] * r
        return ll + np.log(c)
    for j in range(a.size):
        a[j] = b[j]
    return ll


@njit(cache=True, inline="always")
def _forward_finish(a, ll):
    c = 0.0
    for j in range(a.size):
        c += a[j]
    return ll + np.log(c)


@njit(cache=True)
def _forward_rest(E, t_from, t_to, A, band, a, b, ll):
    """Advance a live forward vector over E[t_from:t_to]; returns log P (or -inf)."""
    for t in range(t_from, t_to):
        c = _forward_step(E, t, A, band, a, b)
        if c <= 0.0:
            return -np.inf
        ll = _forward_carry(a, b, c, ll)
    return _forward_finish(a, ll)


@njit(cache=True)
def _sequence_loglik(E, t0, t1, pi, A, band, a, b):
    """Forward pass over E[t0:t1] (a, b: scratch (N,)); returns log P(O | lambda).

    Scoring needs only the total, so the forward vector is rescaled only when its sum
    leaves 1e-150..1e150 (its log is added then), not at every step: Rabiner's scaling,
    done about once per hundred steps. ``band`` (see ``_band``) limits each sum to the
    transitions that can be non-zero.
    """
    ll = _forward_start(E, t0, pi, a)
    if ll == -np.inf:
        return ll
    return _forward_rest(E, t0 + 1, t1, A, band, a, b, ll)


@njit(cache=True)
def _pair_loglik(E, t0, n0, u0, m0, pi, A, band, a, b, a2, b2):
    """Two sequences (E[t0:t0+n0], E[u0:u0+m0]) advanced in one loop, then the longer
    one alone. Their recursions are independent, so interleaving them lets the CPU
    overlap the two chains of dependent multiply-adds: about 1.4x the single speed.
    """
    ll = _forward_start(E, t0, pi, a)
    ll2 = _forward_start(E, u0, pi, a2)
    N = pi.size
    common = min(n0, m0)
    k = 1
    while k < common and ll > -np.inf and ll2 > -np.inf:
        # Both recursions in the same inner loop: two independent chains to overlap.
        c = 0.0
        c2 = 0.0
        for j in range(N):
            acc = 0.0
            acc2 = 0.0
            for i in range(band[0, j], band[1, j]):
                acc += a[i] * A[i, j]
                acc2 += a2[i] * A[i, j]
            b[j] = acc * E[t0 + k, j]
            b2[j] = acc2 * E[u0 + k, j]
            c += b[j]
            c2 += b2[j]
        ll = _forward_carry(a, b, c, ll) if c > 0.0 else -np.inf
        ll2 = _forward_carry(a2, b2, c2, ll2) if c2 > 0.0 else -np.inf
        k += 1
    if ll > -np.inf:
        ll = _forward_rest(E, t0 + k, t0 + n0, A, band, a, b, ll)
    if ll2 > -np.inf:
        ll2 = _forward_rest(E, u0 + k, u0 + m0, A, band, a2, b2, ll2)
    return ll, ll2


@njit(cache=True)
def _sequence_posteriors(E, t0, t1, pi, A, band, alpha, scale, gamma, xi):
    """Forward-backward over E[t0:t1]: fills alpha, scale, gamma and xi (N, N) in place.

    Returns log P(O | lambda), -inf (gamma and xi left zero) if the model cannot
    produce the sequence.
    """
    N = pi.size
    c = 0.0
    for i in range(N):
        alpha[t0, i] = pi[i] * E[t0, i]
        c += alpha[t0, i]
    if c <= 0.0:
        return -np.inf
    scale[t0] = c
    for i in range(N):
        alpha[t0, i] /= c
    for t in range(t0 + 1, t1):
        c = 0.0
        for j in range(N):
            acc = 0.0
            for i in range(band[0, j], band[1, j]):
                acc += alpha[t - 1, i] * A[i, j]
            alpha[t, j] = acc * E[t, j]
            c += alpha[t, j]
        if c <= 0.0:
            return -np.inf
        scale[t] = c
        r = 1.0 / c
        for j in range(N):
            alpha[t, j] *= r
    ll = _sum_logs(scale, t0, t1)
    # Backward with the forward scales, so gamma_t = alpha_hat_t * beta_hat_t. The
    # transition counts sum alpha_{t-1, i} w_t[j] and take the factor A[i, j] once at
    # the end: xi_t[i, j] = alpha_{t-1, i} A[i, j] w_t[j].
    beta = np.ones(N)
    w = np.empty(N)
    outer = np.zeros((N, N))
    for i in range(N):
        gamma[t1 - 1, i] = alpha[t1 - 1, i]
    for t in range(t1 - 1, t0, -1):
        r = 1.0 / scale[t]
        for j in range(N):
            w[j] = E[t, j] * beta[j] * r
        for i in range(N):
            a = alpha[t - 1, i]
            acc = 0.0
            for j in range(band[2, i], band[3, i]):
                outer[i, j] += a * w[j]
                acc += A[i, j] * w[j]
            beta[i] = acc
            gamma[t - 1, i] = a * acc
    for i in range(N):
        for j in range(N):
            xi[i, j] = A[i, j] * outer[i, j]
    return ll


# Two drivers each: threads pay off only with several sequences; one sequence in a
# parallel region only adds the cost of waking the pool (tens of milliseconds when
# the cores are busy with other processes).
@njit(parallel=True, cache=True)
def _loglik_parallel(E, starts, lengths, pi, A, band):
    out = np.empty(starts.size)
    for s in prange(starts.size):
        out[s] = _sequence_loglik(E, starts[s], starts[s] + lengths[s], pi, A, band,
                                  np.empty(pi.size), np.empty(pi.size))
    return out


@njit(cache=True)
def _loglik_serial(E, starts, lengths, pi, A, band):
    N = pi.size
    out = np.empty(starts.size)
    a, b, a2, b2 = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
    for s in range(0, starts.size - 1, 2):
        out[s], out[s + 1] = _pair_loglik(E, starts[s], lengths[s], starts[s + 1],
                                          lengths[s + 1], pi, A, band, a, b, a2, b2)
    if starts.size % 2:
        s = starts.size - 1
        out[s] = _sequence_loglik(E, starts[s], starts[s] + lengths[s], pi, A, band, a, b)
    return out


@njit(parallel=True, cache=True)
def _posteriors_parallel(E, starts, lengths, pi, A, band):
    T, N = E.shape
    alpha, scale, gamma = np.empty((T, N)), np.ones(T), np.zeros((T, N))
    xi, loglik = np.zeros((starts.size, N, N)), np.empty(starts.size)
    for s in prange(starts.size):
        loglik[s] = _sequence_posteriors(E, starts[s], starts[s] + lengths[s], pi, A,
                                         band, alpha, scale, gamma, xi[s])
    return loglik, gamma, xi


@njit(cache=True)
def _posteriors_serial(E, starts, lengths, pi, A, band):
    T, N = E.shape
    alpha, scale, gamma = np.empty((T, N)), np.ones(T), np.zeros((T, N))
    xi, loglik = np.zeros((starts.size, N, N)), np.empty(starts.size)
    for s in range(starts.size):
        loglik[s] = _sequence_posteriors(E, starts[s], starts[s] + lengths[s], pi, A,
                                         band, alpha, scale, gamma, xi[s])
    return loglik, gamma, xi


def _band(trans: np.ndarray) -> np.ndarray:
    """Where transitions can be non-zero, as index ranges the kernels loop over.

    Rows 0-1: for each column j, rows [lo, hi) holding every non-zero A[i, j]; rows 2-3:
    for each row i, the columns. A left-right model's zeros are exact and stay so in
    training, so skipping them changes no number; for Bakis with jumps of 2 it halves
    the work of every step. An ergodic model's band is everything.
    """
    nonzero = trans != 0
    N = trans.shape[0]
    band = np.zeros((4, N), dtype=np.int64)
    for lo, hi, mask in ((0, 1, nonzero.T), (2, 3, nonzero)):  # by column, then by row
        some = mask.any(axis=1)
        band[lo] = np.where(some, mask.argmax(axis=1), 0)
        band[hi] = np.where(some, N - mask[:, ::-1].argmax(axis=1), 0)
    return band


def _arrays(E, startprob, trans, lengths):
    lengths = np.asarray(lengths, dtype=np.int64)
    trans = np.ascontiguousarray(trans, dtype=np.float64)
    return (np.ascontiguousarray(E), _starts(lengths), lengths,
            np.ascontiguousarray(startprob, dtype=np.float64), trans, _band(trans))


def forward_loglik(E, startprob, trans, lengths, parallel: bool = False) -> np.ndarray:
    """Natural-log P(O | lambda) of every sequence, shape (S,), -inf where impossible.

    ``parallel``: sequences on numba's threads (worth it on idle cores only).
    """
    args = _arrays(E, startprob, trans, lengths)
    return (_loglik_parallel if parallel and args[2].size > 1 else _loglik_serial)(*args)


def posteriors(E, startprob, trans, lengths, parallel: bool = False):
    """``(loglik (S,), gamma (sum T, N), xi_sum (N, N))``, as ``_kernels.posteriors``."""
    args = _arrays(E, startprob, trans, lengths)
    kernel = _posteriors_parallel if parallel and args[2].size > 1 else _posteriors_serial
    loglik, gamma, xi = kernel(*args)
    return loglik, gamma, xi.sum(axis=0)
