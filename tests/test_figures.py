"""Figures (issue 13): annotations stay inside the axes whatever the data."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

from hmmskill.io.figures import ranking_plot
from studies.sm2 import monitor_curve_plot


def assert_annotations_inside(fig):
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    (ax,) = fig.axes
    box = ax.get_window_extent(renderer)
    texts = [t for t in ax.texts]  # annotations are texts of the axes
    assert texts
    for text in texts:
        extent = text.get_window_extent(renderer)
        assert (box.x0 <= extent.x0 and extent.x1 <= box.x1 and box.y0 <= extent.y0
                and extent.y1 <= box.y1), (text.get_text(), extent, box)
    plt.close(fig)


@pytest.mark.parametrize("case", ["best last, worst first", "best first, worst last",
                                  "extremes in the middle", "labelled"])
def test_ranking_plot_keeps_best_and_worst_labels_inside(case):
    rng = np.random.default_rng(0)
    scores = rng.normal(-500, 30, 40)
    labels = None
    if case == "best last, worst first":
        scores[-1], scores[0] = 0.0, -1000.0
    elif case == "best first, worst last":
        scores[0], scores[-1] = 0.0, -1000.0
    elif case == "extremes in the middle":
        scores[20], scores[21] = 0.0, -1000.0
    else:
        labels = np.where(np.arange(40) < 30, "smooth", "sluggish")
        scores[-1] = 0.0
    assert_annotations_inside(ranking_plot(scores, "t", "log P", labels))


def test_monitor_curve_labels_stay_off_the_axis_lines():
    # detection 0 at the lowest threshold, 1 at the highest, false alarms from 0
    curve = [(0.005, 0.0, 0.0), (0.01, 0.1, 0.5), (0.02, 0.2, 1.5), (0.05, 0.5, 4.0),
             (0.1, 0.8, 9.0), (0.2, 1.0, 17.0)]
    fig = monitor_curve_plot(curve, "cartesian")
    assert len(fig.axes[0].texts) == 6
    assert_annotations_inside(fig)
