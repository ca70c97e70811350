"""The toy difference equation of paper 000 (section 2.1, Eqs. 1-5, Table 1).

The true system ``y(k+1) = a1 y(k) + a2 y(k-1) + x(k)`` and three learned models that
differ from it by 0.01 in a coefficient; static error on Table 1 barely separates them,
while their behaviour in closed loop does.
"""

from __future__ import annotations

import numpy as np

#: (a1, a2) of the true system (Eq. 1) and of learned models #1-#3 (Eqs. 2-4).
COEFFICIENTS = {
    "system": (0.75, 0.24),
    "model1": (0.76, 0.25),
    "model2": (0.76, 0.23),
    "model3": (0.74, 0.23),
}

#: Table 1 as printed: columns y(k), y(k-1), x(k), y(k+1).
TABLE1_PRINTED = np.array([
    [0.1, 0.1, 0.4, 0.349],
    [0.1, 0.1, 0.5, 0.599],
    [-0.3, 0.2, 0.3, 0.123],
    [0.3, 0.2, 0.4, 0.673],
    [0.2, 0.0, 0.5, 0.650],
    [0.0, 0.2, 0.3, 0.348],
])

#: Row 1's x(k) as read (READING.md): 0.25 satisfies Eq. 1, the printed 0.4 does not.
ROW1_X_CORRECTED = 0.25


def table1(corrected: bool = True) -> np.ndarray:
    """Table 1, with row 1's x(k) corrected unless asked for the print."""
    table = TABLE1_PRINTED.copy()
    if corrected:
        table[0, 2] = ROW1_X_CORRECTED
    return table


def one_step(coefficients: tuple[float, float], rows: np.ndarray) -> np.ndarray:
    """``y(k+1)`` predicted from the (y(k), y(k-1), x(k)) columns of ``rows``."""
    a1, a2 = coefficients
    return a1 * rows[:, 0] + a2 * rows[:, 1] + rows[:, 2]


def rms_error(coefficients: tuple[float, float], table: np.ndarray) -> float:
    """Static RMS error of a model's one-step predictions on a table like Table 1."""
    return float(np.sqrt(np.mean((one_step(coefficients, table) - table[:, 3]) ** 2)))


def simulate(coefficients: tuple[float, float], x: np.ndarray) -> np.ndarray:
    """Run the equation from rest on inputs ``x`` (..., n): returns y(1..n), same shape.

    Leading axes are independent runs, advanced together.
    """
    a1, a2 = coefficients
    x = np.asarray(x, dtype=float)
    y = np.zeros(x.shape[:-1] + (x.shape[-1] + 2,))
    for k in range(x.shape[-1]):  # a recursion: each step needs the two before
        y[..., k + 2] = a1 * y[..., k + 1] + a2 * y[..., k] + x[..., k]
    return y[..., 2:]


def sine_input(n_steps: int, amplitude: float = 0.1, period: float = 100.0) -> np.ndarray:
    """Eq. 5 as read: ``x(k) = 0.1 sin(2 pi k / 100)``, k = 0 .. n_steps - 1."""
    return amplitude * np.sin(2 * np.pi * np.arange(n_steps) / period)


def random_input(shape: tuple[int, ...], std: float, correlation: float,
                 rng: np.random.Generator) -> np.ndarray:
    """A stationary AR(1) input with the given standard deviation and lag-1 correlation.

    Source and model runs draw different realizations with the same statistics, as the
    paper asks of exogenous inputs.
    """
    noise = rng.normal(scale=std * np.sqrt(1 - correlation**2), size=shape)
    x = np.empty(shape)
    x[..., 0] = rng.normal(scale=std, size=shape[:-1])
    for k in range(1, shape[-1]):
        x[..., k] = correlation * x[..., k - 1] + noise[..., k]
    return x
