"""Users' trajectory files: read, validate and write recordings.

One file is one trajectory: rows are time steps, columns are signals. Supported
formats, chosen by suffix:

- ``.csv``: a header row, one column per signal (read with pandas). An unnamed first
  column of whole numbers is the row index pandas' ``to_csv`` writes: it is dropped
  (and logged), never read as a signal; any other unnamed column is an error.
- ``.npy``: one 2-D numeric array; its columns are named ``x0 .. x{d-1}`` unless
  ``names`` are given.
- ``.npz``: either one 2-D array (named like ``.npy``) or one 1-D array per column,
  the array's key being the column's name.
- ``.parquet``: one column per signal (pandas + pyarrow).

An optional time column, named by the caller, is split off into ``Trajectory.time``;
its steps must be increasing and uniform within a relative tolerance, and give
``Trajectory.sample_rate``.

Every data problem raises ``TrajectoryError`` while loading, before any training,
with a message that names the file and, where it applies, the row and column. Besides
NaN and inf, a value larger in magnitude than ``LARGEST`` is refused: its square (a
variance, a power spectrum) would overflow to inf and silently erase the signal; and so
is a sample more than ``OUTLIER_RATIO`` robust spreads from its column's median (a MAD
rule, ``robust_scale``: one glitch moves every sigma), unless ``outlier_ratio`` allows it. Rows
are counted from 1 over data rows; for CSV the message also gives the file's line
(the header being line 1), which is the row a spreadsheet shows.
"""

from __future__ import annotations

import glob
import logging
import os
import re
import stat
import struct
import tempfile
import tokenize
import zipfile
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import FILE_MODE

PathLike = str | os.PathLike[str]
SUFFIXES = (".csv", ".npy", ".npz", ".parquet")
#: The largest magnitude a cell may have: its square summed over 1e8 samples (the
#: normalizer's variance) stays below the float64 maximum of 1.8e308.
LARGEST = 1e150
#: A sample this many robust spreads from its column's median is refused by default
#: (``load_trajectory``'s ``outlier_ratio``): six orders of magnitude, far beyond any
#: heavy tail of a recorded signal, and what a unit slip or a glitch gives.
OUTLIER_RATIO = 1e6
#: the header of an index column that pandas' ``to_csv`` writes (or reads back)
_INDEX_NAME = re.compile(r"|Unnamed: \d+")

log = logging.getLogger(__name__)


class TrajectoryError(ValueError):
    """A trajectory file or set that cannot be used, with the file and place named."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One recording: ``data`` is (t, d) float64 with one column per name in ``columns``."""

    name: str
    path: Path
    data: np.ndarray
    columns: tuple[str, ...]
    sample_rate: float | None = None
    time: np.ndarray | None = None

    def __post_init__(self):
        if self.data.ndim != 2:
            raise ValueError(f"data must be 2-D (t, d), got shape {self.data.shape}")
        if len(self.columns) != self.data.shape[1]:
            raise ValueError(
                f"columns has {len(self.columns)} names for {self.data.shape[1]} data columns"
            )
        if self.time is not None and self.time.shape != (self.data.shape[0],):
            raise ValueError(
                f"time has shape {self.time.shape}, expected ({self.data.shape[0]},)"
            )

    def __len__(self) -> int:
        return self.data.shape[0]


# --- reading -------------------------------------------------------------------------

# A reader opens a file and returns its column names and a function that reads the
# chosen columns as a finite (t, k) float64 array.
Reader = Callable[
    [Path, Sequence[str] | None], tuple[tuple[str, ...], Callable[[list[str]], np.ndarray]]
]


def describe_row(path: Path, i: int) -> str:
    """Describe 0-based data row ``i`` as a user finds it in the file."""
    if path.suffix.lower() == ".csv":
        return f"data row {i + 1} (line {i + 2} of the file, the header being line 1)"
    return f"row {i + 1} (counting from 1)"


def _first_bad(path: Path, values: np.ndarray, columns: Sequence[str], raw=None) -> None:
    """Raise for the first non-finite or overflow-prone cell of ``values`` in reading order.

    ``raw`` holds the cells as read (a DataFrame), to quote what the user wrote.
    """
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(values) <= LARGEST)  # NaN compares False: caught here too
    if not bad.any():
        return
    i, j = np.argwhere(bad)[0]
    value = float(values[i, j])
    too_large = np.isfinite(value)
    cell = None if raw is None else raw.iat[i, j]
    text = str(cell).strip() if cell is not None else None
    quoted = repr(value) if cell is None else repr(text)
    if cell is not None and (text == "" or (not isinstance(cell, str) and pd.isna(cell))):
        what = "an empty cell"
    elif cell is not None and np.isnan(value) and text.lower() not in ("nan", "-nan", "+nan"):
        what = f"the non-numeric value {text!r}"
    elif too_large:
        what = (f"the value {quoted}, larger in magnitude than {LARGEST:g} (its square "
                "overflows: rescale the column)")
    else:
        what = f"the value {quoted} (NaN and inf are not allowed)"
    raise TrajectoryError(f"{path}: {what} at {describe_row(path, i)}, column {columns[j]!r}")


def _numeric_frame(path: Path, frame: pd.DataFrame) -> np.ndarray:
    """Convert a frame's cells to float64, raising for the first cell that is not a number."""
    values = np.column_stack([
        pd.to_numeric(frame[c], errors="coerce").to_numpy(dtype=np.float64, na_value=np.nan)
        for c in frame.columns
    ])
    _first_bad(path, values, list(frame.columns), raw=frame)
    return values


def _open_csv(path: Path, names):
    # The header is read as a data line so that the tokenizer holds every line to its
    # field count; cells are read as text so that the first bad one can be quoted;
    # blank lines are kept so that row numbers match the file's lines.
    try:
        lines = pd.read_csv(
            path, header=None, dtype=str, keep_default_na=False,
            skipinitialspace=True, skip_blank_lines=False,
        )
    except (OSError, ValueError) as error:
        raise TrajectoryError(f"{path}: cannot be read as CSV: {error}") from error
    columns = tuple(lines.iloc[0])
    repeated = sorted({c for c in columns if columns.count(c) > 1})
    if repeated:
        raise TrajectoryError(
            f"{path}: the header names {', '.join(map(repr, repeated))} more than once"
        )
    frame = lines.iloc[1:].reset_index(drop=True)
    frame.columns = columns
    while columns and _INDEX_NAME.fullmatch(columns[0].strip()):  # one per round trip
        index = frame.iloc[:, 0].fillna("").str.strip()
        if not (index.str.fullmatch(r"[+-]?\d+") | (index == "")).all():  # "": blank line
            raise TrajectoryError(
                f"{path}: the first column has no name ({columns[0]!r}) and does not hold "
                "a row index of whole numbers; name it in the header, or drop it")
        # pandas' to_csv writes its index as an unnamed first column: not a signal
        log.info("%s: the unnamed first column (%r) is a row index, as pandas' to_csv "
                 "writes it: dropped", path, columns[0])
        frame, columns = frame.iloc[:, 1:], columns[1:]
    unnamed = [i + 1 for i, c in enumerate(columns) if not c.strip()]
    if unnamed:
        raise TrajectoryError(f"{path}: column {unnamed[0]} of the header has no name")

    def read(selected):
        return _numeric_frame(path, frame[selected])

    return columns, read


def _open_parquet(path: Path, names):
    import pyarrow as pa  # only parquet files need pyarrow
    import pyarrow.parquet as pq

    # what pyarrow raises for a damaged file (its pandas metadata is JSON inside it)
    damage = (OSError, ValueError, KeyError, TypeError, IndexError, pa.ArrowException)
    try:
        schema = pq.read_schema(path)
    except damage as error:
        raise TrajectoryError(f"{path}: cannot be read as Parquet: {error}") from error
    columns = tuple(schema.names)
    repeated = sorted({c for c in columns if columns.count(c) > 1})
    if repeated:
        raise TrajectoryError(
            f"{path}: the schema names {', '.join(map(repr, repeated))} more than once")

    def read(selected):
        for name in selected:
            kind = schema.field(name).type
            # text is converted cell by cell below, so that a bad cell can be quoted
            if not (pa.types.is_integer(kind) or pa.types.is_floating(kind)
                    or pa.types.is_decimal(kind) or pa.types.is_string(kind)
                    or pa.types.is_large_string(kind)):
                raise TrajectoryError(
                    f"{path}: column {name!r} has the Parquet type {kind}, not numbers "
                    "(one number per row and column)")
        try:
            frame = pd.read_parquet(path, columns=selected)
        except damage as error:
            raise TrajectoryError(f"{path}: cannot be read as Parquet: {error}") from error
        return _numeric_frame(path, frame[selected].reset_index(drop=True))

    return columns, read


def _array_columns(path: Path, array: np.ndarray, names) -> tuple[tuple[str, ...], Callable]:
    """Columns and reader for one unnamed 2-D array (``.npy``, or ``.npz`` with one array)."""
    if array.ndim != 2:
        raise TrajectoryError(
            f"{path}: holds a {array.ndim}-D array of shape {array.shape}; "
            "a trajectory is a 2-D array (time steps, signals)"
        )
    if array.dtype.kind not in "biuf":
        raise TrajectoryError(f"{path}: holds a {array.dtype} array, not numbers")
    if names is None:
        columns = tuple(f"x{j}" for j in range(array.shape[1]))
    else:
        columns = tuple(names)
        if len(columns) != array.shape[1]:
            raise TrajectoryError(
                f"{path}: has {array.shape[1]} columns but {len(columns)} names were given "
                f"({', '.join(columns)})"
            )
    values = array.astype(np.float64)

    def read(selected):
        chosen = values[:, [columns.index(c) for c in selected]]
        _first_bad(path, chosen, selected)
        return chosen

    return columns, read


#: what numpy raises for a damaged .npy / .npz: its header is parsed as Python text
#: (SyntaxError, TokenError), zipfile refuses members it cannot read (RuntimeError:
#: encrypted, NotImplementedError: unknown compression) (found by the property tests)
_NUMPY_DAMAGE = (OSError, ValueError, EOFError, zipfile.BadZipFile, SyntaxError,
                 tokenize.TokenError, TypeError, KeyError, IndexError, MemoryError,
                 OverflowError, RuntimeError, struct.error, zlib.error)


def _load_numpy(path: Path, what: str):
    try:
        return np.load(path, allow_pickle=False)
    except _NUMPY_DAMAGE as error:
        raise TrajectoryError(f"{path}: cannot be read as {what}: {error}") from error


def _open_npy(path: Path, names):
    return _array_columns(path, _load_numpy(path, ".npy"), names)


def _open_npz(path: Path, names):
    with _load_numpy(path, ".npz") as archive:
        try:
            arrays = {key: archive[key] for key in archive.files}
        except _NUMPY_DAMAGE as error:
            raise TrajectoryError(f"{path}: cannot be read as .npz: {error}") from error
    if not arrays:
        raise TrajectoryError(f"{path}: is empty (the archive holds no arrays)")
    if len(arrays) == 1 and next(iter(arrays.values())).ndim != 1:
        return _array_columns(path, next(iter(arrays.values())), names)
    for key, array in arrays.items():
        if array.ndim != 1:
            raise TrajectoryError(
                f"{path}: array {key!r} has shape {array.shape}; an .npz holds either one "
                "2-D array or one 1-D array per column"
            )
        if array.dtype.kind not in "biuf":
            raise TrajectoryError(f"{path}: array {key!r} holds {array.dtype}, not numbers")
    lengths = {key: len(array) for key, array in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise TrajectoryError(
            f"{path}: its column arrays differ in length: "
            + ", ".join(f"{key}={n}" for key, n in lengths.items())
        )

    def read(selected):
        chosen = np.column_stack([arrays[c].astype(np.float64) for c in selected])
        _first_bad(path, chosen, selected)
        return chosen

    return tuple(arrays), read


_READERS: dict[str, Reader] = {
    ".csv": _open_csv,
    ".npy": _open_npy,
    ".npz": _open_npz,
    ".parquet": _open_parquet,
}


def _names(value, field: str) -> tuple[str, ...] | None:
    """A tuple of distinct column names from a config value (a lone string is one name)."""
    if value is None:
        return None
    names = (value,) if isinstance(value, str) else tuple(value)
    if not names:
        raise ValueError(f"{field} must name at least one column, got {value!r}")
    if any(not isinstance(n, str) or not n for n in names):
        raise ValueError(f"{field} must be non-empty strings, got {value!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"{field} names a column twice: {value!r}")
    return names


def _select(path: Path, available, columns, time_column) -> list[str]:
    """The columns to read, time column first; raises for a missing one."""
    wanted = list(columns) if columns is not None else [c for c in available if c != time_column]
    if time_column is not None:
        wanted.insert(0, time_column)
    missing = [c for c in wanted if c not in available]
    if missing:
        raise TrajectoryError(
            f"{path}: has no column {', '.join(map(repr, missing))}; "
            f"available: {', '.join(map(repr, available)) or '(none)'}"
        )
    if len(wanted) == (time_column is not None):
        raise TrajectoryError(
            f"{path}: has no signal columns besides the time column {time_column!r}"
        )
    return wanted


def _sample_rate(path: Path, time: np.ndarray, column: str, tolerance: float) -> float:
    """Samples per time unit of a uniform, increasing time column."""
    if len(time) < 2:
        raise TrajectoryError(
            f"{path}: has {len(time)} row; a sample rate needs at least 2 time stamps"
        )
    step = np.diff(time)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        raise TrajectoryError(
            f"{path}: time column {column!r} does not increase at {describe_row(path, i)}: "
            f"{float(time[i])!r} follows {float(time[i - 1])!r}"
        )
    typical = float(np.median(step))
    deviation = np.abs(step - typical) / typical
    if (deviation > tolerance).any():
        i = int(np.argmax(deviation > tolerance)) + 1
        raise TrajectoryError(
            f"{path}: time column {column!r} is not uniformly sampled: the step into "
            f"{describe_row(path, i)} is {float(step[i - 1])!r} but the median step is {typical!r} "
            f"(relative deviation {deviation[i - 1]:.3g} > rate_tolerance {tolerance:g})"
        )
    return (len(time) - 1) / float(time[-1] - time[0])


def robust_scale(values: np.ndarray) -> np.ndarray:
    """Each column's spread, robust to a few wild samples: the larger of two estimates
    of a normal's standard deviation, 1.4826 MAD and the 1-99% range over 4.653 (the
    second is not 0 for a column that takes two values, one of them in most samples);
    where both are 0 (a column constant but for under 1% of its samples), the median
    departure of the samples that differ from the median."""
    median = np.median(values, axis=0)
    departure = np.abs(values - median)
    low, high = np.percentile(values, [1, 99], axis=0)
    scale = np.maximum(1.4826 * np.median(departure, axis=0), (high - low) / 4.653)
    for j in np.flatnonzero(scale == 0):
        moved = departure[:, j][departure[:, j] > 0]
        scale[j] = np.median(moved) if len(moved) else 0.0
    return scale


def _check_outliers(path: Path, values: np.ndarray, columns, ratio: float | None) -> None:
    """Raise for the first sample further from its column's median than ``ratio`` times
    the column's robust scale: a value off by orders of magnitude (a unit slip, a
    sensor glitch) that would silently move every spectrum and sigma."""
    if ratio is None or len(values) == 0:
        return
    median, scale = np.median(values, axis=0), robust_scale(values)
    wild = (np.abs(values - median) > ratio * scale) & (scale > 0)
    if wild.any():
        i, j = np.argwhere(wild)[0]
        raise TrajectoryError(
            f"{path}: {describe_row(path, i)}, column {columns[j]!r}: the value "
            f"{float(values[i, j])!r} is {abs(values[i, j] - median[j]) / scale[j]:.3g} "
            f"times the column's robust spread ({scale[j]:.6g}) from its median "
            f"({median[j]:.6g}), beyond outlier_ratio {ratio:g}: fix the sample, or "
            "accept such samples with a larger outlier_ratio (None: no check)")


def load_trajectory(
    path: PathLike,
    columns: Sequence[str] | None = None,
    time_column: str | None = None,
    rate_tolerance: float = 1e-3,
    names: Sequence[str] | None = None,
    outlier_ratio: float | None = OUTLIER_RATIO,
) -> Trajectory:
    """Read one trajectory file, checked; see the module docstring for the formats.

    ``columns`` selects signals by name, in that order (default: all but the time
    column). ``time_column`` is split off into ``time`` and gives ``sample_rate``; its
    steps may deviate from the median step by ``rate_tolerance`` (relative).
    ``names`` names the columns of unnamed arrays (``.npy``, 2-D ``.npz``).
    ``outlier_ratio``: a signal sample further than this many robust spreads
    (``robust_scale``) from its column's median is an error (None: accept any).
    """
    path = Path(path)
    columns = _names(columns, "columns")
    names = _names(names, "names")
    if not rate_tolerance >= 0:
        raise ValueError(f"rate_tolerance must be >= 0, got {rate_tolerance!r}")
    if outlier_ratio is not None and not (isinstance(outlier_ratio, Real)
                                          and not isinstance(outlier_ratio, bool)
                                          and outlier_ratio > 0):
        raise ValueError(f"outlier_ratio must be > 0 or None, got {outlier_ratio!r}")
    if columns is not None and time_column in columns:
        raise ValueError(f"columns {columns!r} include the time_column {time_column!r}")
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise TrajectoryError(
            f"{path}: unsupported suffix {path.suffix!r}; supported: {', '.join(SUFFIXES)}"
        )
    if not path.is_file():
        raise TrajectoryError(f"{path}: no such file (cwd: {Path.cwd()})")
    if path.stat().st_size == 0:
        raise TrajectoryError(f"{path}: is empty (0 bytes)")

    available, read = reader(path, names)
    selected = _select(path, available, columns, time_column)
    values = read(selected)
    if len(values) == 0:
        raise TrajectoryError(f"{path}: is empty (no data rows)")
    time = rate = None
    if time_column is not None:
        time, values = values[:, 0].copy(), values[:, 1:]
        rate = _sample_rate(path, time, time_column, rate_tolerance)
    signals = tuple(selected[1:] if time_column is not None else selected)
    _check_outliers(path, values, signals, outlier_ratio)
    return Trajectory(
        name=path.stem,
        path=path,
        data=np.ascontiguousarray(values, dtype=np.float64),
        columns=signals,
        sample_rate=rate,
        time=time,
    )


# --- sets ----------------------------------------------------------------------------


def _folder_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in SUFFIXES)


def resolve_spec(spec: PathLike | Iterable[PathLike], name: str = "spec") -> list[Path]:
    """The files a spec names, sorted by path without duplicates.

    ``spec`` is a file, a folder (its supported files, not recursive), a glob
    (``**`` recurses), or a list of these. ``name`` is the setting's name, used in
    messages (e.g. ``"data.source"``).
    """
    entries = [spec] if isinstance(spec, (str, os.PathLike)) else list(spec)
    if not entries:
        raise TrajectoryError(f"{name} is an empty list; give a file, folder or glob")
    found: dict[Path, None] = {}
    for entry in entries:
        text = os.path.expanduser(os.fspath(entry))
        if any(ch in text for ch in "*?["):
            matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))]
            files = [f for m in matches for f in (_folder_files(m) if m.is_dir() else [m])]
            if not files:
                raise TrajectoryError(f"{name}={text!r} matched no files (cwd: {Path.cwd()})")
        elif Path(text).is_dir():
            files = _folder_files(Path(text))
            if not files:
                raise TrajectoryError(
                    f"{name}={text!r} is a folder with no {', '.join(SUFFIXES)} files "
                    f"(cwd: {Path.cwd()})"
                )
        elif Path(text).is_file():
            files = [Path(text)]
        else:
            raise TrajectoryError(
                f"{name}={text!r} is no file, folder or glob match (cwd: {Path.cwd()})"
            )
        found.update(dict.fromkeys(files))
    for f in found:
        if f.suffix.lower() not in SUFFIXES:
            raise TrajectoryError(
                f"{f}: unsupported suffix {f.suffix!r} (matched by {name}); "
                f"supported: {', '.join(SUFFIXES)}"
            )
    # Two spellings of one file count once.
    unique = {f.resolve(): f for f in reversed(list(found))}
    return sorted(unique.values(), key=str)


def _same_columns(first: Trajectory, other: Trajectory) -> Trajectory:
    """``other`` with its columns in ``first``'s order; raises if their sets differ."""
    if other.columns == first.columns:
        return other
    missing = [c for c in first.columns if c not in other.columns]
    extra = [c for c in other.columns if c not in first.columns]
    if missing or extra:
        how = [f"missing {', '.join(map(repr, missing))}"] if missing else []
        how += [f"extra {', '.join(map(repr, extra))}"] if extra else []
        raise TrajectoryError(
            f"{other.path}: its columns ({', '.join(other.columns)}) differ from those of the "
            f"first file {first.path} ({', '.join(first.columns)}): {'; '.join(how)}"
        )
    # Same names in another order: columns are matched by name.
    order = [other.columns.index(c) for c in first.columns]
    return replace(other, data=other.data[:, order], columns=first.columns)


def load_set(
    spec: PathLike | Iterable[PathLike],
    columns: Sequence[str] | None = None,
    time_column: str | None = None,
    min_length: int | None = None,
    name: str = "spec",
    rate_tolerance: float = 1e-3,
    names: Sequence[str] | None = None,
    outlier_ratio: float | None = OUTLIER_RATIO,
) -> list[Trajectory]:
    """Read every file a spec names (see ``resolve_spec``), sorted by path, all checked.

    All files must have the first file's columns (matched by name), at least
    ``min_length`` rows (e.g. one spectral window), and, with a ``time_column``,
    sample rates within ``rate_tolerance`` (relative) of the first file's; each file's
    samples within ``outlier_ratio`` robust spreads of its medians (``load_trajectory``).
    """
    if min_length is not None and (
        isinstance(min_length, bool) or not isinstance(min_length, Integral) or min_length < 1
    ):
        raise ValueError(f"min_length must be a positive integer or None, got {min_length!r}")
    trajectories: list[Trajectory] = []
    for path in resolve_spec(spec, name):
        trajectory = load_trajectory(path, columns, time_column, rate_tolerance, names,
                                     outlier_ratio)
        if min_length is not None and len(trajectory) < min_length:
            raise TrajectoryError(
                f"{path}: has {len(trajectory)} rows, fewer than min_length={min_length}"
            )
        if trajectories:
            first = trajectories[0]
            trajectory = _same_columns(first, trajectory)
            rate, first_rate = trajectory.sample_rate, first.sample_rate
            if time_column is not None and abs(rate - first_rate) > rate_tolerance * first_rate:
                raise TrajectoryError(
                    f"{path}: samples at {rate:.6g} per time unit but the first file "
                    f"{first.path} at {first_rate:.6g} (rate_tolerance {rate_tolerance:g})"
                )
        trajectories.append(trajectory)
    return trajectories


# --- writing -------------------------------------------------------------------------


def _write_frame(fh, table: dict[str, np.ndarray], suffix: str) -> None:
    frame = pd.DataFrame(table)
    if suffix == ".csv":
        frame.to_csv(fh, index=False)  # floats as shortest round-trip text
    else:
        frame.to_parquet(fh, index=False)


def _write_npz(fh, table: dict[str, np.ndarray]) -> None:
    # Written through zipfile rather than np.savez, whose own keyword arguments
    # (file, allow_pickle) would clash with columns of those names.
    with zipfile.ZipFile(fh, "w", compression=zipfile.ZIP_STORED) as archive:
        for key, column in table.items():
            with archive.open(f"{key}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, column, allow_pickle=False)


def _write_npy(fh, table: dict[str, np.ndarray]) -> None:
    np.lib.format.write_array(fh, np.column_stack(list(table.values())), allow_pickle=False)


_WRITERS: dict[str, Callable] = {
    ".csv": lambda fh, table: _write_frame(fh, table, ".csv"),
    ".parquet": lambda fh, table: _write_frame(fh, table, ".parquet"),
    ".npz": _write_npz,
    ".npy": _write_npy,
}


def save_trajectory(
    path: PathLike,
    data: np.ndarray,
    columns: Sequence[str],
    time: np.ndarray | None = None,
    time_column: str = "time",
) -> Path:
    """Write one trajectory by suffix, atomically, so it loads back equal.

    The file is written to a temporary file in the same folder and then renamed over
    ``path``, so a half-written file never looks complete. ``.npy`` has no names: with
    ``time`` it becomes the first column, so load it back with
    ``names=(time_column, *columns), time_column=time_column``.
    """
    path = Path(path)
    writer = _WRITERS.get(path.suffix.lower())
    if writer is None:
        raise TrajectoryError(
            f"{path}: unsupported suffix {path.suffix!r}; supported: {', '.join(SUFFIXES)}"
        )
    data = np.asarray(data, dtype=np.float64)
    columns = _names(columns, "columns")
    if data.ndim != 2 or data.shape[1] != len(columns):
        raise ValueError(
            f"data has shape {data.shape}; expected (t, {len(columns)}) for columns {columns!r}"
        )
    if not np.isfinite(data).all():
        raise ValueError(f"data for {path} holds NaN or inf, which loading would reject")
    table = {}
    if time is not None:
        time = np.asarray(time, dtype=np.float64)
        if time.shape != (data.shape[0],):
            raise ValueError(f"time has shape {time.shape}, expected ({data.shape[0]},)")
        if time_column in columns:
            raise ValueError(f"time_column {time_column!r} is also one of columns {columns!r}")
        table[time_column] = time
    table.update({c: data[:, j] for j, c in enumerate(columns)})

    # mkstemp makes the file private; give it the mode a plain open would have.
    mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else FILE_MODE
    fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            os.fchmod(fh.fileno(), mode)
            writer(fh, table)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(temporary, path)
    except BaseException:
        os.unlink(temporary)
        raise
    return path
