"""study=calibration: the two-sample tests' error rate and power, family by family."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pandas as pd
import pytest
from test_byod import run_inprocess

from studies.sigma import calibration
from studies.sigma.calibration import TESTS, wilson

FAMILIES = ["reaches", "toy"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("calibration")
    return run_inprocess(folder, "calibration", "scale=smoke",
                         f"study.families=[{','.join(FAMILIES)}]")


def test_every_family_and_test_has_its_error_rate_and_power_with_an_interval(run):
    r = pd.read_csv(run / "results.csv").set_index("quantity")["reproduced"].astype(str)
    for family in FAMILIES:
        for test in TESTS:
            for key in [f"error_rate/{family}/{test}", f"power/{family}/offset/{test}"]:
                value, low, high = (float(r[f"{key}{end}"]) for end in ("", "/ci_low",
                                                                         "/ci_high"))
                assert 0 <= low <= value <= high <= 1, key
    # the toy has no clock: a jerk in Hz is left out there, kept for the reaches
    assert "power/reaches/jerky/hmm" in r.index and "power/toy/jerky/hmm" not in r.index
    assert {f"finding/error_rate_in_band/{t}" for t in TESTS} <= set(r.index)
    note = pd.read_csv(run / "results.csv").set_index("quantity").loc[
        "error_rate/reaches/hmm", "note"]
    assert " of 3 comparisons of 4 against 4 called 'differs' at alpha 0.05" in note
    assert note.endswith("development")
    assert (run / "figures" / "calibration.png").stat().st_size > 0


def test_wilson_interval_matches_the_formula():
    low, high = wilson(0, 10)
    assert low == 0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson(10, 200)  # 0.05 of 200
    z = 1.959963984540054
    p, n = 0.05, 200
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z / (1 + z**2 / n) * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    assert (low, high) == pytest.approx((centre - half, centre + half), abs=1e-9)


def test_the_two_sets_of_a_comparison_never_share_a_recording(monkeypatch):
    """Every comparison draws its two sets from disjoint recordings of the pool."""
    seen = []

    def fake(study, name, a, b, seed):
        seen.append((tuple(id(x) for x in a), tuple(id(x) for x in b)))
        return 0.5

    monkeypatch.setattr(calibration, "_p_value", fake)

    class Ctx:
        def seed_for(self, purpose):
            return 7

        class recording:
            @staticmethod
            def series(*args, **kwargs):
                pass

    study = calibration.CalibrationStudy(families=["reaches"], set_size=4, pool_size=10,
                                         null_comparisons=5, power_comparisons=1,
                                         tests=["hmm"])
    pool = [np.zeros((50, 2)) + i for i in range(10)]
    rows = calibration._judge(study, Ctx(), "reaches", pool, {}, 50.0)
    nulls = [r for r in rows if r["change"] == "none"]
    assert len(nulls) == 5 and len(rows) == 5 + 7  # 7 standard changes, one each
    for a, b in seen[:5]:
        assert len(set(a)) == 4 and len(set(b)) == 4 and not set(a) & set(b)


def test_the_trust_page_tables_follow_the_committed_runs(tmp_path):
    """The calibration tables are the committed rows: an edited share changes its cell
    and the summary's counts."""
    import json
    import shutil

    from studies import docs
    from studies.sigma.calibration_page import calibration

    folder = tmp_path / docs.CALIBRATION_RUNS.name
    shutil.copytree(docs.CALIBRATION_RUNS, folder)
    meta = json.loads((folder / "sweep.json").read_text())
    before = calibration(folder, meta)
    path = folder / "reaches" / "results.csv"
    frame = pd.read_csv(path, keep_default_na=False, dtype=str)
    row = frame["quantity"] == "power/reaches/jerky/hmm"
    old = float(frame.loc[row, "reproduced"].item())
    frame.loc[row, "reproduced"] = "0.5"
    frame.to_csv(path, index=False)
    after = calibration(folder, meta)
    cell = [line for line in after if line.startswith("| reaches | jerky |")][0]
    assert cell.split(" | ")[2].startswith("0.50 [")
    assert [line for line in before if line.startswith("| reaches | jerky |")][0].split(
        " | ")[2].startswith(f"{old:.2f} [")
    count = lambda lines: int(lines[-1].split("power >= 0.9 in ")[1].split(" of")[0])  # noqa: E731
    assert count(after) == count(before) - (old >= 0.9)
