"""Compiled forward-backward kernels (numba), one sequence per thread.

The same contract as the array kernels in ``_kernels`` (flat emission likelihoods ``E``
plus a ``Batch``), but each sequence is a plain scaled loop over time (Rabiner's
scaling), compiled, and sequences run in parallel threads. Per-sequence results are
written to separate slots and summed afterwards in a fixed order, so the numbers do not
depend on the thread schedule. Compiled code is cached next to this file after the
first call.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange



def _starts(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


@njit(parallel=True, cache=True)
def _loglik(E, starts, lengths, pi, A):
    S = starts.size
    N = pi.size
    out = np.empty(S)
    for s in prange(S):
        a = np.empty(N)
        b = np.empty(N)
        t0 = starts[s]
        c = 0.0
        for i in range(N):
            a[i] = pi[i] * E[t0, i]
            c += a[i]
        if c <= 0.0:
            out[s] = -np.inf
            continue
        ll = np.log(c)
        for i in range(N):
            a[i] /= c
        for t in range(t0 + 1, t0 + lengths[s]):
            c = 0.0
            for j in range(N):
                acc = 0.0
                for i in range(N):
                    acc += a[i] * A[i, j]
                b[j] = acc * E[t, j]
                c += b[j]
            if c <= 0.0:
                ll = -np.inf
                break
            ll += np.log(c)
            for j in range(N):
                a[j] = b[j] / c
        out[s] = ll
    return out


@njit(parallel=True, cache=True)
def _posteriors(E, starts, lengths, pi, A):
    T, N = E.shape
    S = starts.size
    alpha = np.zeros((T, N))
    scale = np.ones(T)
    gamma = np.zeros((T, N))
    xi = np.zeros((S, N, N))
    loglik = np.empty(S)
    for s in prange(S):
        t0 = starts[s]
        t1 = t0 + lengths[s]
        c = 0.0
        for i in range(N):
            alpha[t0, i] = pi[i] * E[t0, i]
            c += alpha[t0, i]
        ok = c > 0.0
        if ok:
            scale[t0] = c
            for i in range(N):
                alpha[t0, i] /= c
            for t in range(t0 + 1, t1):
                c = 0.0
                for j in range(N):
                    acc = 0.0
                    for i in range(N):
                        acc += alpha[t - 1, i] * A[i, j]
                    alpha[t, j] = acc * E[t, j]
                    c += alpha[t, j]
                if c <= 0.0:
                    ok = False
                    break
                scale[t] = c
                for j in range(N):
                    alpha[t, j] /= c
        if not ok:
            loglik[s] = -np.inf
            continue
        ll = 0.0
        for t in range(t0, t1):
            ll += np.log(scale[t])
        loglik[s] = ll
        # Backward with the forward scales; gamma_t = alpha_hat_t * beta_hat_t.
        beta = np.ones(N)
        nb = np.empty(N)
        w = np.empty(N)
        for i in range(N):
            gamma[t1 - 1, i] = alpha[t1 - 1, i]
        for t in range(t1 - 1, t0, -1):
            for j in range(N):
                w[j] = E[t, j] * beta[j] / scale[t]
            for i in range(N):
                acc = 0.0
                for j in range(N):
                    x = alpha[t - 1, i] * A[i, j] * w[j]
                    xi[s, i, j] += x
                    acc += A[i, j] * w[j]
                nb[i] = acc
            for i in range(N):
                beta[i] = nb[i]
                gamma[t - 1, i] = alpha[t - 1, i] * nb[i]
    return loglik, gamma, xi


def forward_loglik(E, startprob, trans, lengths) -> np.ndarray:
    """Natural-log P(O | lambda) of every sequence, shape (S,), -inf where impossible."""
    lengths = np.asarray(lengths, dtype=np.int64)
    return _loglik(np.ascontiguousarray(E), _starts(lengths), lengths,
                   np.ascontiguousarray(startprob, dtype=np.float64),
                   np.ascontiguousarray(trans, dtype=np.float64))


def posteriors(E, startprob, trans, lengths):
    """``(loglik (S,), gamma (sum T, N), xi_sum (N, N))``, as ``_kernels.posteriors``."""
    lengths = np.asarray(lengths, dtype=np.int64)
    loglik, gamma, xi = _posteriors(
        np.ascontiguousarray(E), _starts(lengths), lengths,
        np.ascontiguousarray(startprob, dtype=np.float64),
        np.ascontiguousarray(trans, dtype=np.float64),
    )
    return loglik, gamma, xi.sum(axis=0)
