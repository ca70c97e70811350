"""DiscreteHMM: a left-right or ergodic HMM over one or several discrete symbol streams.

Paper 001, section 3: a multi-dimensional HMM has R independent symbol streams per time
step, and the emission probability of a step is the product of the streams' emission
probabilities (Eqs. 10, 14, 15); Baum-Welch re-estimates each stream's output matrix
from the same state posteriors (Eqs. 17-19). After each iteration the output
probabilities are floored and renormalized (section 5.1), so that symbols never seen in
training keep a finite score.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import _kernels
from .topology import TOPOLOGIES, random_stochastic, start_mask, transition_mask

FORMAT_NAME = "hmmskill.DiscreteHMM"
FORMAT_VERSION = 1
_SUM_TOL = 1e-6
BACKENDS = ("numba", "numba_parallel", "numpy")


@dataclass
class SufficientStats:
    """Expected counts from the E-step, additive over sequences (for online updates)."""

    start: np.ndarray  # (N,) expected initial-state counts
    trans: np.ndarray  # (N, N) expected transition counts
    emit: list[np.ndarray]  # R arrays (N, M_r) expected symbol counts
    loglik: float
    n_sequences: int

    def __add__(self, other: "SufficientStats") -> "SufficientStats":
        return SufficientStats(
            self.start + other.start,
            self.trans + other.trans,
            [a + b for a, b in zip(self.emit, other.emit)],
            self.loglik + other.loglik,
            self.n_sequences + other.n_sequences,
        )


class DiscreteHMM:
    """Discrete HMM with R symbol streams and a Bakis or ergodic topology.

    Parameters
    ----------
    n_states : number of hidden states N.
    n_symbols : alphabet size M (one stream) or a sequence of R alphabet sizes.
    topology : ``"bakis"`` (left-right, paper 001 Eqs. 5-7) or ``"ergodic"``.
    max_jump : Bakis only: how many states ahead a transition may go (2 in the paper).
    random_state : seed or Generator for the random initial transition matrix.
    backend : ``"numba"`` (compiled scaled loops, one thread; the default),
        ``"numba_parallel"`` (the same, sequences on numba's threads) or ``"numpy"``
        (chunked scans vectorized across sequences and time, no compiler). All give
        the same numbers to round-off; the benchmark study times them.

    Learned (or set by hand): ``startprob_`` (N,), ``transmat_`` (N, N),
    ``emissionprob_`` (list of R arrays (N, M_r)), and after ``fit`` also ``history_``
    (total training log-likelihood per iteration) and ``n_iter_``.
    """

    def __init__(
        self,
        n_states: int,
        n_symbols: int | Sequence[int],
        topology: str = "bakis",
        max_jump: int = 2,
        random_state: int | np.random.Generator | None = None,
        backend: str = "numba",
    ):
        self.n_states = n_states
        self.n_symbols = n_symbols
        self.topology = topology
        self.max_jump = max_jump
        self.random_state = random_state
        self.backend = backend
        self._check_settings()

    # ------------------------------------------------------------------ settings
    def _check_settings(self) -> None:
        if not isinstance(self.n_states, (int, np.integer)) or self.n_states < 1:
            raise ValueError(f"n_states must be a positive int, got {self.n_states!r}")
        sizes = self.alphabet_sizes
        if not sizes or any(m < 1 for m in sizes):
            raise ValueError(f"n_symbols must be positive, got {self.n_symbols!r}")
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {self.topology!r}")
        if not isinstance(self.max_jump, (int, np.integer)) or self.max_jump < 1:
            raise ValueError(f"max_jump must be an int >= 1, got {self.max_jump!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")

    def _forward_loglik(self, E, lengths):
        if self.backend == "numpy":
            return _kernels.forward_loglik(E, self.startprob_, self.transmat_, lengths)
        from . import _kernels_numba  # imported late: loading compiled code costs a moment

        return _kernels_numba.forward_loglik(E, self.startprob_, self.transmat_, lengths,
                                             parallel=self.backend == "numba_parallel")

    def _posteriors(self, E, lengths):
        if self.backend == "numpy":
            return _kernels.posteriors(E, self.startprob_, self.transmat_, lengths)
        from . import _kernels_numba

        return _kernels_numba.posteriors(E, self.startprob_, self.transmat_, lengths,
                                         parallel=self.backend == "numba_parallel")

    @property
    def alphabet_sizes(self) -> tuple[int, ...]:
        """Alphabet size of every stream, as a tuple of R ints."""
        if isinstance(self.n_symbols, (int, np.integer)):
            return (int(self.n_symbols),)
        return tuple(int(m) for m in self.n_symbols)

    @property
    def n_streams(self) -> int:
        return len(self.alphabet_sizes)

    @property
    def transmat_mask(self) -> np.ndarray:
        return transition_mask(self.n_states, self.topology, self.max_jump)

    # ------------------------------------------------------------------ validation
    def _as_symbols(self, sequence, name: str = "sequence") -> np.ndarray:
        """One sequence as an int64 (T, R) array, or a ValueError naming what is wrong."""
        arr = np.asarray(sequence)
        R = self.n_streams
        if arr.ndim == 1 and R == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[1] != R:
            expected = "(T,) or (T, 1)" if R == 1 else f"(T, {R})"
            raise ValueError(
                f"{name} has shape {arr.shape}; this model has {R} stream(s), so each "
                f"sequence must be {expected}"
            )
        if arr.shape[0] == 0:
            raise ValueError(f"{name} is empty")
        if not np.issubdtype(arr.dtype, np.integer):
            if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number):
                raise ValueError(f"{name} must hold integer symbols, got dtype {arr.dtype}")
            bad = ~np.isfinite(arr) | (arr != np.round(arr))
            if bad.any():
                t, r = np.argwhere(bad)[0]
                raise ValueError(
                    f"{name} must hold integer symbols; sample {t}, stream {r} is {arr[t, r].item()!r}"
                )
        arr = arr.astype(np.int64)
        for r, m in enumerate(self.alphabet_sizes):
            col = arr[:, r]
            bad = (col < 0) | (col >= m)
            if bad.any():
                t = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"{name}: symbol {col[t]} at sample {t}, stream {r} is out of range "
                    f"[0, {m})"
                )
        return arr

    def _validated(self, sequences) -> tuple[np.ndarray, np.ndarray]:
        """All sequences as one int64 (sum T, R) array and their lengths, checked.

        The common case (integer arrays of the right shape, symbols in range) is checked
        on the joined array in one pass; only when something is wrong does each sequence
        get the slow, precise check that names it.
        """
        if isinstance(sequences, np.ndarray) or not isinstance(sequences, Sequence):
            raise TypeError(
                "sequences must be a list of symbol arrays (one per observation sequence); "
                f"got {type(sequences).__name__}"
            )
        if len(sequences) == 0:
            raise ValueError("sequences is empty")
        R = self.n_streams
        arrays = [np.asarray(s) for s in sequences]
        plain = all(a.dtype.kind in "iu" and a.size and
                    (a.shape[1:] == (R,) if a.ndim == 2 else (a.ndim == 1 and R == 1))
                    for a in arrays)
        if plain:
            flat = np.concatenate([a.reshape(len(a), R) for a in arrays]).astype(
                np.int64, copy=False)
            sizes = np.asarray(self.alphabet_sizes)
            if flat.min(initial=0) >= 0 and np.all(flat.max(axis=0) < sizes):
                return flat, np.array([len(a) for a in arrays], dtype=np.int64)
        checked = [self._as_symbols(a, f"sequence {i}") for i, a in enumerate(arrays)]
        return np.concatenate(checked), np.array([len(a) for a in checked], dtype=np.int64)

    def _check_params(self) -> None:
        """Check hand-set or loaded parameters: shapes, non-negative, rows sum to one."""
        N = self.n_states
        for name in ("startprob_", "transmat_", "emissionprob_"):
            if not hasattr(self, name):
                raise RuntimeError(f"{name} is not set: call fit() or set it first")
        checks = [("startprob_", np.asarray(self.startprob_, float), (N,))]
        checks.append(("transmat_", np.asarray(self.transmat_, float), (N, N)))
        if len(self.emissionprob_) != self.n_streams:
            raise ValueError(
                f"emissionprob_ has {len(self.emissionprob_)} arrays; the model has "
                f"{self.n_streams} stream(s)"
            )
        for r, (B, m) in enumerate(zip(self.emissionprob_, self.alphabet_sizes)):
            checks.append((f"emissionprob_[{r}]", np.asarray(B, float), (N, m)))
        for name, arr, shape in checks:
            if arr.shape != shape:
                raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")
            if not np.all(np.isfinite(arr)) or (arr < 0).any():
                raise ValueError(f"{name} must be finite and non-negative")
            sums = arr.sum(axis=-1)
            bad = np.abs(sums - 1.0) > _SUM_TOL
            if np.any(bad):
                where = "" if arr.ndim == 1 else f" (row {int(np.flatnonzero(bad)[0])})"
                value = float(np.atleast_1d(sums)[np.flatnonzero(np.atleast_1d(bad))[0]])
                raise ValueError(f"{name} must sum to one{where}; it sums to {value:.6g}")
        self.startprob_ = checks[0][1]
        self.transmat_ = checks[1][1]
        self.emissionprob_ = [c[1] for c in checks[2:]]

    # ------------------------------------------------------------------ core passes
    def _accumulate(self, flat: np.ndarray, lengths: np.ndarray) -> SufficientStats:
        E = _kernels.emission_likelihoods(self.emissionprob_, flat)
        loglik, gamma, xi_sum = self._posteriors(E, lengths)
        impossible = ~np.isfinite(loglik)
        if impossible.any():
            i = int(np.flatnonzero(impossible)[0])
            raise ValueError(
                f"sequence {i} has probability zero under the current model (a symbol "
                "or transition it needs has probability 0); use floor > 0"
            )
        emit = []
        for r, m in enumerate(self.alphabet_sizes):
            counts = np.stack(
                [np.bincount(flat[:, r], weights=gamma[:, i], minlength=m)
                 for i in range(self.n_states)]
            )
            emit.append(counts)
        return SufficientStats(
            gamma[np.cumsum(lengths) - lengths].sum(axis=0), xi_sum, emit,
            float(loglik.sum()), len(lengths)
        )

    def _maximize(self, stats: SufficientStats, floor: float) -> None:
        """M-step (paper 001, Eqs. 17-19), then the emission floor (section 5.1).

        A row whose state was never visited keeps its previous values rather than
        becoming 0/0.
        """
        def normalized(counts, previous):
            total = counts.sum(axis=-1, keepdims=True)
            return np.where(total > 0, counts / np.where(total > 0, total, 1.0), previous)

        self.startprob_ = normalized(stats.start, self.startprob_)
        self.transmat_ = normalized(stats.trans, self.transmat_)
        emissions = []
        for counts, previous in zip(stats.emit, self.emissionprob_):
            B = normalized(counts, previous)
            if floor > 0:
                B = np.maximum(B, floor)
                B /= B.sum(axis=1, keepdims=True)
            emissions.append(B)
        self.emissionprob_ = emissions

    def initialize(self) -> "DiscreteHMM":
        """Set the initial parameters without training; ``fit(init=True)`` starts here.

        B uniform (1/M); A uniform random over the allowed transitions, seeded by
        ``random_state``; pi = (1, 0, ..., 0) for Bakis, uniform for ergodic
        (paper 001, section 5.1). Returns self.
        """
        rng = np.random.default_rng(self.random_state)
        N = self.n_states
        smask = start_mask(N, self.topology)
        self.startprob_ = smask / smask.sum()
        self.transmat_ = random_stochastic(self.transmat_mask, rng)
        self.emissionprob_ = [np.full((N, m), 1.0 / m) for m in self.alphabet_sizes]
        return self

    # ------------------------------------------------------------------ public API
    def fit(
        self,
        sequences: Sequence[np.ndarray],
        n_iter: int = 15,
        tol: float | None = None,
        floor: float = 1e-4,
        init: bool = True,
        callback: Callable[[int, "DiscreteHMM"], None] | None = None,
    ) -> "DiscreteHMM":
        """Baum-Welch re-estimation pooled over all sequences; returns self.

        ``history_[k]`` is the total log-likelihood of the training data under the
        parameters at the start of iteration k (the E-step's), so with ``floor=0`` it
        never decreases. ``tol``: stop once an iteration gains less than this.
        ``callback(k, self)`` is called after each iteration's update (e.g. to score
        held-out sequences per iteration, paper 001 Figure 7).
        """
        if not isinstance(n_iter, (int, np.integer)) or n_iter < 1:
            raise ValueError(f"n_iter must be an int >= 1, got {n_iter!r}")
        max_floor = 1.0 / max(self.alphabet_sizes)
        if not (0.0 <= floor < max_floor):
            raise ValueError(f"floor must be in [0, {max_floor:g}), got {floor!r}")
        flat, lengths = self._validated(sequences)
        if init:
            self.initialize()
        else:
            self._check_params()
        self.history_ = []
        for k in range(n_iter):
            stats = self._accumulate(flat, lengths)
            self.history_.append(stats.loglik)
            self._maximize(stats, floor)
            if callback is not None:
                callback(k, self)
            if tol is not None and k > 0 and self.history_[-1] - self.history_[-2] < tol:
                break
        self.n_iter_ = len(self.history_)
        self.history_ = np.asarray(self.history_)
        return self

    def partial_fit(self, sequences: Sequence[np.ndarray], floor: float = 1e-4):
        """Online update: add the new sequences' expected counts, re-estimate from all.

        The counts of each batch are taken under the model as it was when the batch
        arrived (the usual incremental EM). On a fresh model this initializes first, so
        ``partial_fit(all)`` equals ``fit(all, n_iter=1)``. Returns self.
        """
        flat, lengths = self._validated(sequences)
        if not hasattr(self, "transmat_"):
            self.initialize()
        self._check_params()
        stats = self._accumulate(flat, lengths)
        self.stats_ = stats if not hasattr(self, "stats_") else self.stats_ + stats
        self._maximize(self.stats_, floor)
        return self

    def expected_counts(self, sequences: Sequence[np.ndarray]) -> SufficientStats:
        """The E-step alone: expected counts of the sequences under the current model.

        Counts add over sequences, so sets scored apart (on other machines, say) can be
        summed before one M-step.
        """
        flat, lengths = self._validated(sequences)
        self._check_params()
        return self._accumulate(flat, lengths)

    def score(self, sequence: np.ndarray) -> float:
        """Natural-log P(O | lambda) of one sequence (forward algorithm)."""
        return float(self.score_many([sequence])[0])

    def score_many(self, sequences: Sequence[np.ndarray]) -> np.ndarray:
        """Natural-log P(O | lambda) of each sequence, all computed in one batched pass."""
        flat, lengths = self._validated(sequences)
        self._check_params()
        E = _kernels.emission_likelihoods(self.emissionprob_, flat)
        return self._forward_loglik(E, lengths)

    def log_increments(self, sequence: np.ndarray) -> np.ndarray:
        """``log P(o_t | o_1 .. o_{t-1}, lambda)`` for every t; their sum is ``score``.

        What an online monitor watches: a symbol the model finds unlikely given the past
        makes the forward score fall sharply at that step. A scaled forward pass over
        one sequence (a loop over time, vectorized over states: monitors score short
        live windows, not training sets).
        """
        seq = self._as_symbols(sequence)
        self._check_params()
        E = _kernels.emission_likelihoods(self.emissionprob_, seq)
        out = np.empty(len(seq))
        alpha = self.startprob_ * E[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in range(len(seq)):
                if t:
                    alpha = (alpha @ self.transmat_) * E[t]
                c = alpha.sum()
                out[t] = np.log(c)
                alpha = alpha / c if c > 0 else alpha
        return out

    def viterbi(self, sequence: np.ndarray) -> tuple[float, np.ndarray]:
        """(log-probability, state path) of the most likely state sequence."""
        seq = self._as_symbols(sequence)
        self._check_params()
        E = _kernels.emission_likelihoods(self.emissionprob_, seq)
        with np.errstate(divide="ignore"):
            return _kernels.viterbi(
                np.log(E), np.log(self.startprob_), np.log(self.transmat_)
            )

    def sample(self, n_steps: int, random_state=None) -> tuple[np.ndarray, np.ndarray]:
        """Draw (symbols, states): symbols (n,) for one stream, else (n, R)."""
        if not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise ValueError(f"n_steps must be an int >= 1, got {n_steps!r}")
        self._check_params()
        rng = np.random.default_rng(random_state)
        cum_trans = np.cumsum(self.transmat_, axis=1)
        states = np.empty(n_steps, dtype=np.int64)
        u = rng.uniform(size=n_steps)
        states[0] = min(np.searchsorted(np.cumsum(self.startprob_), u[0], "right"),
                        self.n_states - 1)
        for t in range(1, n_steps):  # a Markov chain: each step needs the previous one
            states[t] = min(np.searchsorted(cum_trans[states[t - 1]], u[t], "right"),
                            self.n_states - 1)
        symbols = np.empty((n_steps, self.n_streams), dtype=np.int64)
        for r, B in enumerate(self.emissionprob_):
            cum = np.cumsum(B, axis=1)[states]
            draws = rng.uniform(size=(n_steps, 1))
            symbols[:, r] = np.minimum((cum < draws).sum(axis=1), B.shape[1] - 1)
        return (symbols[:, 0] if self.n_streams == 1 else symbols), states

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike) -> None:
        """Write a portable ``.npz`` (no pickle), atomically."""
        self._check_params()
        header = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "n_states": int(self.n_states),
            "n_symbols": list(self.alphabet_sizes),
            "topology": self.topology,
            "max_jump": int(self.max_jump),
        }
        arrays = {"header": np.array(json.dumps(header)),
                  "startprob": self.startprob_, "transmat": self.transmat_}
        for r, B in enumerate(self.emissionprob_):
            arrays[f"emission_{r}"] = B
        path = Path(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **arrays)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    @classmethod
    def load(cls, path: str | os.PathLike) -> "DiscreteHMM":
        """Read a model written by ``save``; a corrupt or foreign file is a ValueError."""
        try:
            with np.load(path, allow_pickle=False) as data:
                header = json.loads(str(data["header"]))
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            if isinstance(exc, FileNotFoundError):
                raise
            raise ValueError(f"{path} is not a readable hmmskill model file: {exc}") from exc
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise ValueError(f"{path} is not an hmmskill DiscreteHMM file")
        if header.get("version") != FORMAT_VERSION:
            raise ValueError(
                f"{path} has format version {header.get('version')!r}; this hmmskill "
                f"reads version {FORMAT_VERSION}"
            )
        sizes = header["n_symbols"]
        model = cls(header["n_states"], sizes if len(sizes) > 1 else sizes[0],
                    header["topology"], header["max_jump"])
        try:
            model.startprob_ = arrays["startprob"]
            model.transmat_ = arrays["transmat"]
            model.emissionprob_ = [arrays[f"emission_{r}"] for r in range(len(sizes))]
        except KeyError as exc:
            raise ValueError(f"{path} is missing array {exc}") from exc
        model._check_params()
        return model
