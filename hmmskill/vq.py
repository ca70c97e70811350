"""Linde-Buzo-Gray vector quantizer: grow a codebook by splitting, refine with Lloyd.

The codebook of paper 000 (Figure 3, "iteratively generates codebooks of size 2^m")
and of paper 001 (section 5.1, "the VQ codebook was produced by LBG algorithm", 256
vectors). Distortion is the mean squared Euclidean distance to the nearest codeword.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.cluster.vq import vq

from hmmskill._estimator import is_int

#: Beyond this many times the codebook's largest coordinate, `encode` finds a row's
#: nearest codeword from the terms of ||x - c||^2 that depend on c, ||c||^2 - 2 x.c: far
#: out, the sum of squared differences that `vq` computes rounds every codeword to the
#: same distance (past about 1e13), and it would return codeword 0 for all of them.
RANGE_LIMIT = 1e8


#: Distances per block in `nearest` (rows x codewords): 1 MB, so a block stays in cache.
BLOCK_DISTANCES = 131_072


def nearest(X: np.ndarray, codebook: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest codeword for each row of X, and the squared distance.

    scipy.cluster.vq.vq on blocks of rows: for 5 or more dimensions vq computes
    ||x||^2 + ||c||^2 - 2 x.c with one GEMM into an (n, k) array and then scans it;
    past a few MB that array leaves the cache, and blocks of `BLOCK_DISTANCES`
    distances halve vq's time at 256 codewords x 35,000 rows (47 -> 20 ms). Each
    distance is one dot product of d terms, whatever the block, so the result is vq's
    on the whole of X (the tests check it). Ties go to the lowest index. vq rather
    than cKDTree: a KD-tree gains little in 16 dimensions (64 ms for a single-threaded
    build + query at that size).
    """
    rows = max(1, BLOCK_DISTANCES // len(codebook))
    blocks = [vq(X[start:start + rows], codebook, check_finite=False)
              for start in range(0, max(len(X), 1), rows)]  # one block if X is empty
    codes = np.concatenate([c for c, _ in blocks]).astype(np.intp)
    dist = np.concatenate([d for _, d in blocks])
    return codes, dist**2


def stage_sizes(n_levels: int) -> list[int]:
    """Codebook sizes after each stage: 1, 2, 4, ..., 2^m, then n_levels if not a power of 2."""
    sizes = [1]
    while 2 * sizes[-1] <= n_levels:
        sizes.append(2 * sizes[-1])
    if sizes[-1] != n_levels:
        sizes.append(n_levels)
    return sizes


@dataclass
class LBG:
    """LBG codebook of `n_levels` codewords (scikit-learn conventions).

    Stage s doubles the codebook (the last stage, for a level count that is not a
    power of two, splits only the cells with the largest total distortion). A split
    keeps the codeword c and adds c + delta, delta a Gaussian direction scaled by
    `split_eps` times the cell's RMS distortion per dimension; keeping c means no
    vector gets farther from its nearest codeword, so the distortion never rises
    from one stage to the next. Each stage then runs Lloyd iterations (assign with
    `nearest`, move each codeword to its cell's centroid) until the relative drop
    (D_prev - D) / D is at most `tol` (`final_tol` in the last stage, when set), or
    `max_iter` iterations. A cell left empty is re-seeded at the vector farthest from
    its centroid in the cell with the largest total distortion; a stage does not end
    while a cell is empty.

    `final_tol` (default None: `tol`) is the last stage's tolerance alone: a tighter
    one refines the finished codebook and leaves the earlier stages as they are.
    Measured at 256 levels on 35,000 16-dim spectra (3 seeds), 1e-4 lowers the
    distortion from 1.013-1.027 to 1.006-1.009 times KMeans(n_init=1)'s, at 1.2-1.5
    times the iterations; Lloyd run to its fixed point still ends 0.4-0.8% above
    KMeans (a local optimum of the splitting, not of the stopping rule).

    Fewer distinct vectors than `n_levels` cannot give `n_levels` non-empty cells:
    `fit` raises ValueError before any work.

    Learned: `codebook_` (n_levels, d); `distortion_` (final); `distortion_history_`
    (final distortion of each stage); `lloyd_history_` (per stage, the distortion
    after each assignment, first entry = right after the split); `stage_sizes_`;
    `counts_` (vectors per cell); `n_iter_` (Lloyd iterations in all).
    An int `random_state` gives the same codebook on every fit; a Generator is
    consumed, so a second fit differs.
    """

    n_levels: int = 256
    tol: float = 1e-3
    max_iter: int = 100
    split_eps: float = 1e-2
    random_state: int | np.random.Generator | None = None
    final_tol: float | None = None

    def __post_init__(self) -> None:
        if not is_int(self.n_levels) or self.n_levels < 1:
            raise ValueError(f"n_levels must be a positive integer, got {self.n_levels!r}")
        if not self.tol >= 0:
            raise ValueError(f"tol must be >= 0, got {self.tol!r}")
        if not is_int(self.max_iter) or self.max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {self.max_iter!r}")
        if self.final_tol is not None and not self.final_tol >= 0:
            raise ValueError(f"final_tol must be >= 0 or None, got {self.final_tol!r}")
        if not self.split_eps > 0:
            raise ValueError(f"split_eps must be > 0, got {self.split_eps!r}")

    def fit(self, X: np.ndarray) -> LBG:
        """Grow and refine the codebook on the rows of X, shape (n, d)."""
        X = _check_vectors(X, "X")
        n_distinct = len(np.unique(X, axis=0))
        if n_distinct < self.n_levels:
            raise ValueError(
                f"X has {n_distinct} distinct vectors, fewer than n_levels={self.n_levels}: "
                "no codebook of that size has every cell non-empty"
            )
        rng = np.random.default_rng(self.random_state)
        self.codebook_ = X.mean(axis=0, keepdims=True)
        self.stage_sizes_ = stage_sizes(self.n_levels)
        self.distortion_history_, self.lloyd_history_ = [], []
        self.n_iter_ = 0
        codes, sq = nearest(X, self.codebook_)
        final_tol = self.tol if self.final_tol is None else self.final_tol
        for stage, size in enumerate(self.stage_sizes_):
            if size > len(self.codebook_):
                self.codebook_ = _split(X, self.codebook_, codes, sq, size, self.split_eps, rng)
                codes, sq = nearest(X, self.codebook_)
            last = stage == len(self.stage_sizes_) - 1
            codes, sq, history = self._lloyd(X, codes, sq, final_tol if last else self.tol)
            self.lloyd_history_.append(np.array(history))
            self.distortion_history_.append(history[-1])
        self.distortion_ = self.distortion_history_[-1]
        self.counts_ = np.bincount(codes, minlength=self.n_levels)
        if not self.counts_.all():
            warnings.warn(
                f"LBG ended with {np.sum(self.counts_ == 0)} empty cells after max_iter="
                f"{self.max_iter} Lloyd iterations in the last stage; raise max_iter",
                RuntimeWarning, stacklevel=2,
            )
        return self

    def _lloyd(self, X, codes, sq, tol):
        """Lloyd iterations from the assignment (codes, sq) of the current codebook."""
        history = [float(sq.mean())]
        for _ in range(self.max_iter):
            self.codebook_ = _centroids(X, codes, self.codebook_)
            codes, sq = nearest(X, self.codebook_)
            history.append(float(sq.mean()))
            self.n_iter_ += 1
            full = np.bincount(codes, minlength=len(self.codebook_)).all()
            previous, current = history[-2], history[-1]
            if full and (current == 0 or previous - current <= tol * current):
                break
        return codes, sq, history

    def encode(self, X: np.ndarray) -> np.ndarray:
        """Index of the nearest codeword for each row of X, shape (n,).

        A row more than `RANGE_LIMIT` times the codebook's largest coordinate (a model
        that diverges, say) gets its nearest codeword from ||c||^2 - 2 x.c, which stays
        exact where the full distance rounds (see `RANGE_LIMIT`).
        """
        if not hasattr(self, "codebook_"):
            raise RuntimeError("LBG is not fitted: call fit(X) first")
        X = _check_vectors(X, "X")
        if X.shape[1] != self.codebook_.shape[1]:
            raise ValueError(
                f"X has {X.shape[1]} columns, the codebook {self.codebook_.shape[1]}"
            )
        codebook = self.codebook_
        far = np.abs(X).max(axis=1) > RANGE_LIMIT * np.abs(codebook).max()
        if not far.any():
            return nearest(X, codebook)[0]
        codes = np.empty(len(X), dtype=np.intp)
        codes[~far] = nearest(X[~far], codebook)[0]
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is the error below
            terms = (codebook**2).sum(axis=1) - 2 * X[far] @ codebook.T
        if not np.isfinite(terms).all():
            row = np.flatnonzero(far)[np.flatnonzero(~np.isfinite(terms).all(axis=1))[0]]
            raise ValueError(f"row {row} of X (values up to {np.abs(X[row]).max():.3g}) "
                             "overflows its distance to the codebook")
        codes[far] = np.argmin(terms, axis=1)
        return codes


def _check_vectors(X, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] == 0:
        raise ValueError(f"{name} must be a non-empty (n, d) array, got shape {X.shape}")
    bad = np.argwhere(~np.isfinite(X))
    if len(bad):
        raise ValueError(f"{name} has a non-finite value at row {bad[0][0]}, column {bad[0][1]}")
    return np.ascontiguousarray(X)


def _cell_distortion(codes, sq, n_cells):
    return np.bincount(codes, weights=sq, minlength=n_cells)


def _split(X, codebook, codes, sq, size, split_eps, rng):
    """Add `size - len(codebook)` codewords by splitting the most distorted cells."""
    n_cells, d = codebook.shape
    total = _cell_distortion(codes, sq, n_cells)
    count = np.bincount(codes, minlength=n_cells)
    cells = np.argsort(-total, kind="stable")[: size - n_cells]
    rms = np.sqrt(total[cells] / np.maximum(count[cells], 1) / d)
    delta = split_eps * rms[:, None] * rng.standard_normal((len(cells), d))
    return np.vstack([codebook, codebook[cells] + delta])


def _centroids(X, codes, codebook):
    """Centroid of each cell; an empty cell is re-seeded inside the most distorted one."""
    n_cells = len(codebook)
    count = np.bincount(codes, minlength=n_cells)
    # One sparse (cells x vectors) product: each cell's sum in the order of the rows, as
    # d bincounts would add them (the same numbers), in a third of their time.
    member = sparse.csr_matrix((np.ones(len(codes)), (codes, np.arange(len(codes)))),
                               shape=(n_cells, len(codes)))
    sums = member @ X
    filled = count > 0
    new = codebook.copy()
    new[filled] = sums[filled] / count[filled, None]
    empty = np.flatnonzero(~filled)
    if len(empty):
        # Errors against the new centroids, so a re-seeded vector is the one the
        # centroid update serves worst; zeroing it keeps it from being chosen twice.
        err = ((X - new[codes]) ** 2).sum(axis=1)
        total = _cell_distortion(codes, err, n_cells)
        for cell in empty:
            worst = np.argmax(total)
            members = np.flatnonzero(codes == worst)
            far = members[np.argmax(err[members])]
            new[cell] = X[far]
            total[worst] -= err[far]
            err[far] = 0.0
    return new
