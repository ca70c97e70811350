"""Trajectory files: round trips, set specs, and a clear error for every bad input."""

import os

import numpy as np
import pandas as pd
import pytest

from hmmskill.io import trajectories
from hmmskill.io.trajectories import (
    Trajectory,
    TrajectoryError,
    load_set,
    load_trajectory,
    resolve_spec,
    robust_scale,
    save_trajectory,
)

FORMATS = (".csv", ".npy", ".npz", ".parquet")
COLUMNS = ("speed", "steer", "brake")


def signals(rows=40, seed=0):
    # Values across many magnitudes, to check that text formats round-trip exactly.
    rng = np.random.default_rng(seed)
    return rng.standard_normal((rows, len(COLUMNS))) * 10.0 ** rng.integers(-6, 6, (rows, 1))


def write_csv(path, text):
    path.write_text(text)
    return path


def save(path, rows=40, rate=40.0, seed=0, columns=COLUMNS):
    data = signals(rows, seed)[:, : len(columns)]
    return save_trajectory(path, data, columns, time=np.arange(rows) / rate)


# --- round trips ---------------------------------------------------------------------


@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip_with_time(tmp_path, suffix):
    data, time = signals(), np.arange(40) / 40.0
    path = save_trajectory(tmp_path / f"run{suffix}", data, COLUMNS, time=time, time_column="t")
    # .npy holds no names; they are given back on loading.
    names = ("t", *COLUMNS) if suffix == ".npy" else None
    got = load_trajectory(path, time_column="t", names=names)
    assert got.name == "run" and got.path == path
    assert got.columns == COLUMNS
    assert got.data.dtype == np.float64
    np.testing.assert_array_equal(got.data, data)
    np.testing.assert_array_equal(got.time, time)
    assert got.sample_rate == pytest.approx(40.0, rel=1e-12)
    assert len(got) == 40


@pytest.mark.parametrize("suffix", FORMATS)
def test_round_trip_without_time(tmp_path, suffix):
    data = signals(7)
    path = save_trajectory(tmp_path / f"run{suffix}", data, COLUMNS)
    got = load_trajectory(path, names=COLUMNS if suffix == ".npy" else None)
    assert got.columns == COLUMNS
    np.testing.assert_array_equal(got.data, data)
    assert got.time is None and got.sample_rate is None


def test_unnamed_arrays_get_x_names(tmp_path):
    np.save(tmp_path / "a.npy", np.ones((5, 3)))
    np.savez(tmp_path / "b.npz", whatever=np.ones((5, 2), dtype=np.int32))
    assert load_trajectory(tmp_path / "a.npy").columns == ("x0", "x1", "x2")
    got = load_trajectory(tmp_path / "b.npz", columns=["x1"])
    assert got.columns == ("x1",) and got.data.dtype == np.float64


def test_npz_with_one_array_per_column_keeps_key_order(tmp_path):
    np.savez(tmp_path / "a.npz", zeta=np.arange(4.0), alpha=np.ones(4))
    got = load_trajectory(tmp_path / "a.npz")
    assert got.columns == ("zeta", "alpha")
    np.testing.assert_array_equal(got.data[:, 0], np.arange(4.0))


def test_npz_column_named_like_a_numpy_keyword(tmp_path):
    # np.savez would take "file" for its own argument; the writer must not.
    path = save_trajectory(tmp_path / "a.npz", np.ones((3, 2)), ["file", "allow_pickle"])
    assert load_trajectory(path).columns == ("file", "allow_pickle")


def test_column_selection_by_name_and_order(tmp_path):
    # A text column the caller does not select must not get in the way.
    path = write_csv(tmp_path / "a.csv", "t,label,x,y\n0,fast,1,2\n1,slow,3,4\n")
    got = load_trajectory(path, columns=["y", "x"], time_column="t")
    assert got.columns == ("y", "x")
    np.testing.assert_array_equal(got.data, [[2, 1], [4, 3]])
    np.testing.assert_array_equal(got.time, [0, 1])
    assert load_trajectory(path, columns="x").columns == ("x",)


def test_csv_with_spaces_after_commas(tmp_path):
    path = write_csv(tmp_path / "a.csv", "t, x\n0, 1.5\n0.5, -2\n")
    got = load_trajectory(path, time_column="t")
    assert got.columns == ("x",) and got.sample_rate == 2.0
    np.testing.assert_array_equal(got.data[:, 0], [1.5, -2.0])


def test_rate_tolerance_accepts_small_jitter(tmp_path):
    time = np.arange(20) * 0.025
    time[5] += 0.025 * 5e-4
    path = save_trajectory(tmp_path / "a.csv", np.ones((20, 1)), ["x"], time=time)
    assert load_trajectory(path, time_column="time").sample_rate == pytest.approx(40.0)
    with pytest.raises(TrajectoryError, match="data row 6"):
        load_trajectory(path, time_column="time", rate_tolerance=1e-4)


# --- sets ----------------------------------------------------------------------------


@pytest.fixture
def demos(tmp_path, monkeypatch):
    """A folder of three CSV demos and a note that is not data; cwd is tmp_path."""
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "demos"
    folder.mkdir()
    for i, seed in ((2, 2), (1, 1), (3, 3)):
        save(folder / f"demo{i}.csv", seed=seed)
    (folder / "README.txt").write_text("recorded on Monday")
    return folder


def test_glob_spec(demos):
    got = load_set("demos/*.csv", columns=COLUMNS)
    assert [t.name for t in got] == ["demo1", "demo2", "demo3"]
    np.testing.assert_array_equal(got[0].data, signals(seed=1))


def test_folder_spec_skips_other_files(demos):
    got = load_set(demos, time_column="time")
    assert [t.name for t in got] == ["demo1", "demo2", "demo3"]
    assert all(t.sample_rate == pytest.approx(40.0) for t in got)


def test_list_spec_mixes_formats_sorts_and_deduplicates(demos):
    save(demos / "extra.npz", seed=9)
    got = load_set(["demos/demo3.csv", "demos/*.npz", "demos/demo1.csv", "demos/demo*.csv"])
    assert [t.name for t in got] == ["demo1", "demo2", "demo3", "extra"]
    assert all(t.columns == ("time", *COLUMNS) for t in got)


def test_spec_from_a_hydra_list(demos):
    # The lead passes config values straight through; an OmegaConf ListConfig is no list.
    omegaconf = pytest.importorskip("omegaconf")
    spec = omegaconf.OmegaConf.create({"source": ["demos/demo2.csv", "demos/demo1.csv"]}).source
    assert [t.name for t in load_set(spec, columns=omegaconf.OmegaConf.create(["steer"]))] == [
        "demo1", "demo2"
    ]


def test_set_matches_columns_by_name(tmp_path):
    save_trajectory(tmp_path / "a.csv", np.ones((3, 2)), ["x", "y"])
    save_trajectory(tmp_path / "b.csv", np.array([[1, 2]] * 3), ["y", "x"])
    _, b = load_set(tmp_path)
    assert b.columns == ("x", "y")
    np.testing.assert_array_equal(b.data, [[2, 1]] * 3)


def test_resolve_spec_recursive_glob(tmp_path):
    (tmp_path / "a" / "b").mkdir(parents=True)
    save(tmp_path / "a" / "b" / "deep.npy")
    save(tmp_path / "top.npy")
    found = resolve_spec(str(tmp_path / "**" / "*.npy"))
    assert [p.name for p in found] == ["deep.npy", "top.npy"]


def test_temporary_files_of_a_write_are_not_part_of_a_set(tmp_path):
    save(tmp_path / "a.csv")
    (tmp_path / ".b.csv.abc123.tmp").write_text("time,x\n0,")
    assert [p.name for p in resolve_spec(tmp_path)] == ["a.csv"]
    assert [p.name for p in resolve_spec(str(tmp_path / "*.csv"))] == ["a.csv"]


# --- bad input -----------------------------------------------------------------------


def test_glob_matching_nothing_names_pattern_and_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(TrajectoryError) as error:
        load_set("demos/*.csv", name="data.source")
    message = str(error.value)
    assert "data.source='demos/*.csv'" in message and "matched no files" in message
    assert str(tmp_path) in message


def test_folder_without_data_names_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("nothing here")
    with pytest.raises(TrajectoryError, match=r"is a folder with no \.csv"):
        load_set(tmp_path, name="data.compare.policy")


def test_missing_file_and_empty_list(tmp_path):
    with pytest.raises(TrajectoryError, match="nope.csv.*no file, folder or glob"):
        load_set(str(tmp_path / "nope.csv"))
    with pytest.raises(TrajectoryError, match="data.source is an empty list"):
        load_set([], name="data.source")


def test_unsupported_suffix(tmp_path):
    path = tmp_path / "run.xlsx"
    path.write_text("x")
    with pytest.raises(TrajectoryError, match=r"run\.xlsx: unsupported suffix '\.xlsx'"):
        load_trajectory(path)
    with pytest.raises(TrajectoryError, match=r"run\.xlsx: unsupported suffix"):
        load_set(str(tmp_path / "run.*"))
    with pytest.raises(TrajectoryError, match="unsupported suffix"):
        save_trajectory(path, np.ones((2, 1)), ["x"])


def test_columns_differing_from_first_file(tmp_path):
    save_trajectory(tmp_path / "a.csv", np.ones((3, 2)), ["x", "y"])
    save_trajectory(tmp_path / "b.csv", np.ones((3, 2)), ["x", "z"])
    with pytest.raises(TrajectoryError) as error:
        load_set(tmp_path)
    message = str(error.value)
    assert message.startswith(str(tmp_path / "b.csv"))
    assert str(tmp_path / "a.csv") in message
    assert "missing 'y'" in message and "extra 'z'" in message


def test_npy_column_count_differing_from_first_file(tmp_path):
    np.save(tmp_path / "a.npy", np.ones((3, 2)))
    np.save(tmp_path / "b.npy", np.ones((3, 3)))
    with pytest.raises(TrajectoryError, match=r"b\.npy.*extra 'x2'"):
        load_set(tmp_path)


def test_missing_column_lists_available(tmp_path):
    path = write_csv(tmp_path / "a.csv", "t,x,y\n0,1,2\n")
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(path, columns=["x", "speed"])
    message = str(error.value)
    assert "a.csv" in message and "no column 'speed'" in message
    assert "available: 't', 'x', 'y'" in message
    with pytest.raises(TrajectoryError, match="no column 'time'"):
        load_trajectory(path, time_column="time")


@pytest.mark.parametrize(
    ("cell", "what"),
    [("abc", "the non-numeric value 'abc'"), ("", "an empty cell"),
     ("nan", "the value 'nan'"), ("-inf", "the value '-inf'")],
)
def test_bad_csv_cell_names_file_row_and_column(tmp_path, cell, what):
    path = write_csv(tmp_path / "a.csv", f"t,x,y\n0,1,2\n1,3,4\n2,5,{cell}\n3,abc,6\n")
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(path, time_column="t")
    message = str(error.value)
    assert message.startswith(str(path))
    assert what in message
    assert "data row 3 (line 4 of the file, the header being line 1)" in message
    assert "column 'y'" in message


def test_csv_blank_line_keeps_line_numbers_true(tmp_path):
    path = write_csv(tmp_path / "a.csv", "x,y\n1,2\n\n3,4\n")
    with pytest.raises(TrajectoryError, match=r"empty cell at data row 2 \(line 3"):
        load_trajectory(path)


@pytest.mark.parametrize("text", ["x,y\n1,2\n3,4,5\n", "x,y\n1,2,3\n3,4\n"])
def test_csv_row_with_too_many_fields(tmp_path, text):
    path = write_csv(tmp_path / "a.csv", text)
    with pytest.raises(TrajectoryError, match=r"a\.csv: cannot be read as CSV.*line [23]"):
        load_trajectory(path, columns=["x"])


def test_csv_row_with_too_few_fields(tmp_path):
    path = write_csv(tmp_path / "a.csv", "x,y\n1,2\n3\n")
    with pytest.raises(TrajectoryError, match=r"empty cell at data row 2 \(line 3.*column 'y'"):
        load_trajectory(path)


def test_csv_header_naming_a_column_twice(tmp_path):
    path = write_csv(tmp_path / "a.csv", "x,y,x\n1,2,3\n")
    with pytest.raises(TrajectoryError, match=r"a\.csv: the header names 'x' more than once"):
        load_trajectory(path)


@pytest.mark.parametrize("index", [True, False])
def test_csv_written_by_pandas_to_csv_drops_its_index_column(tmp_path, caplog, index):
    frame = pd.DataFrame({"steer": [0.1, 0.2, 0.3], "pedal": [1.0, 0.0, -1.0]},
                         index=[5, 9, 12])
    frame.to_csv(tmp_path / "a.csv", index=index)
    if index:  # read back and written again by pandas: its index, then "Unnamed: 0"
        pd.read_csv(tmp_path / "a.csv").to_csv(tmp_path / "b.csv")
    with caplog.at_level("INFO", logger="hmmskill.io.trajectories"):
        for name in ("a.csv", "b.csv") if index else ("a.csv",):
            trajectory = load_trajectory(tmp_path / name)
            assert trajectory.columns == ("steer", "pedal")
            np.testing.assert_array_equal(trajectory.data, frame.to_numpy())
    assert ("row index" in caplog.text) == index


@pytest.mark.parametrize("text, message", [
    (",x\na,1\nb,2\n", r"first column has no name \(''\) and does not hold a row index"),
    ("Unnamed: 0,x\n0.5,1\n1.5,2\n", r"first column has no name \('Unnamed: 0'\)"),
    ("x,,y\n1,2,3\n", r"a\.csv: column 2 of the header has no name"),
])
def test_unnamed_csv_columns_that_are_not_an_index_are_refused(tmp_path, text, message):
    with pytest.raises(TrajectoryError, match=message):
        load_trajectory(write_csv(tmp_path / "a.csv", text))


def test_bad_npy_value_names_row_and_column(tmp_path):
    array = np.ones((5, 3))
    array[3, 2] = np.inf
    array[4, 0] = np.nan
    np.save(tmp_path / "a.npy", array)
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(tmp_path / "a.npy", names=["p", "q", "r"])
    message = str(error.value)
    assert "a.npy" in message and "inf" in message
    assert "row 4 (counting from 1)" in message and "column 'r'" in message


def test_bad_npz_and_parquet_values(tmp_path):
    np.savez(tmp_path / "a.npz", x=np.array([1.0, np.nan]), y=np.ones(2))
    with pytest.raises(TrajectoryError, match=r"a\.npz: the value nan.*row 2.*column 'x'"):
        load_trajectory(tmp_path / "a.npz")
    frame = pd.DataFrame({"x": [1.0, 2.0, 3.0], "y": ["1", "2", "oops"]})
    frame.to_parquet(tmp_path / "b.parquet")
    with pytest.raises(TrajectoryError, match=r"b\.parquet: the non-numeric value 'oops' at row 3"):
        load_trajectory(tmp_path / "b.parquet")
    pd.DataFrame({"x": [1.0, None]}).to_parquet(tmp_path / "c.parquet")
    with pytest.raises(TrajectoryError, match=r"c\.parquet: an empty cell at row 2"):
        load_trajectory(tmp_path / "c.parquet")


def test_trajectory_shorter_than_min_length(tmp_path):
    save(tmp_path / "a.csv", rows=20)
    save(tmp_path / "b.csv", rows=12)
    with pytest.raises(TrajectoryError) as error:
        load_set(tmp_path, min_length=16)
    message = str(error.value)
    assert "b.csv" in message and "12 rows" in message and "min_length=16" in message
    assert len(load_set(tmp_path, min_length=12)) == 2


def test_non_uniform_time_says_where(tmp_path):
    time = np.arange(10) * 0.1
    time[6:] += 0.05
    path = save_trajectory(tmp_path / "a.csv", np.ones((10, 1)), ["x"], time=time)
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(path, time_column="time")
    message = str(error.value)
    assert "a.csv" in message and "not uniformly sampled" in message
    assert "data row 7 (line 8" in message and "rate_tolerance 0.001" in message


@pytest.mark.parametrize("glitch", [0.0, -0.3])
def test_non_increasing_time_says_where(tmp_path, glitch):
    time = np.arange(6) * 0.1
    time[4] = time[3] + glitch
    path = save_trajectory(tmp_path / "a.parquet", np.ones((6, 1)), ["x"], time=time)
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(path, time_column="time")
    message = str(error.value)
    assert "a.parquet: time column 'time' does not increase at row 5" in message
    assert f"{float(time[4])!r} follows {float(time[3])!r}" in message


def test_sample_rates_must_agree_across_files(tmp_path):
    save(tmp_path / "a.csv", rate=40.0)
    save(tmp_path / "b.csv", rate=50.0)
    with pytest.raises(TrajectoryError, match=r"b\.csv: samples at 50 .*first file .*a\.csv at 40"):
        load_set(tmp_path, time_column="time")
    assert len(load_set(tmp_path)) == 2  # without a time column there is no rate to compare


@pytest.mark.parametrize("suffix", FORMATS)
def test_zero_byte_file(tmp_path, suffix):
    path = tmp_path / f"a{suffix}"
    path.touch()
    with pytest.raises(TrajectoryError, match=rf"a\{suffix}: is empty"):
        load_trajectory(path)


@pytest.mark.parametrize("suffix", FORMATS)
def test_file_without_rows(tmp_path, suffix):
    path = save_trajectory(tmp_path / f"a{suffix}", np.empty((0, 2)), ["x", "y"])
    with pytest.raises(TrajectoryError, match=rf"a\{suffix}: is empty \(no data rows\)"):
        load_trajectory(path)


def test_npz_without_arrays(tmp_path):
    np.savez(tmp_path / "a.npz")
    with pytest.raises(TrajectoryError, match=r"a\.npz: is empty"):
        load_trajectory(tmp_path / "a.npz")


@pytest.mark.parametrize("shape", [(5,), (2, 3, 4)])
def test_npy_must_be_2d(tmp_path, shape):
    np.save(tmp_path / "a.npy", np.zeros(shape))
    with pytest.raises(TrajectoryError, match=rf"a\.npy: holds a {len(shape)}-D array"):
        load_trajectory(tmp_path / "a.npy")


def test_npz_arrays_must_match(tmp_path):
    np.savez(tmp_path / "a.npz", x=np.ones(3), y=np.ones(4))
    with pytest.raises(TrajectoryError, match=r"a\.npz: .*differ in length: x=3, y=4"):
        load_trajectory(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", x=np.ones(3), y=np.ones((3, 1)))
    with pytest.raises(TrajectoryError, match=r"b\.npz: array 'y' has shape \(3, 1\)"):
        load_trajectory(tmp_path / "b.npz")


def test_npy_names_must_fit(tmp_path):
    np.save(tmp_path / "a.npy", np.ones((3, 2)))
    with pytest.raises(TrajectoryError, match=r"a\.npy: has 2 columns but 3 names"):
        load_trajectory(tmp_path / "a.npy", names=["a", "b", "c"])


def test_corrupt_files(tmp_path):
    (tmp_path / "a.npy").write_bytes(b"not numpy")
    (tmp_path / "a.parquet").write_bytes(b"not parquet")
    (tmp_path / "a.npz").write_bytes(b"not a zip")
    for path in sorted(tmp_path.iterdir()):
        with pytest.raises(TrajectoryError, match=rf"{path.name}: cannot be read as"):
            load_trajectory(path)


def test_only_a_time_column(tmp_path):
    path = write_csv(tmp_path / "a.csv", "t\n0\n1\n")
    with pytest.raises(TrajectoryError, match="no signal columns besides the time column 't'"):
        load_trajectory(path, time_column="t")


def test_settings_are_validated(tmp_path):
    path = save(tmp_path / "a.csv")
    with pytest.raises(ValueError, match="min_length must be a positive integer.*0"):
        load_set(tmp_path, min_length=0)
    assert len(load_set(tmp_path, min_length=np.int64(3))) == 1
    with pytest.raises(ValueError, match="rate_tolerance must be >= 0.*-1"):
        load_trajectory(path, rate_tolerance=-1)
    with pytest.raises(ValueError, match="include the time_column 'time'"):
        load_trajectory(path, columns=["time"], time_column="time")
    with pytest.raises(ValueError, match="columns names a column twice"):
        load_trajectory(path, columns=["speed", "speed"])
    with pytest.raises(ValueError, match=r"data has shape \(3, 2\)"):
        save_trajectory(tmp_path / "b.csv", np.ones((3, 2)), ["x"])
    with pytest.raises(ValueError, match="NaN or inf"):
        save_trajectory(tmp_path / "b.csv", np.full((3, 1), np.nan), ["x"])
    with pytest.raises(ValueError, match="data must be 2-D"):
        Trajectory("a", path, np.ones(3), ("x",))


# --- atomic writes -------------------------------------------------------------------


def fail_midway(fh, table):
    fh.write(b"time,x\n0.0,1.")
    raise OSError("disk full")


@pytest.mark.parametrize("suffix", FORMATS)
def test_failed_write_leaves_no_target(tmp_path, monkeypatch, suffix):
    monkeypatch.setitem(trajectories._WRITERS, suffix, fail_midway)
    with pytest.raises(OSError, match="disk full"):
        save_trajectory(tmp_path / f"a{suffix}", np.ones((3, 1)), ["x"])
    assert list(tmp_path.iterdir()) == []


def test_failed_rewrite_keeps_the_old_file(tmp_path, monkeypatch):
    path = save(tmp_path / "a.csv")
    before = path.read_bytes()

    def to_csv_then_fail(self, fh, **kwargs):
        fh.write(b"time,speed\n0.0,")
        raise RuntimeError("killed")

    monkeypatch.setattr(pd.DataFrame, "to_csv", to_csv_then_fail)
    with pytest.raises(RuntimeError, match="killed"):
        save(path, seed=5)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


def test_written_file_has_ordinary_permissions(tmp_path):
    path = save(tmp_path / "a.npz")
    assert path.stat().st_mode & 0o777 == 0o644
    os.chmod(path, 0o640)
    save(path, seed=1)
    assert path.stat().st_mode & 0o777 == 0o640


def test_a_sample_off_by_orders_of_magnitude_is_named_unless_accepted(tmp_path):
    rng = np.random.default_rng(0)
    table = {"steer": rng.normal(size=500), "pedal": np.where(rng.random(500) < 0.7, 1.0, -1.0)}
    table["steer"][321] = 1e100  # a glitch: within LARGEST, so only this rule sees it
    save_trajectory(tmp_path / "a.csv", np.column_stack(list(table.values())), list(table))
    with pytest.raises(TrajectoryError, match=r"a\.csv: data row 322 \(line 323 .*column "
                                              r"'steer': the value 1e\+100 is .* outlier_ratio"):
        load_trajectory(tmp_path / "a.csv")
    accepted = load_trajectory(tmp_path / "a.csv", outlier_ratio=None)
    assert accepted.data[321, 0] == 1e100
    with pytest.raises(ValueError, match="outlier_ratio must be > 0 or None"):
        load_trajectory(tmp_path / "a.csv", outlier_ratio=0)


@pytest.mark.parametrize("column", [
    np.where(np.arange(1000) % 3 == 0, 4000.0, -3000.0),          # a bang-bang pedal
    np.where(np.arange(1000) == 500, 1.0, 0.0),                    # one event in 1000
    np.random.default_rng(1).standard_cauchy(1000),                # a heavy tail
    np.r_[np.zeros(995), np.full(5, 7.0)],                         # rare, all alike
])
def test_ordinary_signals_are_not_outliers(tmp_path, column):
    np.save(tmp_path / "a.npy", column[:, None])
    assert load_trajectory(tmp_path / "a.npy").data.shape == (1000, 1)


def test_robust_scale_ignores_a_few_wild_samples():
    x = np.random.default_rng(2).normal(size=(2000, 1))
    wild = x.copy()
    wild[::400] = 1e9  # five samples
    assert robust_scale(wild)[0] == pytest.approx(robust_scale(x)[0], rel=0.05)
    assert robust_scale(x)[0] == pytest.approx(1.0, rel=0.1)  # a normal's sigma
