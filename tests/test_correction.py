"""Tests of the closed-loop corrector (hmmskill.correction) and of running the SM^2
operator through it (hmmskill.worlds.sm2.closed_loop)."""

import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # no display here; nothing below renders

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from hmmskill.correction import (  # noqa: E402
    Corrector,
    ForwardFilter,
    Reference,
    Threshold,
    minimum_jerk,
)
from hmmskill.encoding import SymbolEncoder  # noqa: E402
from hmmskill.hmm import DiscreteHMM  # noqa: E402
from hmmskill.io.recording import read_row_counts  # noqa: E402
from hmmskill.monitor import MistakeMonitor  # noqa: E402
from hmmskill.worlds.sm2 import closed_loop, operator, record  # noqa: E402

MISTAKEN = dataclasses.replace(operator.OperatorParams(), quality_mix=(0.0, 0.0, 1.0))
WINDOW, HOP = 16, 8


@pytest.fixture(scope="module")
def model():
    """A small Cartesian skill model of four recorded operations, and its data."""
    operations = [record.record_operation(i, seed=3) for i in range(4)]
    encoder = SymbolEncoder(window=WINDOW, hop=HOP, n_levels=8, random_state=0)
    symbols = encoder.fit_transform([op.z[:, None] for op in operations])
    hmm = DiscreteHMM(4, encoder.n_symbols_, "bakis", 2, random_state=0).fit(
        symbols, n_iter=5, floor=1e-4)
    best = int(np.argmax(hmm.score_many(symbols)))
    reference = Reference.from_performance(hmm, symbols[best], operations[best].commands(),
                                           operations[best].z, WINDOW, HOP)
    return operations, encoder, symbols, hmm, reference


@pytest.fixture(scope="module")
def mistaken():
    """A recorded mistaken operation (its planted mistakes and the commands it gave)."""
    op = record.record_operation(1, MISTAKEN, seed=5)
    assert len(op.mistake_onsets) >= 1
    return op


class Script:
    """A monitor whose alarms are given window by window."""

    threshold_ = 0.5

    def __init__(self, flags):
        self.flags = list(flags)

    def statistics(self, sequence):
        return np.append(np.zeros(len(sequence) - 1), float(self.flags.pop(0)))


def test_forward_filter_is_the_forward_recursion(model):
    _, _, symbols, hmm, _ = model
    seq = symbols[0]
    f = ForwardFilter(hmm)
    steps = [f.update(s) for s in seq]
    np.testing.assert_allclose(steps, hmm.log_increments(seq), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sum(steps), hmm.score(seq), rtol=1e-10)
    # At the last symbol the filtered posterior is the smoothed one.
    np.testing.assert_allclose(f.alpha, hmm.predict_proba(seq)[-1], atol=1e-10)
    assert f.state == int(np.argmax(hmm.predict_proba(seq)[-1]))


def test_reference_states_follow_viterbi_and_alignment_picks_state_then_progress(model):
    operations, _, symbols, hmm, reference = model
    best = int(np.argmax(hmm.score_many(symbols)))
    _, path = hmm.viterbi(symbols[best])
    # Sample k carries the state of the last window ended by k (the first before that).
    assert (reference.states[:WINDOW - 1] == path[0]).all()
    assert reference.states[WINDOW - 1] == path[0]
    assert reference.states[WINDOW - 1 + HOP] == path[1]
    assert reference.states[WINDOW - 2 + HOP] == path[0]
    assert len(reference.states) == len(operations[best].t)
    toy = Reference(np.arange(6.0)[:, None], np.array([0, 0, 1, 1, 3, 3]),
                    np.array([[0.0], [1.0], [2.0], [3.0], [4.0], [5.0]]))
    assert toy.aligned_sample(1, [2.9]) == 3
    assert toy.aligned_sample(0, [4.0]) == 1      # nearest within state 0 only
    assert toy.aligned_sample(2, [4.2]) in (2, 3, 4, 5)  # state 2 unseen: a nearest state
    assert toy.aligned_sample(2, [4.2]) == 4


def test_corrector_substitutes_only_while_flagged_and_plays_the_reference_on(model):
    _, encoder, _, hmm, _ = model
    reference = Reference(np.column_stack([np.arange(10.0), -np.ones(10), np.zeros(10)]),
                          np.zeros(10, dtype=int), np.arange(10.0)[:, None])
    corrector = Corrector(hmm, encoder, reference, Script([False, True, False, False]),
                          release_windows=2)
    window = np.zeros((WINDOW, 1))
    operator_command = np.array([0.5, 1.0, 0.25])
    out = []
    for flagged_window in range(4):
        corrector.observe(window, window)
        out.append(corrector.command(operator_command, [3.0]))
        out.append(corrector.command(operator_command, [3.0]))
    out = np.array(out)
    # Window 0 passes; window 1 flags: the reference from its sample nearest progress 3.0
    # (sample 3), played on; window 2 is likely (one of the two needed); window 3 releases.
    np.testing.assert_array_equal(out[:2], [operator_command] * 2)
    np.testing.assert_array_equal(out[2:6, 0], [3.0, 4.0, 5.0, 6.0])
    np.testing.assert_array_equal(out[2:6, 1:], [[1.0, 0.25]] * 4)  # grip, drive pass
    np.testing.assert_array_equal(out[6:], [operator_command] * 2)
    assert corrector.log["flag"] == [False, True, False, False]
    assert corrector.aligned == [-1, -1, 3, 4, 5, 6, -1, -1]


def test_the_reference_takes_over_and_hands_back_along_minimum_jerk_ramps(model):
    _, encoder, _, hmm, _ = model
    reference = Reference(np.ones((40, 3)), np.zeros(40, dtype=int), np.zeros((40, 1)))
    corrector = Corrector(hmm, encoder, reference, Script([True] + [False] * 3),
                          release_windows=1, blend=4)
    window = np.zeros((WINDOW, 1))
    out, weights = [], []
    for _ in range(4):
        corrector.observe(window, window)
        for _ in range(3):
            out.append(corrector.command(np.zeros(3), [0.0])[0])
            weights.append(corrector.weight)
    ramp = [minimum_jerk(k / 4) for k in (3, 2, 1)]
    np.testing.assert_allclose(out[:3], [1.0] * 3)   # flagged: the reference's, whole
    np.testing.assert_allclose(out[3:6], ramp)       # released: handed back ...
    assert out[6:] == [0.0] * 6                      # ... to the operator
    assert weights == out
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0
    assert minimum_jerk(0.5) == pytest.approx(0.5)
    gentle = Corrector(hmm, encoder, reference, Script([True]), takeover=2)
    gentle.observe(window, window)
    taking = [gentle.command(np.zeros(3), [0.0])[0] for _ in range(3)]
    np.testing.assert_allclose(taking, [0.5, 1.0, 1.0])  # minimum_jerk(1/2), then whole


def test_a_substitution_ends_at_its_limit_or_the_reference_end_and_the_alarm_must_end(model):
    _, encoder, _, hmm, _ = model
    window = np.zeros((WINDOW, 1))

    def drive(corrector, n_windows):
        out = []
        for _ in range(n_windows):
            corrector.observe(window, window)
            out.extend(corrector.command(np.full(3, -1.0), [0.0])[0] for _ in range(2))
        return out

    long = Reference(np.arange(10.0)[:, None].repeat(3, 1), np.zeros(10, dtype=int),
                     np.arange(10.0)[:, None])
    capped = Corrector(hmm, encoder, long, Script([True, True, True, False, True]),
                       max_samples=3)
    # 3 samples of the reference, then the operator while the alarm lasts (muted), then
    # a new alarm after a likely window: the reference again, from its aligned point.
    assert drive(capped, 5) == [0.0, 1.0, 2.0, -1.0, -1.0, -1.0, -1.0, -1.0, 0.0, 1.0]
    short = Reference(np.arange(3.0)[:, None].repeat(3, 1), np.zeros(3, dtype=int),
                      np.zeros((3, 1)))
    ended = Corrector(hmm, encoder, short, Script([True] * 4))
    assert drive(ended, 4) == [0.0, 1.0, 2.0] + [-1.0] * 5


def test_proposed_window_is_the_measured_one_moved_by_the_command_gap():
    measured = np.array([1.0, 2.0, 3.0])
    same = [0.1, 0.2, 0.3]
    for space in closed_loop.SPACES:
        np.testing.assert_array_equal(
            closed_loop.proposed_window(space, measured, same, same, 40.0), measured)
    op, ex = [9.0, 0.4, 0.0], [0.0, 0.0, 0.0]
    np.testing.assert_allclose(closed_loop.proposed_window("cartesian", measured, op, ex, 40.0),
                               [1.0, 2.01, 3.01])
    np.testing.assert_allclose(closed_loop.proposed_window("velocity", measured, op, ex, 40.0),
                               [10.0, 2.4, 3.0])
    with pytest.raises(ValueError, match="joint"):
        closed_loop.proposed_window("joint", measured, op, ex, 40.0)


def test_a_corrector_that_never_flags_reproduces_the_recorded_operation(model, mistaken):
    _, encoder, _, hmm, reference = model
    corrector = Corrector(hmm, encoder, reference, Threshold(hmm, -np.inf))
    run = closed_loop.run_operation(1, corrector, "cartesian", WINDOW, HOP, MISTAKEN, seed=5)
    for name in ("z", "vz", "joints", "command_vz", "grip", "drive", "unit_height"):
        np.testing.assert_array_equal(getattr(run.operation, name), getattr(mistaken, name))
    np.testing.assert_array_equal(run.operation.mistake_onsets, mistaken.mistake_onsets)
    assert not run.substituted.any() and not run.timed_out
    # The online monitor saw the recorded windows: its scores are the offline increments.
    offline = hmm.log_increments(encoder.encode(mistaken.z[:, None]))
    np.testing.assert_allclose(corrector.log["statistic"], -offline, rtol=1e-9)
    raw = closed_loop.outcome(mistaken)
    assert raw == closed_loop.outcome(run.operation, run)
    assert raw["success"] and raw["mistakes"] == len(mistaken.mistake_onsets)
    assert raw["mistakes_executed"] == raw["mistakes"] and raw["executed_share"] == 1.0


def test_correction_keeps_flagged_mistaken_commands_from_the_arm(model, mistaken):
    """Every window flagged: the arm follows the reference from the first window on, so no
    planted mistake after it (and before the reference ends) reaches the arm."""
    _, encoder, _, hmm, reference = model
    corrector = Corrector(hmm, encoder, reference, Threshold(hmm, np.inf))
    run = closed_loop.run_operation(1, corrector, "cartesian", WINDOW, HOP, MISTAKEN, seed=5)
    corrected = closed_loop.outcome(run.operation, run)
    spans = closed_loop.mistake_spans(run.proposed[:, 0], run.operation.mistake_onsets)
    assert corrected["mistakes"] == len(spans) >= 1
    assert all(span[0] >= WINDOW for span in spans)
    assert corrected["mistakes_executed"] == 0 and corrected["executed_share"] == 0.0
    for span in spans:
        np.testing.assert_array_equal(run.operation.command_vz[span],
                                      reference.commands[np.array(corrector.aligned)[span], 0])
        assert (run.operator_share[span] == 0).all()
    # From the first window until the reference ends; then the operator again.
    ended = np.flatnonzero(np.array(corrector.aligned) == len(reference.commands) - 1)
    end = ended[0] if ended.size else len(run.proposed)
    assert (run.operator_share[WINDOW - 1:end + 1] == 0).all()
    assert (run.operator_share[end + 1:] == 1).all()
    np.testing.assert_array_equal(run.operation.grip, run.proposed[:, 1])  # grip passes


def test_with_a_mistake_monitor_the_run_is_the_recording_up_to_its_first_alarm(model, mistaken):
    """The monitor in the loop sees what it would see offline until it first alarms; from
    then on the arm gets the reference's command."""
    operations, encoder, symbols, hmm, reference = model
    minutes = sum(op.duration for op in operations) / 60
    monitor = MistakeMonitor("increment", "cusum", drift=0.5,
                             alarms_per_minute=8.0).fit(hmm, symbols, minutes)
    offline = monitor.flags(encoder.encode(mistaken.z[:, None]))
    assert offline.any()
    first = int(np.argmax(offline))
    corrector = Corrector(hmm, encoder, reference, monitor)
    run = closed_loop.run_operation(1, corrector, "cartesian", WINDOW, HOP, MISTAKEN, seed=5)
    assert corrector.log["flag"][:first + 1] == offline[:first + 1].tolist()
    end = WINDOW - 1 + HOP * first  # the first alarm's window ends here
    np.testing.assert_array_equal(run.operation.z[:end + 1], mistaken.z[:end + 1])
    assert (run.operator_share[:end] == 1).all() and run.operator_share[end] == 0


def test_outcome_counts_a_mistake_executed_by_its_passed_displacement(mistaken):
    spans = closed_loop.mistake_spans(mistaken.command_vz, mistaken.mistake_onsets)
    for span, onset in zip(spans, mistaken.mistake_onsets):
        assert span[0] == onset and len(span) > 1
        assert len(set(np.sign(mistaken.command_vz[span]))) == 1
        assert np.sign(mistaken.command_vz[span[-1] + 1]) != np.sign(mistaken.command_vz[onset])
    share = np.ones(len(mistaken.t))
    share[spans[0]] = 0.4  # 40% of the first mistake's commands reach the arm
    share[spans[0][0] - 1] = 0.0  # a replaced command before the mistake does not count
    run = closed_loop.ClosedLoopRun(mistaken, mistaken.commands(), share, False)
    result = closed_loop.outcome(mistaken, run)
    assert result["mistakes_executed"] == len(spans) - 1
    assert result["executed_share"] == pytest.approx((0.4 + len(spans) - 1) / len(spans))
    assert run.substituted.sum() == len(spans[0]) + 1


def test_the_oracle_alarms_only_inside_planted_mistakes_and_keeps_them_from_the_arm(
        model, mistaken):
    _, encoder, _, hmm, reference = model
    oracle = closed_loop.PlantedMistakes()
    corrector = Corrector(hmm, encoder, reference, oracle)
    run = closed_loop.run_operation(1, corrector, "cartesian", WINDOW, HOP, MISTAKEN, seed=5,
                                    oracle=oracle)
    spans = closed_loop.mistake_spans(run.proposed[:, 0], run.operation.mistake_onsets)
    inside = np.zeros(len(run.proposed), dtype=bool)
    for span in spans:
        inside[span] = True
    # The window ending at sample e holds the commands up to e - 1.
    ends = WINDOW - 1 + HOP * np.arange(len(corrector.log["flag"]))
    np.testing.assert_array_equal(corrector.log["flag"], inside[ends - 1])
    assert any(corrector.log["flag"])
    corrected, raw = closed_loop.outcome(run.operation, run), closed_loop.outcome(mistaken)
    assert corrected["executed_share"] < raw["executed_share"] == 1.0
    assert corrected["success"]


@pytest.fixture(scope="module")
def smoke(sm2_smoke_runs):
    """study=sm2_velocity at smoke scale."""
    return sm2_smoke_runs["velocity"][0]


def test_study_rows_are_the_per_operation_table_and_only_alarmed_runs_are_simulated(smoke):
    table = pd.read_csv(smoke / "correction.csv")
    scores = pd.read_csv(smoke / "scores.csv")
    rows = pd.read_csv(smoke / "results.csv").set_index("quantity")["reproduced"]
    value = lambda q: float(rows[q])  # noqa: E731
    assert table.trajectory.tolist() == scores.trajectory.tolist()
    np.testing.assert_allclose(table.raw_duration, scores.n_samples / 40.0)
    np.testing.assert_array_equal(table.raw_mistakes, scores.n_mistakes)
    np.testing.assert_array_equal(table.raw_mistakes_executed, scores.n_mistakes)
    # Simulated again exactly where the study's monitor alarms offline.
    np.testing.assert_array_equal(table.simulated, scores.monitor_alarms > 0)
    same = table[~table.simulated]
    for measure in ("success", "duration", "path_length", "rms_jerk", "mistakes_executed"):
        np.testing.assert_array_equal(same[f"corrected_{measure}"], same[f"raw_{measure}"])
    assert value("correction/simulated") == table.simulated.sum()
    assert value("correction/success_rate") == pytest.approx(table.corrected_success.mean())
    assert value("correction/raw/success_rate") == pytest.approx(table.raw_success.mean())
    assert value("correction/duration_ratio") == pytest.approx(
        table.corrected_duration.sum() / table.raw_duration.sum())
    assert value("correction/mistakes_executed") == table.corrected_mistakes_executed.sum()
    assert value("correction/raw/mistakes_executed") == table.raw_mistakes.sum()
    mistaken = table[table.quality == "mistaken"]
    assert len(mistaken) >= 1 and mistaken.oracle_mistakes.notna().all()
    for policy in ("oracle", "oracle_stop"):
        assert value(f"correction/{policy}/mistakes_executed") == mistaken[
            f"{policy}_mistakes_executed"].sum()
        assert value(f"correction/{policy}/duration_ratio") == pytest.approx(
            mistaken[f"{policy}_duration"].sum() / mistaken.raw_duration.sum())
    assert (smoke / "figures" / "correction_example.png").stat().st_size > 0
    counts = read_row_counts(smoke / "recording.rrd")
    assert counts["/correction/z/raw"] > 0 and counts["/correction/z/corrected"] > 0
    assert counts["/correction/monitor/alarm"] == counts["/correction/monitor/statistic"]


def test_bad_correction_settings_fail_naming_the_key():
    from studies.sm2.schema import CorrectionConfig, Sm2Cartesian, Sm2Joint

    with pytest.raises(ValueError, match="study.correction.enabled"):
        Sm2Joint(correction=CorrectionConfig(enabled=True))
    with pytest.raises(ValueError, match="study.correction.n_operations"):
        Sm2Cartesian(correction=CorrectionConfig(enabled=True, n_operations=101))
    with pytest.raises(ValueError, match="study.correction.takeover_time"):
        Sm2Cartesian(correction=CorrectionConfig(takeover_time=-0.1))
    with pytest.raises(ValueError, match="release_windows"):
        Corrector(None, None, Reference(np.zeros((2, 3)), np.zeros(2), np.zeros((2, 1))),
                  None, release_windows=0)
    with pytest.raises(ValueError, match="channels"):
        Corrector(None, None, Reference(np.zeros((2, 3)), np.zeros(2), np.zeros((2, 1))),
                  None, channels=(3,))


class _Scripted:
    """A monitor that flags as told: statistic k is ``values[k]``; threshold 0.5. It
    keeps the sequences it judged, to see which symbol the corrector offered it."""

    threshold_ = 0.5

    def __init__(self, values):
        self.values, self.judged = list(values), []

    def statistics(self, sequence):
        self.judged.append(np.array(sequence))
        return np.array(self.values[:len(sequence)], dtype=float)


class _SignEncoder:
    """Two-sample windows; the symbol says whether the window's Z sum is positive."""

    window = 2

    def encode(self, window):
        return np.array([int(np.asarray(window)[:, 0].sum() > 0)])


def scripted_corrector(values, **settings):
    hmm = DiscreteHMM(2, 2, "bakis", max_jump=1)
    hmm.startprob_, hmm.transmat_ = np.array([1.0, 0.0]), np.array([[0.5, 0.5], [0, 1]])
    hmm.emissionprob_ = [np.array([[0.5, 0.5], [0.5, 0.5]])]
    reference = Reference(np.array([[10.0, 1.0], [20.0, 2.0], [30.0, 3.0]]),
                          np.zeros(3, dtype=int), np.array([[0.0], [1.0], [2.0]]))
    detector = _Scripted(values)
    return Corrector(hmm, _SignEncoder(), reference, detector, **settings), detector


def test_the_release_blends_back_along_the_ramp_and_the_reference_holds_its_end():
    corrector, _ = scripted_corrector([0.9, 0.1, 0.1], blend=4)
    window = np.ones((2, 2))
    assert corrector.observe(window, window)  # flagged: the reference at once
    operator_command = np.array([-5.0, 7.0])
    np.testing.assert_array_equal(corrector.command(operator_command, [0.0]), [10.0, 7.0])
    np.testing.assert_array_equal(corrector.command(operator_command, [0.0]), [20.0, 7.0])
    assert not corrector.observe(window, window)  # likely again: released, blending back
    w = minimum_jerk(0.75)
    out = corrector.command(operator_command, [0.0])
    # the reference went on to its last sample (30) and holds it there
    np.testing.assert_allclose(out, [w * 30.0 + (1 - w) * -5.0, 7.0])
    assert corrector.weight == w and corrector.aligned[-1] == 2
    out = corrector.command(operator_command, [0.0])
    np.testing.assert_allclose(out[0], minimum_jerk(0.5) * 30.0 + (1 - minimum_jerk(0.5)) * -5)


def test_a_substitution_ends_where_the_reference_does_and_waits_for_the_alarm_to_end():
    corrector, _ = scripted_corrector([0.9, 0.9, 0.1, 0.9])
    window, proposed = np.ones((2, 2)), np.array([-5.0, 7.0])
    corrector.observe(window, window)
    outs = [corrector.command(proposed, [0.0])[0] for _ in range(4)]
    assert outs == [10.0, 20.0, 30.0, -5.0]  # forced release at the reference's end
    assert corrector.observe(window, window) and not corrector.substituting  # muted
    assert corrector.command(proposed, [0.0])[0] == -5.0
    assert not corrector.observe(window, window)  # the alarm ended: unmuted
    assert corrector.observe(window, window) and corrector.substituting  # a new alarm


def test_a_statistic_at_the_threshold_is_no_alarm_and_the_proposal_is_what_is_judged():
    corrector, detector = scripted_corrector([0.5, 0.9])
    executed, proposed = np.ones((2, 2)), -np.ones((2, 2))
    assert not corrector.observe(executed, executed)  # 0.5 is not above 0.5
    assert corrector.observe(executed, proposed)
    # the monitor saw the executed history, then the operator's proposal (symbol 0)
    np.testing.assert_array_equal(detector.judged[-1], [1, 0])
    np.testing.assert_array_equal(corrector._executed, [1, 1])  # what was done is kept
