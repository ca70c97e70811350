"""The measured parts of ``docs/trust_sigma.md``, written by ``python -m studies.docs``
from committed runs: the toy's interval coverage (``docs/results/toy_coverage_seed0.csv``)
and the sensitivity and measures studies at paper scale on three seeds
(``docs/results/trust_sigma_seeds0-2/``: each job's ``results.csv``, and ``sweep.json``
with the command, commit and machine), so that the page's every number is a run's."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from .._app.markdown import table

FINDINGS = {
    "styles_far_apart": "the styles are far apart (both cross terms < 0.5)",
    "models_closer_to_own_driver": "each model is closer to its own driver",
    "calm_model_closer_than_sharp": "the calm driver's model is the closer one",
    "oliver_model_below_fresh_interval": "Oliver's model below his fresh drive's interval",
    "stan_model_below_fresh_interval": "Stan's model below his fresh drive's interval",
    "toy_order_model2>model3>model1": "toy: sigma orders model 2 > 3 > 1",
    "toy_symmetric_order_model2>model3>model1": "toy: symmetric sigma orders 2 > 3 > 1",
    "toy_model1_lowest": "toy: model 1 lowest",
    "toy_model3_below_fresh_interval": "toy: model 3 below the fresh run's interval",
}
CELLS = {  # sensitivity cell -> what it is: the compared sequence, the HMM's source
    "driving/oliver_model/oliver": "Oliver's model, Oliver's HMM",
    "driving/stan_model/stan": "Stan's model, Stan's HMM",
    "driving/oliver_fresh/oliver": "Oliver's fresh drive, Oliver's HMM",
    "driving/stan_fresh/stan": "Stan's fresh drive, Stan's HMM",
    "driving/stan/oliver": "Stan, Oliver's HMM",
    "driving/oliver/stan": "Oliver, Stan's HMM",
    "toy/system_fresh/system": "toy: a fresh system run, the system's HMM",
    "toy/model1/system": "toy: model 1, the system's HMM",
    "toy/model2/system": "toy: model 2, the system's HMM",
    "toy/model3/system": "toy: model 3, the system's HMM",
}
MEASURES = {"sigma": "sigma (Eq. 7)", "symmetric": "symmetric", "loglik": "log-lik",
            "juang_rabiner": "Juang-Rabiner", "jensen_shannon": "Jensen-Shannon",
            "rms": "paired RMS"}
SIMILARITIES = ("sigma", "symmetric", "loglik")  # larger is closer; the rest: distances
COVERAGE_SETS = {"system_fresh": "the system, fresh run", "model1": "model 1",
                 "model2": "model 2", "model3": "model 3"}
COVERAGE_METHODS = {"independent": "independent pieces", "block": "blocks",
                    "recording": "whole runs"}
COVERAGE_SOURCE_TERMS = {"": "in sample", "/held_out_source": "held out",  # row infix
                         "/expanded/held_out_source": "held out, expanded interval"}
CI = re.compile(r"CI \[([-0-9.e+]+), ([-0-9.e+]+)\]")


def read(path: Path) -> pd.DataFrame:
    """A results.csv as text, indexed by quantity."""
    return pd.read_csv(path, keep_default_na=False, dtype=str).set_index("quantity")


def runs(folder: Path, study: str) -> dict[int, pd.DataFrame]:
    """Every committed seed's results of ``study``: {seed: frame}."""
    found = {int(p.stem.rsplit("_seed", 1)[1]): read(p)
             for p in folder.glob(f"{study}_seed*.csv")}
    return dict(sorted(found.items()))


def value(frame: pd.DataFrame, quantity: str) -> float:
    return float(frame.loc[quantity, "reproduced"])


def coverage(frame: pd.DataFrame) -> list[str]:
    """The toy's coverage table: development and held-out halves per set, source term
    (``COVERAGE_SOURCE_TERMS``) and method, and per source term how many held-out
    cells reach the goal."""
    note = frame.loc["coverage/system_fresh/block/held_out", "note"]
    runs_per_half = re.search(r"share of (\d+) runs", note).group(1)
    held_note = frame.loc["coverage/system_fresh/block/held_out_source/held_out", "note"]
    split = re.search(r"on (\d+) of its (\d+) runs, held out of the codebook's and HMM's "
                      r"training on the other (\d+)", held_note)
    held_out_runs, n_runs, train_runs = split.groups()

    def row(name: str, method: str, term: str, half: str) -> str:
        return f"coverage/{name}/{method}{term}/{half}"

    rows = [[label, term_label,
             *[" / ".join(f"{value(frame, row(name, m, term, half)):.2f}"
                          for half in ("development", "held_out"))
               for m in COVERAGE_METHODS]]
            for name, label in COVERAGE_SETS.items()
            for term, term_label in COVERAGE_SOURCE_TERMS.items()]
    goal = []
    for term, term_label in COVERAGE_SOURCE_TERMS.items():
        held = [value(frame, row(n, m, term, "held_out")) for n in COVERAGE_SETS
                for m in COVERAGE_METHODS]
        within = sum(0.90 <= h <= 0.98 for h in held)
        goal.append(f"source term {term_label}, {within} of {len(held)} "
                    f"(range {min(held):.2f}-{max(held):.2f})")
    return [*table(["compared set", "source term",
                    *[f"{label}, development / held out"
                      for label in COVERAGE_METHODS.values()]], rows), "",
            f"Runs per half: {runs_per_half}. Source term held out: the codebook and HMM "
            f"trained on {train_runs} of the source's {n_runs} runs, drawn at random in "
            f"each replication, the source's term on the other {held_out_runs}.",
            f"Held-out cells within the goal of 90-98%: {'; '.join(goal)}."]


def _holds(note: str) -> tuple[int, int]:
    k, n = re.search(r"(\d+) of (\d+)$", note).groups()
    return int(k), int(n)


def choices(frame: pd.DataFrame) -> list[str]:
    """The choices the run moved, in its order (each has a ``finding/<choice>/...`` row)."""
    first = next(iter(FINDINGS))
    return [q.split("/")[1] for q in frame.index
            if q.startswith("finding/") and q.endswith(f"/{first}")]


def findings(seeds: dict[int, pd.DataFrame]) -> list[str]:
    """Per finding and choice, at how many of the choice's settings it held, per seed;
    and in how many seeds it held at every setting of every choice."""
    moved = choices(next(iter(seeds.values())))
    rows = []
    for finding, label in FINDINGS.items():
        counts = {s: [_holds(f.loc[f"finding/{c}/{finding}", "note"]) for c in moved]
                  for s, f in seeds.items()}
        cells = [f"{' / '.join(str(counts[s][j][0]) for s in seeds)} of "
                 f"{counts[next(iter(seeds))][j][1]}" for j in range(len(moved))]
        everywhere = sum(all(k == n for k, n in c) for c in counts.values())
        rows.append([label, *cells, f"**{everywhere} of {len(seeds)}**"])
    seeds_text = ", ".join(map(str, seeds))
    return [f"At how many settings of each choice a finding holds, seeds {seeds_text} "
            "(one choice moved at a time, the others at the paper's setting):", "",
            *table(["finding", *moved, "at every setting, seeds"], rows)]


def sigma_ranges(seeds: dict[int, pd.DataFrame]) -> list[str]:
    """Each cell's sigma at the paper's setting (init 0) and its range over every
    setting of every choice, per seed; the fresh drives' intervals at the paper's."""
    rows = []
    for cell, label in CELLS.items():
        per_seed = []
        for frame in seeds.values():
            values = [value(frame, q) for q in frame.index
                      if q.startswith("sensitivity/") and q.endswith(f"/{cell}")
                      and "/symmetric/" not in q and "/budget/" not in q]
            at_paper = value(frame, f"sensitivity/init/0/{cell}")
            per_seed.append(f"**{at_paper:.2f}** [{min(values):.2f}, {max(values):.2f}]")
        rows.append([label, *per_seed])
    intervals = []
    for name in ("oliver", "stan"):
        spans = [CI.search(f.loc[f"sensitivity/init/0/driving/{name}_fresh/{name}", "note"])
                 .groups() for f in seeds.values()]
        intervals.append(f"{name.title()}'s {', '.join(f'[{a}, {b}]' for a, b in spans)}")
    return ["sigma of a sequence under an HMM, per seed: bold at the paper's setting, in "
            "brackets the range over every setting of every choice:", "",
            *table(["cell", *[f"seed {s}" for s in seeds]], rows), "",
            "The fresh drives' 95% bootstrap intervals at the paper's setting, seed by "
            f"seed: {'; '.join(intervals)}."]


def spread(seeds: dict[int, pd.DataFrame]) -> list[str]:
    """Training spread (random starts) against data spread (bootstrap width)."""
    parts, starts = [], set()
    for seed, frame in seeds.items():
        ratios = {}
        for q in frame.index:
            if q.startswith("spread/") and q.endswith("/training"):
                cell = q[len("spread/"):-len("/training")]
                data = value(frame, f"spread/{cell}/data")
                starts.add(re.search(r"over (\d+) random starts", frame.loc[q, "note"]).group(1))
                ratios[cell] = value(frame, q) / data if data > 0 else float("inf")
        big = sorted(c for c, r in ratios.items() if r >= 0.5)
        parts.append(f"seed {seed}: median {pd.Series(ratios).median():.2f}, "
                     f"at 0.5 or more for {len(big)} of {len(ratios)} cells"
                     + (f" ({', '.join(f'`{c}`' for c in big)})" if big else ""))
    return [f"Training spread (sigma's range over {'/'.join(sorted(starts))} random starts of "
            "the HMMs) over data "
            f"spread (its bootstrap interval's width), at the paper's setting: "
            f"{'; '.join(parts)}."]


def validity(seeds: dict[int, pd.DataFrame]) -> list[str]:
    """Spearman of every measure with the known degradation, per family and seed."""
    first = next(iter(seeds.values()))
    families = [q.split("/", 2)[2] for q in first.index
                if q.startswith("spearman/sigma/") and q.count("/") == 3]
    rows = []
    for family in families:
        world, name = family.split("/")
        cells = []
        for m in MEASURES:
            rho = [value(f, f"spearman/{m}/{family}") for f in seeds.values()]
            mono = sum(value(f, f"monotone/{m}/{family}") == 1 for f in seeds.values())
            text = f"{' / '.join(f'{r:+.1f}' for r in rho)} ({mono})"
            cells.append(f"**{text}**" if all(r < 0 for r in rho) else text)
        rows.append([f"{'toy' if world == 'toy' else world.title()}, "
                     f"{name.replace('_', ' ')}", *cells])
    rows.append(["mean Spearman", *[" / ".join(f"{value(f, f'spearman/{m}/mean'):.2f}"
                                               for f in seeds.values()) for m in MEASURES]])
    rows.append([f"monotone families (of {len(families)})",
                 *[" / ".join(str(sum(value(f, f"monotone/{m}/{fam}") == 1
                                      for fam in families)) for f in seeds.values())
                   for m in MEASURES]])
    rows.append(["held-out accuracy, mean",
                 *[" / ".join(f"{value(f, f'accuracy/{m}/mean'):.2f}" for f in seeds.values())
                   if f"accuracy/{m}/mean" in first.index else "-" for m in MEASURES]])
    return [f"Spearman of each measure with the known degradation over its levels "
            f"(similarities negated, so +1 is perfect), seeds "
            f"{' / '.join(map(str, seeds))}, in brackets the number of seeds in which it "
            "is strictly monotone; bold: against the truth in every seed. Held-out "
            "accuracy: naming which level produced a held-out recording by the nearest "
            "level under the measure (chance 1 in 6):", "",
            *table(["family", *MEASURES.values()], rows)]


def _own_range(frame: pd.DataFrame, driver: str, measure: str) -> tuple[float, float]:
    """The driver's own drives under the measure: the rerun and each family's level 0."""
    level0 = {}
    for q in frame.index:
        parts = q.split("/")
        if q.startswith(f"measure/{driver}/") and parts[-1] == measure:
            level0.setdefault(parts[2], value(frame, q))  # a family's first level
    own = [value(frame, f"compare/{driver}_rerun/{measure}"), *level0.values()]
    return min(own), max(own)


def learned_models(seeds: dict[int, pd.DataFrame]) -> list[str]:
    """Each learned model against its driver's own range, measure by measure."""
    rows = []
    for m, label in MEASURES.items():
        cells = []
        for driver in ("oliver", "stan"):
            outside, shown = 0, []
            for frame in seeds.values():
                low, high = _own_range(frame, driver, m)
                v = value(frame, f"compare/{driver}_model/{m}")
                outside += not low <= v <= high
                shown.append(f"{v:.3g} [{low:.3g}, {high:.3g}]")
            cells.append(f"{' / '.join(shown)}: **{outside} of {len(seeds)}**")
        rows.append([label, *cells])
    return ["Each learned model on its test road (`compare/<driver>_model/*`) against its "
            "driver's own range: his rerun on that road with other motor noise and his "
            "drives at each family's level 0 (another road), seeds "
            f"{' / '.join(map(str, seeds))}; bold: in how many seeds the model falls "
            "outside the range:", "",
            *table(["measure", "Oliver's model (his range)", "Stan's model (his range)"],
                   rows)]


def sections(coverage_frame: pd.DataFrame, folder: Path, meta: dict) -> dict[str, list[str]]:
    """Each marked section of the page: its name -> its lines."""
    sensitivity, measures = runs(folder, "sensitivity"), runs(folder, "measures")
    run = (f"`{meta['command']}` at {meta['commit']} on {meta['date']}: {meta['machine']}. "
           "Each job's `results.csv` is in `docs/results/trust_sigma_seeds0-2/`.")
    return {"coverage": coverage(coverage_frame),
            "sensitivity": [f"Measured by {run}", "", *findings(sensitivity), "",
                            *sigma_ranges(sensitivity), "", *spread(sensitivity)],
            "validity": ["Measured by the same sweep as the sensitivity tables above.", "",
                         *validity(measures), "",
                         *learned_models(measures)]}
