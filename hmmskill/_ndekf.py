"""Node-decoupled extended Kalman filter (NDEKF) training of new cascade units (numba).

Puskorius and Feldkamp (1991) decouple the EKF by node: each node's incoming weights
form one group with its own covariance, and the groups couple only through the shared
``m x m`` innovation matrix. Nechyba and Xu (1997) use it to train the newest unit of a
cascade network with the output weights, earlier units frozen. Each kernel call here
trains a batch of such candidate networks, one after another, all on the same sequence
of samples. For group ``i`` with Jacobian ``psi_i = dy/dw_i`` (``n_i x m``)::

    A   = (R + sum_i psi_i^T P_i psi_i)^-1
    K_i = P_i psi_i A
    w_i <- w_i + K_i (y_target - y)
    P_i <- P_i - K_i psi_i^T P_i + Q_i

with ``R = r I`` and ``Q_i = q I``. Every group belongs to a single node, so every
``psi_i`` has rank one: the hidden unit's is ``g v^T`` (``g`` its input row, ``v_k`` the
output weight from the unit times ``f'(a)``), output ``k``'s is ``phi e_k^T`` (``phi``
the output layer's input row). So ``A^-1`` is a diagonal plus a rank-one matrix
(inverted by Sherman-Morrison, for any number of outputs), and each update of ``P_i``
is a rank-one downdate ``t t^T``, written with ``t = sqrt(s) P_i g`` so that a
symmetric ``P_i`` stays exactly symmetric. A step costs ``O(n_i^2)`` per group, and
reads each ``P_i`` once: the downdate is fused with the next sample's ``P_i g`` (its
cost measured: docs/notebook/cascade.md). That pass takes
rows four at a time, on a copy of ``P_i`` with a fixed row stride, so each entry of
``P_i g`` is loaded and stored once per four rows; it still adds the rows' terms one
after another, so the results equal row-at-a-time code's bit for bit. Candidates run
one after another on one thread, each one's covariances staying in cache; compiled
code is cached next to this file after the first call.

Weight layout (arrays only; the estimator lives in :mod:`hmmskill.cascade`): the
hidden unit's input row is ``g = [features, 1]`` (``n_h`` entries), the output layer's
``phi = [features, z, 1]`` (``n_h + 1``), ``z = f(w_h . g)`` the unit's output.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["ACTIVATION_CODES", "activate", "ndekf_train"]

ACTIVATION_CODES: dict[str, int] = {
    "sigmoid": 0, "tanh": 1, "gaussian": 2, "sine": 3, "cosine": 4, "bessel": 5,
}
"""Activation names (those of :data:`hmmskill.cascade.ACTIVATIONS`) to kernel codes."""


@njit(cache=True, inline="always")
def _bessel_j0_j1(x):
    """``J0(x)`` and ``J1(x)`` to about 5e-9 (the classic rational fits below 8 and
    asymptotic forms above; the tests check them against scipy).

    Training only needs the value and slope approximately; the network's own outputs
    use scipy's j0.
    """
    ax = abs(x)
    if ax < 8.0:
        y = x * x
        j0 = (57568490574.0 + y * (-13362590354.0 + y * (651619640.7 + y * (
            -11214424.18 + y * (77392.33017 + y * -184.9052456))))) / (
            57568490411.0 + y * (1029532985.0 + y * (9494680.718 + y * (
                59272.64853 + y * (267.8532712 + y)))))
        j1 = x * (72362614232.0 + y * (-7895059235.0 + y * (242396853.1 + y * (
            -2972611.439 + y * (15704.48260 + y * -30.16036606))))) / (
            144725228442.0 + y * (2300535178.0 + y * (18583304.74 + y * (
                99447.43394 + y * (376.9991397 + y)))))
        return j0, j1
    z = 8.0 / ax
    y = z * z
    root = math.sqrt(0.636619772 / ax)
    x0 = ax - 0.785398164
    p0 = 1.0 + y * (-0.1098628627e-2 + y * (0.2734510407e-4 + y * (
        -0.2073370639e-5 + y * 0.2093887211e-6)))
    q0 = -0.1562499995e-1 + y * (0.1430488765e-3 + y * (-0.6911147651e-5 + y * (
        0.7621095161e-6 - y * 0.934935152e-7)))
    x1 = ax - 2.356194491
    p1 = 1.0 + y * (0.183105e-2 + y * (-0.3516396496e-4 + y * (
        0.2457520174e-5 + y * -0.240337019e-6)))
    q1 = 0.04687499995 + y * (-0.2002690873e-3 + y * (0.8449199096e-5 + y * (
        -0.88228987e-6 + y * 0.105787412e-6)))
    j0 = root * (math.cos(x0) * p0 - z * math.sin(x0) * q0)
    j1 = root * (math.cos(x1) * p1 - z * math.sin(x1) * q1)
    return j0, (-j1 if x < 0.0 else j1)


@njit(cache=True, inline="always")
def _activate(code, a):
    """``f(a)`` and ``f'(a)`` of the activation with kernel code ``code``."""
    if code == 0:
        if a >= 0.0:
            f = 1.0 / (1.0 + math.exp(-a))
        else:
            e = math.exp(a)
            f = e / (1.0 + e)
        return f, f * (1.0 - f)
    if code == 1:
        f = math.tanh(a)
        return f, 1.0 - f * f
    if code == 2:
        f = math.exp(-a * a)
        return f, -2.0 * a * f
    if code == 3:
        return math.sin(a), math.cos(a)
    if code == 4:
        return math.cos(a), -math.sin(a)
    j0, j1 = _bessel_j0_j1(a)
    return j0, -j1


@njit(cache=True)
def activate(code, a):
    """The kernel's ``f`` and ``f'`` on an array ``a`` (for tests against the estimator)."""
    f = np.empty_like(a)
    fp = np.empty_like(a)
    for i in range(a.size):
        f.flat[i], fp.flat[i] = _activate(code, a.flat[i])
    return f, fp


@njit(cache=True, inline="always")
def _symmetric_matvec(P, x, out):
    """``out <- P x`` for a symmetric ``P``, as a sum of its rows."""
    n = x.size
    for j in range(n):
        out[j] = 0.0
    for i in range(n):
        xi = x[i]
        row = P[i]
        for j in range(n):
            out[j] += xi * row[j]


_W = 136
"""Row stride of the kernel's working copies of the covariances. A constant lets the
compiler prove that the rows of a block never overlap; with the array's own stride it
checks at run time instead, hoists that check out of the row loop, where it always
fails, and runs the blocked loop unvectorized. Groups of more than ``_W`` weights keep
their own stride and go one row at a time."""


@njit(cache=True, inline="always")
def _downdate_matvec(P, t, q, x, out):
    """``P <- P - t t^T + q I``, then ``out <- P x``, in one pass over ``P``.

    Each entry changes by ``t_i t_j``, the same product as its mirror, so a symmetric
    P stays exactly symmetric. Fusing the next sample's product into the update reads
    P once per step instead of twice. ``P`` is the leading ``n x n`` block of a
    C-contiguous array whose rows are ``_W`` long (or longer, if ``n > _W``).

    Rows go four at a time, so each ``out[j]`` is loaded and stored once per block; it
    still adds the rows' terms one after another in ascending order, as row-at-a-time
    code would. The block's four diagonal columns, where ``q`` enters right after the
    row's own term, are summed again in that order afterwards.
    """
    n = t.size
    for j in range(n):
        out[j] = 0.0
    # Rows longer than _W (n > _W) all take the row-at-a-time loop below.
    nb = n - n % 4 if P.shape[1] == _W else 0
    f = P.reshape(P.size)  # row i + k of a block starts at (i + k) * _W
    for i in range(0, nb, 4):
        t0, t1, t2, t3 = t[i], t[i + 1], t[i + 2], t[i + 3]
        x0, x1, x2, x3 = x[i], x[i + 1], x[i + 2], x[i + 3]
        before = (out[i], out[i + 1], out[i + 2], out[i + 3])
        b = i * _W
        for j in range(n):
            tj = t[j]
            p0 = f[b + j] - t0 * tj
            p1 = f[b + _W + j] - t1 * tj
            p2 = f[b + 2 * _W + j] - t2 * tj
            p3 = f[b + 3 * _W + j] - t3 * tj
            f[b + j] = p0
            f[b + _W + j] = p1
            f[b + 2 * _W + j] = p2
            f[b + 3 * _W + j] = p3
            out[j] = out[j] + x0 * p0 + x1 * p1 + x2 * p2 + x3 * p3
        for c in range(4):
            acc = before[c]
            for k in range(4):
                xk = x[i + k]
                acc += xk * P[i + k, i + c]
                if k == c:
                    acc += q * xk
            out[i + c] = acc
        for c in range(4):
            P[i + c, i + c] += q
    for i in range(nb, n):
        ti = t[i]
        xi = x[i]
        row = P[i]
        for j in range(n):
            p = row[j] - ti * t[j]
            row[j] = p
            out[j] += xi * p
        row[i] += q
        out[i] += q * xi


@njit(cache=True, inline="always")
def _unit_input(design, row, wh, code, n_h, d, phi):
    """The unit's output and slope on data row ``row``; fills ``phi = [features, z, 1]``."""
    g = design[row]
    a = 0.0
    for i in range(n_h):
        a += wh[i] * g[i]
    z, fp = _activate(code, a)
    for i in range(d):
        phi[i] = g[i]
    phi[d] = z
    phi[d + 1] = 1.0
    return fp


@njit(cache=True)
def ndekf_train(design, targets, order, codes, w_hidden, w_out, P_hidden, P_out, r, q):
    """Train candidate networks in place by NDEKF on the rows ``order`` of the data.

    ``design`` (n, n_h): hidden-unit inputs ``[features, 1]``; ``targets`` (n, m);
    ``order``: row indices, presented one at a time in this order (every epoch
    concatenated). Per candidate ``c`` (``C`` of them): ``codes[c]`` its activation,
    ``w_hidden[c]`` (n_h) its input weights, ``w_out[c]`` (m, n_h + 1) the output
    weights on ``[features, z, 1]``, ``P_hidden[c]`` (n_h, n_h) and ``P_out[c]``
    (m, n_h + 1, n_h + 1) their covariances (symmetric positive definite). ``r`` and
    ``q`` scale R and Q. Returns the sum of squared prior errors ``|y_target - y|^2``
    over the presented samples, per candidate (C,).
    """
    n_c, n_h = w_hidden.shape
    m = targets.shape[1]
    n_o = n_h + 1
    d = n_h - 1  # features; the last design column is the constant 1
    sse = np.zeros(n_c)
    if order.size == 0:
        return sse
    phi = np.empty(n_o)
    u_h = np.empty(n_h)
    t_h = np.empty(n_h)
    u_o = np.empty((m, n_o))
    t_o = np.empty((m, n_o))
    c_o = np.empty(m)
    v = np.empty(m)
    err = np.empty(m)
    dv = np.empty(m)
    a_e = np.empty(m)
    a_kk = np.empty(m)
    # Working copies of each candidate's covariances, rows _W long (see _W).
    Ph = np.zeros((n_h, max(n_h, _W)))
    Po = np.zeros((m, n_o, max(n_o, _W)))
    for c in range(n_c):
        code = codes[c]
        wh = w_hidden[c]
        wo = w_out[c]
        Ph[:, :n_h] = P_hidden[c]
        Po[:, :, :n_o] = P_out[c]
        fp = _unit_input(design, order[0], wh, code, n_h, d, phi)
        _symmetric_matvec(P_hidden[c], design[order[0]], u_h)
        for k in range(m):
            _symmetric_matvec(P_out[c, k], phi, u_o[k])
        for t in range(order.size):
            row = order[t]
            g = design[row]
            # On entry: phi, fp and u = P g, P phi at this sample and current weights.
            # Prior output error, the Jacobian factors, g^T P g and phi^T P_k phi. Each
            # sum runs in index order; independent ones share a loop so that their
            # latencies overlap.
            gh = 0.0
            for k in range(m):
                y = 0.0
                ck = 0.0
                for i in range(n_h):
                    y += wo[k, i] * phi[i]
                    ck += u_o[k, i] * phi[i]
                    if k == 0:
                        gh += u_h[i] * g[i]
                y += wo[k, n_h] * phi[n_h]
                ck += u_o[k, n_h] * phi[n_h]
                err[k] = targets[row, k] - y
                sse[c] += err[k] * err[k]
                v[k] = wo[k, d] * fp
                c_o[k] = ck
            # A = (D + gh v v^T)^-1, D = diag(r + c_k), by Sherman-Morrison; the
            # updates need A e, v^T A e, v^T A v and diag(A).
            denom = 1.0
            dv_e = 0.0
            dv_v = 0.0
            for k in range(m):
                dv[k] = v[k] / (r + c_o[k])
                denom += gh * v[k] * dv[k]
                dv_e += dv[k] * err[k]
                dv_v += dv[k] * v[k]
            v_a_e = 0.0
            v_a_v = 0.0
            for k in range(m):
                a_e[k] = err[k] / (r + c_o[k]) - gh * dv[k] * dv_e / denom
                a_kk[k] = 1.0 / (r + c_o[k]) - gh * dv[k] * dv[k] / denom
                v_a_e += v[k] * a_e[k]
                v_a_v += v[k] * (dv[k] - gh * dv[k] * dv_v / denom)
            # Hidden group: K = u_h (A v)^T, so dw = u_h v^T A e and
            # K psi^T P = (v^T A v) u_h u_h^T. Output k: K = u_k A[k, :], so
            # dw = u_k (A e)_k and K psi^T P = A[k, k] u_k u_k^T.
            root = math.sqrt(max(v_a_v, 0.0))
            for i in range(n_h):
                wh[i] += u_h[i] * v_a_e
                t_h[i] = u_h[i] * root
            for k in range(m):
                root = math.sqrt(max(a_kk[k], 0.0))
                for i in range(n_o):
                    wo[k, i] += u_o[k, i] * a_e[k]
                    t_o[k, i] = u_o[k, i] * root
            if t + 1 < order.size:
                # The next sample's inputs use the updated weights; its P products
                # come out of the covariance updates.
                fp = _unit_input(design, order[t + 1], wh, code, n_h, d, phi)
                _downdate_matvec(Ph, t_h, q, design[order[t + 1]], u_h)
                for k in range(m):
                    _downdate_matvec(Po[k], t_o[k], q, phi, u_o[k])
            else:
                _downdate_matvec(Ph, t_h, q, g, u_h)
                for k in range(m):
                    _downdate_matvec(Po[k], t_o[k], q, phi, u_o[k])
        P_hidden[c] = Ph[:, :n_h]
        P_out[c] = Po[:, :, :n_o]
    return sse
