"""Is a compared set the same process as the source? An HMM two-sample test.

Sigma (paper 000, Eq. 7) read against a threshold is no test: its source term is
scored on the very sequences its HMM was trained on, so even a fresh run of the source
falls short of 1, and nothing says how often a rule on it is wrong. ``similarity_test``
makes the comparison a test whose error rate holds by construction, with whole
recordings as the exchangeable unit, and fits, scores and calibrates on disjoint data:

1. The encoder is fitted on every recording of both sets, pooled: it never sees a
   label, so it cannot favour either set.
2. Each set's recordings are dealt into a training part and a test part. The training
   parts fit the HMMs: per symbol stream, one on the source (U) and one on the other
   set (V).
3. Every test recording is scored, whole, under both: ``d = log P(x | U) - log P(x |
   V)``, per stream, with its symbol count.
4. A stream's gap is the per-symbol mean of ``d`` over U's test recordings less that
   over V's: ``-2 log`` of its symmetric sigma. The statistic is the largest gap,
   each standardized by its permutation distribution, so that a stream whose scores
   vary much between recordings (where the motion is) does not drown one that
   differs (how fast).
5. The p-value permutes the set labels among the test recordings. The HMMs were
   trained on other recordings, so under the null (one process) the test recordings
   are exchangeable and the p-value is exact.

Why one split and not cross-fitting: with every recording held out once (K folds) and
the fold's labels permuted, each fold's HMMs carry the other folds' labels, and the
statistic's null spread comes out about twice the permutations' (measured: 0.13-0.27
false "differs" at alpha 0.05 on the development generator). Refitting the HMMs per
permutation would fix it at a hundred times the cost. Both sigmas are held out too, so
a fresh run of the source scores about 1 in both forms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ._estimator import is_int, is_real
from .perturbations import PERTURBATIONS
from .pipeline import cut, origins
from .similarity import expanded_level


@dataclass(frozen=True)
class TwoSampleResult:
    """What ``similarity_test`` found.

    ``p_value``: the permutation p-value ``(1 + #{permuted >= observed}) / (1 +
    n_permutations)`` of the largest standardized stream gap. ``streams``: one row per
    symbol stream (the encoder's ``stream_names_``, or ``"symbols"``): its gap
    (``statistic``), standardized gap (``z``), its own permutation p-value
    (``p_value``, uncorrected: where the sets differ, not the test), and its two
    held-out sigmas with expanded percentile bootstrap intervals over whole test recordings
    (``symmetric``, ``symmetric_low``, ``symmetric_high``; ``sigma``, Eq. 7: V's test
    recordings against U's under U's HMM, ``sigma_low``, ``sigma_high``). ``scores``:
    one row per recording: set, index, part ("train" fitted the HMMs, "test" was
    scored and permuted), symbols, and per stream the log-likelihood of a test
    recording under U's and V's HMM. ``symmetric`` and ``sigma``: (value, low, high)
    of the two held-out sigmas of every stream together (the geometric mean over the
    streams: per symbol of one stream, on the paper's scale), the effect sizes to
    report;
    ``null_symmetric``: the central ``confidence`` range of that symmetric sigma over
    the permutations, what a comparison of one process gives at these set sizes.
    """

    p_value: float
    symmetric: tuple[float, float, float]
    sigma: tuple[float, float, float]
    null_symmetric: tuple[float, float]
    streams: pd.DataFrame
    n_permutations: int
    scores: pd.DataFrame

    def differs(self, alpha: float = 0.05) -> bool:
        """Whether the test rejects "the same process" at level ``alpha``."""
        _check_alpha(alpha)
        return self.p_value <= alpha

    def differing_streams(self, alpha: float = 0.05) -> list[str]:
        """The streams whose own p-value is at most ``alpha``."""
        _check_alpha(alpha)
        return list(self.streams.index[self.streams["p_value"] <= alpha])


def _check_alpha(alpha) -> None:
    if not is_real(alpha) or not 0 < alpha < 1:
        raise ValueError(f"alpha must be a number in (0, 1), got {alpha!r}")


def _clone(estimator, **changes):
    """A fresh, unfitted copy of an estimator of this package, with ``changes``."""
    return type(estimator)(**{**estimator.get_params(), **changes})


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(2**31))


def _stream(symbols: np.ndarray, r: int) -> np.ndarray:
    """Stream ``r`` of (T,) or (T, R) symbols."""
    return symbols if symbols.ndim == 1 else symbols[:, r]


def split_parts(n: int, train_fraction: float, rng: np.random.Generator) -> np.ndarray:
    """A random boolean mask of the ``round(n * train_fraction)`` training recordings
    of ``n`` (at least one in each part)."""
    n_train = min(max(1, round(n * train_fraction)), n - 1)
    mask = np.zeros(n, dtype=bool)
    mask[rng.permutation(n)[:n_train]] = True
    return mask


def _check_set(trajectories, name: str) -> list:
    if isinstance(trajectories, np.ndarray) or not isinstance(trajectories, (list, tuple)):
        raise TypeError(f"{name} must be a list of (t, d) arrays, got "
                        f"{type(trajectories).__name__}")
    if len(trajectories) < MIN_RECORDINGS:
        raise ValueError(f"{name} has {len(trajectories)} recording(s): the test needs at "
                         f"least {MIN_RECORDINGS} (two to fit its HMM, two to score), "
                         "and many more for power")
    return list(trajectories)


#: the fewest recordings a set may have: two to train its HMMs, two to test
MIN_RECORDINGS = 4


def similarity_test(source, other, encoder, hmm, *, subsequence: int = 40,
                    train_fraction: float = 0.5, n_permutations: int = 999,
                    n_boot: int = 1000, confidence: float = 0.95, random_state=None,
                    fit_params: dict | None = None) -> TwoSampleResult:
    """Test "``other`` is the same process as ``source``" (lists of (t, d) arrays).

    ``encoder``: an unfitted encoder (``StreamEncoder``, ``SymbolEncoder``), cloned and
    fitted on both sets pooled. ``hmm``: an unfitted ``DiscreteHMM``, cloned per set and
    stream and given the stream's alphabet, trained on ``subsequence``-long pieces
    (``pipeline.WHOLE``: whole recordings) with ``fit_params``. ``train_fraction`` of
    each set's recordings train the HMMs; the rest are scored. Each set needs at least
    ``MIN_RECORDINGS``. Deterministic for an int ``random_state``.
    """
    for key, value in (("n_permutations", n_permutations), ("n_boot", n_boot)):
        if not is_int(value) or value < 1:
            raise ValueError(f"{key} must be an int >= 1, got {value!r}")
    for key, value in (("train_fraction", train_fraction), ("confidence", confidence)):
        if not is_real(value) or not 0 < value < 1:
            raise ValueError(f"{key} must be a number in (0, 1), got {value!r}")
    sets = (_check_set(source, "source"), _check_set(other, "other"))
    rng = np.random.default_rng(random_state)
    fitted = _clone(encoder, random_state=_seed(rng)).fit(sets[0] + sets[1])
    symbols = [fitted.transform(s) for s in sets]
    train = [split_parts(len(s), train_fraction, rng) for s in sets]
    names = list(getattr(fitted, "stream_names_", ["symbols"]))
    alphabets = np.atleast_1d(fitted.n_symbols_)
    test = [[q for q, t in zip(sym, mask) if not t] for sym, mask in zip(symbols, train)]
    held = test[0] + test[1]
    loglik = np.zeros((2, len(held), len(names)))  # [model U or V, test recording, stream]
    for j in (0, 1):
        fitting = [q for q, t in zip(symbols[j], train[j]) if t]
        for r, size in enumerate(alphabets):
            model = _clone(hmm, n_symbols=int(size), random_state=_seed(rng))
            model.fit(cut([_stream(q, r) for q in fitting], subsequence, 1),
                      **(fit_params or {}))
            pieces = [_stream(q, r) for q in held]
            loglik[j, :, r] = np.bincount(origins(pieces, subsequence, 1),
                                          model.score_many(cut(pieces, subsequence, 1)),
                                          minlength=len(held))
    labels = np.repeat([0, 1], [len(test[0]), len(test[1])])
    lengths = np.array([len(q) for q in held], dtype=float)
    d = loglik[0] - loglik[1]
    observed = _gaps(d, lengths, labels[None])[0]
    permuted = _gaps(d, lengths, _permuted(labels, n_permutations, rng))
    centre, spread = permuted.mean(axis=0), permuted.std(axis=0)
    spread = np.where(spread > 0, spread, 1.0)
    z = (observed - centre) / spread
    p_value = _p_value(z.max(), ((permuted - centre) / spread).max(axis=1))
    streams = pd.DataFrame(
        {"statistic": observed, "z": z,
         "p_value": [_p_value(observed[r], permuted[:, r]) for r in range(len(names))]},
        index=pd.Index(names, name="stream"))
    combined = np.concatenate([loglik, loglik.mean(axis=2, keepdims=True)], axis=2)
    effects = _effects(combined, lengths, labels, n_boot, confidence, rng)
    every = effects.iloc[-1]
    tails = [(1 - confidence) / 2, (1 + confidence) / 2]
    null = np.exp(-0.5 * np.quantile(permuted.mean(axis=1), tails))[::-1]
    return TwoSampleResult(
        float(p_value),
        tuple(float(every[c]) for c in ("symmetric", "symmetric_low", "symmetric_high")),
        tuple(float(every[c]) for c in ("sigma", "sigma_low", "sigma_high")),
        (float(null[0]), float(null[1])),
        streams.join(effects.iloc[:-1].set_axis(streams.index)), n_permutations,
        _scores(symbols, train, loglik, names))


def _scores(symbols, train, loglik, names) -> pd.DataFrame:
    """One row per recording: which part it was in, and its test scores."""
    rows = pd.DataFrame({
        "set": np.repeat(["source", "other"], [len(s) for s in symbols]),
        "index": np.concatenate([np.arange(len(s)) for s in symbols]),
        "part": np.where(np.concatenate(train), "train", "test"),
        "symbols": [len(q) for s in symbols for q in s]})
    tested = rows["part"].to_numpy() == "test"
    for r, name in enumerate(names):
        for j, side in enumerate(("source", "other")):
            column = np.full(len(rows), np.nan)
            column[tested] = loglik[j, :, r]
            rows[f"loglik_{side}/{name}"] = column
    return rows


def _p_value(observed: float, permuted: np.ndarray) -> float:
    """``(1 + #{permuted >= observed}) / (1 + n)``, ties to round-off counted."""
    tie = 1e-12 * max(1.0, abs(observed))
    return (1 + int(np.sum(permuted >= observed - tie))) / (1 + len(permuted))


def _gaps(d: np.ndarray, lengths: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Each stream's gap for set labels ``labels`` (B, n): the per-symbol mean of
    log P(x|U) - log P(x|V) (``d``, (n, R)) over set 0 less that over set 1: (B, R)."""
    u = (labels == 0).astype(float)
    v = 1.0 - u
    return (u @ d) / (u @ lengths)[:, None] - (v @ d) / (v @ lengths)[:, None]


def _permuted(labels: np.ndarray, n: int, rng) -> np.ndarray:
    """``n`` random relabellings of the test recordings: (n, recordings)."""
    return labels[np.argsort(rng.random((n, len(labels))), axis=1)]


def _effects(loglik, lengths, labels, n_boot: int, confidence: float, rng) -> pd.DataFrame:
    """Per stream, the held-out symmetric sigma and Eq. 7's sigma, each with an
    expanded percentile interval (``similarity.expanded_interval``) from resampling
    each set's test recordings whole."""
    sides = []
    for j in (0, 1):
        members = np.flatnonzero(labels == j)
        draws = rng.integers(0, len(members), size=(n_boot, len(members)))
        sides.append(np.vstack([members, members[draws]]))  # row 0: the data as they are

    def pooled(model: int, side: int) -> np.ndarray:  # (1 + n_boot, R)
        rows = sides[side]
        return loglik[model][rows].sum(axis=1) / lengths[rows].sum(axis=1)[:, None]

    log_symmetric = 0.5 * (pooled(1, 0) - pooled(0, 0) + pooled(0, 1) - pooled(1, 1))
    log_sigma = pooled(0, 1) - pooled(0, 0)
    # the expanded percentile interval: with a dozen recordings a side the plain one is
    # too narrow (the toy's coverage study measured it: docs/trust_sigma.md)
    level = expanded_level(confidence, int(min(np.bincount(labels))))
    out = {}
    for name, values in (("symmetric", np.exp(log_symmetric)), ("sigma", np.exp(log_sigma))):
        low, high = np.quantile(values[1:], [level, 1 - level], axis=0)
        out[name], out[f"{name}_low"], out[f"{name}_high"] = values[0], low, high
    return pd.DataFrame(out)


def power_on_source(source, run_test, *, rate: float | None, perturbations=None,
                    repeats: int = 10, alpha: float = 0.05, max_half: int | None = None,
                    random_state=None) -> pd.DataFrame:
    """What the test sees on this source: its rejection rate at ``alpha`` against each
    standard change (``hmmskill.perturbations.PERTURBATIONS`` by default) applied to
    held-out source recordings, and on the unchanged ones (``"none"``: the error
    rate).

    Each of ``repeats`` rounds deals the source's recordings at random into two halves
    (of at most ``max_half`` recordings each, drawn at random: a large source's power
    is measured on a sample of it, at a cost that does not grow with it),
    changes the second half (each change sized by the first half, its reference) and
    tests the halves with ``run_test(a, b, seed)`` (a ``TwoSampleResult``). Half the
    source against half is a smaller comparison than the user's, so the power is, if
    anything, too low for sets of the source's size. Changes that need the sample rate
    (a jerk at 4 Hz) are left out when ``rate`` is None. Returns one row per change:
    ``description``, ``rejected`` (of ``repeats``), ``power``.
    """
    if not is_int(repeats) or repeats < 1:
        raise ValueError(f"repeats must be an int >= 1, got {repeats!r}")
    _check_alpha(alpha)
    source = _check_set(source, "source")
    if len(source) < 2 * MIN_RECORDINGS:
        raise ValueError(f"source has {len(source)} recordings: measuring the test's "
                         f"power on it needs {2 * MIN_RECORDINGS} (two halves of "
                         f"{MIN_RECORDINGS})")
    changes = dict(PERTURBATIONS if perturbations is None else perturbations)
    if rate is None:
        changes.pop("jerky", None)
    rng = np.random.default_rng(random_state)
    rejected = {name: 0 for name in ["none", *changes]}
    if max_half is not None and (not is_int(max_half) or max_half < MIN_RECORDINGS):
        raise ValueError(f"max_half must be None or an int >= {MIN_RECORDINGS}, got "
                         f"{max_half!r}")
    size = len(source) if max_half is None else min(len(source), 2 * max_half)
    for _ in range(repeats):
        drawn = (np.arange(size) if size == len(source)
                 else rng.permutation(len(source))[:size])
        half = split_parts(size, 0.5, rng)
        a = [source[i] for i, h in zip(drawn, half) if h]
        b = [source[i] for i, h in zip(drawn, half) if not h]
        for name in rejected:
            changed = b if name == "none" else [changes[name](x, rate, rng, a) for x in b]
            rejected[name] += run_test(a, changed, _seed(rng)).differs(alpha)
    return pd.DataFrame({
        "description": ["no change (the error rate)",
                        *(changes[n].describe for n in changes)],
        "rejected": list(rejected.values()),
        "power": [v / repeats for v in rejected.values()]},
        index=pd.Index(list(rejected), name="change"))
