"""The pace executor (hmmskill.pace): takes over from a slow operator, hands back on agreement."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_monitor import task_hmm  # three phases in order, two symbols of six each

from hmmskill.correction import Reference
from hmmskill.pace import PaceExecutor

WINDOW = HOP = 2


class Encoder:
    """Windows of two samples whose last sample is the symbol itself."""

    window, effective_hop = WINDOW, HOP

    def encode(self, x):
        return np.array([int(round(np.asarray(x)[-1, 0]))])


def operation(lengths, rng):
    """Symbols of phases 0, 1, 2 with `lengths` windows each."""
    return np.concatenate([rng.integers(2 * k, 2 * k + 2, size=n)
                           for k, n in enumerate(lengths)])


def reference(n=60):
    """A reference whose command is its sample number (so the played sample shows)."""
    states = np.repeat([0, 1, 2], n // 3)
    return Reference(np.arange(n, dtype=float)[:, None], states, np.zeros((n, 1)))


def executor(calibration, **settings):
    ex = PaceExecutor(task_hmm(), Encoder(), reference(), channels=(0,), **settings)
    return ex.fit(calibration, [np.zeros(len(s) * HOP) for s in calibration])


def drive(ex, symbols, proposed=None, progress=0.0):
    """Runs `symbols` (one per window) through `ex` as closed_loop.run_operation calls it;
    returns the command and the reference's weight at every sample."""
    signal = np.repeat(np.asarray(symbols, float), HOP)
    proposed = np.full(len(signal), -1.0) if proposed is None else proposed
    ex.reset()
    out, weight = [], []
    for k in range(len(signal)):
        if k >= WINDOW - 1 and (k - WINDOW + 1) % HOP == 0:
            ex.observe(signal[k - WINDOW + 1:k + 1, None], signal[k - WINDOW + 1:k + 1, None])
        out.append(ex.command([proposed[k]], [progress])[0])
        weight.append(ex.weight)
    return np.array(out), np.array(weight)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(*[st.integers(3, 12)] * 3), min_size=1, max_size=5),
       st.integers(0, 2**16))
def test_an_operation_paced_like_the_calibration_is_never_taken_over(lengths, seed):
    rng = np.random.default_rng(seed)
    calibration = [operation(n, rng) for n in lengths]
    ex = executor(calibration)
    for seq in calibration:
        _, weight = drive(ex, seq)
        assert not weight.any()


def test_takeover_comes_at_the_first_window_beyond_the_calibrated_bound():
    rng = np.random.default_rng(0)
    calibration = [operation((5, 6, 7), rng), operation((8, 4, 6), rng)]
    ex = executor(calibration)
    bound = ex.bound(0, [0.0])  # progress is flat: the latest phase-0 window of any
    assert bound == int(ex.elapsed_[ex.states_ == 0].max()) >= 7
    slow = np.concatenate([np.zeros(bound + 4, int), operation((0, 5, 5), rng)])
    _, weight = drive(ex, slow)
    assert np.flatnonzero(weight)[0] == (bound + 1) * HOP + WINDOW - 1  # that window's end
    assert ex.log["slow"][:bound + 1] == [False] * (bound + 1) and ex.log["slow"][bound + 1]


def test_slack_delays_the_takeover_by_as_many_windows():
    rng = np.random.default_rng(1)
    calibration = [operation((5, 6, 7), rng)]
    slow = np.zeros(20, int)
    firsts = [np.flatnonzero(drive(executor(calibration, slack=s), slow)[1])[0]
              for s in (0, 3)]
    assert firsts[1] - firsts[0] == 3 * HOP


def test_the_reference_plays_on_from_the_aligned_sample_and_hands_back_on_agreement():
    rng = np.random.default_rng(2)
    calibration = [operation((5, 6, 7), rng)]
    ex = executor(calibration, agree_samples=5, agree_tol=0.0)
    n = 40
    slow = np.zeros(n // HOP, int)
    out, weight = drive(ex, slow)  # the operator (-1) never agrees: never handed back
    first = np.flatnonzero(weight)[0]
    assert weight[first:].all()
    assert np.array_equal(out[first:], np.arange(n - first))  # from sample 0 of phase 0, on

    # An operator who does what the reference does from sample 25 on gets the robot
    # back after agree_samples samples, and no earlier.
    proposed = np.full(n, -1.0)
    proposed[25:] = out[25:]
    _, weight = drive(ex, slow, proposed)
    assert weight[:25 + 4][first:].all() and not weight[25 + 4]


def test_alignment_is_the_earliest_nearest_sample_and_never_goes_back():
    commands = np.zeros((6, 1))
    ref = Reference(commands, np.array([0, 0, 1, 1, 1, 2]),
                    np.array([[0.0], [1.0], [2.0], [2.001], [2.0], [3.0]]))
    ex = PaceExecutor(task_hmm(), Encoder(), ref, channels=(0,), progress_tol=0.01)
    assert ex.aligned_sample(1, [2.0]) == 2          # flat progress: the earliest
    assert ex.aligned_sample(1, [2.0], start=3) == 3
    assert ex.aligned_sample(0, [0.0], start=4) == 4  # state 0 is behind: nearest from 4 on
    assert ex.aligned_sample(2, [0.0], start=0) == 5


def test_tracking_pulls_the_played_rate_toward_the_reference_progress():
    ref = Reference(np.zeros((20, 1)), np.zeros(20, int), np.full((20, 1), 1.0))
    for gain in (0.0, 2.0):
        ex = PaceExecutor(task_hmm(), Encoder(), ref, channels=(0,), tracking=gain)
        ex.fit([np.array([0, 0])], [np.ones(4)])
        out, weight = drive(ex, np.zeros(8, int), progress=0.25)
        assert weight.any() and np.allclose(out[weight > 0], gain * 0.75)


@pytest.mark.parametrize("bad, word", [
    ({"channels": (3,)}, "channels"), ({"slack": -1}, "slack"),
    ({"progress_tol": -0.1}, "progress_tol"), ({"agree_samples": 0}, "agree_samples"),
    ({"agree_tol": float("nan")}, "agree_tol"), ({"tracking": -1.0}, "tracking"),
])
def test_bad_settings_are_named(bad, word):
    with pytest.raises(ValueError, match=word):
        PaceExecutor(task_hmm(), Encoder(), reference(), **{"channels": (0,), **bad})


def test_bad_calibration_is_named():
    ex = PaceExecutor(task_hmm(), Encoder(), reference(), channels=(0,))
    with pytest.raises(ValueError, match="sequences and progress"):
        ex.fit([np.array([0, 1])], [])
    with pytest.raises(ValueError, match=r"progress\[0\]"):
        ex.fit([np.array([0, 1, 2])], [np.zeros(3)])  # 3 windows need 6 samples
