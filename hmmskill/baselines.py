"""Two-sample tests without an HMM, reported beside the HMM's validation.

``study=validate`` asks whether rollouts and demonstrations come from one process. The
exchangeable unit is the whole recording (a ``(t, d)`` array), so every test here first
turns each recording into one feature vector (:func:`recording_features`) and then
compares two sets of such vectors with a well-kept test: the energy distance
(Szekely and Rizzo) and the maximum mean discrepancy (Gretton et al., 2012) from
hyppo, and a classifier two-sample test (Lopez-Paz and Oquab, ICLR 2017) with
scikit-learn. Each returns a :class:`BaselineResult` whose p-value comes from
permutations of whole recordings between the two sets.

Every normalization before a test is computed from the pooled set (source and other
together), so the feature map does not depend on which recording carries which label
and permuting the labels stays an exact permutation test.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ._estimator import is_int

#: The per-window quantities, in the order of :func:`recording_features`' columns.
WINDOW_FEATURES = ("level", "velocity", "speed", "roughness")
#: How a recording summarizes its windows' quantities, in column order.
SUMMARIES = ("mean", "std")
#: Added to the mean squared second difference before its log: far below the jerk of
#: any real recording in normalized units, it keeps a straight-line window finite.
ROUGHNESS_FLOOR = 1e-10


@dataclass(frozen=True)
class BaselineResult:
    """One two-sample test: its name, statistic (larger means more different), the
    permutation p-value ``(1 + #{null >= observed}) / (1 + n_permutations)`` and the
    number of permutations it drew."""

    name: str
    statistic: float
    p_value: float
    n_permutations: int


# --- input checks -----------------------------------------------------------------

def _check_window(window, hop):
    """``window`` and ``hop`` as ints; ``hop`` defaults to half a window."""
    if not is_int(window) or window < 3:
        raise ValueError("window must be an integer >= 3 (the roughness takes second "
                         f"differences), got {window!r}")
    if hop is None:
        hop = window // 2
    if not is_int(hop) or hop < 1:
        raise ValueError(f"hop must be a positive integer, got {hop!r}")
    return int(window), int(hop)


def _check_permutations(n_permutations):
    if not is_int(n_permutations) or n_permutations < 1:
        raise ValueError(f"n_permutations must be a positive integer, got {n_permutations!r}")
    return int(n_permutations)


def _check_set(recordings, name: str, window: int, *, min_recordings: int = 1,
               n_columns: int | None = None, columns_from: str = "") -> list[np.ndarray]:
    """``recordings`` as a list of finite float ``(t, d)`` arrays with ``t >= window``
    and, when ``n_columns`` is given, ``d == n_columns`` (the count of
    ``columns_from``, named in the error). Errors name the set and the recording."""
    if isinstance(recordings, np.ndarray) and recordings.ndim == 2:
        raise ValueError(f"{name} must be a list of (t, d) recordings, got one array of "
                         f"shape {recordings.shape}")
    if isinstance(recordings, (str, bytes)) or not isinstance(recordings,
                                                              (Sequence, np.ndarray)):
        raise ValueError(f"{name} must be a list of (t, d) recordings, "
                         f"got {type(recordings).__name__}")
    if len(recordings) < min_recordings:
        raise ValueError(f"{name} holds {len(recordings)} recording(s); at least "
                         f"{min_recordings} are needed")
    checked = []
    for i, recording in enumerate(recordings):
        try:
            array = np.asarray(recording, dtype=float)
        except (TypeError, ValueError) as error:
            raise ValueError(f"{name}[{i}] is not a numeric array: {error}") from None
        if array.ndim != 2:
            raise ValueError(f"{name}[{i}] must be a 2-D (t, d) array, got shape "
                             f"{array.shape}")
        if array.shape[1] == 0:
            raise ValueError(f"{name}[{i}] has no columns")
        if n_columns is None:
            n_columns, columns_from = array.shape[1], f"{name}[{i}]"
        elif array.shape[1] != n_columns:
            raise ValueError(f"{name}[{i}] has {array.shape[1]} columns; {columns_from} "
                             f"has {n_columns}")
        if array.shape[0] < window:
            raise ValueError(f"{name}[{i}] has {array.shape[0]} rows, fewer than "
                             f"window={window}")
        if not np.isfinite(array).all():
            bad = int(np.argwhere(~np.isfinite(array))[0, 0])
            raise ValueError(f"{name}[{i}] has a non-finite value (first at row {bad})")
        checked.append(array)
    return checked


#: Fewest recordings per set: two for the classifier; hyppo's k-sample tests refuse
#: sets of three or fewer.
MIN_RECORDINGS = {"classifier_auc": 2, "energy": 4, "mmd": 4}


def _check_pair(source, other, window, min_recordings):
    source = _check_set(source, "source", window, min_recordings=min_recordings)
    other = _check_set(other, "other", window, min_recordings=min_recordings,
                       n_columns=source[0].shape[1], columns_from="source")
    return source, other


# --- features -----------------------------------------------------------------------

def feature_names(n_columns: int) -> list[str]:
    """Names of :func:`recording_features`' ``8 * n_columns`` columns, in order:
    ``"{feature}_{summary}[{column}]"``, summary outermost, then feature, then column."""
    return [f"{feature}_{summary}[{j}]" for summary in SUMMARIES
            for feature in WINDOW_FEATURES for j in range(n_columns)]


def _pooled_moments(recordings: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of each column over every row of every recording;
    a constant column keeps its scale (std 1), so that its offsets still show."""
    rows = np.concatenate(recordings, axis=0)
    std = rows.std(axis=0)
    return rows.mean(axis=0), np.where(std > 0, std, 1.0)


def _window_features(z: np.ndarray, window: int, hop: int) -> np.ndarray:
    """``(n_windows, 4, d)``: level, velocity, speed and roughness of each window."""
    windows = sliding_window_view(z, window, axis=0)[::hop]  # (n_windows, d, window)
    step = np.diff(windows, axis=-1)
    bend = np.diff(step, axis=-1)
    return np.stack([windows.mean(axis=-1),
                     step.mean(axis=-1),
                     np.abs(step).mean(axis=-1),
                     np.log((bend ** 2).mean(axis=-1) + ROUGHNESS_FLOOR)], axis=1)


def recording_features(trajectories, window: int, hop: int | None = None,
                       reference=None) -> np.ndarray:
    """One feature vector per recording, summarizing its short windows: ``(n, 8 d)``.

    Columns are first normalized by the ``reference`` set's pooled mean and standard
    deviation (default: the ``trajectories``' own). Each plain window of ``window``
    samples, ``hop`` apart (default ``window // 2``), gives per column:

    - level, the window's mean: catches offsets;
    - velocity, its mean first difference (net drift per sample): catches direction
      and tempo of slow movements;
    - speed, its mean absolute first difference: catches tempo, and noise;
    - roughness, ``log(mean second difference ** 2 + ROUGHNESS_FLOOR)``: catches noise
      and jerk, which first differences of a slow movement hide.

    A recording's vector is the mean over its windows of each quantity (where the
    recording sits on average), then the standard deviation over its windows (how much
    it moves between windows: amplitude of the movement, steadiness of tempo and
    noise); :func:`feature_names` names the columns. The window mean, not a spectrum,
    carries slow movements: amplitude spectra of short windows put a reach under 1 Hz
    in their first bin.
    """
    window, hop = _check_window(window, hop)
    trajectories = _check_set(trajectories, "trajectories", window)
    n_columns = trajectories[0].shape[1]
    if reference is None:
        reference = trajectories
    else:
        reference = _check_set(reference, "reference", window, n_columns=n_columns,
                               columns_from="trajectories")
    mean, std = _pooled_moments(reference)
    rows = []
    for recording in trajectories:
        per_window = _window_features((recording - mean) / std, window, hop)
        rows.append(np.concatenate([per_window.mean(axis=0).ravel(),
                                    per_window.std(axis=0).ravel()]))
    return np.stack(rows)


def _pair_features(source, other, window: int,
                   min_recordings: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Both sets' recording features, normalized by the pooled set, then each feature
    standardized by the pooled features (a constant feature is left unscaled)."""
    source, other = _check_pair(source, other, window, min_recordings)
    pooled = source + other
    features = recording_features(pooled, window, reference=pooled)
    std = features.std(axis=0)
    features = (features - features.mean(axis=0)) / np.where(std > 0, std, 1.0)
    return features[:len(source)], features[len(source):]


def _hyppo_seed(random_state):
    """hyppo seeds with an int or a legacy RandomState (sklearn's check_random_state):
    an int goes through unchanged, so a result can be reproduced with hyppo directly;
    a numpy Generator gives one."""
    if random_state is None or is_int(random_state):
        return random_state
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(np.iinfo(np.int32).max))
    raise ValueError("random_state must be None, an integer or a numpy Generator, "
                     f"got {type(random_state).__name__}")


# --- the tests ----------------------------------------------------------------------

def energy_test(source, other, window: int, n_permutations: int = 1000,
                random_state=None) -> BaselineResult:
    """Energy-distance two-sample test (hyppo.ksample.Energy) on recording features.

    ``auto=False`` keeps hyppo on its permutation test: with more than 20 recordings in
    all, its default switches to a chi-squared approximation and ignores
    ``n_permutations``. hyppo's p-value is ``(1 + #{null >= observed}) / (1 + reps)``,
    and its permutations follow ``random_state``.
    """
    from hyppo.ksample import Energy

    n_permutations = _check_permutations(n_permutations)
    x, y = _pair_features(source, other, window, MIN_RECORDINGS["energy"])
    stat, p_value = Energy().test(x, y, reps=n_permutations, auto=False,
                                  random_state=_hyppo_seed(random_state))
    return BaselineResult("energy", float(stat), float(p_value), n_permutations)


def mmd_test(source, other, window: int, n_permutations: int = 1000,
             random_state=None) -> BaselineResult:
    """Maximum mean discrepancy (hyppo.ksample.MMD, gaussian kernel with hyppo's
    median-distance bandwidth) on recording features.

    The statistic is ``MMD().statistic``. The p-value repeats what ``MMD().test`` does
    (the pooled features against their labels, hyppo's kernels, HSIC's permutation
    test, as in hyppo.independence.Hsic.test), because hyppo 0.5.2's Hsic.test drops
    its ``random_state`` and draws its permutations from numpy's global generator: the
    same seed would give a different p-value on every call. With an integer seed, this
    p-value equals hyppo's own after ``np.random.seed(seed)``.
    """
    from hyppo.independence import Hsic
    from hyppo.ksample import MMD, k_sample_transform
    from hyppo.tools import compute_kern, perm_test

    n_permutations = _check_permutations(n_permutations)
    x, y = _pair_features(source, other, window, MIN_RECORDINGS["mmd"])
    pooled, labels = k_sample_transform([x, y])
    kernel_pooled, kernel_labels = compute_kern(pooled, labels, metric="gaussian")
    _, p_value, _ = perm_test(Hsic(compute_kernel=None).statistic, kernel_pooled,
                              kernel_labels, reps=n_permutations, is_distsim=True,
                              random_state=_hyppo_seed(random_state))
    return BaselineResult("mmd", float(MMD().statistic(x, y)), float(p_value),
                          n_permutations)


def _held_out_auc(scores: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """ROC AUC of each row of ``scores`` (Mann-Whitney U over ranks, ties halved)."""
    from scipy.stats import rankdata

    ranks = rankdata(scores, axis=-1)
    positive = labels == 1
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    u = ranks[:, positive].sum(axis=-1) - n_pos * (n_pos + 1) / 2
    return u / (n_pos * n_neg)


def _stratified_folds(labels: np.ndarray, n_splits: int, rng: np.random.Generator):
    """``min(n_splits, smaller set)`` shuffled stratified folds as (train, test) pairs."""
    from sklearn.model_selection import StratifiedKFold

    n_folds = min(int(n_splits), int(np.bincount(labels).min()))
    splitter = StratifiedKFold(n_folds, shuffle=True,
                               random_state=int(rng.integers(np.iinfo(np.int32).max)))
    return list(splitter.split(np.zeros((len(labels), 1)), labels))


def classifier_test(source, other, window: int, n_permutations: int = 200,
                    random_state=None, n_splits: int = 5) -> BaselineResult:
    """Classifier two-sample test (Lopez-Paz and Oquab, ICLR 2017) on recording features.

    A scikit-learn Pipeline (StandardScaler, then L2 logistic regression with C = 1)
    learns to tell the sets apart; the statistic is its held-out ROC AUC, averaged over
    stratified folds (``min(n_splits, smaller set)`` of them), 0.5 for sets it cannot
    tell apart. AUC rather than accuracy: with 20 recordings a side, accuracy takes few
    values and wastes the classifier's ranking, so the permutation p-value is coarser
    and the test weaker.

    The null distribution refits the whole procedure after shuffling which features
    sit in which row, with the labels and folds kept: that is the same as permuting
    labels, and every fold stays stratified. The p-value is
    ``(1 + #{null >= observed}) / (1 + n_permutations)``.

    What is vectorized: the folds are drawn once, the AUCs of all permutations are
    computed in one ranking per fold, held-out scores come from the fitted scaler and
    coefficients as one linear map, and scikit-learn's per-call parameter checks are
    switched off (the inputs are checked once, here). The fits themselves stay
    scikit-learn's, ``(1 + n_permutations) * folds`` of them, with the liblinear
    solver: on problems this small it is the quickest of scikit-learn's solvers. It
    also penalizes the intercept, which standardized features and balanced folds keep
    near zero anyway.
    """
    import sklearn
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    n_permutations = _check_permutations(n_permutations)
    if not is_int(n_splits) or n_splits < 2:
        raise ValueError(f"n_splits must be an integer >= 2, got {n_splits!r}")
    x, y = _pair_features(source, other, window, MIN_RECORDINGS["classifier_auc"])
    features = np.vstack([x, y])
    labels = np.r_[np.zeros(len(x), dtype=int), np.ones(len(y), dtype=int)]
    rng = np.random.default_rng(random_state)
    folds = _stratified_folds(labels, n_splits, rng)
    orders = [np.arange(len(labels))] + [rng.permutation(len(labels))
                                         for _ in range(n_permutations)]
    model = make_pipeline(StandardScaler(),
                          LogisticRegression(solver="liblinear", random_state=0))
    scaler, classifier = model[0], model[-1]
    scores = np.empty((len(orders), len(labels)))
    with sklearn.config_context(assume_finite=True, skip_parameter_validation=True):
        for row, order in enumerate(orders):
            shuffled = features[order]
            for train, test in folds:
                model.fit(shuffled[train], labels[train])
                # the scaler and the linear model compose to one linear map: applying
                # it directly skips the pipeline's second round of input checks
                weights = classifier.coef_[0] / scaler.scale_
                scores[row, test] = (shuffled[test] @ weights + classifier.intercept_[0]
                                     - scaler.mean_ @ weights)
    auc = np.mean([_held_out_auc(scores[:, test], labels[test]) for _, test in folds],
                  axis=0)
    p_value = (1 + np.count_nonzero(auc[1:] >= auc[0])) / (1 + n_permutations)
    return BaselineResult("classifier_auc", float(auc[0]), float(p_value), n_permutations)
