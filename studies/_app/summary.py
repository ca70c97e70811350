"""Across a sweep's runs: the spread of every quantity over seeds (``summary.csv``).

Runs whose overrides differ only in ``seed`` form a group (``cache_dir`` and
``use_cache`` are left out too: they never change a number). Every numeric quantity of
a group gets one row: the paper's value (once), how many runs gave a number, and their
mean, standard deviation, median and range; a 0/1 quantity (``finding/*``,
``*/order_*``) says in how many runs it ``holds`` (``k/n``); a sigma row
(``sigma/*``, ``symmetric/*``) gets the 95% Student-t interval of its mean. With the
3-10 seeds of a sweep a bootstrap interval of the mean would be too narrow (it never
leaves the range of the values), so the t interval is the honest one.
"""

from __future__ import annotations

import fnmatch
import math
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from scipy import stats

from hmmskill.io.atomic import atomic_path
from hmmskill.io.results import value_column

COLUMNS = ("study", "group", "quantity", "paper", "n", "mean", "std", "median", "min",
           "max", "holds", "t95_low", "t95_high")
#: override keys that do not make a group: the seed is what a group spreads over
NOT_GROUPING = ("seed", "cache_dir", "use_cache")
BINARY = ("finding/*", "*/order_*")
WITH_INTERVAL = ("sigma/*", "symmetric/*")
#: rows that name a trajectory (its number in the run's data set): each seed simulates
#: other operations, so a median of these numbers would mean nothing
NAMES = ("best", "worst", "ranking/best", "ranking/worst")
CONFIDENCE = 0.95


def override_key(override: str) -> str:
    """``+study.x=1`` -> ``study.x``; ``~key`` -> ``key``."""
    return override.split("=", 1)[0].lstrip("+~")


def override_value(override: str) -> str:
    return override.split("=", 1)[1] if "=" in override else ""


def grouping(overrides) -> tuple[str, ...]:
    """The overrides that define a run's group, in the order they were written."""
    return tuple(o for o in overrides if override_key(o) not in NOT_GROUPING)


def is_binary(quantity: str) -> bool:
    return any(fnmatch.fnmatchcase(quantity, p) for p in BINARY)


def has_interval(quantity: str) -> bool:
    return (not is_binary(quantity) and not quantity.endswith(("/ci_low", "/ci_high"))
            and any(fnmatch.fnmatchcase(quantity, p) for p in WITH_INTERVAL))


@dataclass(frozen=True)
class Run:
    """One job folder: its config, overrides and (if complete) its results."""

    folder: Path

    @cached_property
    def config(self):
        return OmegaConf.load(self.folder / ".hydra" / "config.yaml")

    @cached_property
    def overrides(self) -> tuple[str, ...]:
        path = self.folder / ".hydra" / "overrides.yaml"
        return tuple(OmegaConf.load(path)) if path.is_file() else ()

    @property
    def study(self) -> str:
        return str(self.config.study.name)

    @property
    def scale(self) -> str:
        return str(self.config.scale.name)

    @property
    def seed(self) -> int:
        return int(self.config.seed)

    @property
    def group(self) -> str:
        """The overrides but the seed, as written: ``study=toy scale=smoke``."""
        return " ".join(grouping(self.overrides)) or "(defaults)"

    @property
    def complete(self) -> bool:
        return (self.folder / "results.csv").is_file()

    @cached_property
    def results(self) -> pd.DataFrame:
        return pd.read_csv(self.folder / "results.csv", dtype=str, keep_default_na=False)


def job_dirs(sweep_dir: str | os.PathLike) -> list[Path]:
    """The sweep's job folders, in Hydra's job order (``<num>_<study>_<overrides>``)."""
    jobs = [d for d in Path(sweep_dir).iterdir() if (d / ".hydra" / "config.yaml").is_file()]

    def number(d: Path):
        head = d.name.split("_", 1)[0]
        return (int(head), d.name) if head.isdigit() else (math.inf, d.name)

    return sorted(jobs, key=number)


def load_runs(sweep_dir: str | os.PathLike) -> list[Run]:
    return [Run(d) for d in job_dirs(sweep_dir)]


def values(runs: list[Run]) -> pd.DataFrame:
    """Long table of every complete run's numeric results.

    Columns: study, group, run (folder name), seed, quantity, paper, value; rows whose
    value (``reproduced``, or ``value`` for own data) is not a finite number, or names a
    trajectory (``NAMES``), are left out.
    """
    frames = []
    for run in runs:
        if not run.complete:
            continue
        table = run.results
        value = pd.to_numeric(table[value_column(table)], errors="coerce")
        keep = np.isfinite(value.to_numpy(dtype=float)) & ~table["quantity"].isin(NAMES)
        frames.append(pd.DataFrame({
            "study": run.study, "group": run.group, "run": run.folder.name,
            "seed": run.seed, "quantity": table["quantity"][keep],
            "paper": table["paper"][keep], "value": value[keep]}))
    if not frames:
        return pd.DataFrame(columns=["study", "group", "run", "seed", "quantity", "paper",
                                     "value"])
    return pd.concat(frames, ignore_index=True)


def t_interval(x: np.ndarray, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Student-t interval of the mean of ``x``; NaNs for fewer than two values."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return math.nan, math.nan
    half = stats.t.ppf(0.5 + confidence / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size)
    return float(x.mean() - half), float(x.mean() + half)


def _paper(column: pd.Series) -> str:
    """The paper's value once (several only if the runs disagree, joined by ``|``)."""
    return " | ".join(dict.fromkeys(v for v in column if v != ""))


def summarize(long: pd.DataFrame) -> pd.DataFrame:
    """One row per (group, quantity), in the order of the runs and their results."""
    rows = []
    for (study, group), part in long.groupby(["study", "group"], sort=False):
        for quantity, rows_q in part.groupby("quantity", sort=False):
            x = rows_q["value"].to_numpy(dtype=float)
            low, high = t_interval(x) if has_interval(quantity) else (math.nan, math.nan)
            rows.append({
                "study": study, "group": group, "quantity": quantity,
                "paper": _paper(rows_q["paper"]), "n": x.size, "mean": x.mean(),
                "std": x.std(ddof=1) if x.size > 1 else math.nan,
                "median": float(np.median(x)), "min": x.min(), "max": x.max(),
                "holds": f"{int(np.sum(x == 1))}/{x.size}" if is_binary(quantity) else "",
                "t95_low": low, "t95_high": high})
    return pd.DataFrame(rows, columns=list(COLUMNS))


def write_summary(summary: pd.DataFrame, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        summary.to_csv(tmp, index=False)


def swept_keys(groups: list[tuple[str, ...]]) -> list[str]:
    """Override keys (``study`` aside) whose value differs between the groups.

    A group that does not override a key counts as a value of its own (the default).
    """
    parsed = [{override_key(o): override_value(o) for o in g} for g in groups]
    keys = dict.fromkeys(k for p in parsed for k in p if k != "study")
    return [k for k in keys if len({p.get(k) for p in parsed}) > 1]
