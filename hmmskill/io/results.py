"""The results table every study writes: one row per reported quantity."""

from __future__ import annotations

import os

import pandas as pd

from .atomic import atomic_path

#: the column of a study's own numbers: ``reproduced`` beside a paper's, ``value`` for a
#: user's own data, where there is nothing to reproduce
VALUE_COLUMNS = ("reproduced", "value")


def value_column(frame: pd.DataFrame) -> str:
    """Which of ``VALUE_COLUMNS`` a results table holds its numbers in."""
    found = [c for c in VALUE_COLUMNS if c in frame.columns]
    if len(found) != 1:
        raise ValueError(f"a results table has one of the columns {VALUE_COLUMNS}, got "
                         f"{list(frame.columns)}")
    return found[0]


class ResultTable:
    """Rows of (quantity, paper, value, note); ``paper`` empty where it printed none.
    ``value_column`` names the value column (``VALUE_COLUMNS``)."""

    def __init__(self, value_column: str = "reproduced") -> None:
        if value_column not in VALUE_COLUMNS:
            raise ValueError(f"value_column must be one of {VALUE_COLUMNS}, got "
                             f"{value_column!r}")
        self.value_column = value_column
        self._rows: list[dict] = []

    def add(self, quantity: str, value, paper=None, note: str = "") -> None:
        if any(row["quantity"] == quantity for row in self._rows):
            raise ValueError(f"quantity {quantity!r} is reported twice")
        self._rows.append({"quantity": quantity, "paper": "" if paper is None else paper,
                           self.value_column: value, "note": note})

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self._rows, columns=["quantity", "paper", self.value_column,
                                                 "note"])

    def write(self, path: str | os.PathLike) -> None:
        with atomic_path(path) as tmp:
            self.to_frame().to_csv(tmp, index=False)

    def __len__(self) -> int:
        return len(self._rows)
