"""The non-HMM two-sample tests: what each recording feature means, calibration on
null data, power on obvious changes, determinism, and input errors."""


import numpy as np
import pytest
from scipy.signal import lfilter

from hmmskill import baselines
from hmmskill.baselines import (
    ROUGHNESS_FLOOR, BaselineResult, classifier_test, energy_test, feature_names,
    mmd_test, recording_features,
)

# hyppo warns on every call with fewer than 1,000 permutations; these tests use fewer
# on purpose, and check the p-values themselves
pytestmark = pytest.mark.filterwarnings("ignore:The number of replications is low")

TESTS = {"energy": energy_test, "mmd": mmd_test, "classifier_auc": classifier_test}


def ar1(rng, n, t=300, d=2, phi=0.9, offset=0.0, noise=0.1):
    """``n`` recordings of unit-variance AR(1) columns plus white noise of std ``noise``."""
    innovations = rng.normal(size=(n, t, d)) * np.sqrt(1 - phi ** 2)
    slow = lfilter([1.0], [1.0, -phi], innovations, axis=1)
    return list(slow + offset + noise * rng.normal(size=(n, t, d)))


@pytest.fixture(scope="module")
def compiled():
    """hyppo's numba kernels, compiled (or loaded from numba's cache) once."""
    rng = np.random.default_rng(0)
    energy_test(ar1(rng, 4), ar1(rng, 4), 25, n_permutations=5, random_state=0)


def _unit_reference(t=400, d=1):
    """A reference set with column mean 0 and std 1, so features read in raw units."""
    return [np.tile([[-1.0], [1.0]], (t // 2, d))]


def _named(features, n_columns):
    return dict(zip(feature_names(n_columns), features))


# --- features -----------------------------------------------------------------------

def test_features_shape_and_names():
    rng = np.random.default_rng(1)
    features = recording_features(ar1(rng, 5, t=250, d=3), window=50)
    assert features.shape == (5, 24)
    names = feature_names(3)
    assert len(names) == 24 and len(set(names)) == 24
    assert names[:4] == ["level_mean[0]", "level_mean[1]", "level_mean[2]",
                         "velocity_mean[0]"]
    assert names[12] == "level_std[0]" and names[-1] == "roughness_std[2]"
    # default hop is half a window
    recordings = ar1(rng, 2, t=250, d=3)
    np.testing.assert_array_equal(recording_features(recordings, 50),
                                  recording_features(recordings, 50, hop=25))


def test_offset_moves_only_the_level_mean():
    rng = np.random.default_rng(2)
    recording = ar1(rng, 1, t=400, d=2)[0]
    shifted = recording + np.array([1.5, 0.0])
    reference = ar1(rng, 4, t=400, d=2)
    base, moved = recording_features([recording, shifted], 40, reference=reference)
    std = np.concatenate(reference).std(axis=0)[0]
    change = _named(moved - base, 2)
    assert change.pop("level_mean[0]") == pytest.approx(1.5 / std)
    np.testing.assert_allclose(list(change.values()), 0.0, atol=1e-12)


def test_a_ramp_has_constant_velocity_and_no_roughness():
    t = np.arange(400.0)
    ramp = (0.25 * t)[:, None]
    features = _named(recording_features([ramp], 40, reference=_unit_reference())[0], 1)
    assert features["velocity_mean[0]"] == pytest.approx(0.25)
    assert features["speed_mean[0]"] == pytest.approx(0.25)
    assert features["velocity_std[0]"] == pytest.approx(0.0, abs=1e-12)
    assert features["roughness_mean[0]"] == pytest.approx(np.log(ROUGHNESS_FLOOR))
    # consecutive windows sit half a window apart: levels climb by 0.25 * 20 each
    windows = (400 - 40) // 20 + 1
    assert features["level_std[0]"] == pytest.approx(5.0 * np.std(np.arange(windows)))
    falling = _named(recording_features([-ramp], 40, reference=_unit_reference())[0], 1)
    assert falling["velocity_mean[0]"] == pytest.approx(-0.25)
    assert falling["speed_mean[0]"] == pytest.approx(0.25)


def test_amplitude_tempo_and_noise_each_move_their_features():
    t = np.arange(800) / 50.0
    reference = _unit_reference()

    def features(amplitude=1.0, hertz=0.5, noise=0.0):
        rng = np.random.default_rng(3)
        signal = amplitude * np.sin(2 * np.pi * hertz * t) + noise * rng.normal(size=t.size)
        return _named(recording_features([signal[:, None]], 25, reference=reference)[0], 1)

    base = features()
    louder, faster, noisy = features(amplitude=2.0), features(hertz=1.0), features(noise=0.05)
    # amplitude: the window levels spread twice as far, and the speed doubles
    assert louder["level_std[0]"] == pytest.approx(2 * base["level_std[0]"], rel=1e-9)
    assert louder["speed_mean[0]"] == pytest.approx(2 * base["speed_mean[0]"], rel=1e-9)
    # tempo: twice the frequency, about twice the speed; the level stays centred
    assert 1.8 < faster["speed_mean[0]"] / base["speed_mean[0]"] < 2.2
    assert abs(faster["level_mean[0]"]) < 0.1
    # noise: the roughness jumps by orders of magnitude while level and speed barely
    # notice it
    assert noisy["roughness_mean[0]"] - base["roughness_mean[0]"] > 5.0
    assert abs(noisy["level_mean[0]"] - base["level_mean[0]"]) < 0.01


# --- calibration, power, determinism --------------------------------------------------

@pytest.fixture(scope="module")
def null_p_values(compiled):
    """p-values of each test on 40 pairs of sets of the same AR(1) process (10 vs 10
    recordings of 200 x 2); 39 permutations, so that p <= 0.05 is reachable."""
    rng = np.random.default_rng(4)
    p_values = {name: [] for name in TESTS}
    for repetition in range(40):
        source, other = ar1(rng, 10, t=200), ar1(rng, 10, t=200)
        for name, test in TESTS.items():
            options = {"n_splits": 2} if name == "classifier_auc" else {}
            p_values[name].append(test(source, other, 25, n_permutations=39,
                                       random_state=repetition, **options).p_value)
    return {name: np.array(values) for name, values in p_values.items()}


@pytest.mark.parametrize("name", list(TESTS))
def test_error_rate_on_null_data(null_p_values, name):
    p = null_p_values[name]
    assert ((p > 0) & (p <= 1)).all()
    assert np.mean(p <= 0.05) <= 0.2
    # a test that never rejects is no test: under the null p is near uniform
    assert 0.3 < p.mean() < 0.7


@pytest.mark.parametrize("change", ["offset", "noise"])
@pytest.mark.parametrize("name", list(TESTS))
def test_obvious_differences_are_found(compiled, name, change):
    rng = np.random.default_rng(5)
    source = ar1(rng, 12)
    other = ar1(rng, 12, offset=1.0) if change == "offset" else ar1(rng, 12, noise=0.5)
    result = TESTS[name](source, other, 25, n_permutations=99, random_state=0)
    assert result == BaselineResult(name, result.statistic, result.p_value, 99)
    assert result.p_value < 0.05


@pytest.mark.parametrize("name", list(TESTS))
def test_a_seed_fixes_the_result(compiled, name):
    rng = np.random.default_rng(6)
    source, other = ar1(rng, 6), ar1(rng, 6, offset=0.2)
    first = TESTS[name](source, other, 25, n_permutations=19, random_state=11)
    again = TESTS[name](source, other, 25, n_permutations=19, random_state=11)
    assert first == again
    from_generator = TESTS[name](source, other, 25, n_permutations=19,
                                 random_state=np.random.default_rng(11))
    assert from_generator == TESTS[name](source, other, 25, n_permutations=19,
                                         random_state=np.random.default_rng(11))


def test_mmd_p_value_is_hyppos_own(compiled):
    """hyppo 0.5.2's MMD.test ignores its random_state and draws from numpy's global
    generator; seeded that way, it gives mmd_test's p-value."""
    from hyppo.ksample import MMD

    rng = np.random.default_rng(7)
    source, other = ar1(rng, 8), ar1(rng, 8, offset=0.3)
    result = mmd_test(source, other, 25, n_permutations=99, random_state=5)
    x, y = baselines._pair_features(source, other, 25)
    state = np.random.get_state()
    try:
        np.random.seed(5)
        stat, p_value = MMD().test(x, y, reps=99, auto=False)
    finally:
        np.random.set_state(state)
    assert (result.statistic, result.p_value) == pytest.approx((stat, p_value))


def test_classifier_statistic_is_scikit_learns_cross_validated_auc():
    from sklearn.linear_model import LogisticRegression
    from sklearn.model_selection import cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    rng = np.random.default_rng(8)
    source, other = ar1(rng, 10), ar1(rng, 9, offset=0.3)
    result = classifier_test(source, other, 25, n_permutations=9, random_state=3)
    x, y = baselines._pair_features(source, other, 25)
    labels = np.r_[np.zeros(10, dtype=int), np.ones(9, dtype=int)]
    folds = baselines._stratified_folds(labels, 5, np.random.default_rng(3))
    model = make_pipeline(StandardScaler(),
                          LogisticRegression(solver="liblinear", random_state=0))
    expected = cross_val_score(model, np.vstack([x, y]), labels, cv=folds,
                               scoring="roc_auc").mean()
    assert result.statistic == pytest.approx(expected)


# --- input errors -----------------------------------------------------------------------

def _good(n=4, t=60, d=2):
    return ar1(np.random.default_rng(9), n, t=t, d=d)


def _with(recordings, index, value):
    recordings = list(recordings)
    recordings[index] = value
    return recordings


def _nan_at_row(recording, row):
    recording = recording.copy()
    recording[row, 1] = np.nan
    return recording


BAD_PAIRS = {
    "non-finite": (_good(), _with(_good(), 1, _nan_at_row(_good()[1], 7)),
                   r"other\[1\] has a non-finite value \(first at row 7\)"),
    "columns within a set": (_with(_good(), 2, _good(d=3)[0]), _good(),
                             r"source\[2\] has 3 columns; source\[0\] has 2"),
    "columns between sets": (_good(), _with(_good(), 0, _good(d=3)[0]),
                             r"other\[0\] has 3 columns; source has 2"),
    "too short": (_with(_good(), 1, _good(t=10)[0]), _good(),
                  r"source\[1\] has 10 rows, fewer than window=25"),
    "not 2-D": (_with(_good(), 0, np.zeros(60)), _good(),
                r"source\[0\] must be a 2-D \(t, d\) array, got shape \(60,\)"),
    "one recording": (_good(), _good(n=1), r"other holds 1 recording\(s\); at least "),
    "one array": (_good()[0], _good(), r"source must be a list of \(t, d\) recordings"),
}


@pytest.mark.parametrize("name", list(TESTS))
@pytest.mark.parametrize("case", list(BAD_PAIRS))
def test_input_errors_name_the_set_and_recording(name, case):
    source, other, message = BAD_PAIRS[case]
    with pytest.raises(ValueError, match=message):
        TESTS[name](source, other, 25, n_permutations=5, random_state=0)


@pytest.mark.parametrize("name", list(TESTS))
def test_bad_settings_are_refused(name):
    with pytest.raises(ValueError, match="window must be an integer >= 3"):
        TESTS[name](_good(), _good(), 2)
    with pytest.raises(ValueError, match="n_permutations must be a positive integer"):
        TESTS[name](_good(), _good(), 25, n_permutations=0)


@pytest.mark.parametrize("name", list(TESTS))
def test_fewest_recordings(compiled, name):
    fewest = baselines.MIN_RECORDINGS[name]
    result = TESTS[name](_good(n=fewest), _good(n=fewest), 25, n_permutations=5,
                         random_state=0)
    assert 0 < result.p_value <= 1
    with pytest.raises(ValueError, match=rf"source holds {fewest - 1} recording\(s\); "
                                         rf"at least {fewest} are needed"):
        TESTS[name](_good(n=fewest - 1), _good(n=fewest), 25, n_permutations=5)


def test_feature_input_errors():
    with pytest.raises(ValueError, match=r"trajectories\[1\] has a non-finite value"):
        recording_features(_with(_good(), 1, _nan_at_row(_good()[1], 0)), 25)
    with pytest.raises(ValueError, match=r"reference\[0\] has 3 columns; trajectories has 2"):
        recording_features(_good(), 25, reference=_good(d=3))
    with pytest.raises(ValueError, match="hop must be a positive integer"):
        recording_features(_good(), 25, hop=0)


# --- speed ------------------------------------------------------------------------------
