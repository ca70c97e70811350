"""The rules that turn numbers into the studies' conclusions, by hand at their edges: a
sound learned driver, paper 000's findings on Table 2, and a sweep's k-of-n counts."""

import math

import numpy as np
import pandas as pd
import pytest

from studies._app.summary import (
    COLUMNS,
    grouping,
    is_binary,
    override_key,
    summarize,
    t_interval,
)
from studies.driving.models import (
    SOUND_DEPARTURES,
    SOUND_SPEED_RATIO,
    driving_findings,
    is_sound,
)


def test_sound_is_inclusive_at_both_bounds_on_every_road():
    assert SOUND_SPEED_RATIO == 0.8 and SOUND_DEPARTURES == 2
    assert is_sound([0.8, 1.0], 0, 10)
    assert not is_sound([0.7999, 1.2], 0, 10)  # one slow road is enough
    # departures count per 10 minutes of all the roads driven: 2 roads of 5 minutes
    assert is_sound([1.0, 1.0], 2, 5) and not is_sound([1.0, 1.0], 3, 5)
    assert is_sound([1.0, 1.0, 1.0], 6, 10) and not is_sound([1.0, 1.0, 1.0], 7, 10)


def table(**cells):
    """Table 2 (rows: compared drives, columns: HMMs) with the given cross terms."""
    rows = ["oliver", "stan", "oliver_model", "stan_model"]
    frame = pd.DataFrame(1.0, index=rows, columns=["oliver", "stan"])
    for key, value in cells.items():
        row, column = key.split("__")
        frame.loc[row, column] = value
    return frame


def test_findings_by_hand_and_at_their_edges():
    base = dict(stan__oliver=0.2, oliver__stan=0.3, oliver_model__oliver=0.6,
                oliver_model__stan=0.1, stan_model__stan=0.7, stan_model__oliver=0.2)
    assert driving_findings(table(**base)) == {
        "styles_far_apart": True, "models_closer_to_own_driver": True,
        "calm_model_closer_than_sharp": True}
    # each finding is a strict inequality: equality does not hold
    assert not driving_findings(table(**{**base, "oliver__stan": 0.5}))["styles_far_apart"]
    assert not driving_findings(table(**{**base, "stan__oliver": 0.5}))["styles_far_apart"]
    assert not driving_findings(table(**{**base, "oliver_model__stan": 0.6}))[
        "models_closer_to_own_driver"]
    assert not driving_findings(table(**{**base, "stan_model__oliver": 0.7}))[
        "models_closer_to_own_driver"]
    assert not driving_findings(table(**{**base, "stan_model__stan": 0.6}))[
        "calm_model_closer_than_sharp"]
    # without the models' rows only the first finding can be judged
    assert driving_findings(table(**base).loc[["oliver", "stan"]]) == {
        "styles_far_apart": True}


def long_table(quantity, values):
    return pd.DataFrame({"study": "driving", "group": "study=driving", "run": "r",
                         "seed": range(len(values)), "quantity": quantity,
                         "paper": ["0.9"] + [""] * (len(values) - 1), "value": values})


def test_a_finding_holds_in_k_of_n_runs_and_other_rows_get_their_spread():
    rows = pd.concat([long_table("finding/oliver_model_sound", [1.0, 0.0, 1.0, 1.0]),
                      long_table("closed_loop/speed_ratio/oliver_model", [0.5, 1.0, 0.75]),
                      long_table("sigma/oliver_model/oliver", [0.4, 0.6])])
    summary = summarize(rows).set_index("quantity")
    finding = summary.loc["finding/oliver_model_sound"]
    assert finding["holds"] == "3/4" and finding["n"] == 4 and finding["mean"] == 0.75
    ratio = summary.loc["closed_loop/speed_ratio/oliver_model"]
    assert ratio["holds"] == "" and ratio["median"] == 0.75 and ratio["paper"] == "0.9"
    assert (ratio["min"], ratio["max"]) == (0.5, 1.0)
    assert ratio["std"] == pytest.approx(0.25) and math.isnan(ratio["t95_low"])
    sigma = summary.loc["sigma/oliver_model/oliver"]
    # t interval of the mean of 0.4 and 0.6: 0.5 -+ t(0.975, 1) * s / sqrt(2)
    half = 12.706204736 * np.std([0.4, 0.6], ddof=1) / math.sqrt(2)
    assert (sigma["t95_low"], sigma["t95_high"]) == pytest.approx((0.5 - half, 0.5 + half))
    assert sigma["std"] == pytest.approx(np.std([0.4, 0.6], ddof=1))  # two runs: a spread
    one = summarize(long_table("finding/x", [1.0])).iloc[0]
    assert one["holds"] == "1/1" and math.isnan(one["std"])


def test_the_summary_keeps_the_runs_order_and_names_its_columns():
    rows = pd.concat([long_table("sigma/b", [0.1, 0.2]), long_table("finding/a", [1.0, 1.0])])
    later = long_table("sigma/a", [0.3, 0.4]).assign(study="toy", group="study=toy")
    later["paper"] = ["0.5", "0.6"]  # runs that disagree on the paper's value: both kept
    summary = summarize(pd.concat([later, rows]))
    assert list(summary.columns) == list(COLUMNS)
    assert summary[["study", "group", "quantity"]].values.tolist() == [
        ["toy", "study=toy", "sigma/a"], ["driving", "study=driving", "sigma/b"],
        ["driving", "study=driving", "finding/a"]]
    assert summary["paper"].tolist() == ["0.5 | 0.6", "0.9", "0.9"]


def test_what_counts_as_a_finding_and_a_group():
    assert is_binary("finding/styles_far_apart") and is_binary("toy/order_rms")
    assert not is_binary("findings_table") and not is_binary("sigma/oliver/stan")
    assert override_key("+study.x=1") == "study.x" and override_key("~key") == "key"
    assert override_key("data.source=a=b.csv") == "data.source"  # "=" in a value
    assert override_key("++study.y=[1,2]") == "study.y"
    assert grouping(["study=toy", "seed=3", "cache_dir=/c", "scale=smoke"]) == (
        "study=toy", "scale=smoke")
    assert all(math.isnan(v) for v in t_interval(np.array([1.0])))
