"""The offline metrics of a learned controller (hmmskill.offline), by hand and by property."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hmmskill.offline import offline_errors


def test_a_small_case_worked_by_hand():
    expert = np.array([[1.0, 0.0], [2.0, 1.0], [-1.0, 1.0], [0.0, 0.0]])
    predicted = np.array([[1.05, 0.0], [2.5, 0.2], [-1.0, 1.0], [0.3, 0.0]])
    scale = np.array([2.0, 0.5])
    errors = offline_errors(expert, predicted, scale, threshold=0.1, width=0.25)
    # errors over scale: column 0: .025, .25, 0, .15; column 1: 0, -1.6, 0, 0
    assert errors["mse"] == pytest.approx((0.025**2 + 0.25**2 + 0.15**2 + 1.6**2) / 8)
    assert errors["mae"] == pytest.approx((0.025 + 0.25 + 0.15 + 1.6) / 8)
    # |e| > 0.1 |a|: (1, 0.05 no) (2, 0.5 yes) (-1, 0 no) (0, 0.3 yes); col 1: .8 yes, 0 0 0
    assert errors["thresholded_relative_error"] == pytest.approx(3 / 8)
    # bins of 0.5 (column 0) and 0.125 (column 1): 1.05 and 1 share [1, 1.5), 0.3 and 0
    # share [0, 0.5); 2.5 and 2 do not, nor 0.2 and 1
    assert errors["quantized_error"] == pytest.approx(2 / 8)


def test_scale_defaults_to_the_experts_spread_and_one_column_is_accepted():
    rng = np.random.default_rng(0)
    expert = rng.normal(size=(50, 2)) * [3.0, 0.1]
    predicted = expert + rng.normal(size=(50, 2)) * 0.05
    assert offline_errors(expert, predicted) == offline_errors(expert, predicted,
                                                               expert.std(axis=0))
    one = offline_errors(expert[:, 0], predicted[:, 0])
    assert one == offline_errors(expert[:, :1], predicted[:, :1])


@pytest.mark.parametrize("expert, predicted, scale, message", [
    (np.zeros((3, 2)), np.zeros((3, 1)), 1.0, "of one shape"),
    (np.zeros((0, 2)), np.zeros((0, 2)), 1.0, "n >= 1"),
    (np.array([[0.0, 1.0], [np.nan, 0.0]]), np.zeros((2, 2)), 1.0, "row 1, column 0"),
    (np.zeros((3, 2)), np.zeros((3, 2)), None, "scale must be > 0"),  # a constant expert
    (np.ones((3, 2)), np.ones((3, 2)), [1.0, 0.0], "scale must be > 0"),
])
def test_bad_commands_are_named(expert, predicted, scale, message):
    with pytest.raises(ValueError, match=message):
        offline_errors(expert, predicted, scale)


def test_threshold_and_width_must_be_positive():
    with pytest.raises(ValueError, match="threshold and width must be > 0"):
        offline_errors(np.eye(2), np.eye(2), 1.0, threshold=0.0)


commands = arrays(float, st.tuples(st.integers(1, 30), st.integers(1, 3)),
                  elements=st.floats(-10, 10, allow_subnormal=False))


@settings(max_examples=60, deadline=None)
@given(commands, st.floats(-5, 5), st.floats(0.1, 10))
def test_metrics_are_errors_and_do_not_depend_on_the_unit(expert, shift, unit):
    rng = np.random.default_rng(len(expert))
    predicted = expert + shift * rng.random(expert.shape)
    scale = np.full(expert.shape[1], 1.5)
    errors = offline_errors(expert, predicted, scale)
    assert offline_errors(expert, expert, scale) == {name: 0.0 for name in errors}
    assert errors["mse"] >= errors["mae"] ** 2 - 1e-12  # Jensen
    assert 0 <= errors["thresholded_relative_error"] <= 1
    assert 0 <= errors["quantized_error"] <= 1
    # the same commands in another unit, their spread with them: the same errors
    # (the quantization bins move with the unit only where no value sits on an edge)
    rescaled = offline_errors(expert * unit, predicted * unit, scale * unit)
    for name in ("mse", "mae"):
        assert rescaled[name] == pytest.approx(errors[name], rel=1e-9, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(commands, st.floats(0.01, 1), st.floats(1.01, 4))
def test_a_looser_threshold_counts_fewer_errors(expert, threshold, factor):
    predicted = expert + np.random.default_rng(1).normal(size=expert.shape)
    tight = offline_errors(expert, predicted, 1.0, threshold=threshold)
    loose = offline_errors(expert, predicted, 1.0, threshold=threshold * factor)
    assert loose["thresholded_relative_error"] <= tight["thresholded_relative_error"]
    assert loose["mse"] == tight["mse"]
