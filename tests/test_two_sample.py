"""The HMM two-sample test: an exact permutation p-value calibrated on null data, power
on obvious changes and the streams that carry them, determinism, the train/test parts,
the gap statistic and effects recomputed by hand from the scores, input errors, and the
power of the test on a source's own recordings."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from hmmskill.encoding import SymbolEncoder
from hmmskill.hmm import DiscreteHMM
from hmmskill.perturbations import PERTURBATIONS
from hmmskill.pipeline import cut
from hmmskill.streams import StreamEncoder
from hmmskill.two_sample import (
    MIN_RECORDINGS, TwoSampleResult, power_on_source, similarity_test, split_parts,
)
from hmmskill.worlds.reaches import ReachGenerator

RATE = 50.0
REACHES = ReachGenerator(rows=(200, 300))


def ar1(rng, n, t=120, d=2, phi=0.9, noise=0.1):
    """``n`` recordings of unit-variance AR(1) columns plus white noise of std ``noise``."""
    innovations = rng.normal(size=(n, t, d)) * np.sqrt(1 - phi**2)
    slow = lfilter([1.0], [1.0, -phi], innovations, axis=1)
    return list(slow + noise * rng.normal(size=(n, t, d)))


def small_encoder(**changes):
    return StreamEncoder(**{"window": 8, "n_levels": 4, **changes})


def reach_encoder():
    return StreamEncoder(window=16, n_levels={"level": 8, "speed": 6, "roughness": 6,
                                              "wobble": 6})


def small_test(source, other, seed, **changes):
    """The test at a size that runs in tens of milliseconds."""
    return similarity_test(source, other, small_encoder(), DiscreteHMM(3, None),
                           **{"n_permutations": 99, "n_boot": 50, "random_state": seed,
                              "fit_params": {"n_iter": 3}, **changes})


@pytest.fixture(scope="module")
def null_result():
    rng = np.random.default_rng(11)
    return small_test(ar1(rng, 10), ar1(rng, 9), seed=3, n_permutations=199, n_boot=100)


# --- exactness ------------------------------------------------------------------------

def test_p_values_have_the_permutation_form(null_result):
    assert isinstance(null_result, TwoSampleResult)
    assert null_result.n_permutations == 199
    for p in [null_result.p_value, *null_result.streams["p_value"]]:
        k = p * 200 - 1
        assert k == pytest.approx(round(k), abs=1e-9) and 0 <= round(k) <= 199


def test_null_rejection_rate_is_near_its_level():
    """Both sets from one AR(1) process, 50 times: about 10% of p-values at most 0.1,
    and neither a test that always rejects nor one that never does passes."""
    p_values = []
    for repetition in range(50):
        rng = np.random.default_rng(1000 + repetition)
        p_values.append(small_test(ar1(rng, 8), ar1(rng, 8), seed=repetition).p_value)
    p_values = np.array(p_values)
    rejected = np.mean(p_values <= 0.1)
    assert 0.02 <= rejected <= 0.25, p_values
    assert 0.35 <= p_values.mean() <= 0.65, p_values


# --- power on obvious changes ---------------------------------------------------------

@pytest.fixture(scope="module")
def reach_sets():
    rng = np.random.default_rng(5)
    return REACHES.sample(16, rng), REACHES.sample(16, rng)


def reach_test(source, other, seed=0):
    return similarity_test(source, other, reach_encoder(), DiscreteHMM(3, None),
                           n_permutations=199, n_boot=100, random_state=seed)


def test_an_offset_of_one_spread_is_found_in_its_column_level(reach_sets):
    source, other = reach_sets
    spread = np.concatenate(source).std(axis=0)
    result = reach_test(source, [x + [spread[0], 0.0] for x in other])
    assert result.p_value <= 0.05 and result.differs(0.05)
    assert "level/0" in result.differing_streams(0.05)
    assert result.streams["statistic"].idxmax() == "level/0"
    # the effect: the offset set is far from the source on the level of column 0
    assert result.streams.loc["level/0", "symmetric_high"] < 0.9


def test_five_times_the_noise_is_found_in_the_roughness(reach_sets):
    source, other = reach_sets
    rng = np.random.default_rng(6)
    noisy = [PERTURBATIONS["noise_x5"](x, RATE, rng, source) for x in other]
    result = reach_test(source, noisy)
    assert result.differs(0.05)
    assert "roughness" in result.differing_streams(0.05)
    assert not any(s.startswith("level/") for s in result.differing_streams(0.01))
    assert result.symmetric[0] < 0.5


def test_the_same_process_is_not_found_to_differ_on_reaches(reach_sets):
    source, other = reach_sets
    result = reach_test(source, other)
    assert not result.differs(0.05)
    # held out, a fresh run of the source scores about 1 (in-sample sigma would not)
    assert 0.75 < result.symmetric[0] < 1.33 and 0.75 < result.sigma[0] < 1.33
    lo, hi = result.null_symmetric
    assert lo < 1 < hi


# --- determinism and the parts --------------------------------------------------------

def test_same_seed_same_result_other_seed_other_split():
    rng = np.random.default_rng(21)
    source, other = ar1(rng, 8), ar1(rng, 8)
    first, again = small_test(source, other, 4), small_test(source, other, 4)
    assert first.p_value == again.p_value
    assert first.symmetric == again.symmetric and first.sigma == again.sigma
    assert first.null_symmetric == again.null_symmetric
    pd.testing.assert_frame_equal(first.streams, again.streams)
    pd.testing.assert_frame_equal(first.scores, again.scores)
    another = small_test(source, other, 5)
    assert not np.array_equal(first.scores["part"], another.scores["part"])


def test_scores_mark_the_training_part_and_score_only_the_test_part(null_result):
    scores = null_result.scores
    assert list(scores["set"]) == ["source"] * 10 + ["other"] * 9
    assert list(scores["index"]) == list(range(10)) + list(range(9))
    for side, n in (("source", 10), ("other", 9)):
        part = scores.loc[scores["set"] == side, "part"]
        assert (part == "train").sum() == round(n * 0.5) and set(part) == {"train", "test"}
    names = list(null_result.streams.index)
    assert names == ["level/0", "level/1", "speed", "roughness", "wobble"]
    columns = [f"loglik_{side}/{name}" for name in names for side in ("source", "other")]
    assert list(scores.columns) == ["set", "index", "part", "symbols", *columns]
    test = scores["part"] == "test"
    values = scores[columns].to_numpy()
    assert np.all(np.isfinite(values[test])) and np.all(values[test] < 0)
    assert np.all(np.isnan(values[~test]))
    # every recording has 120 samples: the encoder's n_windows(120) symbols
    assert set(scores["symbols"]) == {small_encoder().n_windows(120)}


def test_train_fraction_sets_the_size_of_the_training_parts():
    rng = np.random.default_rng(22)
    result = small_test(ar1(rng, 10), ar1(rng, 6), 1, train_fraction=0.3)
    parts = result.scores.groupby("set")["part"].apply(lambda p: (p == "train").sum())
    assert parts["source"] == 3 and parts["other"] == round(6 * 0.3) == 2


def test_the_protocol_redone_by_hand():
    """The documented protocol: an encoder fitted on both sets pooled, per set and
    stream an HMM trained on the training part's subsequences (never on a test
    recording), every test recording scored whole, the test recordings' labels
    permuted. The seeds are drawn from ``random_state`` in the order the test draws
    them."""
    rng = np.random.default_rng(23)
    sets = ar1(rng, 6), ar1(rng, 6)
    result = small_test(*sets, 8, subsequence=10)
    draw = np.random.default_rng(8)
    encoder = small_encoder(random_state=int(draw.integers(2**31))).fit(sets[0] + sets[1])
    symbols = [encoder.transform(s) for s in sets]
    train = [split_parts(len(s), 0.5, draw) for s in sets]
    scores = result.scores
    np.testing.assert_array_equal(scores["part"] == "train", np.concatenate(train))
    held = [q for sym, mask in zip(symbols, train) for q, t in zip(sym, mask) if not t]
    for j, side in enumerate(("source", "other")):
        fitting = [q for q, t in zip(symbols[j], train[j]) if t]
        for r, name in enumerate(encoder.stream_names_):
            hmm = DiscreteHMM(3, encoder.n_symbols_[r],
                              random_state=int(draw.integers(2**31)))
            hmm.fit(cut([q[:, r] for q in fitting], 10, 1), n_iter=3)
            expected = [hmm.score_many(cut([q[:, r]], 10, 1)).sum() for q in held]
            got = scores.loc[scores["part"] == "test", f"loglik_{side}/{name}"]
            np.testing.assert_allclose(got, expected, rtol=1e-10)
    # the permutations come next: each stream's gap under every relabelling of the
    # test recordings, standardized by its permutation mean and std; the test's
    # statistic is the largest standardized gap
    test = scores[scores["part"] == "test"]
    names = result.streams.index
    d = np.column_stack([test[f"loglik_source/{n}"] - test[f"loglik_other/{n}"]
                         for n in names])
    lengths = test["symbols"].to_numpy(dtype=float)
    labels = (test["set"] == "other").to_numpy().astype(int)
    permuted = labels[np.argsort(draw.random((99, len(labels))), axis=1)]

    def gaps(labelling):  # (B, n) -> (B, R)
        u = (labelling == 0).astype(float)
        v = 1 - u
        return (u @ d) / (u @ lengths)[:, None] - (v @ d) / (v @ lengths)[:, None]

    observed, null = gaps(labels[None])[0], gaps(permuted)
    np.testing.assert_allclose(result.streams["statistic"], observed, rtol=1e-10)
    centre, spread = null.mean(axis=0), null.std(axis=0)
    z = (observed - centre) / spread
    np.testing.assert_allclose(result.streams["z"], z, rtol=1e-9)
    largest = ((null - centre) / spread).max(axis=1)
    assert result.p_value == pytest.approx((1 + np.sum(largest >= z.max() - 1e-12)) / 100)
    for r, name in enumerate(names):
        assert result.streams.loc[name, "p_value"] == pytest.approx(
            (1 + np.sum(null[:, r] >= observed[r] - 1e-12)) / 100)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(2, 40), fraction=st.floats(0.001, 0.999), seed=st.integers(0, 2**16))
def test_split_parts_has_round_n_fraction_training_recordings_and_both_parts(n, fraction,
                                                                              seed):
    mask = split_parts(n, fraction, np.random.default_rng(seed))
    assert mask.dtype == bool and mask.shape == (n,)
    assert mask.sum() == min(max(1, round(n * fraction)), n - 1)
    assert 1 <= mask.sum() <= n - 1


def test_split_parts_edge_cases_and_randomness():
    rng = np.random.default_rng(0)
    assert split_parts(2, 0.01, rng).sum() == 1
    assert split_parts(2, 0.99, rng).sum() == 1
    assert split_parts(4, 0.1, rng).sum() == 1  # round(0.4) = 0: one in training anyway
    assert split_parts(4, 0.9, rng).sum() == 3  # round(3.6) = 4: one left to test
    assert split_parts(10, 0.5, rng).sum() == 5
    masks = {tuple(split_parts(10, 0.5, np.random.default_rng(s))) for s in range(20)}
    assert len(masks) > 10  # the recordings are dealt at random, not the first ones


# --- the statistic and the effects by hand --------------------------------------------

def test_gap_statistic_and_effects_recomputed_from_the_scores(null_result):
    scores, streams = null_result.scores, null_result.streams
    test = scores[scores["part"] == "test"]
    u, v = test[test["set"] == "source"], test[test["set"] == "other"]

    def per_symbol(rows, model, name):
        return rows[f"loglik_{model}/{name}"].sum() / rows["symbols"].sum()

    gaps = []
    for name in streams.index:
        gap = (per_symbol(u, "source", name) - per_symbol(u, "other", name)
               - per_symbol(v, "source", name) + per_symbol(v, "other", name))
        gaps.append(gap)
        assert streams.loc[name, "statistic"] == pytest.approx(gap, abs=1e-10)
        # row 0 of the bootstrap is the data: -2 log of the symmetric sigma is the gap
        assert streams.loc[name, "symmetric"] == pytest.approx(np.exp(-gap / 2), abs=1e-10)
        # Eq. 7: V's test recordings against U's, under U's HMM
        sigma = np.exp(per_symbol(v, "source", name) - per_symbol(u, "source", name))
        assert streams.loc[name, "sigma"] == pytest.approx(sigma, abs=1e-10)
    # every stream together: the geometric mean over the streams
    assert null_result.symmetric[0] == pytest.approx(np.exp(-np.mean(gaps) / 2), abs=1e-10)
    log_sigma = np.mean([np.log(streams.loc[n, "sigma"]) for n in streams.index])
    assert null_result.sigma[0] == pytest.approx(np.exp(log_sigma), abs=1e-10)


def test_effect_intervals_contain_their_values(null_result):
    for name in ("symmetric", "sigma"):
        value, low, high = getattr(null_result, name)
        assert low <= value <= high and low < high
        column = null_result.streams[name]
        assert np.all(null_result.streams[f"{name}_low"] <= column)
        assert np.all(column <= null_result.streams[f"{name}_high"])
    low, high = null_result.null_symmetric
    assert 0 < low < high


def test_a_wider_confidence_gives_wider_intervals():
    rng = np.random.default_rng(24)
    sets = ar1(rng, 8), ar1(rng, 8)
    narrow = small_test(*sets, 2, confidence=0.5)
    wide = small_test(*sets, 2, confidence=0.99)
    assert narrow.p_value == wide.p_value
    assert (wide.symmetric[1] < narrow.symmetric[1] <= narrow.symmetric[2]
            < wide.symmetric[2])
    assert (wide.null_symmetric[0] < narrow.null_symmetric[0]
            < narrow.null_symmetric[1] < wide.null_symmetric[1])


def test_the_test_takes_the_largest_standardized_gap(null_result):
    streams = null_result.streams
    assert set(streams.columns) == {"statistic", "z", "p_value", "symmetric",
                                    "symmetric_low", "symmetric_high", "sigma",
                                    "sigma_low", "sigma_high"}
    # a permutation's largest z is at least that of the observed largest z's stream,
    # so the test's p-value is at least that stream's own
    assert null_result.p_value >= streams.loc[streams["z"].idxmax(), "p_value"] - 1e-12


# --- one stream -----------------------------------------------------------------------

def test_a_single_stream_encoder_gives_one_stream_named_symbols():
    rng = np.random.default_rng(25)
    encoder = SymbolEncoder(window=16, n_levels=8, spectrum="power", fft_mode="onesided")
    result = similarity_test(ar1(rng, 6), ar1(rng, 6), encoder, DiscreteHMM(3, None),
                             n_permutations=49, n_boot=20, random_state=0,
                             fit_params={"n_iter": 3})
    assert list(result.streams.index) == ["symbols"]
    test = result.scores["part"] == "test"
    assert np.all(np.isfinite(result.scores.loc[test, "loglik_source/symbols"]))
    # one stream: the streams together are that stream
    assert result.symmetric[0] == pytest.approx(result.streams["symmetric"].iloc[0],
                                                abs=1e-12)
    assert result.p_value == result.streams["p_value"].iloc[0]


# --- errors ---------------------------------------------------------------------------

@pytest.mark.parametrize("side", ["source", "other"])
def test_a_set_with_too_few_recordings_is_named(side):
    rng = np.random.default_rng(26)
    sets = {"source": ar1(rng, 6), "other": ar1(rng, 6)}
    sets[side] = sets[side][:MIN_RECORDINGS - 1]
    with pytest.raises(ValueError, match=side):
        small_test(sets["source"], sets["other"], 0)


@pytest.mark.parametrize("side", ["source", "other"])
def test_an_array_instead_of_a_list_is_a_type_error(side):
    rng = np.random.default_rng(27)
    sets = {"source": ar1(rng, 6), "other": ar1(rng, 6)}
    sets[side] = np.stack(sets[side])
    with pytest.raises(TypeError, match=side):
        small_test(sets["source"], sets["other"], 0)


@pytest.mark.parametrize("key, value", [
    ("train_fraction", 0), ("train_fraction", 1.0), ("train_fraction", 1.5),
    ("train_fraction", True), ("n_permutations", 0), ("n_permutations", 9.0),
    ("n_boot", 0), ("confidence", 1.0), ("confidence", 0.0), ("confidence", "0.9"),
])
def test_bad_settings_are_value_errors_naming_the_key(key, value):
    rng = np.random.default_rng(28)
    with pytest.raises(ValueError, match=key):
        small_test(ar1(rng, 6), ar1(rng, 6), 0, **{key: value})


@pytest.mark.parametrize("alpha", [1.5, 0, 1, -0.1, True, "0.05"])
def test_differs_and_differing_streams_reject_a_bad_alpha(null_result, alpha):
    with pytest.raises(ValueError, match="alpha"):
        null_result.differs(alpha=alpha)
    with pytest.raises(ValueError, match="alpha"):
        null_result.differing_streams(alpha=alpha)


@pytest.mark.parametrize("alpha", [0.01, 0.05, 0.2, 0.5, 0.9])
def test_differs_and_differing_streams_compare_p_values_with_alpha(null_result, alpha):
    assert null_result.differs(alpha) == (null_result.p_value <= alpha)
    assert null_result.differs(null_result.p_value)  # at most alpha: p itself rejects
    p = null_result.streams["p_value"]
    assert null_result.differing_streams(alpha) == [n for n in p.index if p[n] <= alpha]


# --- power_on_source ------------------------------------------------------------------

class Verdict:
    def __init__(self, reject):
        self.reject = reject
        self.alphas = []

    def differs(self, alpha):
        self.alphas.append(alpha)
        return self.reject


class FakeTest:
    """Records every call; rejects every comparison but a round's first, the unchanged
    one, when a round makes ``per_round`` calls."""

    def __init__(self, per_round=1 + len(PERTURBATIONS)):
        self.per_round = per_round
        self.calls, self.verdicts = [], []

    def __call__(self, a, b, seed):
        self.calls.append((a, b, seed))
        self.verdicts.append(Verdict(reject=len(self.calls) % self.per_round != 1))
        return self.verdicts[-1]


@pytest.fixture(scope="module")
def source():
    return REACHES.sample(10, np.random.default_rng(30))


def test_power_on_source_calls_the_test_for_every_change_of_every_round(source):
    fake = FakeTest()
    table = power_on_source(source, fake, rate=RATE, repeats=3, alpha=0.1, random_state=0)
    assert list(table.index) == ["none", *PERTURBATIONS]
    assert table.index.name == "change"
    assert len(fake.calls) == 3 * (1 + len(PERTURBATIONS))
    assert all(v.alphas == [0.1] for v in fake.verdicts)
    assert table.loc["none", "rejected"] == 0 and table.loc["none", "power"] == 0
    assert np.all(table.drop(index="none")["rejected"] == 3)
    np.testing.assert_allclose(table["power"], table["rejected"] / 3)
    assert table.loc["offset", "description"] == PERTURBATIONS["offset"].describe
    assert all(isinstance(seed, int) for _, _, seed in fake.calls)


def test_power_on_source_compares_disjoint_halves_and_changes_the_second(source):
    fake = FakeTest()
    power_on_source(source, fake, rate=RATE, repeats=2, random_state=1)
    ids = {id(x) for x in source}
    per_round = 1 + len(PERTURBATIONS)
    rounds = [fake.calls[i:i + per_round] for i in range(0, len(fake.calls), per_round)]
    halves = []
    for calls in rounds:
        a, unchanged, _ = calls[0]
        assert {id(x) for x in a} | {id(x) for x in unchanged} == ids
        assert not {id(x) for x in a} & {id(x) for x in unchanged}  # no recording on both
        assert len(a) == len(unchanged) == 5
        halves.append(frozenset(id(x) for x in a))
        for (a_changed, changed, _), name in zip(calls[1:], PERTURBATIONS):
            assert a_changed is a  # the reference half is given as it is
            assert len(changed) == len(unchanged)
            for x, y in zip(unchanged, changed):
                assert not (x.shape == y.shape and np.allclose(x, y)), name
        # the offset is sized by the first half: 0.2 of its spread
        offset = dict(zip(PERTURBATIONS, calls[1:]))["offset"][1]
        np.testing.assert_allclose(offset[0] - unchanged[0],
                                   np.broadcast_to(0.2 * np.concatenate(a).std(axis=0),
                                                   offset[0].shape), rtol=1e-9)
        # a tempo change changes the length: it acted on the unchanged half's recording
        slow = dict(zip(PERTURBATIONS, calls[1:]))["tempo_slow"][1]
        assert [len(y) for y in slow] == [round(len(x) * 1.3) for x in unchanged]
    assert halves[0] != halves[1]  # each round deals the halves anew


def test_power_on_source_without_a_rate_leaves_the_jerky_change_out(source):
    fake = FakeTest()
    table = power_on_source(source, lambda a, b, s: Verdict(False), rate=None, repeats=2)
    assert "jerky" not in table.index
    assert list(table.index) == ["none", *(n for n in PERTURBATIONS if n != "jerky")]
    assert np.all(table["rejected"] == 0)
    # own changes replace the registry
    table = power_on_source(source, fake, rate=None, repeats=4, random_state=2,
                            perturbations={"offset": PERTURBATIONS["offset"]})
    assert list(table.index) == ["none", "offset"] and len(fake.calls) == 8


def test_power_on_source_with_the_real_test_sees_five_times_the_noise():
    source = REACHES.sample(20, np.random.default_rng(31))

    def run(a, b, seed):
        return similarity_test(a, b, reach_encoder(), DiscreteHMM(3, None),
                               n_permutations=99, n_boot=10, random_state=seed)

    table = power_on_source(source, run, rate=RATE, repeats=3, random_state=0,
                            perturbations={"noise_x5": PERTURBATIONS["noise_x5"]})
    assert table.loc["noise_x5", "power"] == 1.0
    assert 0 <= table.loc["none", "power"] <= 1
    assert table["power"].between(0, 1).all()


def test_power_on_source_rejects_bad_input(source):
    fake = FakeTest()
    with pytest.raises(ValueError, match="source"):
        power_on_source(source[:2 * MIN_RECORDINGS - 1], fake, rate=RATE)
    with pytest.raises(TypeError, match="source"):
        power_on_source(np.stack([x[:200] for x in source]), fake, rate=RATE)
    for repeats in (0, 2.0, True):
        with pytest.raises(ValueError, match="repeats"):
            power_on_source(source, fake, rate=RATE, repeats=repeats)
    with pytest.raises(ValueError, match="alpha"):
        power_on_source(source, fake, rate=RATE, alpha=1.5)
    assert fake.calls == []


def test_the_expanded_interval_widens_for_few_units_and_not_for_many():
    """Hesterberg's expanded percentile: the level whose normal deviate is
    sqrt(n / (n - 1)) t_{n-1}; about the plain 0.025 for many units."""
    from scipy.stats import norm, t

    from hmmskill.similarity import expanded_interval, expanded_level

    assert expanded_level(0.95, 10) == pytest.approx(
        norm.sf(np.sqrt(10 / 9) * t.ppf(0.975, 9)), rel=1e-12)
    assert expanded_level(0.95, 10) < 0.01 < expanded_level(0.95, 10_000)
    assert expanded_level(0.95, 10_000) == pytest.approx(0.025, abs=1e-4)
    replicates = np.random.default_rng(0).normal(size=10_000)
    plain = np.quantile(replicates, [0.025, 0.975])
    low, high = expanded_interval(replicates, 0.95, 10)
    assert low < plain[0] and high > plain[1]
    with pytest.raises(ValueError, match="n_units must be an int >= 2"):
        expanded_level(0.95, 1)
