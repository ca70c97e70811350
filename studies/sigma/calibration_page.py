"""The error-rate and power tables of ``docs/trust_sigma.md``, written by ``python -m
studies.docs`` from the committed ``study=calibration`` runs
(``docs/results/calibration_seed0/``: each family's ``results.csv``, and
``sweep.json`` with the command and commit)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .._app.markdown import table

VALUE = "reproduced"  # the results' value column of a study of our own worlds
TEST_NAMES = {"hmm": "HMM test (validate's)", "hmm_paper": "HMM test, paper's encoding",
              "energy": "energy distance (hyppo)", "classifier": "classifier (C2ST)"}


def read(folder: Path) -> pd.DataFrame:
    """Every family's rows of the committed runs, as (kind, family, change, test, share,
    low, high, note)."""
    rows = []
    for path in sorted(folder.glob("*/results.csv")):
        frame = pd.read_csv(path, keep_default_na=False, dtype=str).set_index("quantity")
        for quantity, row in frame.iterrows():
            parts = quantity.split("/")
            if parts[0] not in ("error_rate", "power") or parts[-1].startswith("ci_"):
                continue
            family, test = parts[1], parts[-1]
            change = "none" if parts[0] == "error_rate" else parts[2]
            rows.append({"family": family, "change": change, "test": test,
                         "share": float(row[VALUE]),
                         "low": float(frame.loc[f"{quantity}/ci_low", VALUE]),
                         "high": float(frame.loc[f"{quantity}/ci_high", VALUE]),
                         "part": row["note"].rsplit("; ", 1)[-1],
                         "count": row["note"].split(" comparisons")[0]})
    if not rows:
        raise FileNotFoundError(f"{folder}: no calibration runs (*/results.csv)")
    return pd.DataFrame(rows)


def _cell(row) -> str:
    return f"{row.share:.2f} [{row.low:.2f}, {row.high:.2f}]"


def error_table(rows: pd.DataFrame) -> list[str]:
    """Each test's false "differs" rate per family, with its Wilson interval."""
    null = rows[rows["change"] == "none"]
    tests = list(dict.fromkeys(null["test"]))
    body = []
    for family, part in null.groupby("family", sort=False):
        cells = {r.test: _cell(r) for r in part.itertuples()}
        body.append([f"{family} ({part['part'].iloc[0]}, {part['count'].iloc[0]})",
                     *(cells.get(t, "") for t in tests)])
    return table(["family (its role, comparisons)", *(TEST_NAMES.get(t, t) for t in tests)],
                 body)


def power_table(rows: pd.DataFrame) -> list[str]:
    """Each test's power per family and change, with its Wilson interval."""
    power = rows[rows["change"] != "none"]
    tests = list(dict.fromkeys(power["test"]))
    body = []
    for (family, change), part in power.groupby(["family", "change"], sort=False):
        cells = {r.test: _cell(r) for r in part.itertuples()}
        body.append([family, change, *(cells.get(t, "") for t in tests)])
    return table(["family", "change", *(TEST_NAMES.get(t, t) for t in tests)], body)


def summary(rows: pd.DataFrame, band=(0.02, 0.08), goal: float = 0.9) -> str:
    """Per test: in how many families the error rate is within ``band``, against how
    many changes its power reaches ``goal``, and against how many it is the best or
    tied with the best test."""
    null, power = rows[rows["change"] == "none"], rows[rows["change"] != "none"]
    best = power.groupby(["family", "change"])["share"].transform("max")
    parts = []
    for test in dict.fromkeys(rows["test"]):
        mine, cases = null[null["test"] == test], power[power["test"] == test]
        in_band = mine["share"].between(*band).sum()
        top = (cases["share"] >= best[cases.index] - 1e-12).sum()
        parts.append(f"{TEST_NAMES.get(test, test)}: error rate within {band[0]:g}-"
                     f"{band[1]:g} in {in_band} of {len(mine)} families; power >= "
                     f"{goal:g} in {(cases['share'] >= goal).sum()} of {len(cases)} "
                     f"(family, change) cases; the most powerful (or tied) in {top}")
    return "; ".join(parts) + "."


def extended(path: Path) -> str:
    """The sentence on a family's null comparisons extended (the same draws, more of
    them): each test's rate with its interval."""
    frame = pd.read_csv(path, keep_default_na=False, dtype=str).set_index("quantity")
    parts = []
    for quantity, row in frame.iterrows():
        if quantity.startswith("error_rate/") and not quantity.endswith(("ci_low", "ci_high")):
            _, family, test = quantity.split("/")
            parts.append(f"{TEST_NAMES.get(test, test)} {row['note'].split(' comparisons')[0]}"
                         f" ({float(row[VALUE]):.3f} [{float(frame.loc[quantity + '/ci_low', VALUE]):.3f}, "
                         f"{float(frame.loc[quantity + '/ci_high', VALUE]):.3f}])")
    return (f"The {family} family's null comparisons extended to more draws (the first "
            f"200 are the table's; `docs/results/{path.parent.name}/`): "
            + "; ".join(parts) + ".")


def calibration(folder: Path, meta: dict, more: Path | None = None) -> list[str]:
    rows = read(folder)
    return [f"`{meta['command']}` at {meta['commit']} on {meta['date']} "
            f"({meta['time']}; every run in `docs/results/{folder.name}/`). "
            "A share with its Wilson 95% interval.", "",
            "False \"differs\" at alpha 0.05 (two disjoint sets of one process):", "",
            *error_table(rows), "",
            "Power at alpha 0.05 (the second set changed):", "",
            *power_table(rows), "", summary(rows),
            *(["", extended(more)] if more is not None and more.exists() else [])]


def calibration_line(folder: Path, band=(0.02, 0.08), goal: float = 0.9) -> str:
    """The README's sentence on the test's measured error rate and power."""
    rows = read(folder)
    mine = rows[rows["test"] == "hmm"]
    null, power = mine[mine["change"] == "none"], mine[mine["change"] != "none"]
    weak = power[power["share"] < goal]
    return (f"Measured by `study=calibration` on {len(null)} families of recordings "
            f"(`docs/trust_sigma.md`): the test's false \"differs\" rate at alpha 0.05 is "
            f"{null['share'].min():.2f}-{null['share'].max():.2f} (within {band[0]:g}-"
            f"{band[1]:g} in {null['share'].between(*band).sum()} of {len(null)}); its "
            f"power at 20 against 20 recordings is >= {goal:g} against {len(power) - len(weak)}"
            f" of {len(power)} (family, change) cases"
            + (f", below it against {', '.join(f'{r.change} ({r.family}, {r.share:.2f})' for r in weak.itertuples())}"
               if len(weak) else "") + ".")
