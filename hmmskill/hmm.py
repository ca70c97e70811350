"""DiscreteHMM: a left-right or ergodic HMM over one or several discrete symbol streams.

Paper 001, section 3: a multi-dimensional HMM has R independent symbol streams per time
step, and the emission probability of a step is the product of the streams' emission
probabilities (Eqs. 10, 14, 15); Baum-Welch re-estimates each stream's output matrix
from the same state posteriors (Eqs. 17-19). After each iteration the output
probabilities are floored and renormalized (section 5.1), so that symbols never seen in
training keep a finite score.

The estimator follows scikit-learn's contract (settings in the constructor, ``fit``
returns self, learned attributes end in ``_``) and hmmlearn's conventions: sequences
as a list of arrays, or all samples in one array cut by ``lengths``; ``params`` /
``init_params`` name the parameters (``s`` start, ``t`` transitions, ``e`` emissions)
that training updates / initializes; ``monitor_`` keeps the convergence history.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import _kernels, persistence, sequences
from ._estimator import Estimator, is_int, is_real, not_fitted
from .topology import TOPOLOGIES, random_stochastic, start_mask, transition_mask

_SUM_TOL = 1e-6
BACKENDS = ("numba", "numba_parallel", "numpy")
PARAMS = "ste"  # start, transitions, emissions (hmmlearn's letters)
_PARAM_NAMES = ("startprob_", "transmat_", "emissionprob_")
#: Keyword arguments ``fit`` accepts in place of the constructor's settings.
FIT_OVERRIDES = ("n_iter", "tol", "floor", "init_params", "init")


def _alphabet_sizes(n_symbols) -> tuple[int, ...]:
    """``n_symbols`` (an int, or a list of ints, one per stream) as a checked tuple."""
    if is_int(n_symbols):
        sizes = (n_symbols,)
    elif isinstance(n_symbols, (list, tuple, np.ndarray)) and np.ndim(n_symbols) == 1:
        sizes = tuple(n_symbols)
    else:
        sizes = ()
    if not sizes or not all(is_int(m) and m >= 1 for m in sizes):
        raise ValueError(
            "n_symbols must be a positive int or a non-empty list of positive ints "
            f"(one per stream), got {n_symbols!r}"
        )
    return tuple(int(m) for m in sizes)


def _check_letters(value, name: str) -> None:
    if not isinstance(value, str) or set(value) - set(PARAMS):
        raise ValueError(
            f"{name} must be a string of the letters {PARAMS!r} (s start, t transitions, "
            f"e emissions), got {value!r}"
        )


@dataclass
class ConvergenceMonitor:
    """Training log-likelihood per iteration and the stopping rule (hmmlearn's monitor).

    ``history[k]`` is the total log-likelihood under the parameters at the start of
    iteration k. Training stops once an iteration gains less than ``tol`` (never with
    ``tol=None``); ``verbose`` prints each iteration to stderr as hmmlearn does.
    """

    tol: float | None
    n_iter: int
    verbose: bool = False
    history: list[float] = field(default_factory=list)

    @property
    def iter(self) -> int:
        return len(self.history)

    @property
    def converged(self) -> bool:
        """True when the last iteration gained less than ``tol``."""
        return (self.tol is not None and len(self.history) > 1
                and self.history[-1] - self.history[-2] < self.tol)

    def report(self, loglik: float) -> bool:
        """Record one iteration's log-likelihood; True once converged."""
        if self.verbose:
            delta = loglik - self.history[-1] if self.history else float("nan")
            print(f"{self.iter:>10d} {loglik:>16.8f} {delta:>+16.8f}", file=sys.stderr)
        self.history.append(float(loglik))
        return self.converged


@dataclass
class SufficientStats:
    """Expected counts from the E-step, additive over sequences (for online updates)."""

    start: np.ndarray  # (N,) expected initial-state counts
    trans: np.ndarray  # (N, N) expected transition counts
    emit: list[np.ndarray]  # R arrays (N, M_r) expected symbol counts
    loglik: float
    n_sequences: int

    def __add__(self, other: SufficientStats) -> SufficientStats:
        return SufficientStats(
            self.start + other.start,
            self.trans + other.trans,
            [a + b for a, b in zip(self.emit, other.emit)],
            self.loglik + other.loglik,
            self.n_sequences + other.n_sequences,
        )


class DiscreteHMM(Estimator):
    """Discrete HMM with R symbol streams and a Bakis or ergodic topology.

    Parameters
    ----------
    n_states : number of hidden states N (default 5, paper 001's).
    n_symbols : alphabet size M (one stream) or a list of R alphabet sizes; ``None``
        (the default): ``fit`` takes the largest symbol of each stream plus one, as
        hmmlearn does. Learned either way: ``n_symbols_``.
    topology : ``"bakis"`` (left-right, paper 001 Eqs. 5-7) or ``"ergodic"``.
    max_jump : Bakis only: how many states ahead a transition may go (2 in the paper).
    random_state : seed or Generator for the random initial transition matrices.
    backend : ``"numba"`` (compiled scaled loops, one thread; the default),
        ``"numba_parallel"`` (the same, sequences on numba's threads) or ``"numpy"``
        (chunked scans vectorized across sequences and time, no compiler). All give
        the same numbers to round-off; the benchmark study times them.
    n_iter : most Baum-Welch iterations per restart.
    tol : stop once an iteration gains less than this in total log-likelihood
        (``None``: always run ``n_iter``).
    floor : least output probability after each M-step (paper 001, section 5.1),
        in ``[0, 1 / max(n_symbols))``.
    n_init : random restarts (different initial transition matrices); the one with
        the highest final training log-likelihood is kept.
    params, init_params : letters of the parameters that training updates and that
        ``fit`` initializes (``s`` start, ``t`` transitions, ``e`` emissions); one
        left out of ``init_params`` must be set by hand before ``fit``.
    verbose : print each iteration's log-likelihood and gain to stderr.

    Learned (or set by hand): ``n_symbols_``, ``startprob_`` (N,), ``transmat_`` (N, N),
    ``emissionprob_`` (list of R arrays (N, M_r)); after ``fit`` also ``monitor_``,
    ``history_`` (its history as an array), ``n_iter_`` and ``converged_``.

    Sequences: a list of arrays, each (T,) for one stream or (T, R); or, as in
    hmmlearn, all samples in one array (n,) or (n, R) with ``lengths`` (one sequence
    if ``lengths`` is None and X is not a list).
    """

    def __init__(
        self,
        n_states: int = 5,
        n_symbols: int | Sequence[int] | None = None,
        topology: str = "bakis",
        max_jump: int = 2,
        random_state: int | np.random.Generator | None = None,
        backend: str = "numba",
        n_iter: int = 15,
        tol: float | None = 1e-2,
        floor: float = 1e-4,
        n_init: int = 1,
        params: str = PARAMS,
        init_params: str = PARAMS,
        verbose: bool = False,
    ):
        self.n_states = n_states
        self.n_symbols = n_symbols
        self.topology = topology
        self.max_jump = max_jump
        self.random_state = random_state
        self.backend = backend
        self.n_iter = n_iter
        self.tol = tol
        self.floor = floor
        self.n_init = n_init
        self.params = params
        self.init_params = init_params
        self.verbose = verbose
        self._check_settings()

    # ------------------------------------------------------------------ settings
    def _check_settings(self, **overrides) -> dict:
        """All settings (with ``fit``'s overrides) checked; returns them by name."""
        s = {**self.get_params(), **overrides}
        if not is_int(s["n_states"]) or s["n_states"] < 1:
            raise ValueError(f"n_states must be a positive int, got {s['n_states']!r}")
        sizes = None if s["n_symbols"] is None else _alphabet_sizes(s["n_symbols"])
        if s["topology"] not in TOPOLOGIES:
            raise ValueError(f"topology must be one of {TOPOLOGIES}, got {s['topology']!r}")
        if not is_int(s["max_jump"]) or s["max_jump"] < 1:
            raise ValueError(f"max_jump must be an int >= 1, got {s['max_jump']!r}")
        seed = s["random_state"]
        if not (seed is None or isinstance(seed, (np.random.Generator, np.random.SeedSequence))
                or is_int(seed) and seed >= 0):
            raise ValueError(f"random_state must be None, an int >= 0 or a numpy Generator, "
                             f"got {seed!r}")
        if s["backend"] not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {s['backend']!r}")
        for name in ("n_iter", "n_init"):
            if not is_int(s[name]) or s[name] < 1:
                raise ValueError(f"{name} must be an int >= 1, got {s[name]!r}")
        tol = s["tol"]
        if tol is not None and (not is_real(tol) or np.isnan(tol)):
            raise ValueError(f"tol must be a number or None, got {tol!r}")
        self._check_floor(s["floor"], sizes)
        _check_letters(s["params"], "params")
        _check_letters(s["init_params"], "init_params")
        if not isinstance(s["verbose"], (bool, np.bool_, int)):
            raise TypeError(f"verbose must be a bool, got {s['verbose']!r}")
        return s

    @staticmethod
    def _check_floor(floor, sizes: tuple[int, ...] | None) -> None:
        """``floor`` in [0, 1/M) for the largest alphabet M (not yet known: [0, 1))."""
        top = 1 if sizes is None else max(sizes)
        if not is_real(floor) or not 0.0 <= floor < 1.0 / top:
            raise ValueError(
                f"floor must be in [0, 1/{top} = {1.0 / top:g}) for n_symbols="
                f"{sizes[0] if sizes and len(sizes) == 1 else sizes!r} (a floor of 1/M "
                f"makes every output probability uniform), got {floor!r}"
            )

    def _infer_symbols(self, X, lengths) -> None:
        """``n_symbols_``: the given ``n_symbols``, or each stream's largest symbol in X
        plus one. Data that is not integer symbols is left to ``_validated`` to name."""
        if self.n_symbols is not None:
            self.n_symbols_ = self.n_symbols
            return
        self.__dict__.pop("n_symbols_", None)
        arrays = (self._cut(np.asarray(X), lengths, "X")
                  if lengths is not None or not isinstance(X, (list, tuple)) else X)
        arrays = [np.asarray(a) for a in arrays]
        if not arrays or any(a.size == 0 or a.ndim not in (1, 2) for a in arrays):
            raise ValueError("X has no symbols to infer n_symbols from: give n_symbols, or "
                             "non-empty sequences (T,) or (T, R)")
        R = 1 if arrays[0].ndim == 1 else arrays[0].shape[1]
        try:
            tops = np.max([np.asarray(a, float).reshape(len(a), -1).max(axis=0)
                           for a in arrays], axis=0)
        except ValueError:  # ragged streams, or not numbers: _validated names the problem
            tops = np.zeros(R)
        sizes = [int(m) + 1 if np.isfinite(m) and m >= 0 else 1 for m in tops]
        self.n_symbols_ = sizes[0] if len(sizes) == 1 else sizes
        self._check_floor(self.floor, tuple(sizes))

    def _kernels(self):
        """The kernel module of the backend: the compiled one is imported late, as
        loading compiled code costs a moment."""
        if self.backend == "numpy":
            return _kernels, {}
        from . import _kernels_numba

        return _kernels_numba, {"parallel": self.backend == "numba_parallel"}

    def _forward_loglik(self, flat, lengths):
        module, options = self._kernels()
        return module.forward_loglik(self.emissionprob_, flat, self.startprob_,
                                     self.transmat_, lengths, **options)

    def _posteriors(self, flat, lengths, keep_gamma: bool, work=None):
        module, options = self._kernels()
        if work is not None:
            options["work"] = work
        return module.posteriors(self.emissionprob_, flat, self.startprob_, self.transmat_,
                                 lengths, keep_gamma=keep_gamma, **options)

    @property
    def alphabet_sizes(self) -> tuple[int, ...]:
        """Alphabet size of every stream, as a tuple of R ints."""
        if self.n_symbols is not None:
            return _alphabet_sizes(self.n_symbols)
        if "n_symbols_" not in self.__dict__:
            raise not_fitted("n_symbols is not known yet: give it, or fit() infers it "
                               "from the training sequences")
        return _alphabet_sizes(self.n_symbols_)

    @property
    def n_streams(self) -> int:
        return len(self.alphabet_sizes)

    @property
    def transmat_mask(self) -> np.ndarray:
        return transition_mask(self.n_states, self.topology, self.max_jump)

    # ------------------------------------------------------------------ validation
    def _as_symbols(self, sequence, name: str = "sequence") -> np.ndarray:
        return sequences.as_symbols(sequence, self.alphabet_sizes, name)

    def _validated(self, X, lengths=None, name: str = "X") -> tuple[np.ndarray, np.ndarray]:
        """All sequences as one int64 (sum T, R) array and their lengths, checked."""
        return sequences.validated(X, lengths, self.alphabet_sizes, name)

    _cut = staticmethod(sequences.cut)

    def _check_params(self) -> None:
        """Check hand-set or loaded parameters: shapes, non-negative, rows sum to one,
        zero wherever the topology allows no start or transition."""
        N = self.n_states
        for name, letter in zip(_PARAM_NAMES, PARAMS):
            if not hasattr(self, name):
                raise not_fitted(
                    f"{name} is not set: call fit() (with {letter!r} in init_params) or "
                    "set it first"
                )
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
        for (name, arr, _), allowed in zip(checks, (start_mask(N, self.topology),
                                                    self.transmat_mask)):
            outside = np.argwhere((arr != 0) & ~allowed)
            if len(outside):
                raise ValueError(
                    f"{name} is non-zero at {tuple(int(i) for i in outside[0])}, which the "
                    f"{self.topology} topology (max_jump={self.max_jump}) does not allow"
                )
        self.startprob_ = checks[0][1]
        self.transmat_ = checks[1][1]
        self.emissionprob_ = [c[1] for c in checks[2:]]

    # ------------------------------------------------------------------ core passes
    def _checked_posteriors(self, flat: np.ndarray, lengths: np.ndarray,
                            keep_gamma: bool = True, work=None):
        """The kernel's posteriors and counts; a sequence of probability zero is an error.

        ``work``: scratch for the compiled kernels' forward vectors, kept across a fit's
        iterations.
        """
        result = self._posteriors(flat, lengths, keep_gamma, work)
        impossible = ~np.isfinite(result[0])
        if impossible.any():
            i = int(np.flatnonzero(impossible)[0])
            raise ValueError(
                f"sequence {i} has probability zero under the current model (a symbol "
                "or transition it needs has probability 0); use floor > 0"
            )
        return result

    def _accumulate(self, flat: np.ndarray, lengths: np.ndarray,
                    work=None) -> SufficientStats:
        loglik, _, xi_sum, start, emit = self._checked_posteriors(flat, lengths, False, work)
        return SufficientStats(start, xi_sum, emit, float(loglik.sum()), len(lengths))

    def _maximize(self, stats: SufficientStats, floor: float, params: str) -> None:
        """M-step (paper 001, Eqs. 17-19) of the parameters in ``params``, then the
        emission floor (section 5.1).

        A row whose state was never visited keeps its previous values rather than
        becoming 0/0.
        """
        def normalized(counts, previous):
            total = counts.sum(axis=-1, keepdims=True)
            return np.where(total > 0, counts / np.where(total > 0, total, 1.0), previous)

        if "s" in params:
            self.startprob_ = normalized(stats.start, self.startprob_)
        if "t" in params:
            self.transmat_ = normalized(stats.trans, self.transmat_)
        if "e" not in params:
            return
        emissions = []
        for counts, previous in zip(stats.emit, self.emissionprob_):
            B = normalized(counts, previous)
            if floor > 0:
                B = np.maximum(B, floor)
                B /= B.sum(axis=1, keepdims=True)
            emissions.append(B)
        self.emissionprob_ = emissions

    def initialize(self) -> DiscreteHMM:
        """Set the parameters in ``init_params`` without training; ``fit`` starts here.

        B uniform (1/M); A uniform random over the allowed transitions, seeded by
        ``random_state``; pi = (1, 0, ..., 0) for Bakis, uniform for ergodic
        (paper 001, section 5.1). Returns self.
        """
        return self._initialize(self.init_params, np.random.default_rng(self.random_state))

    def _initialize(self, which: str, rng: np.random.Generator) -> DiscreteHMM:
        N = self.n_states
        if "s" in which:
            smask = start_mask(N, self.topology)
            self.startprob_ = smask / smask.sum()
        if "t" in which:
            self.transmat_ = random_stochastic(self.transmat_mask, rng)
        if "e" in which:
            self.emissionprob_ = [np.full((N, m), 1.0 / m) for m in self.alphabet_sizes]
        return self

    # ------------------------------------------------------------------ public API
    def fit(self, X, lengths=None, *,
            callback: Callable[[int, DiscreteHMM], None] | None = None,
            **overrides) -> DiscreteHMM:
        """Baum-Welch re-estimation pooled over all sequences; returns self.

        ``history_[k]`` is the total log-likelihood of the training data under the
        parameters at the start of iteration k (the E-step's), so with ``floor=0`` it
        never decreases. ``converged_``: the last iteration gained less than ``tol``.
        ``callback(k, self)`` is called after each iteration's update, in every restart
        (e.g. to score held-out sequences per iteration, paper 001 Figure 7).
        ``overrides`` replace the constructor's ``n_iter``, ``tol``, ``floor`` or
        ``init_params`` for this call only (``init=False`` means ``init_params=""``).
        """
        unknown = set(overrides) - set(FIT_OVERRIDES)
        if unknown:
            raise TypeError(f"fit() got unexpected keyword argument(s) {sorted(unknown)}; "
                            f"it takes {list(FIT_OVERRIDES)}")
        if "init" in overrides:
            if "init_params" in overrides:
                raise TypeError("fit() takes init or init_params, not both")
            overrides["init_params"] = PARAMS if overrides.pop("init") else ""
        s = self._check_settings(**overrides)
        if s["n_init"] > 1 and "t" not in s["init_params"]:
            raise ValueError(
                f"n_init={s['n_init']} restarts need 't' in init_params (got "
                f"{s['init_params']!r}): only the initial transition matrix is random"
            )
        self._infer_symbols(X, lengths)
        flat, lengths = self._validated(X, lengths)
        self.__dict__.pop("stats_", None)  # partial_fit's counts belong to another model
        rng = np.random.default_rng(self.random_state)
        # Parameters fit does not initialize: every restart starts from the values set.
        given = {name: getattr(self, name) for name, letter in zip(_PARAM_NAMES, PARAMS)
                 if letter not in s["init_params"] and hasattr(self, name)}
        best = None
        # The compiled kernels' forward vectors, one buffer for every iteration.
        work = None if self.backend == "numpy" else np.empty((len(flat), self.n_states))
        for restart in range(s["n_init"]):
            if self.verbose and s["n_init"] > 1:
                print(f"restart {restart}", file=sys.stderr)
            self.__dict__.update(given)
            self._initialize(s["init_params"], rng)
            self._check_params()
            monitor = ConvergenceMonitor(s["tol"], s["n_iter"], bool(self.verbose))
            for k in range(s["n_iter"]):
                stats = self._accumulate(flat, lengths, work)
                self._maximize(stats, s["floor"], s["params"])
                if callback is not None:
                    callback(k, self)
                if monitor.report(stats.loglik):
                    break
            if s["n_init"] > 1:
                final = float(self._forward_loglik(flat, lengths).sum())
                if best is None or final > best[0]:
                    best = (final, self.startprob_, self.transmat_, self.emissionprob_,
                            monitor)
        if best is not None:
            _, self.startprob_, self.transmat_, self.emissionprob_, monitor = best
        self.monitor_ = monitor
        self.history_ = np.asarray(monitor.history)
        self.n_iter_ = monitor.iter
        self.converged_ = monitor.converged
        return self

    def partial_fit(self, X, lengths=None, floor: float | None = None) -> DiscreteHMM:
        """Online update: add the new sequences' expected counts, re-estimate from all.

        The counts of each batch are taken under the model as it was when the batch
        arrived (the usual incremental EM). On a fresh model this initializes first, so
        ``partial_fit(all)`` equals ``fit(all, n_iter=1)``. ``floor`` (default: the
        constructor's) is checked as in ``fit``. Returns self.
        """
        s = self._check_settings(**({} if floor is None else {"floor": floor}))
        if not hasattr(self, "transmat_"):
            self._infer_symbols(X, lengths)
        flat, lengths = self._validated(X, lengths)
        if not hasattr(self, "transmat_"):
            self.initialize()
        self._check_params()
        stats = self._accumulate(flat, lengths)
        self.stats_ = stats if not hasattr(self, "stats_") else self.stats_ + stats
        self._maximize(self.stats_, s["floor"], s["params"])
        return self

    def expected_counts(self, X, lengths=None) -> SufficientStats:
        """The E-step alone: expected counts of the sequences under the current model.

        Counts add over sequences, so sets scored apart (on other machines, say) can be
        summed before one M-step.
        """
        self._check_params()  # unfitted: say so before judging the data
        flat, lengths = self._validated(X, lengths)
        return self._accumulate(flat, lengths)

    def score(self, X, lengths=None) -> float:
        """Natural-log P(O | lambda) of one sequence, or the sum over several (forward)."""
        return float(self.score_many(X, lengths).sum())

    def score_many(self, X, lengths=None, name: str = "sequences") -> np.ndarray:
        """Natural-log P(O | lambda) of each sequence, all computed in one batched pass."""
        self._check_params()
        flat, lengths = self._validated(X, lengths, name)
        return self._forward_loglik(flat, lengths)

    def score_samples(self, X, lengths=None) -> tuple[float, np.ndarray]:
        """(total log-likelihood, state posteriors P(q_t = i | O) of shape (n, N))."""
        self._check_params()  # unfitted: say so before judging the data
        flat, lengths = self._validated(X, lengths)
        loglik, gamma = self._checked_posteriors(flat, lengths)[:2]
        return float(loglik.sum()), gamma

    def predict_proba(self, X, lengths=None) -> np.ndarray:
        """State posteriors P(q_t = i | O), shape (n, N), the samples of all sequences."""
        return self.score_samples(X, lengths)[1]

    def decode(self, X, lengths=None) -> tuple[float, np.ndarray]:
        """(log-probability of the most likely state paths, summed over the sequences;
        those paths joined, shape (n,)): hmmlearn's ``decode`` with Viterbi."""
        self._check_params()
        flat, lengths = self._validated(X, lengths)
        paths = [self.viterbi(seq) for seq in np.split(flat, np.cumsum(lengths)[:-1])]
        return float(sum(p for p, _ in paths)), np.concatenate([q for _, q in paths])

    def predict(self, X, lengths=None) -> np.ndarray:
        """The Viterbi state path of every sequence, joined: shape (n,)."""
        return self.decode(X, lengths)[1]

    def free_parameters(self) -> int:
        """Free non-zero parameters: start and transition entries the topology allows,
        less one per row (rows sum to one), plus ``N * (M_r - 1)`` for every stream r.

        Only the parameters that training updates count (``params``: ``s`` start,
        ``t`` transitions, ``e`` emissions); frozen ones are not estimated.
        """
        counts = {
            "s": int(start_mask(self.n_states, self.topology).sum()) - 1,
            "t": int((self.transmat_mask.sum(axis=1) - 1).sum()),
            "e": sum(self.n_states * (m - 1) for m in self.alphabet_sizes),
        }
        return sum(n for letter, n in counts.items() if letter in self.params)

    def aic(self, X, lengths=None) -> float:
        """Akaike's criterion: -2 log L + 2 k, k = ``free_parameters()``."""
        return -2.0 * self.score(X, lengths) + 2.0 * self.free_parameters()

    def bic(self, X, lengths=None) -> float:
        """Schwarz's criterion: -2 log L + k log n, n samples (time steps) in all."""
        n = int(self._validated(X, lengths)[1].sum())
        return -2.0 * self.score(X, lengths) + self.free_parameters() * np.log(n)

    def log_increments(self, sequence: np.ndarray) -> np.ndarray:
        """``log P(o_t | o_1 .. o_{t-1}, lambda)`` for every t; their sum is ``score``.

        What an online monitor watches: a symbol the model finds unlikely given the past
        makes the forward score fall sharply at that step.
        """
        return self.forward_filter(sequence)[1]

    def forward_filter(self, sequence: np.ndarray):
        """(P(q_t | o_1 .. o_{t-1}) (T, N), log P(o_t | o_1 .. o_{t-1}) (T,), output
        likelihoods b_j(o_t) (T, N)) of one sequence: the scaled forward pass, keeping
        what a causal monitor reads at each step (a loop over time, vectorized over
        states: monitors score short live windows, not training sets).
        """
        seq = self._as_symbols(sequence)
        self._check_params()
        E = _kernels.emission_likelihoods(self.emissionprob_, seq)
        predicted, increments = np.empty_like(E), np.empty(len(E))
        alpha = self.startprob_
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in range(len(E)):
                if t:
                    alpha = alpha @ self.transmat_
                predicted[t] = alpha
                joint = alpha * E[t]
                c = joint.sum()
                increments[t] = np.log(c)
                alpha = joint / c if c > 0 else joint
        return predicted, increments, E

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
        if not is_int(n_steps) or n_steps < 1:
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
        """Write a portable ``.npz`` (no pickle), atomically (``persistence``)."""
        persistence.save(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> DiscreteHMM:
        """Read a model written by ``save``; a corrupt or foreign file is a ValueError."""
        return persistence.load(cls, path)
