"""``python -m studies.docs``: every page with measured numbers, written from committed
runs so that every number in the docs has a run behind it: the results pages and the
README's findings table from the summary of the paper-scale reproduction, the README's
measured times from the timing files, the benchmark page's measured half from one
benchmark run, the trust-sigma page's tables from the sensitivity, measures and
coverage runs, and the own-data page's examples and the README's glimpse of them from
the runs of ``study=validate`` on the example files and the reach case
(``tests/test_docs.py`` checks the committed pages are what this renders).

The summary is a sweep's own ``summary.csv`` (``docs/results/reproduction_seeds0-4.csv``)
and the command and commit that made it (``reproduction_seeds0-4.json`` beside it).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd

from hmmskill.io.atomic import write_text

from ._app.markdown import cell, table
from .benchmark.page import measured
from .own_data.page import readme as own_data_readme
from .own_data.page import sections as own_data_sections
from .sigma.calibration_page import calibration, calibration_line
from .sigma.page import read, sections

ROOT = Path(__file__).resolve().parents[1]
SUMMARY = ROOT / "docs" / "results" / "reproduction_seeds0-4.csv"
README = ROOT / "README.md"
BEGIN, END = "<!-- findings: begin -->", "<!-- findings: end -->"
TIMES_BEGIN, TIMES_END = "<!-- times: begin -->", "<!-- times: end -->"
REPRODUCTION_TIMES = ROOT / "docs" / "results" / "reproduction_times.csv"
SUITE_TIMES = ROOT / "docs" / "results" / "test_suite_times.csv"
BENCHMARK = ROOT / "docs" / "results" / "benchmark.csv"
BENCHMARK_PAGE = ROOT / "docs" / "benchmark.md"
MEASURED_BEGIN, MEASURED_END = "<!-- measured: begin -->", "<!-- measured: end -->"
TRUST_PAGE = ROOT / "docs" / "trust_sigma.md"
TRUST_RUNS = ROOT / "docs" / "results" / "trust_sigma_seeds0-2"
COVERAGE = ROOT / "docs" / "results" / "toy_coverage_seed0.csv"
CALIBRATION_RUNS = ROOT / "docs" / "results" / "calibration_seed0"
VALIDATE_TIMES = ROOT / "docs" / "results" / "validate_times.csv"
CALIBRATION_MORE = ROOT / "docs" / "results" / "calibration_examples_600"
OWN_DATA_PAGE = ROOT / "docs" / "own_data.md"
EXAMPLE_RUNS = ROOT / "docs" / "results" / "validate_examples_seeds0-4"
REACH_RUNS = ROOT / "docs" / "results" / "validate_reaches_seeds0-4"
OWN_BEGIN, OWN_END = "<!-- own-data: begin -->", "<!-- own-data: end -->"

#: the README's findings at a glance: (paper, claim, study, quantity)
HEADLINES = [
    ("000, 2.1", "sigma orders the toy models 2 > 3 > 1 (RMS cannot)", "toy",
     "sigma/order_model2>model3>model1"),
    ("000, 2.1", "the same, symmetric sigma", "toy", "symmetric/order_model2>model3>model1"),
    ("000, Table 2", "sigma(Oliver's model | Oliver)", "driving", "sigma/oliver_model/oliver"),
    ("000, Table 2", "sigma(Stan's model | Stan)", "driving", "sigma/stan_model/stan"),
    ("000, Table 2", "the two styles are far apart", "driving", "finding/styles_far_apart"),
    ("000, Table 2", "each model is closer to its own driver", "driving",
     "finding/models_closer_to_own_driver"),
    ("000, Table 2", "the calm driver's model is the closer one", "driving",
     "finding/calm_model_closer_than_sharp"),
    ("001, Fig. 7", "Baum-Welch converges in about 6 iterations (Z position)",
     "sm2_cartesian", "iterations_to_converge"),
    ("001, Fig. 7", "the same, Z velocity", "sm2_velocity", "iterations_to_converge"),
    ("001, Figs. 8-10", "the score ranks smooth operations above the rest (AUC, Z position)",
     "sm2_cartesian", "auc/total"),
    ("001, Figs. 8-10", "the same, joint space", "sm2_joint", "auc/total"),
    ("001, 6", "the model catches mistaken commands (Z position)", "sm2_cartesian",
     "finding/monitor_detects"),
    ("001, 6", "the corrector keeps mistakes out of the task (Z position)", "sm2_cartesian",
     "finding/correction_keeps_mistakes_out"),
    ("001, 6", "the model removes sluggish motion (Z position)", "sm2_cartesian",
     "finding/sluggish_removed"),
]

#: rows of the results pages beside those with a paper value or a finding
EXTRA_ROWS = ("auc/total", "auc/per_symbol", "auc/length_controlled", "hmm/free_parameters",
              "online/spearman_after_100", "correction/success_rate",
              "correction/mistakes_executed", "sluggish/duration_ratio",
              "sluggish/success_rate")

PAGES = {
    "paper000.md": ("Paper 000: validating a learned model of a human driver by stochastic "
                    "similarity", ["toy", "driving"]),
    "paper001.md": ("Paper 001: the most likely performance of a teleoperated task (SM^2)",
                    ["sm2_cartesian", "sm2_joint", "sm2_velocity"]),
}
TABLE2 = ["oliver", "oliver_model", "stan", "stan_model"]


def load() -> tuple[pd.DataFrame, dict]:
    summary = pd.read_csv(SUMMARY, keep_default_na=False, dtype={"paper": str, "holds": str})
    return summary, json.loads(SUMMARY.with_suffix(".json").read_text())


def number(x: float) -> str:
    """Three significant digits; a whole number as it is."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e7 else f"{x:.3g}"


def paper_value(row: pd.Series) -> str:
    """The paper's value; for a finding, whether the paper finds it."""
    if row["holds"] and row["paper"] in ("1", "1.0"):
        return "holds"
    return row["paper"] or "(no number)"


def ours(row: pd.Series) -> str:
    """k/n for a finding, else the median and range over the seeds."""
    if row["holds"]:
        return f"{row['holds']} seeds"
    if row["min"] == row["max"]:
        return f"{number(row['median'])} (every seed)"
    return f"{number(row['median'])} [{number(row['min'])}, {number(row['max'])}]"


def findings_table(summary: pd.DataFrame, meta: dict) -> list[str]:
    index = summary.set_index(["study", "quantity"])
    rows = []
    for paper, claim, study, quantity in HEADLINES:
        row = index.loc[(study, quantity)]
        rows.append([paper, cell(claim), cell(paper_value(row)), ours(row)])
    n = int(summary["n"].max())
    return [f"Ours: the median [min, max] over {n} seeds, or in how many seeds a finding "
            f"held; `{meta['command']}` at {meta['commit']} ({meta['date']}). Generated by "
            "`python -m studies.docs` from `docs/results/reproduction_seeds0-4.csv`; "
            "every row, per study, in `docs/results/paper000.md` and `paper001.md`.", "",
            *table(["paper", "claim", "paper's value", "ours"], rows)]


def minutes(seconds: float) -> str:
    return f"{int(seconds // 60)} min {round(seconds % 60)} s"


def times_text() -> list[str]:
    """The last measured reproduction and the last fresh-clone CI suite, as recorded."""
    runs = pd.read_csv(REPRODUCTION_TIMES, keep_default_na=False)
    whole = runs[runs["study"] == "all"].iloc[-1]
    suites = pd.read_csv(SUITE_TIMES, keep_default_na=False)
    ci = suites[suites["command"] == ".ci/run"].iloc[-1]
    return [f"Measured on 2 cores: the reproduction, {minutes(float(whole['job_seconds']))} "
            f"at {whole['commit']} ({whole['note']}); the test suite, {ci['passed']} tests "
            f"in {minutes(float(ci['pytest_seconds']))} at {ci['commit']} through "
            f"`.ci/run` ({ci['note']}). Every run: `docs/results/reproduction_times.csv`, "
            "`docs/results/test_suite_times.csv`."]


def _between(text: str, begin: str, end: str, lines: list[str]) -> str:
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return head + begin + "\n" + "\n".join(lines) + "\n" + end + tail


def _table2(rows: pd.DataFrame) -> list[str]:
    cells = rows.set_index("quantity")
    body = [[f"`{seq}`", *[f"{ours(cells.loc[f'sigma/{seq}/{hmm}'])} (paper "
                           f"{cells.loc[f'sigma/{seq}/{hmm}', 'paper']})"
                           for hmm in ("oliver", "stan")]] for seq in TABLE2]
    return ["Table 2, sigma of each sequence (rows) under each driver's HMM (columns):", "",
            *table(["sequence", "HMM of oliver", "HMM of stan"], body), ""]


def page(title: str, studies: list[str], summary: pd.DataFrame, meta: dict) -> str:
    n = int(summary["n"].max())
    lines = [f"# {title}", "",
             "<!-- generated by `python -m studies.docs` from reproduction_seeds0-4.csv: "
             "do not edit -->", "",
             f"The paper-scale reproduction, `{meta['command']}`, at commit "
             f"{meta['commit']} ({meta['date']}, {meta['machine']}). Ours: the median "
             f"[min, max] over {n} seeds, or in how many seeds a finding held. Every row "
             "that the paper gives a value for, every finding, and the headline measures "
             "the paper has no number for.", ""]
    for study in studies:
        rows = summary[summary["study"] == study]
        lines += [f"## `{study}`", ""]
        if study == "driving":
            lines += _table2(rows)
        keep = rows[(rows["paper"] != "") | (rows["holds"] != "")
                    | rows["quantity"].isin(EXTRA_ROWS)]
        if study == "driving":
            keep = keep[~keep["quantity"].str.match(r"sigma/[a-z_]+/[a-z]+$")]
        lines += [*table(["quantity", "paper", "ours"],
                         [[f"`{r['quantity']}`", cell(paper_value(r)), ours(r)]
                          for _, r in keep.iterrows()]), ""]
    return "\n".join(lines)


def render() -> dict[Path, str]:
    """Every generated file's path and its text (the README with its table replaced)."""
    summary, meta = load()
    out = {ROOT / "docs" / "results" / name: page(title, studies, summary, meta)
           for name, (title, studies) in PAGES.items()}
    readme = _between(README.read_text(), BEGIN, END, findings_table(summary, meta))
    readme = _between(readme, OWN_BEGIN, OWN_END, [
        *own_data_readme(EXAMPLE_RUNS, REACH_RUNS), "", calibration_line(CALIBRATION_RUNS)])
    out[README] = _between(readme, TIMES_BEGIN, TIMES_END, times_text())
    out[BENCHMARK_PAGE] = _between(BENCHMARK_PAGE.read_text(), MEASURED_BEGIN, MEASURED_END,
                                   benchmark_text())
    trust = TRUST_PAGE.read_text()
    for name, lines in trust_sections().items():
        trust = _between(trust, f"<!-- {name}: begin -->", f"<!-- {name}: end -->", lines)
    out[TRUST_PAGE] = trust
    own = OWN_DATA_PAGE.read_text()
    for name, lines in own_data_sections(EXAMPLE_RUNS, REACH_RUNS, VALIDATE_TIMES).items():
        own = _between(own, f"<!-- {name}: begin -->", f"<!-- {name}: end -->", lines)
    out[OWN_DATA_PAGE] = own
    return out


def trust_sections() -> dict[str, list[str]]:
    """The trust-sigma page's measured sections, from the committed runs."""
    meta = json.loads((TRUST_RUNS / "sweep.json").read_text())
    calibrated = json.loads((CALIBRATION_RUNS / "sweep.json").read_text())
    return {**sections(read(COVERAGE), TRUST_RUNS, meta),
            "calibration": calibration(CALIBRATION_RUNS, calibrated,
                                       CALIBRATION_MORE / "results.csv")}


def benchmark_text() -> list[str]:
    """The benchmark page's measured half, from the committed run and its settings."""
    frame = pd.read_csv(BENCHMARK, keep_default_na=False, dtype={"reproduced": str})
    return measured(frame, json.loads(BENCHMARK.with_suffix(".json").read_text()))


def main() -> None:
    for path, text in render().items():
        if not path.exists() or path.read_text() != text:
            write_text(path, text)
            print(f"wrote {path.relative_to(ROOT)}")


if __name__ == "__main__":
    sys.exit(main())
