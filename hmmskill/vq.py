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

from hmmskill._estimator import is_int, not_fitted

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
    distances about halve vq's time at 256 codewords x 35,000 rows (measured:
    docs/notebook/kernels.md). The codes
    and distances are vq's on the whole of X to rounding: the GEMM may sum a dot
    product in another order for another block shape, so a code may differ only
    between codewords equally near to rounding (the tests check it). Ties go to the
    lowest index. vq rather than cKDTree: a KD-tree gains little in 16 dimensions (its
    build and query were slower at that size).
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
    (D_prev - D) / D is at most `tol`, or `max_iter` iterations. A cell left empty is
    re-seeded at the vector farthest from its centroid in the cell with the largest
    total distortion; a stage does not end while a cell is empty.

    Two options refine the finished codebook; they leave every stage as it is (and
    the defaults, None and 0, leave the codebook as the stages made it):

    - `shift_rounds` moves codewords out of the stages' local optimum, as the enhanced
      LBG of Patanè and Russo (2001) does, simplified. In a round, each cell's gain
      (the distortion it loses when split in two by a few 2-means steps along its
      principal axis) is paired, largest first, with the smallest cost of another
      cell (the distortion its vectors add when they go to their second-nearest
      codeword) while the gain is larger; each such cheap codeword moves to one half
      of its partner's split, and Lloyd iterations to `tol` follow. A round that does
      not lower the distortion is undone and ends the shifting.
    - `final_tol`: a last run of Lloyd iterations, from where the stages (and shifts)
      ended, until the relative drop is at most `final_tol`.

    Measured at 256 levels on 35,000 16-dim spectra (3 seeds; the benchmark study
    times them): the stages alone end at 1.013-1.027 times KMeans(n_init=1)'s
    distortion; final_tol=1e-4 at 1.006-1.009, and Lloyd to its fixed point still
    0.4-0.8% above KMeans (a local optimum of the splitting, not of the stopping rule);
    3 shift rounds and final_tol=1e-4 at 0.998-0.999.

    Fewer distinct vectors than `n_levels` cannot give `n_levels` non-empty cells:
    `fit` raises ValueError before any work.

    Learned: `codebook_` (n_levels, d); `distortion_` (final); `distortion_history_`
    (final distortion of each stage); `lloyd_history_` (per stage, the distortion
    after each assignment, first entry = right after the split); `stage_sizes_`;
    `counts_` (vectors per cell); `n_iter_` (Lloyd iterations in all, those of an
    undone shift round too); `shift_history_` (the distortion before shifting and
    after each kept round; empty without shifts); `n_shifted_` (codewords moved by the
    kept rounds); `refine_history_` (the distortion after each assignment of the
    final_tol run, first entry = where it started; empty without final_tol).
    An int `random_state` gives the same codebook on every fit; a Generator is
    consumed, so a second fit differs.
    """

    n_levels: int = 256
    tol: float = 1e-3
    max_iter: int = 100
    split_eps: float = 1e-2
    random_state: int | np.random.Generator | None = None
    final_tol: float | None = None
    shift_rounds: int = 0

    def __post_init__(self) -> None:
        if not is_int(self.n_levels) or self.n_levels < 1:
            raise ValueError(f"n_levels must be a positive integer, got {self.n_levels!r}")
        if not self.tol >= 0:
            raise ValueError(f"tol must be >= 0, got {self.tol!r}")
        if not is_int(self.max_iter) or self.max_iter < 1:
            raise ValueError(f"max_iter must be a positive integer, got {self.max_iter!r}")
        if self.final_tol is not None and not self.final_tol >= 0:
            raise ValueError(f"final_tol must be >= 0 or None, got {self.final_tol!r}")
        if not is_int(self.shift_rounds) or self.shift_rounds < 0:
            raise ValueError(f"shift_rounds must be an integer >= 0, got {self.shift_rounds!r}")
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
        for size in self.stage_sizes_:
            if size > len(self.codebook_):
                self.codebook_ = _split(X, self.codebook_, codes, sq, size, self.split_eps, rng)
                codes, sq = nearest(X, self.codebook_)
            codes, sq, history = self._lloyd(X, codes, sq, self.tol)
            self.lloyd_history_.append(np.array(history))
            self.distortion_history_.append(history[-1])
        codes, sq = self._shift(X, codes, sq)
        self.refine_history_ = []
        if self.final_tol is not None:
            codes, sq, self.refine_history_ = self._lloyd(X, codes, sq, self.final_tol,
                                                          refine=True)
        self.distortion_ = float(sq.mean())
        self.counts_ = np.bincount(codes, minlength=self.n_levels)
        if not self.counts_.all():
            warnings.warn(
                f"LBG ended with {np.sum(self.counts_ == 0)} empty cells after max_iter="
                f"{self.max_iter} Lloyd iterations in the last stage; raise max_iter",
                RuntimeWarning, stacklevel=2,
            )
        return self

    def _lloyd(self, X, codes, sq, tol, refine=False):
        """Lloyd iterations from the assignment (codes, sq) of the current codebook.

        `refine` (the options' iterations, after the stages) assigns with the compiled
        search among neighbouring codewords (`_vq_numba`), from the previous codes;
        the stages always use `nearest`, so the default's codebooks never depend on it.
        """
        if refine:
            from hmmskill import _vq_numba  # compiled code loads only when needed
        history = [float(sq.mean())]
        for _ in range(self.max_iter):
            self.codebook_ = _centroids(X, codes, self.codebook_)
            if refine:
                codes, sq = _vq_numba.nearest_from(X, self.codebook_, codes)
            else:
                codes, sq = nearest(X, self.codebook_)
            history.append(float(sq.mean()))
            self.n_iter_ += 1
            full = np.bincount(codes, minlength=len(self.codebook_)).all()
            previous, current = history[-2], history[-1]
            if full and (current == 0 or previous - current <= tol * current):
                break
        return codes, sq, history

    def _shift(self, X, codes, sq):
        """Up to `shift_rounds` rounds of codeword shifts, each followed by Lloyd."""
        self.shift_history_, self.n_shifted_ = [], 0
        if not self.shift_rounds:
            return codes, sq
        from hmmskill import _vq_numba

        self.shift_history_.append(float(sq.mean()))
        for _ in range(self.shift_rounds):
            kept = self.codebook_, codes, sq
            self.codebook_, moved = _shifted(X, self.codebook_, codes, sq)
            if not moved:
                break
            codes, sq = _vq_numba.nearest_from(X, self.codebook_, codes)
            codes, sq, history = self._lloyd(X, codes, sq, self.tol, refine=True)
            if not history[-1] < self.shift_history_[-1]:
                self.codebook_, codes, sq = kept
                break
            self.shift_history_.append(history[-1])
            self.n_shifted_ += moved
        return codes, sq

    def encode(self, X: np.ndarray) -> np.ndarray:
        """Index of the nearest codeword for each row of X, shape (n,).

        A row more than `RANGE_LIMIT` times the codebook's largest coordinate (a model
        that diverges, say) gets its nearest codeword from ||c||^2 - 2 x.c, which stays
        exact where the full distance rounds (see `RANGE_LIMIT`).
        """
        if not hasattr(self, "codebook_"):
            raise not_fitted("LBG is not fitted: call fit(X) first")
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


def _shifted(X, codebook, codes, sq):
    """One round of shifts (see `LBG`): the new codebook and how many codewords moved."""
    from hmmskill import _vq_numba

    n_cells = len(codebook)
    if n_cells < 3:  # a shift needs a cell to give up and another one to split
        return codebook, 0
    total = _cell_distortion(codes, sq, n_cells)
    cost = _cell_distortion(codes, _vq_numba.second_nearest_sq(X, codebook, codes) - sq,
                            n_cells)
    halves, after, ok = _vq_numba.split_cells(X, codes, n_cells, 5)
    gain = np.where(ok, total - after, -np.inf)
    new, used, moved = codebook.copy(), np.zeros(n_cells, dtype=bool), 0
    cheap = iter(np.argsort(cost, kind="stable"))
    for rich in np.argsort(-gain, kind="stable"):
        if used[rich]:
            continue
        poor = next((c for c in cheap if not used[c] and c != rich), None)
        if poor is None or not gain[rich] > cost[poor]:
            break
        new[poor], new[rich] = halves[rich]
        used[[poor, rich]] = True
        moved += 1
    return new, moved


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
