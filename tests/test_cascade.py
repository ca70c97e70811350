"""Tests for the cascade network with variable activation functions (paper 000, 3.1)."""

import numpy as np
import pytest

from hmmskill import _ndekf
from hmmskill.cascade import ACTIVATIONS, CascadeNetwork, NetworkCommittee


def _sin_square(n, seed):
    """y = sin(3 x1) + x2^2 on [-1, 1]^2: smooth, nonlinear, out of a linear model's reach."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, size=(n, 2))
    return X, np.sin(3 * X[:, 0]) + X[:, 1] ** 2


def _rms(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@pytest.fixture(scope="module")
def sin_square_net():
    X, y = _sin_square(600, seed=0)
    return CascadeNetwork(n_hidden=8, candidate_epochs=80, random_state=0).fit(X, y)


def test_units_are_added_one_at_a_time_and_training_error_does_not_rise(sin_square_net):
    net = sin_square_net
    assert len(net.units_) == 8
    assert len(net.history_) == len(net.units_) + 1
    assert len(net.activations_) == len(net.units_)
    # Each unit sees all inputs and every earlier unit.
    for j, unit in enumerate(net.units_):
        assert unit.input_weights.shape == (2,)
        assert unit.hidden_weights.shape == (j,)
        assert unit.activation in net.activations
    assert net.output_weights_.shape == (2 + 8, 1)
    steps = np.diff(net.history_)
    assert np.all(steps <= 1e-9), net.history_
    assert net.history_[-1] < 0.1 * net.history_[0]


def test_fits_a_nonlinear_function_a_linear_model_cannot(sin_square_net):
    X_test, y_test = _sin_square(2000, seed=1)
    linear = CascadeNetwork(n_hidden=0).fit(*_sin_square(600, seed=0))
    linear_rms = _rms(linear.predict(X_test), y_test)
    cascade_rms = _rms(sin_square_net.predict(X_test), y_test)
    assert linear_rms > 0.4
    assert cascade_rms < 0.05
    assert sin_square_net.predict(X_test).shape == (2000,)


def test_two_outputs_of_different_scales():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, size=(500, 3))
    # Outputs scaled like steering (rad) and pedal force (N).
    Y = np.column_stack([0.2 * np.tanh(2 * X[:, 0] * X[:, 1]), 4000 * np.cos(2 * X[:, 2])])
    net = CascadeNetwork(n_hidden=6, candidate_epochs=80, random_state=1).fit(X, Y)
    pred = net.predict(X)
    assert pred.shape == (500, 2)
    relative = np.sqrt(np.mean((pred - Y) ** 2, axis=0)) / Y.std(axis=0)
    assert np.all(relative < 0.1), relative


@pytest.mark.parametrize(
    ("target", "expected"),
    [
        # Two periods over the input range: one sine unit fits it, no other shape can.
        (lambda x: np.sin(3 * x), "sine"),
        # A single bump: a Gaussian unit fits it.
        (lambda x: np.exp(-4 * x**2), "gaussian"),
    ],
)
def test_first_unit_takes_the_activation_the_target_needs(target, expected):
    rng = np.random.default_rng(5)
    X = rng.uniform(-2, 2, size=(400, 1))
    net = CascadeNetwork(n_hidden=1, candidate_epochs=100, random_state=0)
    net.fit(X, target(X[:, 0]))
    assert net.activations_ == (expected,)


def test_chooses_a_different_activation_for_each_part_of_a_mixed_problem():
    # A periodic term in x1 plus a bump in x2: the largest part of the residual is
    # the sine, then the bump, so the first two units take one type each.
    rng = np.random.default_rng(6)
    X = rng.uniform(-2, 2, size=(600, 2))
    y = np.sin(3 * X[:, 0]) + np.exp(-4 * X[:, 1] ** 2)
    net = CascadeNetwork(n_hidden=2, random_state=0).fit(X, y)
    assert net.activations_ == ("sine", "gaussian")
    assert net.history_[-1] < 0.1 * net.history_[0]


def test_single_activation_pool_is_respected():
    X, y = _sin_square(200, seed=2)
    net = CascadeNetwork(n_hidden=3, activations=("bessel",), candidate_epochs=20,
                         random_state=0).fit(X, y)
    assert net.activations_ == ("bessel",) * 3


def test_same_seed_same_network_other_seed_other_network():
    X, y = _sin_square(200, seed=4)

    def fit(seed):
        return CascadeNetwork(n_hidden=3, candidate_epochs=30, random_state=seed).fit(X, y)

    a, b, c = fit(7), fit(7), fit(8)
    assert a.history_ == b.history_
    assert a.activations_ == b.activations_
    np.testing.assert_array_equal(a.output_weights_, b.output_weights_)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    assert not np.array_equal(a.output_weights_, c.output_weights_)


@pytest.mark.parametrize("y_2d", [False, True])
def test_predict_one_equals_predict_on_single_rows(y_2d):
    rng = np.random.default_rng(9)
    X = rng.normal(loc=3.0, scale=[1.0, 10.0, 0.1, 2.0], size=(300, 4))
    X[:, 3] = 5.0  # a constant input column must not break the scaling
    y = np.tanh(X[:, 0] - 3) + 0.1 * X[:, 1]
    Y = np.column_stack([y, 100 * np.sin(X[:, 2] * 10)]) if y_2d else y
    pool = tuple(ACTIVATIONS)  # every activation, so every scalar version is exercised
    net = CascadeNetwork(n_hidden=len(pool) * 2, activations=pool, n_candidates=2,
                         candidate_epochs=20, random_state=0).fit(X, Y)
    batch = net.predict(X[:20])
    singles = np.array([net.predict_one(x) for x in X[:20]])
    assert singles.shape == batch.shape
    np.testing.assert_allclose(singles, batch, rtol=1e-10, atol=1e-10)


def test_bad_inputs_raise_clear_errors(sin_square_net):
    X, y = _sin_square(50, seed=0)
    net = CascadeNetwork(n_hidden=1, candidate_epochs=5)
    bad_x = X.copy()
    bad_x[3, 1] = np.nan
    with pytest.raises(ValueError, match="X contains NaN"):
        net.fit(bad_x, y)
    with pytest.raises(ValueError, match="Y contains NaN"):
        net.fit(X, np.where(np.arange(50) == 7, np.inf, y))
    with pytest.raises(ValueError, match="X must be 2-D"):
        net.fit(X[:, 0], y)
    with pytest.raises(ValueError, match="same rows"):
        net.fit(X, y[:-1])
    with pytest.raises(ValueError, match="at least 2 rows"):
        net.fit(X[:1], y[:1])
    with pytest.raises(RuntimeError, match="not fitted"):
        net.predict(X)
    with pytest.raises(RuntimeError, match="not fitted"):
        net.predict_one(X[0])
    with pytest.raises(ValueError, match="X must have 2 columns"):
        sin_square_net.predict(np.ones((4, 3)))
    with pytest.raises(ValueError, match="X contains NaN"):
        sin_square_net.predict(bad_x)
    with pytest.raises(ValueError, match=r"x must have shape \(2,\)"):
        sin_square_net.predict_one(np.ones(3))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"n_hidden": -1}, "n_hidden"),
        ({"n_hidden": 2.5}, "n_hidden"),
        ({"activations": ("sigmoid", "relu")}, "activations"),
        ({"activations": ()}, "activations"),
        ({"activations": ("sine", "sine")}, "activations"),
        ({"n_candidates": 0}, "n_candidates"),
        ({"candidate_epochs": 0}, "candidate_epochs"),
        ({"learning_rate": 0.0}, "learning_rate"),
        ({"init_scales": (float("nan"), 1.0)}, "init_scales"),
        ({"init_scales": (2.0, 1.0)}, "init_scales"),
        ({"ridge": -1e-3}, "ridge"),
    ],
)
def test_bad_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CascadeNetwork(**kwargs)


def test_ridge_is_the_documented_penalty_on_standardised_weights():
    rng = np.random.default_rng(10)
    X = rng.normal(loc=2.0, scale=[1.0, 5.0, 0.2], size=(400, 3))
    y = X @ np.array([0.5, -0.1, 3.0]) + rng.normal(scale=0.3, size=400)
    ridge = 0.05
    net = CascadeNetwork(n_hidden=0, ridge=ridge).fit(X, y)
    xs = (X - X.mean(axis=0)) / X.std(axis=0)
    ys = (y - y.mean()) / y.std()
    design = np.hstack([xs, np.ones((400, 1))])
    gram = design.T @ design + np.diag([ridge * 400] * 3 + [0.0])  # bias unpenalised
    expected = np.linalg.solve(gram, design.T @ ys)
    np.testing.assert_allclose(net.output_weights_[:, 0], expected[:3], rtol=1e-9)
    np.testing.assert_allclose(net.output_bias_, expected[3:], atol=1e-12)


def _lagged_with_hidden_drift(n, seed):
    """y(k) = 0.9 y(k-1) + 0.1 u(k) + d(k), d a slow drift the inputs (y(k-1), u(k)) miss.

    The closed-loop controller's situation in miniature: least squares lets y(k-1)
    stand in for the drift and puts more than the true 0.9 on it.
    """
    rng = np.random.default_rng(seed)
    u, e = rng.normal(size=n), rng.normal(size=n)
    y, d = np.zeros(n), np.zeros(n)
    for k in range(1, n):
        d[k] = 0.995 * d[k - 1] + 0.01 * e[k]
        y[k] = 0.9 * y[k - 1] + 0.1 * u[k] + d[k]
    return np.column_stack([y[:-1], u[1:]]), y[1:]


def test_ridge_shrinks_the_weight_on_the_previous_output():
    X, y = _lagged_with_hidden_drift(3000, seed=0)

    def lag_weight_and_rms(ridge):
        net = CascadeNetwork(n_hidden=0, ridge=ridge).fit(X, y)
        weight = net.output_weights_[0, 0] * net.y_scale_[0] / net.x_scale_[0]
        return weight, net.history_[-1]

    (w0, rms0), (w1, rms1), (w2, rms2) = (lag_weight_and_rms(r) for r in (1e-6, 1e-3, 1e-2))
    assert w0 > 0.95  # biased towards "repeat the previous output"
    assert w0 > w1 > w2
    assert rms0 <= rms1 <= rms2  # the price: a slightly larger one-step error


# ------------------------------------------------------- NDEKF trainer (Nechyba & Xu)


def _tanh_ridge(n, seed):
    """y = tanh(4 u.x - 0.5) on [-1, 1]^6: one tanh unit, once its direction u is found;
    a random unit is nearly useless."""
    u = np.array([1.0, -1.0, 0.5, 0.0, 0.0, 2.0]) / 2.5
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, size=(n, 6))
    return X, np.tanh(4 * (X @ u) - 0.5)


def test_ndekf_fits_a_nonlinear_function_a_linear_model_cannot():
    X, y = _tanh_ridge(600, seed=0)
    X_test, y_test = _tanh_ridge(2000, seed=1)

    def rms(seed, **kwargs):
        net = CascadeNetwork(n_hidden=1, activations=("tanh",), trainer="ndekf",
                             random_state=seed, **kwargs).fit(X, y)
        assert net.history_[1] < net.history_[0]
        return _rms(net.predict(X_test), y_test)

    linear_rms = _rms(CascadeNetwork(n_hidden=0).fit(X, y).predict(X_test), y_test)
    assert linear_rms > 0.3
    for seed in range(3):
        # Noise-free targets: a larger process noise keeps the filter learning to the end.
        assert rms(seed, ekf_q=1e-4) < 1e-3
        # The same pool with the filter's steps on the unit's weights switched off: the
        # random candidates it starts from.
        assert rms(seed, ekf_q=0.0, ekf_p0_hidden=1e-12) > 0.25


def _one_tanh_unit(n, seed):
    """Data made by one tanh unit on [x, 1] feeding two outputs, and its weights."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(n, 3))
    design = np.hstack([x, np.ones((n, 1))])
    w_true = np.array([1.5, -1.0, 0.5, 0.3])
    h = np.tanh(design @ w_true)
    # Output weights on [x, h, 1].
    out_true = np.array([[0.2, 0, 0, 0.8, 0], [0, 0, 0, -0.5, 0.1]])
    return design, np.column_stack([0.8 * h + 0.2 * x[:, 0], -0.5 * h + 0.1]), w_true, out_true


def test_ndekf_kernel_recovers_a_unit_and_keeps_covariances_symmetric_positive_definite():
    design, targets, w_true, out_true = _one_tanh_unit(300, seed=0)
    rng = np.random.default_rng(1)
    w = rng.normal(scale=0.3, size=(1, 4))
    w_out = np.zeros((1, 2, 5))
    w_out[0, :, 3] = 0.1  # a nonzero weight from the unit, so its inputs get a gradient
    P_hidden = np.eye(4)[None].copy()
    P_out = np.repeat(np.eye(5)[None, None], 2, axis=1).copy()
    codes = np.array([_ndekf.ACTIVATION_CODES["tanh"]])
    errors = []
    for _ in range(20):
        sse = _ndekf.ndekf_train(design, targets, rng.permutation(300), codes, w, w_out,
                                 P_hidden, P_out, 1e-2, 1e-3)
        errors.append(sse[0] / 300)
        for P in (P_hidden[0], P_out[0, 0], P_out[0, 1]):
            np.testing.assert_array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0
    assert errors[0] > 1e-2
    assert errors[-1] < 1e-7
    # tanh is odd, so (-w, -weight from the unit) is the same network.
    sign = np.sign(w[0] @ w_true)
    np.testing.assert_allclose(sign * w[0], w_true, atol=5e-3)
    out_true[:, 3] *= sign
    np.testing.assert_allclose(w_out[0], out_true, atol=5e-3)


def test_ndekf_covariance_step_matches_one_row_at_a_time_to_the_last_bit():
    # The kernel's fused downdate and product, four rows at a time on rows _W long (one
    # at a time when wider), against numpy doing one row after another: the same
    # operations in the same order, so equal bit for bit. Sizes cover every remainder
    # mod 4, a block filling the row and the wider case.
    rng = np.random.default_rng(5)
    W = _ndekf._W
    for n in (1, 2, 3, 4, 5, 6, 7, 42, 43, 97, 98, W, W + 1):
        A = rng.normal(size=(n, n))
        P0 = A @ A.T / n + np.eye(n)
        P0 = (P0 + P0.T) / 2
        t, x, q = 0.3 * rng.normal(size=n), rng.normal(size=n), 1e-3
        P_ref, out_ref = P0.copy(), np.zeros(n)
        for i in range(n):
            P_ref[i] = P_ref[i] - t[i] * t
            out_ref = out_ref + x[i] * P_ref[i]
            P_ref[i, i] += q
            out_ref[i] += q * x[i]
        work = np.zeros((n, max(n, W)))
        work[:, :n] = P0
        out = np.empty(n)
        _ndekf._downdate_matvec(work, t, q, x, out)
        np.testing.assert_array_equal(work[:, :n], P_ref, err_msg=str(n))
        np.testing.assert_array_equal(out, out_ref, err_msg=str(n))
        assert not work[:, n:].any()
        np.testing.assert_array_equal(work[:, :n], work[:, :n].T)
        np.testing.assert_allclose(out, P_ref @ x, rtol=1e-12, atol=1e-12)


def test_ndekf_kernel_activations_match_the_estimators():
    assert set(_ndekf.ACTIVATION_CODES) == set(ACTIVATIONS)
    a = np.linspace(-30, 30, 6001)
    for name, code in _ndekf.ACTIVATION_CODES.items():
        f, fp = _ndekf.activate(code, a)
        f_ref, fp_ref = ACTIVATIONS[name].pair(a)
        # Bessel functions use 5e-9 fits in the kernel; the rest are exact formulas.
        np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-8, err_msg=name)
        np.testing.assert_allclose(fp, fp_ref, rtol=0, atol=1e-8, err_msg=name)


def test_ndekf_same_seed_same_network_and_predict_one_agrees():
    X, y = _sin_square(200, seed=4)
    Y = np.column_stack([y, 50 * np.cos(2 * X[:, 0])])

    def fit(seed):
        return CascadeNetwork(n_hidden=3, trainer="ndekf", ekf_samples=100, ekf_rounds=3,
                              random_state=seed).fit(X, Y)

    a, b, c = fit(7), fit(7), fit(8)
    assert a.history_ == b.history_
    assert a.activations_ == b.activations_
    np.testing.assert_array_equal(a.output_weights_, b.output_weights_)
    for unit_a, unit_b in zip(a.units_, b.units_, strict=True):
        np.testing.assert_array_equal(unit_a.input_weights, unit_b.input_weights)
    np.testing.assert_array_equal(a.predict(X), b.predict(X))
    assert not np.array_equal(a.output_weights_, c.output_weights_)
    singles = np.array([a.predict_one(x) for x in X[:20]])
    np.testing.assert_allclose(singles, a.predict(X[:20]), rtol=1e-10, atol=1e-10)


def test_ndekf_settings_do_not_touch_the_adam_trainer():
    X, y = _sin_square(200, seed=4)
    plain = CascadeNetwork(n_hidden=2, candidate_epochs=20, random_state=3).fit(X, y)
    other = CascadeNetwork(n_hidden=2, candidate_epochs=20, random_state=3, ekf_samples=7,
                           ekf_rounds=2, ekf_p0_hidden=9.0, ekf_r=0.5, ekf_q=0.0).fit(X, y)
    np.testing.assert_array_equal(plain.predict(X), other.predict(X))


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"trainer": "kalman"}, "trainer"),
        ({"ekf_samples": 0}, "ekf_samples"),
        ({"ekf_samples": 10.5}, "ekf_samples"),
        ({"ekf_rounds": 0}, "ekf_rounds"),
        ({"ekf_rounds": True}, "ekf_rounds"),
        ({"ekf_p0_hidden": 0.0}, "ekf_p0_hidden"),
        ({"ekf_p0_output": -1.0}, "ekf_p0_output"),
        ({"ekf_p0_output": float("inf")}, "ekf_p0_output"),
        ({"ekf_r": float("nan")}, "ekf_r"),
        ({"ekf_r": "1"}, "ekf_r"),
        ({"ekf_q": -1e-6}, "ekf_q"),
    ],
)
def test_bad_ndekf_settings_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CascadeNetwork(**kwargs)


def test_committee_outputs_the_members_mean_on_both_paths():
    X, y = _sin_square(300, seed=3)
    Y = np.column_stack([y, 10 * X[:, 0]])
    members = [CascadeNetwork(n_hidden=3, candidate_epochs=20, random_state=k).fit(X, Y)
               for k in range(3)]
    committee = NetworkCommittee(members)
    outputs = np.stack([m.predict(X[:40]) for m in members])
    assert not np.allclose(outputs[0], outputs[1])  # the members differ, so the mean matters
    np.testing.assert_allclose(committee.predict(X[:40]), outputs.mean(axis=0))
    for x, row in zip(X[:5], committee.predict(X[:5])):
        np.testing.assert_allclose(committee.predict_one(x), row, rtol=1e-10, atol=1e-12)


def test_committee_refuses_no_members_and_members_of_different_inputs():
    X, y = _sin_square(100, seed=4)
    one = CascadeNetwork(n_hidden=1, candidate_epochs=5, random_state=0).fit(X, y)
    wider = CascadeNetwork(n_hidden=1, candidate_epochs=5, random_state=0).fit(
        np.column_stack([X, X[:, 0]]), y)
    with pytest.raises(ValueError, match="at least one fitted network"):
        NetworkCommittee([])
    with pytest.raises(ValueError, match=r"different inputs: \[2, 3\]"):
        NetworkCommittee([one, wider])
