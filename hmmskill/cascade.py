"""Cascade neural networks with variable activation functions (paper 000, section 3.1).

The network starts with no hidden units (a linear map from inputs to outputs) and grows
one hidden unit at a time. Each new unit sees every input and the output of every
earlier unit, and its activation function is chosen from a pool: for each activation in
the pool a batch of candidate units is trained, and the candidate that would remove the
most residual error joins the network. After each addition the output weights are
re-solved, so the network is always the best linear read-out of its units.

Two ways to train a new unit (``trainer``); either way the output weights are then
solved in closed form by ridge regression on ``[inputs, hidden outputs, 1]`` (the bias
is not penalised), and each candidate's initial weight scales spread over
``init_scales``:

- ``"adam"`` (the default): candidates maximise the fraction of residual variance they
  would explain with their own least-squares output weights,
  ``S = |E^T z_c|^2 / (|z_c|^2 |E|^2)`` (E the centred residual, z_c the centred unit
  output), by full-batch Adam gradient ascent in float32; all candidates train together
  as the rows of one weight matrix, and the one with the highest S joins.
- ``"ndekf"``, the authors' method (Nechyba and Xu 1997, after Puskorius and Feldkamp
  1991): each candidate is trained together with the output weights by node-decoupled
  extended Kalman filtering, one sample at a time, earlier units frozen; the new unit
  is one weight group and each output unit one, each with its own covariance (the
  kernel is :mod:`hmmskill._ndekf`). Each output starts from the current ridge weights
  plus the candidate's least-squares weight, and the filter works in units of the
  current residual (R, P and Q mean the same at every unit). One sample at a time the
  filter needs many passes to find a unit, more than the whole pool can afford, so the
  pool is trained by successive halving: every candidate sees ``ekf_samples`` samples,
  then the better half (by the selection score) continues on twice as many new ones,
  for ``ekf_rounds`` rounds; every round costs the same, and the last few candidates
  see many epochs. The unit whose column lowers the ridge fit's error most joins.

The ridge matters most when the network is a controller run in closed loop on its own
previous outputs: least squares then puts a weight of about one on the previous command
and the model drifts once it drives; a ridge of a few 1e-3 shrinks it
(``docs/notebook/cascade.md`` has the measurements behind these defaults).

Modules: ``activations`` (the pool), ``_ridge`` (the closed-form output weights and the
candidates' scores), ``_ndekf`` (the Kalman filter's kernel).

Inputs and outputs are standardised inside ``fit``; the scaling is folded into the
weights for ``predict_one``, the per-step fast path of a closed-loop simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hmmskill._estimator import not_fitted
from hmmskill._ndekf import ACTIVATION_CODES, ndekf_train
from hmmskill.io.progress import progress

from ._ridge import (
    candidate_outputs,
    explained_fraction,
    ridge_sse_with_column,
    rms,
    solve_outputs,
    standardisation,
)
from .activations import ACTIVATIONS, Activation

__all__ = ["ACTIVATIONS", "CascadeNetwork", "CascadeUnit"]

# Standardisation needs a spread, so fit needs at least two samples.
_MIN_SAMPLES = 2
_TRAINERS = ("adam", "ndekf")


@dataclass(frozen=True, eq=False)
class CascadeUnit:
    """One hidden unit: ``h = f(input_weights . x_s + hidden_weights . h_prev + bias)``.

    ``x_s`` is the standardised input (``(x - x_mean_) / x_scale_``) and ``h_prev`` the
    outputs of all earlier units, so ``hidden_weights`` has one entry per earlier unit.
    """

    activation: str
    input_weights: np.ndarray
    hidden_weights: np.ndarray
    bias: float


def _check_matrix(name: str, value, n_columns: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise naming ``name``."""
    array = np.asarray(value, dtype=float)
    if array.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n_samples, n_features), got shape {array.shape}")
    if n_columns is not None and array.shape[1] != n_columns:
        raise ValueError(f"{name} must have {n_columns} columns, got {array.shape[1]}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


@dataclass(eq=False)
class CascadeNetwork:
    """Cascade network that grows ``n_hidden`` units with activations chosen per unit.

    Settings (stored unchanged, validated on construction):

    - ``n_hidden``: hidden units to add (paper 000: 30 for Stan, 32 for Oliver).
    - ``activations``: names from :data:`ACTIVATIONS` forming the candidate pool.
    - ``n_candidates``: candidates trained per activation for each new unit.
    - ``candidate_epochs``: full-batch Adam steps per candidate batch.
    - ``learning_rate``: Adam step size for candidate weights.
    - ``init_scales``: (low, high) range of the standard deviation of a candidate's net
      input at initialisation; each activation's candidates spread geometrically over
      it, because gradient ascent only refines the frequency or width it starts near
      (a sine started slow never finds a fast oscillation).
    - ``ridge``: ridge penalty per sample on the output weights (standardised units).
      The default 1e-6 only keeps the solve well conditioned; for a model that runs in
      closed loop on its own previous outputs use about 3e-3 (see the module notes).
    - ``random_state``: seed or ``numpy.random.Generator``; same seed, same network.
    - ``trainer``: ``"adam"`` or ``"ndekf"`` (see the module notes). ``candidate_epochs``
      and ``learning_rate`` are Adam's; the ``ekf_*`` settings are NDEKF's.
    - ``ekf_samples``: samples each candidate is trained on in the first NDEKF round.
    - ``ekf_rounds``: rounds of successive halving; round ``r`` trains the surviving
      half of the previous round on ``ekf_samples * 2**r`` new samples (1: every
      candidate trains on ``ekf_samples`` only). Samples come from consecutive
      shuffled passes over the rows.
    - ``ekf_p0_hidden``, ``ekf_p0_output``: initial covariances (times the identity) of
      the new unit's input weights and of each output unit's weights.
    - ``ekf_r``: measurement noise R (times the identity).
    - ``ekf_q``: process noise Q added to every covariance at each sample, which keeps
      the filter learning (0 lets the covariances shrink without bound). The default
      suits noisy targets like the driving study's (1e-4 there gave a clearly worse
      network); noise-free targets train much further with about 1e-4.
      R, P and Q are in units where each output's current residual has RMS one.

    Learned attributes (set by :meth:`fit`): ``units_`` (list of :class:`CascadeUnit`),
    ``activations_`` (activation name per unit), ``output_weights_``
    (``(n_features_in_ + n_units, n_outputs_)``, on standardised inputs and unit
    outputs, giving standardised outputs), ``output_bias_``, ``history_`` (training RMS
    in standardised output units after 0, 1, ..., n_hidden units), ``x_mean_``,
    ``x_scale_``, ``y_mean_``, ``y_scale_``, ``n_features_in_``, ``n_outputs_``.
    """

    n_hidden: int = 30
    activations: tuple[str, ...] = ("sigmoid", "gaussian", "sine", "tanh")
    n_candidates: int = 8
    candidate_epochs: int = 100
    learning_rate: float = 0.05
    init_scales: tuple[float, float] = (0.25, 4.0)
    ridge: float = 1e-6
    random_state: int | np.random.Generator | None = None
    trainer: str = "adam"
    ekf_samples: int = 300
    ekf_rounds: int = 6
    ekf_p0_hidden: float = 3.0
    ekf_p0_output: float = 0.1
    ekf_r: float = 1.0
    ekf_q: float = 1e-6

    def __post_init__(self):
        self.activations = tuple(self.activations)
        if isinstance(self.n_hidden, bool) or not isinstance(self.n_hidden, int | np.integer) \
                or self.n_hidden < 0:
            raise ValueError(f"n_hidden must be an integer >= 0, got {self.n_hidden!r}")
        if not self.activations:
            raise ValueError("activations must name at least one activation, got ()")
        unknown = [name for name in self.activations if name not in ACTIVATIONS]
        if unknown:
            raise ValueError(
                f"activations has unknown names {unknown}; choose from {sorted(ACTIVATIONS)}"
            )
        if len(set(self.activations)) != len(self.activations):
            raise ValueError(f"activations has duplicates: {self.activations}")
        for name in ("n_candidates", "candidate_epochs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not (np.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be a finite number > 0, "
                             f"got {self.learning_rate!r}")
        self.init_scales = tuple(self.init_scales)
        if not (len(self.init_scales) == 2 and np.all(np.isfinite(self.init_scales))
                and 0 < self.init_scales[0] <= self.init_scales[1]):
            raise ValueError(f"init_scales must be (low, high) with 0 < low <= high, "
                             f"got {self.init_scales!r}")
        if not (np.isfinite(self.ridge) and self.ridge >= 0):
            raise ValueError(f"ridge must be a finite number >= 0, got {self.ridge!r}")
        if self.trainer not in _TRAINERS:
            raise ValueError(f"trainer must be one of {_TRAINERS}, got {self.trainer!r}")
        for name in ("ekf_samples", "ekf_rounds"):
            value = getattr(self, name)
            if not _is_count(value):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("ekf_p0_hidden", "ekf_p0_output", "ekf_r"):
            value = getattr(self, name)
            if not _is_real(value) or not value > 0:
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not _is_real(self.ekf_q) or not self.ekf_q >= 0:
            raise ValueError(f"ekf_q must be a finite number >= 0, got {self.ekf_q!r}")

    # ------------------------------------------------------------------ fitting

    def fit(self, X, Y) -> CascadeNetwork:
        """Grow the network on inputs ``X`` (n, d) and targets ``Y`` (n, m) or (n,)."""
        X = _check_matrix("X", X)
        Y = np.asarray(Y, dtype=float)
        y_was_1d = Y.ndim == 1
        Y = _check_matrix("Y", Y[:, None] if y_was_1d else Y)
        if len(X) != len(Y):
            raise ValueError(f"X and Y must have the same rows, got {len(X)} and {len(Y)}")
        if len(X) < _MIN_SAMPLES:
            raise ValueError(f"X must have at least {_MIN_SAMPLES} rows, got {len(X)}")
        rng = np.random.default_rng(self.random_state)
        self._y_was_1d = y_was_1d

        self.n_features_in_, self.n_outputs_ = X.shape[1], Y.shape[1]
        self.x_mean_, self.x_scale_ = standardisation(X)
        self.y_mean_, self.y_scale_ = standardisation(Y)
        xs = (X - self.x_mean_) / self.x_scale_
        ys = (Y - self.y_mean_) / self.y_scale_

        features = xs
        self.units_: list[CascadeUnit] = []
        weights, residual = solve_outputs(features, ys, self.ridge)
        self.history_ = [rms(residual)]
        for _ in progress(range(self.n_hidden), desc="cascade network", unit="unit"):
            if self.trainer == "adam":
                unit, h = self._best_candidate(features, residual, rng)
            else:
                unit, h = self._best_candidate_ndekf(features, ys, weights, rng)
            self.units_.append(unit)
            features = np.hstack([features, h[:, None]])
            weights, residual = solve_outputs(features, ys, self.ridge)
            self.history_.append(rms(residual))

        self.output_weights_, self.output_bias_ = weights[:-1], weights[-1]
        self.activations_ = tuple(unit.activation for unit in self.units_)
        self._compile_fast_path()
        return self

    def _best_candidate(
        self, features: np.ndarray, residual: np.ndarray, rng: np.random.Generator
    ) -> tuple[CascadeUnit, np.ndarray]:
        """Train the candidate pool on ``residual``; return the best unit and its output."""
        n, d = features.shape
        design = np.hstack([features, np.ones((n, 1))])
        residual = residual - residual.mean(axis=0)
        k = self.n_candidates
        n_total = k * len(self.activations)
        w, groups = self._initial_candidates(d, rng)

        # Candidate training runs in float32 (about twice as fast, and much faster
        # for sin/cos); the final choice and the unit's output are float64.
        design32 = design.astype(np.float32)
        design32_t = np.ascontiguousarray(design32.T)
        residual32 = residual.astype(np.float32)
        residual32_t = np.ascontiguousarray(residual32.T)
        residual_ss = float(np.sum(residual**2)) + 1e-300
        z = np.empty((n_total, n), dtype=np.float32)
        dz_da = np.empty((n_total, n), dtype=np.float32)
        m1 = np.zeros_like(w)
        m2 = np.zeros_like(w)
        beta1, beta2 = 0.9, 0.999
        for step in range(1, self.candidate_epochs + 1):
            a = w.astype(np.float32) @ design32_t
            for act, rows in groups:
                z[rows], dz_da[rows] = act.pair(a[rows])
            score, z_c, p, q = explained_fraction(z, residual32, residual_ss)
            # d score / d z for score = |z_c @ E|^2 / (|z_c|^2 |E|^2); it is already
            # centred, so no projection for the mean subtraction is needed.
            grad_z = (p / q[:, None]) @ residual32_t - z_c * (score * residual_ss / q)[:, None]
            grad = (2.0 / residual_ss) * ((grad_z * dz_da) @ design32).astype(float)
            m1 = beta1 * m1 + (1 - beta1) * grad
            m2 = beta2 * m2 + (1 - beta2) * grad**2
            m1_hat = m1 / (1 - beta1**step)
            m2_hat = m2 / (1 - beta2**step)
            w += self.learning_rate * m1_hat / (np.sqrt(m2_hat) + 1e-8)

        a = w @ design.T
        z = np.empty((n_total, n))
        for act, rows in groups:
            z[rows] = act.f(a[rows])
        score = explained_fraction(z, residual, residual_ss)[0]
        best = int(np.argmax(score))
        unit = CascadeUnit(
            activation=self.activations[best // k],
            input_weights=w[best, : self.n_features_in_].copy(),
            hidden_weights=w[best, self.n_features_in_: d].copy(),
            bias=float(w[best, -1]),
        )
        return unit, z[best].copy()

    def _initial_candidates(
        self, d: int, rng: np.random.Generator
    ) -> tuple[np.ndarray, list[tuple[Activation, slice]]]:
        """Initial weights of the candidate pool (one candidate per row, ``d + 1``
        columns: features, bias) and each activation's block of rows."""
        k = self.n_candidates
        # The feature columns have unit-order scale, so a weight variance spread over
        # the fan-in gives a net input of about the candidate's scale. One candidate
        # per row, so each activation's group is a contiguous block.
        scales = np.tile(np.geomspace(*self.init_scales, num=k), len(self.activations))
        w = rng.normal(size=(k * len(self.activations), d + 1)) * scales[:, None]
        w[:, :-1] /= math.sqrt(max(d, 1))
        groups = [(ACTIVATIONS[name], slice(i * k, (i + 1) * k))
                  for i, name in enumerate(self.activations)]
        return w, groups

    def _best_candidate_ndekf(
        self, features: np.ndarray, ys: np.ndarray, weights: np.ndarray,
        rng: np.random.Generator,
    ) -> tuple[CascadeUnit, np.ndarray]:
        """Train the candidate pool by NDEKF, each with the output weights; return the
        unit whose column lowers the ridge fit's error most, and its output.

        ``weights`` are the current ridge output weights (``[features, 1]`` rows), the
        starting point of every candidate's output weights.
        """
        n, d = features.shape
        m = ys.shape[1]
        design = np.hstack([features, np.ones((n, 1))])
        w = self._initial_candidates(d, rng)[0]
        n_total = len(w)
        names = np.repeat(np.array(self.activations), self.n_candidates)
        z = candidate_outputs(w, design, names)

        # The filter works in units of the current residual: each output is divided
        # by its residual RMS, so the error it sees has unit size however much the
        # network already explains, and R, P and Q mean the same at every unit.
        residual = ys - design @ weights
        unit_scale = np.sqrt(np.mean(residual**2, axis=0)) + 1e-12
        targets, weights, residual = ys / unit_scale, weights / unit_scale, residual / unit_scale
        # Each candidate starts as the ridge fit plus the candidate with its own
        # least-squares weight on the residual (centred, so the bias absorbs its mean);
        # a zero weight would give the unit's input weights a zero gradient at first.
        z_mean = z.mean(axis=1)
        z_c = z - z_mean[:, None]
        beta = (z_c @ residual) / (np.einsum("ij,ij->i", z_c, z_c) + 1e-9 * n)[:, None]
        w_out = np.empty((n_total, m, d + 2))
        w_out[:, :, :d] = weights[:d].T
        w_out[:, :, d] = beta
        w_out[:, :, d + 1] = weights[d] - beta * z_mean[:, None]
        P_hidden = np.repeat(self.ekf_p0_hidden * np.eye(d + 1)[None], n_total, axis=0)
        P_out = np.repeat(self.ekf_p0_output * np.eye(d + 2)[None, None], n_total, axis=0)
        P_out = np.ascontiguousarray(np.repeat(P_out, m, axis=1))
        codes = np.array([ACTIVATION_CODES[name] for name in names], dtype=np.int64)

        # Successive halving: after each round the better half (by the score that
        # picks the unit) trains on, on twice as many new samples, so every round
        # costs the same and the final few see many epochs' worth. Samples come from
        # consecutive shuffled passes over the rows (epochs).
        counts = [self.ekf_samples * 2**r for r in range(self.ekf_rounds)]
        n_epochs = -(-sum(counts) // n)
        stream = np.concatenate([rng.permutation(n) for _ in range(n_epochs)])
        design_gram, design_rhs = design.T @ design, design.T @ ys
        start = 0
        for r, count in enumerate(counts):
            ndekf_train(design, targets, stream[start: start + count], codes, w, w_out,
                        P_hidden, P_out, float(self.ekf_r), float(self.ekf_q))
            start += count
            z = candidate_outputs(w, design, names)
            sse = ridge_sse_with_column(design, ys, z, self.ridge, design_gram, design_rhs)
            sse[~np.isfinite(sse)] = np.inf
            if r + 1 < len(counts) and len(w) > 1:
                # A stable sort keeps ties in pool order, so runs are reproducible.
                keep = np.sort(np.argsort(sse, kind="stable")[: (len(w) + 1) // 2])
                names, codes, w, w_out = names[keep], codes[keep], w[keep], w_out[keep]
                P_hidden, P_out = P_hidden[keep], P_out[keep]
        best = int(np.argmin(sse))
        if not np.isfinite(sse[best]):
            raise FloatingPointError(
                "NDEKF diverged for every candidate; lower ekf_p0_hidden or raise ekf_r")
        unit = CascadeUnit(
            activation=str(names[best]),
            input_weights=w[best, : self.n_features_in_].copy(),
            hidden_weights=w[best, self.n_features_in_: d].copy(),
            bias=float(w[best, -1]),
        )
        return unit, z[best].copy()

    # --------------------------------------------------------------- prediction

    def predict(self, X) -> np.ndarray:
        """Outputs for inputs ``X`` (n, d): shape (n, m), or (n,) if fit had a 1-D ``Y``."""
        self._check_fitted()
        X = _check_matrix("X", X, self.n_features_in_)
        features = (X - self.x_mean_) / self.x_scale_
        n_in = self.n_features_in_
        for unit in self.units_:
            a = features[:, :n_in] @ unit.input_weights \
                + features[:, n_in:] @ unit.hidden_weights + unit.bias
            features = np.hstack([features, ACTIVATIONS[unit.activation].f(a)[:, None]])
        Y = (features @ self.output_weights_ + self.output_bias_) * self.y_scale_ + self.y_mean_
        return Y[:, 0] if self._y_was_1d else Y

    def predict_one(self, x) -> np.ndarray:
        """Outputs for one input vector ``x`` (d,): the cheap per-step path.

        Returns shape (m,), or () if fit had a 1-D ``Y``; equals ``predict`` on the
        row to rounding. Checks only the shape: a non-finite ``x`` gives non-finite
        outputs.
        """
        if not hasattr(self, "_fast_units"):
            self._check_fitted()
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_features_in_,):
            raise ValueError(f"x must have shape ({self.n_features_in_},), got {x.shape}")
        # One matrix-vector product gives every unit's input part and the outputs'
        # input part; the cascade itself is a short loop over Python floats.
        base = (self._fast_x @ x + self._fast_bias).tolist()
        n_units = len(self._fast_units)
        h: list[float] = []
        for j, (f, w_h) in enumerate(self._fast_units):
            h.append(f(base[j] + _dot_in_order(w_h, h)))
        y = [base[n_units + i] + _dot_in_order(w_o, h) for i, w_o in enumerate(self._fast_out)]
        return np.array(y[0] if self._y_was_1d else y)

    def _compile_fast_path(self) -> None:
        """Fold the scalings into the weights so predict_one works on raw x and y."""
        n_in = self.n_features_in_
        w_in = np.array([u.input_weights for u in self.units_]).reshape(-1, n_in)
        b_in = np.array([u.bias for u in self.units_])
        out_x = self.output_weights_[:n_in].T * self.y_scale_[:, None]  # (m, d)
        out_h = self.output_weights_[n_in:].T * self.y_scale_[:, None]  # (m, units)
        b_out = self.output_bias_ * self.y_scale_ + self.y_mean_
        stacked = np.vstack([w_in, out_x]) / self.x_scale_
        self._fast_x = stacked
        self._fast_bias = np.concatenate([b_in, b_out]) - stacked @ self.x_mean_
        self._fast_units = [(ACTIVATIONS[u.activation].scalar, u.hidden_weights.tolist())
                            for u in self.units_]
        self._fast_out = out_h.tolist()

    def fast_path(self) -> dict[str, np.ndarray]:
        """``predict_one``'s folded weights as arrays, for a compiled closed loop
        (``hmmskill.worlds.driving._compiled``) that repeats its arithmetic exactly.

        ``x`` (units + outputs, inputs) and ``bias``: every unit's input part and the
        outputs' input part on raw x; ``codes``: each unit's activation
        (:data:`hmmskill._ndekf.ACTIVATION_CODES`); ``hidden`` (units, units): row j holds
        unit j's weights on the earlier units; ``out`` (outputs, units): the outputs'
        weights on the units (raw output scale).
        """
        self._check_fitted()
        n_units = len(self.units_)
        hidden = np.zeros((n_units, n_units))
        for j, unit in enumerate(self.units_):
            hidden[j, :j] = unit.hidden_weights
        return {"x": self._fast_x, "bias": self._fast_bias,
                "codes": np.array([ACTIVATION_CODES[name] for name in self.activations_],
                                  dtype=np.int64),
                "hidden": hidden, "out": np.array(self._fast_out).reshape(self.n_outputs_, n_units)}

    def _check_fitted(self) -> None:
        if not hasattr(self, "units_"):
            raise not_fitted("CascadeNetwork is not fitted: call fit(X, Y) first")


class NetworkCommittee:
    """The mean output of fitted networks: a committee (Perrone and Cooper, 1993).

    Networks grown from different seeds on the same data agree where the data are dense
    and differ where they are thin; in closed loop a single network's error there
    compounds (a learned driver that brakes to a standstill before one curve stays
    there). Their mean keeps what they agree on and shrinks what they do not.
    """

    def __init__(self, networks):
        self.networks = list(networks)
        if not self.networks:
            raise ValueError("a committee needs at least one fitted network, got none")
        sizes = {net.n_features_in_ for net in self.networks}
        if len(sizes) != 1:
            raise ValueError(f"the committee's networks take different inputs: {sorted(sizes)}")

    def predict(self, X) -> np.ndarray:
        """The members' mean of :meth:`CascadeNetwork.predict`."""
        return np.mean([net.predict(X) for net in self.networks], axis=0)

    def predict_one(self, x) -> np.ndarray:
        """The members' mean of :meth:`CascadeNetwork.predict_one`."""
        return np.mean([net.predict_one(x) for net in self.networks], axis=0)


def _dot_in_order(weights, values) -> float:
    """``sum(w * v)`` added one term after another from 0.0, on Python floats.

    Written out rather than ``sum()``: from Python 3.12 ``sum`` compensates its
    rounding, and a closed loop's outputs (and the compiled drive loop, which adds in
    this order) must not depend on the Python version.
    """
    total = 0.0
    for w, v in zip(weights, values):
        total += w * v
    return total


def _is_count(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | np.integer) and value >= 1


def _is_real(value) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float | np.number)
            and math.isfinite(value))
