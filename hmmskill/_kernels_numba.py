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


@njit(cache=True)
def _sequence_loglik(E, t0, t1, pi, A, band, a, b, scale):
    """Forward pass over E[t0:t1]; a, b are scratch (N,); ``scale`` is unused here.

    Scoring needs only the total, so the forward vector is rescaled only when its sum
    leaves 1e-150..1e150 (its log is added then), not at every step: the same
    Rabiner scaling, done about once per hundred steps. ``band`` (see ``_band``)
    limits each sum to the transitions that can be non-zero.
    """
    N = pi.size
    c = 0.0
    for i in range(N):
        a[i] = pi[i] * E[t0, i]
        c += a[i]
    if c <= 0.0:
        return -np.inf
    ll = np.log(c)
    r = 1.0 / c
    for i in range(N):
        a[i] *= r
    for t in range(t0 + 1, t1):
        c = 0.0
        for j in range(N):
            acc = 0.0
            for i in range(band[0, j], band[1, j]):
                acc += a[i] * A[i, j]
            b[j] = acc * E[t, j]
            c += b[j]
        if c <= 0.0:
            return -np.inf
        if c < 1.0 / _PRODUCT_BOUND or c > _PRODUCT_BOUND:
            ll += np.log(c)
            r = 1.0 / c
            for j in range(N):
                a[j] = b[j] * r
        else:
            for j in range(N):
                a[j] = b[j]
    c = 0.0
    for j in range(N):
        c += a[j]
    return ll + np.log(c)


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
    out, scale = np.empty(starts.size), np.empty(E.shape[0])
    for s in prange(starts.size):
        out[s] = _sequence_loglik(E, starts[s], starts[s] + lengths[s], pi, A, band,
                                  np.empty(pi.size), np.empty(pi.size), scale)
    return out


@njit(cache=True)
def _loglik_serial(E, starts, lengths, pi, A, band):
    out, scale = np.empty(starts.size), np.empty(E.shape[0])
    a, b = np.empty(pi.size), np.empty(pi.size)
    for s in range(starts.size):
        out[s] = _sequence_loglik(E, starts[s], starts[s] + lengths[s], pi, A, band, a, b,
                                  scale)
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
