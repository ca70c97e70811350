"""Figures: atomic PNG output and the plot kinds several studies share."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")  # no display on the machines this runs on

import matplotlib.pyplot as plt
from matplotlib.colors import LogNorm
import numpy as np
import pandas as pd

from .atomic import atomic_path


def save_figure(fig: plt.Figure, path: str | os.PathLike, dpi: int = 120) -> None:
    """Save as PNG atomically and close the figure."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)


def label_point(ax: plt.Axes, text: str, xy, arrow: bool = False, fontsize: float = 8,
                offset: float = 12):
    """Annotate a data point with the label pointing into the axes, never off them.

    The label goes left of a point in the right half and below a point in the top half
    (and the other way round), so it stays inside the axes whatever the point. Call it
    once the axes' limits are final (after plotting and ``set_ylim``).
    """
    ax.autoscale_view()
    x, y = ax.transLimits.transform(xy)  # data -> fraction of the axes
    right, top = x > 0.5, y > 0.5
    return ax.annotate(text, xy, xytext=(-offset if right else offset,
                                         -offset if top else offset),
                       textcoords="offset points", ha="right" if right else "left",
                       va="top" if top else "bottom", fontsize=fontsize,
                       annotation_clip=True,
                       arrowprops={"arrowstyle": "->", "lw": 0.8} if arrow else None)


def similarity_heatmap(table: pd.DataFrame, title: str, paper: pd.DataFrame | None = None,
                       intervals: dict | None = None):
    """Annotated heatmap of a sigma table (rows compared, columns HMMs), paper beside it
    (then the two panels are titled ``reproduced`` and ``paper``). ``intervals``: (low,
    high) by (row, column), written under our value in its cell."""
    panels = ([("reproduced", table), ("paper", paper)] if paper is not None
              else [("", table)])
    rows, columns = table.shape
    fig, axes = plt.subplots(1, len(panels), squeeze=False, figsize=(
        max(4.2, 0.95 * columns + 1.8) * len(panels), max(3.8, 0.55 * rows + 1.8)))
    # one log scale for every panel, wide enough for every real value (sigma runs from
    # near 0 to above 1: a linear scale clipped at 1.2 flattened a 2.15 to the top)
    every = np.concatenate([d.to_numpy(dtype=float).ravel() for _, d in panels])
    positive = every[np.isfinite(every) & (every > 0)]
    low = min(positive.min(), 0.5) if positive.size else 0.5
    high = max(positive.max(), 1.5) if positive.size else 1.5
    norm = LogNorm(vmin=low, vmax=high)
    for ax, (label, data) in zip(axes[0], panels):
        values = data.to_numpy(dtype=float)
        im = ax.imshow(np.clip(values, low, high), cmap="viridis", norm=norm)
        ax.set_xticks(range(data.shape[1]), list(data.columns), rotation=30, ha="right")
        ax.set_xlabel("HMM trained on")
        ax.set_yticks(range(data.shape[0]), list(data.index))
        for (i, j), v in np.ndenumerate(values):
            text = f"{v:.3f}"
            interval = (intervals or {}).get((data.index[i], data.columns[j]))
            if interval is not None and data is table:
                text += f"\n[{interval[0]:.2f}, {interval[1]:.2f}]"
            ax.text(j, i, text, ha="center", va="center", fontsize=8 if intervals else 10,
                    color="black" if norm(max(v, low)) > 0.5 else "white")
        ax.set_title(label)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="sigma (log scale)")
    fig.suptitle(title)
    return fig


def ranking_plot(scores: np.ndarray, title: str, ylabel: str, labels=None):
    """Score of every trajectory, best and worst marked (paper 001, Figures 8-10)."""
    scores = np.asarray(scores, dtype=float)
    numbers = np.arange(1, len(scores) + 1)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    if labels is None:
        ax.plot(numbers, scores, "o-", ms=3, lw=0.8)
    else:
        labels = np.asarray(labels)
        ax.plot(numbers, scores, "-", color="0.7", lw=0.8)
        for name in dict.fromkeys(labels):
            sel = labels == name
            ax.plot(numbers[sel], scores[sel], "o", ms=4, label=name)
        ax.legend(fontsize=8, loc="best", framealpha=0.9)
    best, worst = int(np.argmax(scores)), int(np.argmin(scores))
    # Margins above and below the data hold the two labels, so they cover no point.
    ax.margins(x=0.03, y=0.3)
    x_limits = ax.get_xlim()
    for idx, word, height in ((best, "best", 0.94), (worst, "worst", 0.06)):
        x = numbers[idx]
        where = (x - x_limits[0]) / (x_limits[1] - x_limits[0])
        ax.annotate(f"{word}: No. {idx + 1}", (x, scores[idx]), xytext=(x, height),
                    textcoords=("data", "axes fraction"), fontsize=8,
                    ha="left" if where < 0.2 else "right" if where > 0.8 else "center",
                    va="center", arrowprops={"arrowstyle": "->", "lw": 0.8})
    ax.set_xlabel("trajectory number")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return fig
