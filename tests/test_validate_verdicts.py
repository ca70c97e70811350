"""study=validate's verdicts as a test: the reach case's truths, a set too small to
judge, and recordings too short for the test's longest window."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pandas as pd
import pytest
from test_byod import results, run_inprocess

from hmmskill.examples import REACH_CASE, write_reach_case
from hmmskill.io.trajectories import save_trajectory
from studies._app.run import InputError


@pytest.fixture(scope="module")
def reaches(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reaches")
    write_reach_case(folder / "reaches")
    return folder


def compare(names, folder="reaches"):
    return [f"+data.compare.{n}={folder}/{n}/*.csv" for n in names]


def test_the_reach_case_gets_its_true_verdicts(reaches):
    """20 demos; a new sample of their process and six sets changed in one way each."""
    r = results(run_inprocess(reaches, "validate", "data.source=reaches/demos/*.csv",
                              "study.power_repeats=2", *compare(REACH_CASE)))
    for name, (_, truth) in REACH_CASE.items():
        assert r[f"verdict/{name}"].startswith(f"{truth} from the source"), (name, r[
            f"verdict/{name}"])
        assert (float(r[f"p_value/{name}"]) <= 0.05) == (truth == "differs"), name
    # the offset is seen in the level streams; the slower tempo in speed or wobble
    assert "level of x" in r["verdict/offset_large"]
    assert "speed" in r["verdict/slower"] or "wobble" in r["verdict/slower"]


def test_a_set_too_small_for_the_test_is_not_judged(reaches, tmp_path):
    few = tmp_path / "few"
    few.mkdir()
    for path in sorted((reaches / "reaches" / "slower").glob("*.csv"))[:3]:
        (few / path.name).write_text(path.read_text())
    r = results(run_inprocess(reaches, "validate", "data.source=reaches/demos/*.csv",
                              "study.power_repeats=0", f"+data.compare.few={few}"))
    assert r["verdict/few"].startswith("too few recordings to judge: 3")
    assert "p_value/few" not in r.index
    assert "sigma/few" in r.index  # the paper's number is still given


def test_a_recording_shorter_than_the_tests_longest_window_is_named(reaches, tmp_path):
    short = tmp_path / "short"
    short.mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        rows = 20 if i == 2 else 400  # one window of 16, not the speed's 32
        save_trajectory(short / f"s_{i}.csv", rng.random((rows, 2)), ("x", "y"),
                        time=np.arange(rows) / 50.0)
    with pytest.raises(InputError, match=r"s_2\.csv: has 20 rows, shorter than the "
                                         r"two-sample test's longest window \(32"):
        run_inprocess(reaches, "validate", "data.source=reaches/demos/*.csv",
                      f"+data.compare.short={short}")
