"""The example of ``docs/own_data.md``, written by ``python -m studies.docs`` from the
committed runs of ``study=validate`` on the example files
(``docs/results/validate_examples_seeds0-4/``: each seed's ``results.csv`` and
``sweep.json``): seed 0's table, and each set's verdicts over the seeds."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd

from .._app.markdown import table
from .data import SOURCE

HELDOUT = "source_heldout"


def runs(folder: Path) -> dict[int, pd.DataFrame]:
    """Every committed seed's results: {seed: frame indexed by quantity}."""
    found = {int(p.stem.rsplit("_seed", 1)[1]):
             pd.read_csv(p, keep_default_na=False, dtype=str).set_index("quantity")
             for p in folder.glob("validate_seed*.csv")}
    return dict(sorted(found.items()))


def _bounds(frame: pd.DataFrame, quantity: str) -> str:
    low, high = (float(frame.loc[f"{quantity}/ci_{end}", "value"]) for end in ("low", "high"))
    return f"[{low:.2f}, {high:.2f}]"


def _interval(frame: pd.DataFrame, quantity: str) -> str:
    return f"{float(frame.loc[quantity, 'value']):.2f} {_bounds(frame, quantity)}"


def compared_sets(frame: pd.DataFrame) -> list[str]:
    return [q.split("/", 1)[1] for q in frame.index if q.startswith("verdict/")]


def example_table(frame: pd.DataFrame) -> list[str]:
    """One run's sigma, symmetric sigma and verdict per set, the noise floor first."""
    source = f"1 by definition {_bounds(frame, f'sigma/{SOURCE}')}"
    rows = [["source (the demos themselves)", source, "", ""],
            ["source, held-out half (the noise floor)", _interval(frame, f"sigma/{HELDOUT}"),
             _interval(frame, f"symmetric/{HELDOUT}"), ""]]
    for name in compared_sets(frame):
        rows.append([name, _interval(frame, f"sigma/{name}"),
                     _interval(frame, f"symmetric/{name}")
                     if f"symmetric/{name}" in frame.index else "",
                     frame.loc[f"verdict/{name}", "value"]])
    return table(["validate", "one-sided sigma (95% CI)", "symmetric (95% CI)", "verdict"],
                 rows)


def verdicts(seeds: dict[int, pd.DataFrame]) -> str:
    """How often each set got each verdict, and where the minority ones fell."""
    parts = []
    for name in compared_sets(next(iter(seeds.values()))):
        said = {s: f.loc[f"verdict/{name}", "value"].split(":")[0]  # the verdict's head
                for s, f in seeds.items()}
        counts = Counter(said.values()).most_common()
        (usual, k), others = counts[0], counts[1:]
        text = f"{name}: \"{usual}\" in {k} of {len(seeds)}"
        for verdict, _ in others:
            where = [s for s, v in said.items() if v == verdict]
            floors = ", ".join(f"seed {s}'s held-out interval "
                               f"{_bounds(seeds[s], f'sigma/{HELDOUT}')}" for s in where)
            text += f", \"{verdict}\" in {len(where)} ({floors})"
        differs = sum("differs" in f.loc[f"verdict/{name}", "value"] for f in seeds.values())
        parts.append(text + f"; it differs from the source in {differs} of {len(seeds)}")
    return (f"Over seeds {', '.join(map(str, seeds))}: " + "; ".join(parts) + ".")


def example(folder: Path, meta: dict) -> list[str]:
    seeds = runs(folder)
    return [f"On the example files (seed {next(iter(seeds))}; `{meta['command']}` at "
            f"{meta['commit']} on {meta['date']}, every run in "
            "`docs/results/validate_examples_seeds0-4/`):", "",
            *example_table(next(iter(seeds.values()))), "", verdicts(seeds)]
