"""The rank study says when its answer may be an artefact: a ranking score that follows
the recordings' length, and a labelled AUC below one half; and it ranks by the total
score held for length (``study.rank_by=length_controlled``).

Every recording comes from one process (``EXPERT``) and only their lengths differ, so
any order the total score gives them is an order of length.
"""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # other studies' worlds import dm_control

import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from hmmskill.examples import DEMO_COLUMNS, DEMO_RATE, EXPERT
from hmmskill.io.trajectories import save_trajectory
from hmmskill.length_control import residual_auc
from hmmskill.metrics import roc_auc
from studies.own_data.rank import AUC_CHANCE, LENGTH_RHO_LIMIT
from test_byod import results, run_inprocess

N_FILES = 12


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """12 recordings of one process, 8 to 41 segments long (files rec00 .. rec11 in order
    of length); labels.csv calls the 6 short ones fine and long.csv the 6 long ones."""
    root = tmp_path_factory.mktemp("lengths")
    (root / "recs").mkdir()
    rng = np.random.default_rng(11)
    for i in range(N_FILES):
        signal, _ = EXPERT.sample(8 + 3 * i, rng)
        save_trajectory(root / "recs" / f"rec{i:02d}.csv", signal, DEMO_COLUMNS,
                        time=np.arange(len(signal)) / DEMO_RATE)
    short = [i < N_FILES // 2 for i in range(N_FILES)]
    for name, good in (("labels.csv", short), ("long.csv", [not s for s in short])):
        pd.DataFrame({"trajectory": [f"rec{i:02d}" for i in range(N_FILES)],
                      "label": ["fine" if g else "bad" for g in good]}).to_csv(
            root / name, index=False)
    return root


def rank(root, name, *overrides):
    run = run_inprocess(root / name, "rank", f"data.source={root / 'recs'}", *overrides)
    return results(run), pd.read_csv(run / "ranking.csv").set_index("trajectory")


def test_a_total_score_that_follows_length_is_flagged(recordings, caplog):
    with caplog.at_level("WARNING", logger="studies.own_data.rank"):
        r, ranking = rank(recordings, "total", f"data.labels={recordings / 'labels.csv'}",
                          "data.good=[fine]")
    rho = spearmanr(ranking.loglik_total, ranking.symbols).statistic
    assert float(r["length_spearman/total"]) == pytest.approx(rho)
    assert rho < -LENGTH_RHO_LIMIT
    assert r["warning/length_effect"] == "1"
    assert "the ranking by total follows recording length" in caplog.text
    per_symbol = spearmanr(ranking.loglik_per_symbol, ranking.symbols).statistic
    assert float(r["length_spearman/per_symbol"]) == pytest.approx(per_symbol)
    # the short ones are the good ones: the AUC is high and no AUC warning
    assert float(r["auc/total"]) > AUC_CHANCE
    assert r["warning/auc_below_half"] == "0"
    assert "orders good recordings below bad ones" not in caplog.text


def test_an_auc_below_half_is_flagged(recordings, caplog):
    with caplog.at_level("WARNING", logger="studies.own_data.rank"):
        r, ranking = rank(recordings, "auc", f"data.labels={recordings / 'long.csv'}",
                          "data.good=[fine]")
    good = (ranking.label == "fine").to_numpy()
    assert float(r["auc/total"]) == pytest.approx(roc_auc(ranking.loglik_total.to_numpy(),
                                                          good))
    assert float(r["auc/total"]) < AUC_CHANCE
    assert r["warning/auc_below_half"] == "1"
    assert "orders good recordings below bad ones" in caplog.text
    note = pd.read_csv(recordings / "auc" / "run" / "results.csv").set_index(
        "quantity").note["warning/auc_below_half"]
    assert "length or tempo effect" in note and "auc/length_controlled/residual" in note
    # the length-controlled AUC is the library's residual AUC, all operations labelled
    assert float(r["auc/length_controlled/residual"]) == pytest.approx(residual_auc(
        ranking.loglik_total, good, ranking.symbols))


def test_rank_by_length_controlled_takes_length_out(recordings, caplog):
    with caplog.at_level("WARNING", logger="studies.own_data.rank"):
        r, held = rank(recordings, "held", "study.rank_by=length_controlled")
    assert "follows recording length" not in caplog.text
    assert r["warning/length_effect"] == "0"
    # the residual after a line on the symbol count, fitted over all operations
    slope, intercept = np.polyfit(held.symbols, held.loglik_total, 1)
    residual = held.loglik_total - (intercept + slope * held.symbols)
    assert held.loglik_length_controlled.to_numpy() == pytest.approx(residual.to_numpy(),
                                                                     abs=1e-8)
    by_held = held.sort_values("rank").index
    assert list(by_held) == list(residual.sort_values(ascending=False, kind="stable").index)
    rho = spearmanr(held.loglik_length_controlled, held.symbols).statistic
    assert float(r["length_spearman/length_controlled"]) == pytest.approx(rho)
    assert abs(rho) <= LENGTH_RHO_LIMIT
    assert r["ranking/best"] == by_held[0]
    # ranked by total, the same recordings come in (nearly) the order of their length
    by_total = held.sort_values("loglik_total", ascending=False, kind="stable").index
    assert list(by_held) != list(by_total)
    assert spearmanr(held.loc[by_total].symbols, np.arange(N_FILES)).statistic > 0.9


def test_the_own_data_page_states_the_thresholds():
    page = (Path(__file__).resolve().parents[1] / "docs" / "own_data.md").read_text()
    words = " ".join(page.split())
    assert f"|rho| above {LENGTH_RHO_LIMIT}" in words
    assert f"AUC is below {AUC_CHANCE}" in words
