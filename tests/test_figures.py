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


def test_ranking_labels_cover_no_point():
    """The best and worst labels sit in the margins above and below the data: no
    trajectory's marker lies under either label (Figures 8 and 10 with 100 runs)."""
    rng = np.random.default_rng(1)
    scores = rng.normal(-150, 30, 100)
    fig = ranking_plot(scores, "t", "log P", np.where(scores < -170, "sluggish", "smooth"))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    (ax,) = fig.axes
    points = ax.transData.transform(np.c_[np.arange(1, 101), scores])
    for text in ax.texts:
        box = text.get_window_extent(renderer).expanded(1.05, 1.2)
        inside = ((points[:, 0] >= box.x0) & (points[:, 0] <= box.x1)
                  & (points[:, 1] >= box.y0) & (points[:, 1] <= box.y1))
        assert not inside.any(), (text.get_text(), np.flatnonzero(inside) + 1)
    plt.close(fig)


def test_a_summary_figure_shows_findings_as_shares_and_leaves_constants_out():
    import pandas as pd

    from studies._app.summary_figures import spread_figure

    rows = []
    for seed in range(5):
        for quantity, paper, value in (
                ("sigma/oliver/oliver", "1.000", 1.0),  # 1 by definition: not drawn
                ("sigma/stan/oliver", "0.052", 0.05 + 0.01 * seed),
                ("auc/total", "", 0.7 + 0.02 * seed),  # a headline without a paper value
                ("finding/stan_closer", "expected", float(seed < 3)),
                ("hidden_units", "32", 32.0)):  # a setting: not drawn
            rows.append({"study": "s", "group": "g", "run": f"r{seed}", "seed": seed,
                         "quantity": quantity, "paper": paper, "value": value})
        for side, offset in (("low", -0.01), ("high", 0.02)):  # sigma's interval, per run
            rows.append({"study": "s", "group": "g", "run": f"r{seed}", "seed": seed,
                         "quantity": f"sigma/stan/oliver/ci_{side}", "paper": "",
                         "value": 0.05 + 0.01 * seed + offset})
    fig = spread_figure(pd.DataFrame(rows), "s", {"g": ("study=s",)})
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert [t.split("\n")[0] for t in titles] == ["sigma/stan/oliver", "auc/total",
                                                  "finding/stan_closer"]
    finding = fig.axes[2]
    assert [t.get_text() for t in finding.texts] == ["3/5"]
    assert [p.get_height() for p in finding.patches] == [pytest.approx(0.6)]
    assert "2 quantities the same in every run not drawn" in fig._suptitle.get_text()
    # each run's sigma carries its own interval; the AUC, which has none, no bars
    [bars] = fig.axes[0].collections
    spans = np.array(sorted((seg[0][1], seg[1][1]) for seg in bars.get_segments()))
    np.testing.assert_allclose(spans, [(0.04 + 0.01 * k, 0.07 + 0.01 * k) for k in range(5)])
    assert not fig.axes[1].collections
    plt.close(fig)
    # one run shows no spread, so nothing is left out as constant
    one = spread_figure(pd.DataFrame([r for r in rows if r["seed"] == 0]), "s",
                        {"g": ("study=s",)})
    assert len([ax for ax in one.axes if ax.get_visible()]) == 5
    assert "(1 run per group)" in one._suptitle.get_text()
    plt.close(one)


def test_table2_of_medians_sits_beside_the_papers_in_the_sweep_report():
    import pandas as pd

    from studies._app.report import _frame_table
    from studies.driving import study as driving

    rows = pd.DataFrame({"quantity": [f"sigma/{v}/{u}" for v in driving.SEQUENCES
                                      for u in driving.DRIVERS],
                         "median": np.arange(8) / 10})
    [(title, table)] = driving.summary_tables(rows)
    assert title.startswith("Table 2")
    assert table.loc["stan_model", "stan's HMM: ours (median)"] == pytest.approx(0.7)
    assert table.loc["stan_model", "stan's HMM: paper"] == pytest.approx(0.911)
    lines = _frame_table(table)
    assert lines[0].startswith("| compared drive | oliver's HMM: ours (median) |")
    assert "| stan_model | 0.6 | 0.022 | 0.7 | 0.911 |" in lines
    assert driving.summary_tables(rows.iloc[:-1]) == []  # a cell missing: no table
