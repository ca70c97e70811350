"""The results table every study writes: one row per reported quantity."""

from __future__ import annotations

import os

import pandas as pd

from .atomic import atomic_path

COLUMNS = ("quantity", "paper", "reproduced", "note")


class ResultTable:
    """Rows of (quantity, paper, reproduced, note); ``paper`` empty where it printed none."""

    def __init__(self) -> None:
        self._rows: list[dict] = []

    def add(self, quantity: str, reproduced, paper=None, note: str = "") -> None:
        if any(row["quantity"] == quantity for row in self._rows):
            raise ValueError(f"quantity {quantity!r} is reported twice")
        self._rows.append({"quantity": quantity, "paper": "" if paper is None else paper,
                           "reproduced": reproduced, "note": note})

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame(self._rows, columns=list(COLUMNS))

    def write(self, path: str | os.PathLike) -> None:
        with atomic_path(path) as tmp:
            self.to_frame().to_csv(tmp, index=False)

    def __len__(self) -> int:
        return len(self._rows)
