"""The mistake monitor (hmmskill.monitor) and the length-controlled AUCs."""

import numpy as np
import pytest

from hmmskill.hmm import DiscreteHMM
from hmmskill.length_control import length_strata, residual_auc, stratified_auc
from hmmskill.monitor import (
    DETECTORS,
    MistakeMonitor,
    alarm_starts,
    budget_threshold,
    cusum,
    score_alarms,
    subsequence_scores,
    with_durations,
)
from hmmskill.similarity import split_subsequences


def task_hmm() -> DiscreteHMM:
    """Three phases in order, each with its own two symbols of six; symbol 5 is rare."""
    hmm = DiscreteHMM(3, 6, "bakis", max_jump=1)
    hmm.startprob_ = np.array([1.0, 0.0, 0.0])
    hmm.transmat_ = np.array([[0.9, 0.1, 0.0], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    hmm.emissionprob_ = [np.array([[0.5, 0.49, 0.005, 0.003, 0.001, 0.001],
                                   [0.003, 0.001, 0.5, 0.49, 0.005, 0.001],
                                   [0.001, 0.005, 0.003, 0.001, 0.49, 0.5]])]
    return hmm


def operations(n=40, seed=0):
    """Phase symbols in order, 10 to 14 windows a phase (no mistakes)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(np.concatenate([rng.integers(2 * k, 2 * k + 2, size=rng.integers(10, 15))
                                   for k in range(3)]))
    return out


@pytest.mark.parametrize("detector", DETECTORS)
def test_a_planted_mistake_is_flagged_and_clean_operations_mostly_are_not(detector):
    hmm, train = task_hmm(), operations()
    monitor = MistakeMonitor(detector, alarms_per_minute=0.5).fit(hmm, train, minutes=40.0)
    # At most the budget on the training operations: 0.5 a minute of 40 minutes.
    assert sum(len(alarm_starts(monitor.flags(s))) for s in train) <= 20
    # A mistake: three windows of the last phase's symbols in the middle of the first.
    test = operations(1, seed=7)[0].copy()
    test[5:8] = [5, 4, 5]
    flags = monitor.flags(test)
    assert flags[5:9].any(), detector
    assert not flags[:5].any(), detector


def test_the_monitor_is_causal_online_equals_offline():
    hmm, train = task_hmm(), operations()
    monitor = MistakeMonitor("state_duration", alarm="cusum").fit(hmm, train, 40.0)
    test = operations(1, seed=3)[0].copy()
    test[20:23] = 0
    flags = monitor.flags(test)
    assert [monitor.is_alarm(test[:t + 1]) for t in range(len(test))] == flags.tolist()


def test_the_increment_detector_is_the_standardized_forward_score():
    hmm, train = task_hmm(), operations()
    monitor = MistakeMonitor("increment", alarm="window").fit(hmm, train, 40.0)
    raw = np.concatenate([-hmm.log_increments(s) for s in train])
    centre = np.median(raw)
    scale = 1.4826 * np.median(np.abs(raw - centre))
    np.testing.assert_allclose(monitor.statistics(train[0]),
                               (-hmm.log_increments(train[0]) - centre) / scale)
    predicted, increments, _ = hmm.forward_filter(train[0])
    np.testing.assert_allclose(increments, hmm.log_increments(train[0]))
    np.testing.assert_allclose(predicted.sum(axis=1), 1.0)
    assert predicted[0].tolist() == [1.0, 0.0, 0.0]


def test_cusum_by_hand():
    z = np.array([2.0, 0.5, -1.0, 3.0, 0.0])
    # drift 1: 1, 0.5, 0 (floored), 2, 1
    np.testing.assert_allclose(cusum(z, 1.0), [1.0, 0.5, 0.0, 2.0, 1.0])


def test_budget_threshold_is_the_least_with_at_most_the_budget():
    stats = [np.array([0.0, 3.0, 0.0, 2.0, 2.5]), np.array([1.0, 0.0])]
    # Alarms (runs above h) by h: [0, 1): 3.0, the run 2.0-2.5, 1.0 -> 3; [1, 2): 2;
    # [2, 2.5): 3.0 and 2.5 alone -> 2; [2.5, 3): 1; from 3: none.
    assert budget_threshold(stats, minutes=1.0, alarms_per_minute=3) == 0.0
    assert budget_threshold(stats, minutes=1.0, alarms_per_minute=2) == 1.0
    assert budget_threshold(stats, minutes=1.0, alarms_per_minute=1) == 2.5
    assert budget_threshold(stats, minutes=2.0, alarms_per_minute=0.4) == 3.0
    for budget in (3, 2, 1, 0.4):
        h = budget_threshold(stats, minutes=1.0, alarms_per_minute=budget)
        assert sum(len(alarm_starts(s > h)) for s in stats) <= budget


def test_durations_expand_each_state_into_a_chain_with_its_dwell_times():
    hmm = task_hmm()
    # Deterministic dwell of 4 windows in phases 0 and 1: k = m^2 / (m + 0) = 4, p = 0.
    seqs = [np.array([0] * 4 + [2] * 4 + [4] * 6)] * 5
    expanded = with_durations(hmm, seqs)
    assert expanded.parent_.tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 2]
    np.testing.assert_allclose(expanded.transmat_.sum(axis=1), 1.0)
    np.testing.assert_allclose(np.diag(expanded.transmat_)[:8], 0.0)
    assert expanded.transmat_[3, 4] == 1.0 and expanded.transmat_[8, 8] == 1.0
    # Under the expanded model phase 0 lasts exactly 4 windows: a fifth 0 must come from
    # phase 1 (output probability 0.003), which the plain HMM's geometric dwell allows.
    four, five = seqs[0], np.array([0] * 5 + [2] * 4 + [4] * 5)
    assert expanded.score(five) < expanded.score(four) - 5
    assert hmm.score(five) > hmm.score(four) - 1
    # Spread dwell times give fewer sub-states that stay.
    rng = np.random.default_rng(1)
    spread = [np.concatenate([[0] * rng.integers(2, 12), [2] * rng.integers(2, 12), [4] * 3])
              for _ in range(30)]
    loose = with_durations(hmm, spread)
    assert (loose.parent_ == 0).sum() < 4 and loose.transmat_[0, 0] > 0


def test_monitor_settings_and_use_before_fit_are_named():
    with pytest.raises(ValueError, match="detector"):
        MistakeMonitor("loudness")
    with pytest.raises(ValueError, match="alarm"):
        MistakeMonitor(alarm="bell")
    with pytest.raises(ValueError, match="alarms_per_minute"):
        MistakeMonitor(alarms_per_minute=0)
    with pytest.raises(RuntimeError, match="not fitted"):
        MistakeMonitor().flags(np.array([0, 1]))
    with pytest.raises(ValueError, match="minutes"):
        MistakeMonitor().fit(task_hmm(), operations(2), minutes=0)


def test_length_strata_and_the_stratified_auc_by_hand():
    lengths = np.array([10, 11, 12, 30, 31, 32])
    assert length_strata(lengths, 2).tolist() == [0, 0, 0, 1, 1, 1]
    scores = np.array([5.0, 1.0, 3.0, 2.0, 0.0, 4.0])
    positive = np.array([True, False, True, True, False, False])
    # Stratum 0: positives 5, 3 against 1: 2 wins of 2. Stratum 1: 2 against 0 (win)
    # and 4 (loss): 1 of 2. Pooled: 3 of 4 pairs.
    assert stratified_auc(scores, positive, lengths, 2) == (0.75, 4)
    auc, pairs = stratified_auc(scores, np.array([True] * 3 + [False] * 3), lengths, 2)
    assert np.isnan(auc) and pairs == 0


def test_the_residual_auc_removes_what_length_explains():
    rng = np.random.default_rng(0)
    lengths = rng.integers(40, 120, size=60).astype(float)
    positive = rng.random(60) < 0.5
    # Long operations score low whatever their class; the class adds 5 at any length.
    scores = -3.0 * lengths + 5.0 * positive + rng.normal(0, 0.5, 60)
    assert residual_auc(scores, positive, lengths) > 0.99
    # A score that is length alone has no residual information: about chance.
    just_length = -3.0 * lengths + rng.normal(0, 0.5, 60)
    assert 0.3 < residual_auc(just_length, positive, lengths) < 0.7


def test_an_alarm_detects_an_onset_from_its_sample_to_the_tolerance_inclusive():
    # onset at 100, tolerance 10: alarms ending at 100 and 110 detect it (delays 0, 10);
    # 99 comes before it and 111 too late: both false alarms
    for end, detected in ((99, False), (100, True), (110, True), (111, False)):
        found, delays, false = score_alarms([end], [100], 10)
        assert found.tolist() == [detected] and false == int(not detected)
        assert delays == ([end - 100] if detected else [])
    found, delays, false = score_alarms([104, 100, 150], [100, 140], 10)
    assert found.tolist() == [True, True] and delays == [0, 10] and false == 0


def test_alarm_starts_counts_a_run_from_the_first_window_and_reads_flags_as_truth():
    assert alarm_starts([True, True, False, True]).tolist() == [0, 3]
    assert alarm_starts([1, 2, 0, 1]).tolist() == [0, 3]  # any non-zero is a flag
    assert alarm_starts([]).tolist() == []


def test_the_budget_is_a_rate_per_minute_of_the_sequences():
    stats = [np.array([0.0, 3.0, 0.0, 2.0, 2.5]), np.array([1.0, 0.0])]
    # 1 alarm a minute over 2 minutes allows 2 alarms: from h = 1 (see above)
    assert budget_threshold(stats, minutes=2.0, alarms_per_minute=1) == 1.0
    assert budget_threshold(stats, minutes=0.5, alarms_per_minute=4) == 1.0
    assert budget_threshold(stats, minutes=1.0, alarms_per_minute=0) == 3.0  # none at all
    for minutes, rate in ((0, 1), (1, -1)):
        with pytest.raises(ValueError, match="minutes must be > 0 and alarms_per_minute"):
            budget_threshold(stats, minutes=minutes, alarms_per_minute=rate)
    with pytest.raises(ValueError, match="needs at least one statistic"):
        budget_threshold([np.array([])], minutes=1.0, alarms_per_minute=1)


def test_a_zero_drift_is_allowed_and_a_negative_one_named():
    assert MistakeMonitor(drift=0.0).drift == 0.0
    with pytest.raises(ValueError, match="drift must be >= 0, got -1"):
        MistakeMonitor(drift=-1)


def test_subsequence_scores_are_each_piece_per_symbol_at_its_centre():
    hmm = task_hmm()
    symbols = operations(1)[0]
    scores, centres = subsequence_scores(hmm, symbols, length=10, hop=8, window=16)
    expected = [hmm.score(p) / len(p) for p in split_subsequences(symbols, 10)]
    np.testing.assert_allclose(scores, expected)
    first = np.cumsum([0] + [len(p) for p in split_subsequences(symbols, 10)])[:-1]
    sizes = np.array([len(p) for p in split_subsequences(symbols, 10)])
    # the centre of symbols first .. first + size - 1, each covering samples
    # [k * hop, k * hop + window): (first + (size - 1) / 2) * hop + window / 2
    assert centres.tolist() == [int(round((f + (n - 1) / 2) * 8 + 8)) for f, n in
                                zip(first, sizes)]
    assert centres[0] == round(4.5 * 8 + 8)


def test_strata_of_one_and_lengths_on_an_edge():
    lengths = [10, 20, 20, 30]
    assert length_strata(lengths, 1).tolist() == [0, 0, 0, 0]
    # the median is 20: a length equal to an edge belongs to the stratum above it
    assert length_strata(lengths, 2).tolist() == [0, 1, 1, 1]
    with pytest.raises(ValueError, match="n_strata must be >= 1, got 0"):
        length_strata(lengths, 0)


def test_length_controlled_aucs_read_positive_as_truth_values():
    lengths = np.array([10, 11, 12, 30, 31, 32])
    scores = np.array([5.0, 1.0, 3.0, 2.0, 0.0, 4.0])
    as_bool = np.array([True, False, True, True, False, False])
    assert stratified_auc(scores, as_bool.astype(int), lengths, 2) == (0.75, 4)
    assert residual_auc(scores, as_bool.astype(int), lengths) == residual_auc(
        scores, as_bool, lengths)
