"""Offline metrics of a learned controller: its commands against an expert's, row by row.

Imitation learning judges a policy before deploying it by how well it predicts an
expert's commands on held-out expert data. Codevilla et al., "On Offline Evaluation of
Vision-based Driving Models" (ECCV 2018), compared such metrics with closed-loop
success and found them weak guides (mean squared error correlated at about 0.39, the
best at about 0.6). These are the metrics that paper defines, for commands of any
number of columns, each column put on the scale of the expert's spread so that the
columns count alike; the result is their mean over columns.

- ``mse``, ``mae``: mean squared and mean absolute error, over the spread (squared for
  the MSE);
- ``thresholded_relative_error``: the share of rows whose error exceeds ``threshold``
  times the size of the expert's command;
- ``quantized_error``: the share of rows whose command falls in another class than the
  expert's, classes being bins of ``width`` times the spread.
"""

from __future__ import annotations

import numpy as np


def _checked(expert, predicted, scale):
    expert = np.asarray(expert, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    if expert.ndim == 1:
        expert, predicted = expert[:, None], predicted.reshape(-1, 1)
    if expert.ndim != 2 or predicted.shape != expert.shape or len(expert) == 0:
        raise ValueError(f"expert and predicted commands must be (n, d) arrays of one "
                         f"shape with n >= 1, got {expert.shape} and {predicted.shape}")
    bad = np.argwhere(~np.isfinite(expert) | ~np.isfinite(predicted))
    if len(bad):
        raise ValueError(f"commands must be finite: row {bad[0][0]}, column {bad[0][1]}")
    scale = expert.std(axis=0) if scale is None else np.broadcast_to(
        np.asarray(scale, dtype=float), expert.shape[1:])
    if not (np.isfinite(scale).all() and (scale > 0).all()):
        raise ValueError(f"scale must be > 0 for every column, got {scale}")
    return expert, predicted, scale


def offline_errors(expert, predicted, scale=None, threshold: float = 0.1,
                   width: float = 0.25) -> dict[str, float]:
    """All four metrics of ``predicted`` against ``expert`` commands, (n, d) each.

    ``scale``: each column's spread (default: the expert's standard deviation).
    Every metric is 0 for a perfect prediction and larger for a worse one.
    """
    if not threshold > 0 or not width > 0:
        raise ValueError(f"threshold and width must be > 0, got {threshold} and {width}")
    expert, predicted, scale = _checked(expert, predicted, scale)
    error = predicted - expert
    classes = lambda u: np.floor(u / (width * scale))  # noqa: E731
    return {"mse": float(np.mean((error / scale) ** 2)),
            "mae": float(np.mean(np.abs(error) / scale)),
            "thresholded_relative_error":
                float(np.mean(np.abs(error) > threshold * np.abs(expert))),
            "quantized_error": float(np.mean(classes(predicted) != classes(expert)))}
