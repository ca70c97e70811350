"""Property-based tests of the trajectory loaders (issue 14): random bytes and tables.

Whatever a file holds, loading gives a checked trajectory or a ``TrajectoryError``
naming the file, never another exception; a table that is fine round-trips exactly in
every format; the first bad cell of a CSV is the one the error names.
"""

import io
import os
import zipfile

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from hmmskill.io.trajectories import (
    LARGEST,
    SUFFIXES,
    TrajectoryError,
    load_trajectory,
    save_trajectory,
)

SETTINGS = settings(max_examples=int(os.environ.get("HMMSKILL_EXAMPLES", "60")), deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])


def check_loaded(trajectory):
    assert trajectory.data.dtype == np.float64 and trajectory.data.ndim == 2
    assert len(trajectory) >= 1 and len(trajectory.columns) == trajectory.data.shape[1]
    assert np.isfinite(trajectory.data).all() and (np.abs(trajectory.data) <= LARGEST).all()


def load_or_refuse(path, **kwargs):
    try:
        trajectory = load_trajectory(path, **kwargs)
    except TrajectoryError as error:
        assert str(path) in str(error)
        return None
    check_loaded(trajectory)
    return trajectory


def npz_bytes(arrays):
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def valid_start(suffix):
    """The first bytes of a well-formed file of this kind, for damaged variants."""
    frame = pd.DataFrame({"time": [0.0, 0.1, 0.2], "a": [1.0, 2.0, 3.0]})
    if suffix == ".csv":
        return frame.to_csv(index=False).encode()
    if suffix == ".parquet":
        buffer = io.BytesIO()
        frame.to_parquet(buffer)
        return buffer.getvalue()
    if suffix == ".npz":
        return npz_bytes({"time": frame.time.to_numpy(), "a": frame.a.to_numpy()})
    buffer = io.BytesIO()
    np.save(buffer, frame.to_numpy())
    return buffer.getvalue()


@SETTINGS
@given(suffix=st.sampled_from(SUFFIXES), data=st.binary(max_size=400),
       cut=st.floats(0, 1), flip=st.integers(0, 10_000))
def test_any_bytes_load_or_raise_a_trajectory_error(tmp_path, suffix, data, cut, flip):
    for k, content in enumerate([data, *damaged(valid_start(suffix), cut, flip)]):
        path = tmp_path / f"f{k}{suffix}"
        path.write_bytes(content)
        load_or_refuse(path)
        load_or_refuse(path, time_column="time")


def damaged(content, cut, flip):
    truncated = content[: int(len(content) * cut)]
    flipped = bytearray(content)
    flipped[flip % len(flipped)] ^= 0x5A
    return truncated, bytes(flipped)


finite = st.floats(-1e12, 1e12, allow_nan=False, allow_infinity=False)
names = st.lists(st.text("abcdefghij_", min_size=1, max_size=6), min_size=1, max_size=4,
                 unique=True)


@SETTINGS
@given(suffix=st.sampled_from(SUFFIXES), columns=names, n=st.integers(1, 30),
       data=st.data())
def test_a_good_table_round_trips_in_every_format(tmp_path, suffix, columns, n, data):
    values = data.draw(hnp.arrays(np.float64, (n, len(columns)), elements=finite))
    time = np.arange(n) * 0.02
    path = save_trajectory(tmp_path / f"t{suffix}", values, columns, time=time)
    kwargs = {"names": ["time", *columns]} if suffix == ".npy" else {}
    loaded = load_trajectory(path, time_column="time" if n >= 2 else None, **kwargs)
    if n >= 2:
        assert loaded.columns == tuple(columns)
        np.testing.assert_array_equal(loaded.data, values)
        assert loaded.sample_rate == pytest.approx(50)
    else:
        np.testing.assert_array_equal(loaded.data[:, 1:], values)


bad_cells = st.sampled_from(["nan", "inf", "-inf", "1e200", "-1e151", "oops", "", "1,5"])


@SETTINGS
@given(n=st.integers(2, 20), n_columns=st.integers(1, 4), data=st.data())
def test_the_first_bad_csv_cell_is_the_one_named(tmp_path, n, n_columns, data):
    columns = [f"c{j}" for j in range(n_columns)]
    frame = pd.DataFrame(data.draw(hnp.arrays(np.float64, (n, n_columns), elements=finite)),
                         columns=columns).astype(object)
    cells = data.draw(st.lists(st.tuples(st.integers(0, n - 1),
                                         st.integers(0, n_columns - 1), bad_cells),
                               min_size=1, max_size=4))
    for i, j, text in cells:
        frame.iat[i, j] = text
    path = tmp_path / "t.csv"
    text = frame.to_csv(index=False)
    assume("1,5" not in text or '"1,5"' in text)
    path.write_text(text)
    i, j = min((i, j) for i, j, _ in cells)
    with pytest.raises(TrajectoryError) as error:
        load_trajectory(path)
    message = str(error.value)
    assert f"data row {i + 1} (line {i + 2}" in message and f"column 'c{j}'" in message


@SETTINGS
@given(arrays=st.dictionaries(st.text("abc", min_size=1, max_size=3),
                              hnp.arrays(st.sampled_from([np.float64, np.int32, np.bool_,
                                                          np.complex128, np.float32]),
                                         hnp.array_shapes(min_dims=0, max_dims=3,
                                                          max_side=4)),
                              max_size=3))
def test_any_npz_of_arrays_loads_or_raises_a_trajectory_error(tmp_path, arrays):
    path = tmp_path / "a.npz"
    with zipfile.ZipFile(path, "w") as archive:
        for key, array in arrays.items():
            with archive.open(f"{key}.npy", "w") as member:
                np.lib.format.write_array(member, array)
    load_or_refuse(path)
