"""The files of an own-data study (``data.*``) and what ``study=validate`` and
``study=rank`` do with them alike: read and check every set before any fitting, check
that a codebook can be learned, note the paper's parameter budget, record a
trajectory beside its window scores, write a table."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any, List, Optional

import numpy as np
import pandas as pd

from hmmskill.io.atomic import atomic_path
from hmmskill.io.trajectories import (
    OUTLIER_RATIO,
    Trajectory,
    TrajectoryError,
    describe_row,
    load_set,
)
from hmmskill.metrics import parameter_budget

from .._app.config import EncoderConfig, check_codebook, require
from .._app.run import InputError, RunContext

log = logging.getLogger(__name__)
SOURCE = "source"
#: how many source standard deviations a comparison value may lie from the source's
#: mean: the power spectrum's squared distance to a codeword, about (window * z)^4,
#: stays finite
MAX_DEVIATIONS = 1e50



def entity_name(name: str) -> str:
    """A name as one part of a rerun entity path (no '/', spaces or other specials)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _require_spec(key: str, spec) -> None:
    ok = isinstance(spec, str) and spec.strip() != "" or (
        isinstance(spec, (list, tuple)) and len(spec) > 0
        and all(isinstance(s, str) and s.strip() for s in spec))
    require(ok, key, spec, "a file, folder or glob, or a non-empty list of them")


@dataclass
class DataConfig:
    """Which files make a set and how to read them (``hmmskill.io.trajectories``).

    Paths are relative to the current directory. ``columns``: the signals, by name
    (default: every column but the time column). ``time_column``: split off, checked to
    be uniformly sampled within ``rate_tolerance``, and the same rate in every set.
    ``names``: column names for unnamed ``.npy`` / 2-D ``.npz`` arrays. ``skip_short``:
    skip (with a warning) rather than reject trajectories shorter than one window.
    ``outlier_ratio``: a sample further than this many robust spreads from its column's
    median is an error naming file, row and column (null: accept every sample).
    ``window_seconds``: the encoder's window in the time column's units (seconds,
    usually), in place of ``study.encoder.window`` in samples.
    """

    source: Any = "examples/demos/*.csv"
    columns: Optional[List[str]] = None
    time_column: Optional[str] = "time"
    names: Optional[List[str]] = None
    rate_tolerance: float = 1e-3
    skip_short: bool = False
    outlier_ratio: Optional[float] = OUTLIER_RATIO
    window_seconds: Optional[float] = None

    def __post_init__(self):
        _require_spec("data.source", self.source)
        require(self.rate_tolerance >= 0, "data.rate_tolerance", self.rate_tolerance,
                ">= 0")
        require(self.outlier_ratio is None or self.outlier_ratio > 0,
                "data.outlier_ratio", self.outlier_ratio, "> 0, or null (no check)")
        for key in ("columns", "names"):
            value = getattr(self, key)
            require(value is None or (len(value) > 0 and len(set(value)) == len(value)),
                    f"data.{key}", value, "null or a list of distinct column names")
        require(self.window_seconds is None or self.window_seconds > 0,
                "data.window_seconds", self.window_seconds, "> 0, or null (use "
                "study.encoder.window, in samples)")
        require(self.window_seconds is None or self.time_column is not None,
                "data.window_seconds", self.window_seconds,
                "given with a time column (data.time_column) that fixes the sample "
                "rate; without one, give study.encoder.window in samples")
        require(self.columns is None or self.time_column not in self.columns,
                "data.columns", self.columns,
                f"without the time column {self.time_column!r}")


def load_sets(data: DataConfig, specs: dict[str, Any], window: int
              ) -> tuple[dict[str, list[Trajectory]], int]:
    """Read and check every named set (``specs``: name -> spec) before any fitting;
    returns the sets and the window in samples (``window``, or ``data.window_seconds``
    at the first set's sample rate).

    The first set fixes the columns (the others must have them, by name) and the sample
    rate. Trajectories shorter than the window are an error, or skipped with
    ``data.skip_short``; a set left with no window at all is an error.
    """
    sets: dict[str, list[Trajectory]] = {}
    columns = data.columns
    for name, spec in specs.items():
        key = "data.source" if name == SOURCE else f"data.compare.{name}"
        trajectories = load_set(spec, columns, data.time_column, name=key,
                                rate_tolerance=data.rate_tolerance, names=data.names,
                                outlier_ratio=data.outlier_ratio)
        check_unique_names(trajectories, key)
        if sets:
            _check_rate(trajectories, sets[SOURCE][0], data.rate_tolerance)
            _check_range(trajectories, sets[SOURCE])
        else:
            columns = list(trajectories[0].columns)
            window = _window(data, trajectories[0], window)
        sets[name] = _long_enough(trajectories, key, window, data.skip_short)
        log.info("%s: %d trajectories, %d samples, columns %s", key, len(sets[name]),
                 sum(len(t) for t in sets[name]), ", ".join(columns))
    return sets, window


def _window(data: DataConfig, first: Trajectory, window: int) -> int:
    """The window in samples: ``data.window_seconds`` at the source's sample rate, or
    ``window`` as given; logged in both units."""
    rate = first.sample_rate
    if data.window_seconds is not None:
        window = int(round(data.window_seconds * rate))
        if window < 2:
            raise TrajectoryError(
                f"data.window_seconds={data.window_seconds:g} is {window} sample(s) "
                f"at the source's rate of {rate:.6g} per time unit ({first.path}); a "
                "window needs at least 2")
    if rate is not None:
        log.info("window: %d samples = %.4g time units", window, window / rate)
    return window


def check_unique_names(trajectories: list[Trajectory], key: str) -> None:
    """Trajectories are reported (``scores.csv``, labels, the recording) by file stem, so
    the stems within one set must differ."""
    seen: dict[str, Path] = {}
    for t in trajectories:
        if t.name in seen:
            raise TrajectoryError(
                f"{t.path}: has the same name {t.name!r} as {seen[t.name]} ({key}); "
                "trajectories are reported and labelled by file stem, so each must be "
                "unique within a set")
        seen[t.name] = t.path


def _check_range(trajectories: list[Trajectory], source: list[Trajectory]) -> None:
    """A comparison value so far from the source's that its spectra would overflow once
    measured in the source's units (the encoder's normalizer) is an error."""
    pooled = np.concatenate([t.data for t in source])
    mean, std = pooled.mean(axis=0), pooled.std(axis=0)
    scale = np.where(std > 1e-12 * np.maximum(1.0, np.abs(pooled).max(axis=0)), std, 1.0)
    for t in trajectories:
        z = np.abs(t.data - mean) / scale
        if (z > MAX_DEVIATIONS).any():
            i, j = np.argwhere(z > MAX_DEVIATIONS)[0]
            raise TrajectoryError(
                f"{t.path}: the value {float(t.data[i, j])!r} at "
                f"{describe_row(t.path, i)}, "
                f"column {t.columns[j]!r} is {z[i, j]:.3g} source standard deviations from "
                f"the source's mean (at most {MAX_DEVIATIONS:g}): its spectra would "
                "overflow in the source's units; check the file or its units")


def _check_rate(trajectories: list[Trajectory], first: Trajectory, tolerance: float):
    if first.sample_rate is None:
        return
    for t in trajectories:
        if abs(t.sample_rate - first.sample_rate) > tolerance * first.sample_rate:
            raise TrajectoryError(
                f"{t.path}: samples at {t.sample_rate:.6g} per time unit but the source "
                f"({first.path}) at {first.sample_rate:.6g}: the sets must share one "
                f"sample rate (data.rate_tolerance {tolerance:g})")


def _long_enough(trajectories: list[Trajectory], key: str, window: int, skip: bool):
    short = [t for t in trajectories if len(t) < window]
    if short and not skip:
        t = short[0]
        raise TrajectoryError(
            f"{t.path}: has {len(t)} rows, shorter than one window "
            f"(study.encoder.window={window}); set data.skip_short=true to skip "
            "such files")
    for t in short:
        log.warning("%s: skipped, %d rows is shorter than one window (%d)", t.path, len(t),
                    window)
    kept = [t for t in trajectories if len(t) >= window]
    if not kept:
        raise TrajectoryError(
            f"{key}: no usable window: all {len(trajectories)} files are shorter than "
            f"one window (study.encoder.window={window}), e.g. {short[0].path} "
            f"({len(short[0])} rows)")
    return kept


#: the note of every score when output probabilities are not floored
FLOOR_ZERO = ("study.hmm.floor=0: a symbol the training set never produced has "
              "probability 0, so a trajectory holding one scores -inf and its sigma is 0")


def budget_note(hmm, n_symbols: int, what: str, per_parameter: float) -> str:
    """Paper 000's rule as a note ('' when met), also logged as a warning."""
    warning = parameter_budget(hmm.free_parameters(), n_symbols, per_parameter)
    if warning is None:
        return ""
    log.warning("%s: %s", what, warning)
    return f"WARNING {what}: {warning}"


def record_trajectory(ctx: RunContext, entity: str, trajectory: Trajectory,
                      window_scores: np.ndarray, hop: int, window: int) -> None:
    """The signals and the per-window score on one ``sample`` timeline, so they line up:
    a window's score sits at its centre sample."""
    seconds = None if trajectory.sample_rate is None else 1.0 / trajectory.sample_rate
    for j, column in enumerate(trajectory.columns):
        ctx.recording.series(f"data/{entity}/{column}", trajectory.data[:, j],
                             timeline="sample", seconds_per_step=seconds)
    centres = np.arange(len(window_scores)) * hop + window // 2
    ctx.recording.series(f"hmm/window_loglik/{entity}", window_scores, steps=centres,
                         timeline="sample", seconds_per_step=seconds)


def write_table(ctx: RunContext, frame: pd.DataFrame, name: str) -> None:
    with atomic_path(ctx.output_dir / name) as tmp:
        frame.to_csv(tmp, index=False)
    log.info("table: %s", ctx.output_dir / name)


def check_source(encoder: EncoderConfig, trajectories: list[Trajectory], key: str) -> None:
    """The codebook can be learned from the source (``config.check_codebook``)."""
    try:
        check_codebook(encoder, [t.data for t in trajectories], key,
                       list(trajectories[0].columns))
    except ValueError as exc:
        raise InputError(str(exc)) from exc
