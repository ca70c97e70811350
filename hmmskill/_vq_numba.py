"""Compiled nearest-codeword search that looks only at a vector's neighbouring codewords.

For LBG's optional refinement (`shift_rounds`, `final_tol`), where the codebook is
finished and a Lloyd iteration moves few vectors. If codeword j is at least twice as
far from codeword a as a vector x is (||c_j - c_a|| >= 2 ||x - c_a||), then by the
triangle inequality x is no closer to c_j than to c_a (Elkan 2003, lemma 1). So, from
a starting guess a for each vector (its previous codeword), only the codewords within
2 ||x - c_a|| of c_a can be nearer; they are read from the codewords sorted by their
distance from c_a. Measured at 256 codewords on the benchmark's spectra: about 7
distances per vector instead of 256.

The radius is widened by `MARGIN` so that rounding in the computed distances (a
relative d eps) cannot drop a codeword that is as near: the result is the nearest
codeword by these sums of squared differences, ties to the lowest index, whatever the
guess (the tests check it against brute force).
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: Relative widening of the search radius (computed distances err by about d eps).
MARGIN = 1e-9


@nb.njit(cache=True, inline="always")
def _sq_dist(A, i, B, j):
    total = 0.0
    for k in range(A.shape[1]):
        diff = A[i, k] - B[j, k]
        total += diff * diff
    return total


@nb.njit(cache=True)
def _neighbours(codebook):
    """Distances between codewords, and each codeword's others sorted by distance."""
    n = codebook.shape[0]
    between = np.empty((n, n))
    for a in range(n):
        for j in range(n):
            between[a, j] = np.sqrt(_sq_dist(codebook, a, codebook, j))
    order = np.empty((n, n), dtype=np.intp)
    for a in range(n):
        order[a] = np.argsort(between[a], kind="mergesort")
    return between, order


@nb.njit(cache=True)
def nearest_from(X, codebook, guess):
    """Nearest codeword of each row of X, and its squared distance, from a guess of it."""
    between, order = _neighbours(codebook)
    n, k = X.shape[0], codebook.shape[0]
    codes = np.empty(n, dtype=np.intp)
    sq = np.empty(n)
    for i in range(n):
        a = guess[i]
        best, best_sq = a, _sq_dist(X, i, codebook, a)
        radius = 2.0 * np.sqrt(best_sq) * (1.0 + MARGIN)
        for t in range(k):
            j = order[a, t]
            if between[a, j] > radius:
                break
            if j == a:
                continue
            s = _sq_dist(X, i, codebook, j)
            if s < best_sq or (s == best_sq and j < best):
                best, best_sq = j, s
        codes[i], sq[i] = best, best_sq
    return codes, sq


@nb.njit(cache=True)
def second_nearest_sq(X, codebook, codes):
    """Squared distance from each row to its second-nearest codeword (codes: the nearest).

    By the triangle inequality ||x - c_j|| >= ||c_j - c_a|| - ||x - c_a||, so the scan
    of c_a's neighbours stops once that bound passes the second-nearest found.
    """
    between, order = _neighbours(codebook)
    n, k = X.shape[0], codebook.shape[0]
    out = np.full(n, np.inf)
    for i in range(n):
        a = codes[i]
        u = np.sqrt(_sq_dist(X, i, codebook, a))
        second = np.inf
        for t in range(k):
            j = order[a, t]
            if j == a:
                continue
            if (between[a, j] - u) * (1.0 - MARGIN) > second:
                break
            second = min(second, np.sqrt(_sq_dist(X, i, codebook, j)))
        out[i] = second * second
    return out


@nb.njit(cache=True)
def split_cells(X, codes, n_cells, steps):
    """Each cell split in two: from +-0.8 sd along its principal axis (the two halves'
    means for a Gaussian), then `steps` 2-means steps. Returns the two centres per
    cell, the cell's distortion after the split, and whether it could be split (at
    least two distinct vectors on either side)."""
    d = X.shape[1]
    members = np.argsort(codes, kind="mergesort")
    starts = np.zeros(n_cells + 1, dtype=np.intp)
    for i in range(codes.shape[0]):
        starts[codes[i] + 1] += 1
    starts = np.cumsum(starts)
    halves = np.zeros((n_cells, 2, d))
    after = np.full(n_cells, np.inf)
    ok = np.zeros(n_cells, dtype=np.bool_)
    for cell in range(n_cells):
        P = X[members[starts[cell]:starts[cell + 1]]]
        m = P.shape[0]
        if m < 2:
            continue
        centre = np.zeros(d)
        for r in range(m):
            centre += P[r]
        centre /= m
        dev = P - centre
        variances, axes = np.linalg.eigh(dev.T @ dev / (m - 1))
        if not variances[-1] > 0:
            continue
        step = 0.8 * np.sqrt(variances[-1]) * axes[:, -1]
        c0, c1 = centre - step, centre + step
        side = np.zeros(m, dtype=np.bool_)
        split = True
        for _ in range(steps + 1):
            n1 = 0
            for r in range(m):
                d0 = 0.0
                d1 = 0.0
                for q in range(d):
                    d0 += (P[r, q] - c0[q]) ** 2
                    d1 += (P[r, q] - c1[q]) ** 2
                side[r] = d1 < d0
                n1 += side[r]
            if n1 == 0 or n1 == m:
                split = False
                break
            if _ == steps:
                break
            c0, c1 = np.zeros(d), np.zeros(d)
            for r in range(m):
                if side[r]:
                    c1 += P[r]
                else:
                    c0 += P[r]
            c0 /= m - n1
            c1 /= n1
        if not split:
            continue
        total = 0.0
        for r in range(m):
            c = c1 if side[r] else c0
            for q in range(d):
                total += (P[r, q] - c[q]) ** 2
        halves[cell, 0], halves[cell, 1] = c0, c1
        after[cell], ok[cell] = total, True
    return halves, after, ok
