"""The examples of ``docs/own_data.md`` and the README's, written by ``python -m
studies.docs`` from committed runs of ``study=validate`` (a folder of each seed's
``results.csv`` as ``validate_seed<k>.csv`` and the sweep's ``sweep.json``): on the
example files, seed 0's test per compared set, the test's power on the source and the
verdicts over the seeds; on the reach case, the same beside each set's truth
(``hmmskill.examples.REACH_CASE``) and how often the verdict was true."""

from __future__ import annotations

import json
import re
from collections import Counter
from pathlib import Path

import pandas as pd

from hmmskill.examples import REACH_CASE

from .._app.markdown import cell, table
from .data import SOURCE

#: a power row's note, as study=validate writes it
POWER_NOTE = re.compile(r"(?P<what>.+?): 'differs' at alpha (?P<alpha>\S+) in (?P<k>\d+) "
                        r"of (?P<n>\d+) tests of (?P<a>\d+) source recordings against "
                        r"(?P<b>\d+) others")


def runs(folder: Path) -> dict[int, pd.DataFrame]:
    """Every committed seed's results: {seed: frame indexed by quantity}."""
    found = {int(p.stem.rsplit("_seed", 1)[1]):
             pd.read_csv(p, keep_default_na=False, dtype=str).set_index("quantity")
             for p in folder.glob("validate_seed*.csv")}
    return dict(sorted(found.items()))


def _value(frame: pd.DataFrame, quantity: str) -> float:
    return float(frame.loc[quantity, "value"])


def _bounds(frame: pd.DataFrame, quantity: str, ends=("ci_low", "ci_high")) -> str:
    if f"{quantity}/{ends[0]}" not in frame.index:
        return ""
    low, high = (_value(frame, f"{quantity}/{end}") for end in ends)
    return f"[{low:.2f}, {high:.2f}]"


def _interval(frame: pd.DataFrame, quantity: str) -> str:
    """``value [low, high]``, or nothing for a row the run did not write."""
    if quantity not in frame.index:
        return ""
    return f"{_value(frame, quantity):.2f} {_bounds(frame, quantity)}"


def compared_sets(frame: pd.DataFrame) -> list[str]:
    return [q.split("/", 1)[1] for q in frame.index if q.startswith("verdict/")]


def said(frame: pd.DataFrame, name: str) -> str:
    """The verdict's first word: differs, indistinguishable, or too (few)."""
    return frame.loc[f"verdict/{name}", "value"].split(" ", 1)[0]


def _p(frame: pd.DataFrame, name: str) -> str:
    quantity = f"p_value/{name}"
    return f"{_value(frame, quantity):.3g}" if quantity in frame.index else ""


def set_table(frame: pd.DataFrame, extra: dict[str, dict[str, str]] | None = None
              ) -> list[str]:
    """One run's test per compared set beside the paper's in-sample sigma; ``extra``:
    more columns (header -> set -> cell)."""
    extra = extra or {}
    pct = frame.loc[f"sigma/{SOURCE}/ci_low", "note"].split(" ", 1)[0]
    rows = [[name, _p(frame, name), _interval(frame, f"effect/{name}"),
             _bounds(frame, f"effect/{name}", ("null_low", "null_high")),
             _interval(frame, f"sigma/{name}"),
             cell(frame.loc[f"verdict/{name}", "value"]),
             *(column[name] for column in extra.values())]
            for name in compared_sets(frame)]
    return table(["set", "p-value", f"held-out symmetric sigma ({pct} CI)",
                  "one process gives", f"paper's sigma, in-sample ({pct} CI)", "verdict",
                  *extra], rows)


def power_table(frame: pd.DataFrame) -> list[str]:
    """The test's power against each standard change of held-out source recordings,
    the error rate (no change) first."""
    changes = sorted((q for q in frame.index if q.startswith("power/")),
                     key=lambda q: q != "power/none")
    if not changes:
        return ["The test's power on this source was not measured."]
    notes = {q: POWER_NOTE.match(frame.loc[q, "note"]) for q in changes}
    first = notes[changes[0]]
    return [f"The test's power on this source: the share of {first['n']} tests of "
            f"{first['a']} of its recordings against {first['b']} others that say "
            f"\"differs\" at alpha {first['alpha']}, the others changed as the row says:",
            "",
            *table(["change", "\"differs\"", "power"],
                   [[cell(notes[q]["what"]), f"{notes[q]['k']} of {notes[q]['n']}",
                     f"{_value(frame, q):.2f}"] for q in changes])]


def _seeds(seeds: dict) -> str:
    """The seeds as a range when they are one, else listed."""
    first, last = min(seeds), max(seeds)
    if list(seeds) == list(range(first, last + 1)):
        return f"{first}-{last}"
    return ", ".join(map(str, seeds))


def verdicts(seeds: dict[int, pd.DataFrame]) -> str:
    """How often each set got each verdict over the seeds (naming the seeds of any but
    the unanimous one), with its p-values' range."""
    parts = []
    for name in compared_sets(next(iter(seeds.values()))):
        words = {s: said(f, name) for s, f in seeds.items()}
        counts = []
        for word, k in Counter(words.values()).most_common():
            where = [str(s) for s, w in words.items() if w == word]
            counts.append(f"\"{word}\" in {k} of {len(seeds)}"
                          + ("" if k == len(seeds) else f" (seed {', '.join(where)})"))
        p = [_value(f, f"p_value/{name}") for f in seeds.values()
             if f"p_value/{name}" in f.index]
        span = f" (p from {min(p):.3g} to {max(p):.3g})" if p else ""
        parts.append(f"{name}: {', '.join(counts)}{span}")
    return f"Over seeds {_seeds(seeds)}: " + "; ".join(parts) + "."


def true_counts(seeds: dict[int, pd.DataFrame]) -> dict[str, int]:
    """In how many seeds each reach set's verdict was its truth (``REACH_CASE``)."""
    names = compared_sets(next(iter(seeds.values())))
    return {n: sum(said(f, n) == REACH_CASE[n][1] for f in seeds.values()) for n in names}


def _true_total(seeds: dict[int, pd.DataFrame]) -> str:
    right = true_counts(seeds)
    return (f"Over seeds {_seeds(seeds)}, {sum(right.values())} of "
            f"{len(right) * len(seeds)} verdicts are true")


def _made(folder: Path) -> str:
    meta = json.loads((folder / "sweep.json").read_text())
    return (f"`{meta['before']}`, then `{meta['command']}` at {meta['commit']} on "
            f"{meta['date']}; every run in `docs/results/{folder.name}/`")


def times(path: Path) -> list[str]:
    """How long validate takes, from the committed timings (``validate_times.csv``)."""
    frame = pd.read_csv(path)
    return [f"Measured on 2 cores (`docs/results/{path.name}`, at "
            f"{', '.join(dict.fromkeys(frame['commit']))}):", "",
            *table(["case", "wall clock", "peak memory", "load average before"],
                   [[r.case, f"{r.wall_s:.0f} s", f"{r.peak_rss_mib:.0f} MiB",
                     f"{r.load_average_before:g}"] for r in frame.itertuples()])]


def sections(example_runs: Path, reach_runs: Path,
             timings: Path | None = None) -> dict[str, list[str]]:
    """The page's generated blocks: {marker name: lines} (``timings``: the committed
    ``validate_times.csv``, for the block of validate's times)."""
    example, reaches = runs(example_runs), runs(reach_runs)
    (seed, first), reach = next(iter(example.items())), next(iter(reaches.values()))
    columns = {"truth": {n: REACH_CASE[n][1] for n in compared_sets(reach)},
               f"true in seeds {_seeds(reaches)}": {
                   n: f"{k} of {len(reaches)}" for n, k in true_counts(reaches).items()}}
    return {
        "example": [f"On the example files (seed {seed}; {_made(example_runs)}):", "",
                    *set_table(first), "", *power_table(first), "", verdicts(example)],
        "reaches": [f"On the reach case (seed {next(iter(reaches))}; "
                    f"{_made(reach_runs)}):", "", *set_table(reach, columns), "",
                    *power_table(reach), "", _true_total(reaches) + "."],
        **({"validate-times": times(timings)} if timings is not None else {})}


def readme(example_runs: Path, reach_runs: Path) -> list[str]:
    """The README's glimpse: the example's verdicts, and those of the reach case's sets
    that are the source's own process, with the blind spots their verdicts name."""
    (seed, frame), reaches = next(iter(runs(example_runs).items())), runs(reach_runs)
    reach = next(iter(reaches.values()))
    same = [n for n in compared_sets(reach) if REACH_CASE[n][1] == "indistinguishable"]

    def lines(frame, names):
        return [f"- `{n}`: {frame.loc[f'verdict/{n}', 'value']}" for n in names]

    return [f"What it says on the example files (seed {seed}, "
            f"`docs/results/{example_runs.name}/`):", "",
            *lines(frame, compared_sets(frame)), "",
            "and on the reach case (`examples/reaches/`), of a fresh sample of the "
            "source's process:", "", *lines(reach, same), "",
            f"{_true_total(reaches)} on the reach case (`docs/own_data.md`)."]
