"""The closed-form side of a cascade network: output weights by ridge regression on
``[inputs, hidden outputs, 1]`` (the bias not penalised), the share of residual
variance a candidate unit would explain, the ridge fit's error with one more column,
and the standardisation both use."""

from __future__ import annotations

import numpy as np

from .activations import ACTIVATIONS


def solve_outputs(
    features: np.ndarray, targets: np.ndarray, ridge: float
) -> tuple[np.ndarray, np.ndarray]:
    """Ridge weights for ``[features, 1] @ W ~ targets`` (bias unpenalised), and the residual.

    The penalty is ``ridge * n_samples`` so that its strength does not depend on n.
    """
    design = np.hstack([features, np.ones((len(features), 1))])
    if ridge == 0:
        weights = np.linalg.lstsq(design, targets, rcond=None)[0]
    else:
        gram = design.T @ design
        penalty = np.full(design.shape[1], ridge * len(features))
        penalty[-1] = 0.0
        gram[np.diag_indices_from(gram)] += penalty
        weights = np.linalg.solve(gram, design.T @ targets)
    return weights, targets - design @ weights


def explained_fraction(
    z: np.ndarray, residual: np.ndarray, residual_ss: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Fraction of the residual sum of squares each candidate would remove.

    ``z`` holds one candidate's outputs per row (n_candidates, n_samples); ``residual``
    (n_samples, n_outputs) must be centred. Returns the scores and the pieces their
    gradient needs: the centred ``z``, ``z_c @ residual`` and ``|z_c|^2`` per row.
    """
    z_c = z - z.mean(axis=1, keepdims=True)
    p = z_c @ residual
    # A small floor keeps constant (saturated) candidates from dividing by zero.
    q = np.einsum("ij,ij->i", z_c, z_c) + 1e-9 * z.shape[1]
    p2 = np.einsum("ij,ij->i", p, p)
    return p2 / (q * residual_ss), z_c, p, q


def candidate_outputs(w: np.ndarray, design: np.ndarray, names: np.ndarray) -> np.ndarray:
    """Outputs (n_candidates, n_samples) of candidates ``w`` (activation ``names[c]``)
    on rows ``design``; a diverged candidate's outputs are non-finite, not an error."""
    a = w @ design.T
    z = np.empty_like(a)
    for name in dict.fromkeys(names.tolist()):
        rows = names == name
        with np.errstate(over="ignore", invalid="ignore"):
            z[rows] = ACTIVATIONS[name].f(a[rows])
    return z


def ridge_sse_with_column(
    design: np.ndarray, targets: np.ndarray, z: np.ndarray, ridge: float,
    design_gram: np.ndarray, design_rhs: np.ndarray,
) -> np.ndarray:
    """Residual sum of squares of the ridge fit (as in ``solve_outputs``) of
    ``targets`` on ``[design, z_c]``, for each candidate's column ``z_c`` (a row of z).

    ``design`` ends with the unpenalised ones column; ``design_gram`` and
    ``design_rhs`` are ``design.T @ design`` and ``design.T @ targets``, shared by
    every candidate, so each costs one border row and one small solve.
    """
    n, p = design.shape
    n_c = len(z)
    gram = np.empty((n_c, p + 1, p + 1))
    gram[:, :p, :p] = design_gram
    cross = z @ design  # (n_c, p)
    gram[:, p, :p] = cross
    gram[:, :p, p] = cross
    gram[:, p, p] = np.einsum("ij,ij->i", z, z)
    rhs = np.empty((n_c, p + 1, targets.shape[1]))
    rhs[:, :p] = design_rhs
    rhs[:, p] = z @ targets
    # A constant candidate duplicates the ones column; a floor on the penalty keeps
    # the solve defined even without a ridge.
    penalty = np.full(p + 1, max(ridge, 1e-10) * n)
    penalty[p - 1] = 0.0
    penalised = gram.copy()
    penalised[:, np.arange(p + 1), np.arange(p + 1)] += penalty
    finite = np.isfinite(z).all(axis=1)
    sse = np.full(n_c, np.inf)
    coef = np.linalg.solve(penalised[finite], rhs[finite])
    fitted_ss = np.einsum("cik,cij,cjk->c", coef, gram[finite], coef)
    sse[finite] = np.sum(targets**2) - 2 * np.einsum("cik,cik->c", coef, rhs[finite]) \
        + fitted_ss
    return sse


def standardisation(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Column means and scales; constant columns get scale 1 so they stay finite."""
    mean = values.mean(axis=0)
    scale = values.std(axis=0)
    scale[scale < 1e-12 * np.maximum(1.0, np.abs(mean))] = 1.0
    return mean, scale


def rms(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(residual**2)))
