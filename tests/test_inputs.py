"""Issue 14: inputs that used to give silent wrong results or tracebacks.

Each case must stop with one message naming the file, row, column, set or key, before
any fitting, and leave no ``results.csv`` (and no cache entry) behind.
"""

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from test_byod import results, run_app, run_inprocess

from hmmskill.examples import operation
from hmmskill.io.trajectories import TrajectoryError, load_trajectory, save_trajectory
from studies._app.run import InputError
from studies.own_data.validate import CompareData

QUICK = ["study.n_boot=20", "study.power_repeats=0"]


def copy_set(source, folder, change=None, n=3):
    """The first ``n`` files of ``source`` in ``folder``, the 2nd changed by ``change``."""
    folder.mkdir(parents=True)
    for k, path in enumerate(sorted(source.glob("*.csv"))[:n]):
        frame = pd.read_csv(path)
        if k == 1 and change is not None:
            frame = change(frame)
        frame.to_csv(folder / path.name, index=False)
    return folder


def with_cell(row, column, value):
    def change(frame):
        frame = frame.astype({column: object})
        frame.loc[row, column] = value
        return frame
    return change


def assert_nothing_written(tmp_path):
    assert not (tmp_path / "run" / "results.csv").exists()
    assert not (tmp_path / "run" / "recording.rrd").exists()
    cache = tmp_path / "cache"
    assert not cache.exists() or not any(cache.rglob("arrays.npz"))


# --- values whose square overflows ------------------------------------------------------


@pytest.mark.parametrize("value", [1e300, -1e200, 1e151])
def test_an_overflowing_cell_names_file_row_and_column(styles, tmp_path, value):
    folder = copy_set(styles / "demos", tmp_path / "src", with_cell(41, "steer", value))
    with pytest.raises(TrajectoryError, match=r"demo_002.csv: the value '.*e\+?\d+', larger "
                                              r"in magnitude than 1e\+150 .* at data row 42 "
                                              r".*column 'steer'"):
        run_inprocess(tmp_path, "validate", f"data.source={folder}")
    assert_nothing_written(tmp_path)


def test_a_large_but_safe_value_is_accepted(tmp_path):
    path = tmp_path / "a.csv"
    save_trajectory(path, np.array([[1e149], [-1e149]]), ("x",))
    assert load_trajectory(path).data[0, 0] == 1e149


def test_an_overflowing_value_in_a_comparison_set_is_one_error_line(styles, tmp_path):
    folder = copy_set(styles / "other", tmp_path / "big", with_cell(5, "pedal", 1e200))
    proc = run_app("study=validate", "scale=smoke", f"data.source={styles / 'demos'}",
                   f"+data.compare.big={folder}", f"hydra.run.dir={tmp_path / 'run'}",
                   f"cache_dir={tmp_path / 'cache'}", cwd=tmp_path)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert "other_002.csv" in lines[0] and "data row 6" in lines[0] and "'pedal'" in lines[0]
    assert_nothing_written(tmp_path)


def assert_refused(tmp_path, pattern, *overrides):
    """study=validate with ``overrides`` stops on a TrajectoryError matching ``pattern``,
    having written nothing."""
    with pytest.raises(TrajectoryError, match=pattern):
        run_inprocess(tmp_path, "validate", *overrides)
    assert_nothing_written(tmp_path)


def test_a_comparison_far_outside_the_sources_units_is_an_error(styles, tmp_path):
    # 1e100 is finite and loads. Against its own file's spread it is a glitch (the
    # outlier rule); accepted there, it would still overflow in the spectra once
    # normalized by the source's spread: named, with its file, row and column, either way.
    folder = copy_set(styles / "other", tmp_path / "far", with_cell(7, "steer", 1e100))
    sets = (f"data.source={styles / 'demos'}", f"+data.compare.far={folder}")
    assert_refused(tmp_path, r"other_002.csv: data row 8 \(line 9 .*column 'steer': the "
                             r"value 1e\+100 is .* times the column's robust spread", *sets)
    assert_refused(tmp_path, r"other_002.csv: the value 1e\+100 at data row 8 .*column "
                             r"'steer' is .* source standard deviations", *sets,
                   "data.outlier_ratio=null")


def test_a_parquet_list_column_is_named(tmp_path):
    table = pa.table({"time": [0.0, 0.1, 0.2], "a": [[1.0], [2.0], [3.0]], "b": [1, 2, 3]})
    pq.write_table(table, tmp_path / "l.parquet")
    with pytest.raises(TrajectoryError, match=r"l.parquet: column 'a' has the Parquet type "
                                              r"list<.*>, not numbers"):
        load_trajectory(tmp_path / "l.parquet", time_column="time")
    assert load_trajectory(tmp_path / "l.parquet", columns=["b"]).data[:, 0].tolist() == [
        1, 2, 3]


# --- sources the codebook cannot be learned from ----------------------------------------


@pytest.mark.parametrize("case, overrides, message", [
    ("constant", [], r"data.source: every column takes one value throughout the set"),
    ("tiny", [], (r"data.source: has 6 distinct spectra \(6 windows of 16 samples in "
                  r"1 trajectory\), fewer than study.encoder.n_levels=16")),
    ("pedal constant", ["study.encoder.layout=streams"],
     r"data.source: has 1 distinct spectra in column 'pedal'"),
    ("demos", ["study.encoder.n_levels=4096"],
     r"data.source: has \d+ distinct spectra .*fewer than study.encoder.n_levels=4096"),
])
def test_a_source_without_enough_distinct_spectra_is_an_error(styles, tmp_path, case,
                                                              overrides, message):
    def constant(frame):
        return frame.assign(steer=1.0, pedal=2.0)

    if case in ("constant", "pedal constant"):
        source = tmp_path / "const"
        source.mkdir()
        for path in sorted((styles / "demos").glob("*.csv"))[:3]:
            frame = pd.read_csv(path)
            frame = constant(frame) if case == "constant" else frame.assign(pedal=2.0)
            frame.to_csv(source / path.name, index=False)
    elif case == "tiny":
        source = tmp_path / "tiny"
        source.mkdir()
        pd.read_csv(styles / "demos" / "demo_001.csv").iloc[:60].to_csv(source / "t.csv",
                                                                        index=False)
    else:
        source = styles / "demos"
    with pytest.raises(InputError, match=message):
        run_inprocess(tmp_path, "validate", f"data.source={source}", *overrides)
    assert_nothing_written(tmp_path)


def test_sm2_checks_its_codebook_before_lbg(tmp_path):
    with pytest.raises(InputError, match=r"the 14 simulated operations: has \d+ distinct "
                                         r"spectra .*in 14 trajectories\), fewer than "
                                         r"study.encoder.n_levels=4096"):
        run_inprocess(tmp_path, "sm2_cartesian", "study.encoder.n_levels=4096",
                      "study.hmm.floor=1e-5")
    # the simulated operations are fine and stay cached for the next run; no results
    assert not (tmp_path / "run" / "results.csv").exists()
    assert not (tmp_path / "run" / "recording.rrd").exists()


def test_rank_checks_its_codebook_too(tmp_path):
    rng = np.random.default_rng(0)
    (tmp_path / "ops").mkdir()
    for i in range(2):
        time, xyz = operation(rng, False)
        save_trajectory(tmp_path / "ops" / f"op{i}.csv", xyz, ("x", "y", "z"), time=time)
    with pytest.raises(InputError, match=r"fewer than study.encoder.n_levels=100000"):
        run_inprocess(tmp_path, "rank", f"data.source={tmp_path / 'ops'}",
                      "study.encoder.n_levels=100000", "study.hmm.floor=0")
    assert_nothing_written(tmp_path)


# --- settings checked with the library's rules ------------------------------------------


@pytest.mark.parametrize("study", ["validate", "rank", "toy", "sm2_cartesian", "driving"])
@pytest.mark.parametrize("override, message", [
    ("study.hmm.floor=0.1", r"study.hmm.floor must be < 1 / study.encoder.n_levels = "),
    ("study.encoder.n_levels=1", r"study.encoder(.|: )n_levels must be (an integer )?>= 2"),
])
def test_encoder_and_hmm_settings_are_checked_together(tmp_path, study, override, message):
    with pytest.raises((InputError, ValueError), match=message):
        run_inprocess(tmp_path, study, override)
    assert_nothing_written(tmp_path)


# --- names --------------------------------------------------------------------------------


def test_renaming_a_comparison_set_changes_none_of_its_numbers(styles, tmp_path):
    def numbers(name):
        run = run_inprocess(tmp_path, "validate", f"data.source={styles / 'demos'}",
                            f"+data.compare.{name}={styles / 'fresh'}", *QUICK)
        table = results(run)
        table.index = table.index.str.replace(f"/{name}", "/SET", regex=False)
        (run / "results.csv").unlink()
        return table

    policy, other = numbers("policy"), numbers("a_b")
    pd.testing.assert_series_equal(policy, other)  # the numbers, and the verdict's words
    assert "verdict/SET" in policy.index
    assert "symmetric/SET" in policy.index and "sigma/SET/ci_low" in policy.index


@pytest.mark.parametrize("compare, message", [
    ({"source": "x.csv"}, r"names other than 'source' \(rows of their own"),
    ({"a b": "x.csv", "a_b": "y.csv"}, r"'a b' and 'a_b' both become 'a_b'"),
    ({"p/q": "x.csv"}, r"without '/'"),
])
def test_set_names_that_would_collide_are_refused(compare, message):
    with pytest.raises(ValueError, match=message):
        CompareData(source="s.csv", compare=compare)


def test_reserved_set_name_is_refused_before_any_work(tmp_path):
    with pytest.raises((InputError, ValueError), match="names other than 'source'"):
        run_inprocess(tmp_path, "validate", "+data.compare.source=x.csv")
    assert_nothing_written(tmp_path)


def test_two_files_with_one_stem_in_a_set_are_refused(styles, tmp_path):
    for folder in ("a", "b"):
        copy_set(styles / "other", tmp_path / folder, n=1)
    assert_refused(tmp_path, r"b/other_001.csv: has the same name 'other_001' as "
                             r".*a/other_001.csv \(data.compare.policy\)",
                   f"data.source={styles / 'demos'}",
                   f"+data.compare.policy=[{tmp_path / 'a'},{tmp_path / 'b'}]")


def test_an_empty_label_names_its_line(tmp_path):
    rng = np.random.default_rng(0)
    (tmp_path / "ops").mkdir()
    for i in range(3):
        time, xyz = operation(rng, i == 2)
        save_trajectory(tmp_path / "ops" / f"op{i:02d}.csv", xyz, ("x", "y", "z"), time=time)
    (tmp_path / "labels.csv").write_text("trajectory,label\nop00,fine\nop01,\nop02,bad\n")
    with pytest.raises(TrajectoryError, match=r"labels.csv: line 3 gives trajectory 'op01' "
                                              r"an empty 'label'"):
        run_inprocess(tmp_path, "rank", f"data.source={tmp_path / 'ops'}",
                      "data.labels=labels.csv", "data.good=[fine]")
    assert_nothing_written(tmp_path)


def test_floor_zero_is_allowed_and_its_consequence_is_in_the_notes(styles, tmp_path):
    run = run_inprocess(tmp_path, "validate", f"data.source={styles / 'demos'}",
                        f"+data.compare.other={styles / 'other'}", "study.hmm.floor=0",
                        *QUICK)
    table = pd.read_csv(run / "results.csv", keep_default_na=False).set_index("quantity")
    for name in ("source", "other"):
        assert "study.hmm.floor=0" in table.loc[f"sigma/{name}", "note"]
        assert "-inf" in table.loc[f"sigma/{name}", "note"]
