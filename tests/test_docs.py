"""The docs: the results pages and the README's findings table are what
``python -m studies.docs`` renders from the committed summary, the README stays short,
and no document speaks of the project's issues."""

import json
import re
import shutil
from pathlib import Path

import pandas as pd

from hmmskill.examples import REACH_CASE
from studies import docs
from studies.benchmark.page import PARTS, measured
from studies.own_data import page as own_data_page
from studies.sigma import page

ROOT = Path(__file__).resolve().parents[1]


def test_the_committed_pages_are_what_the_summary_renders():
    rendered = docs.render()
    assert set(rendered) == {ROOT / "README.md", ROOT / "docs/results/paper000.md",
                             ROOT / "docs/results/paper001.md", ROOT / "docs/benchmark.md",
                             ROOT / "docs/trust_sigma.md", ROOT / "docs/own_data.md"}
    for path, text in rendered.items():
        assert path.read_text() == text, f"{path.name}: run python -m studies.docs"


def test_every_headline_is_a_row_of_the_summary_and_reads_as_it():
    """A headline's 'ours' is the summary row's k/n or median: changing the summary
    changes the table."""
    summary, meta = docs.load()
    table = docs.findings_table(summary, meta)
    rows = summary.set_index(["study", "quantity"])
    for (_, _, study, quantity), line in zip(docs.HEADLINES, table[-len(docs.HEADLINES):]):
        row = rows.loc[(study, quantity)]
        expected = f"{row['holds']} seeds" if row["holds"] else docs.number(row["median"])
        assert expected in line.split(" | ")[-1]
    changed = summary.copy()
    changed.loc[changed["quantity"] == "sigma/oliver_model/oliver", "median"] = 0.123
    assert "0.123" in "\n".join(docs.findings_table(changed, meta))


def test_the_benchmark_page_reads_its_run():
    """Every table of the measured half is the committed run's rows: a changed time or
    ratio in the CSV changes the page, and every part the run ran has its section."""
    frame = pd.read_csv(docs.BENCHMARK, keep_default_na=False, dtype={"reproduced": str})
    meta = json.loads(docs.BENCHMARK.with_suffix(".json").read_text())
    text = "\n".join(measured(frame, meta))
    assert all(f"### {PARTS[part][0]}" in text for part in meta["config"]["parts"])
    assert f"at {meta['commit']}" in text
    rows = dict(zip(frame["quantity"], frame["reproduced"]))
    assert f"**{float(rows['hmm_long/bakis/score/speedup_numba']):.1f}x**" in text
    assert f"{float(rows['sim/driving/compiled_speedup']):.1f}x" in text
    changed = frame.copy()
    for quantity, value in (("hmm_long/bakis/score/speedup_numba", "123.4"),
                            ("kernels/bakis/n5/generic_ns", "98765"),
                            ("sim/sm2/compiled_s", "4321")):
        changed.loc[changed["quantity"] == quantity, "reproduced"] = value
    text = "\n".join(measured(changed, meta))
    assert "**123.4x**" in text and "| 9.88e+04 |" in text and "4321.00 s" in text


def test_the_trust_sigma_tables_read_their_runs():
    """The coverage, findings and validity tables follow the committed rows: a changed
    share, a finding that fails at one more setting, or a Spearman turned negative in
    every seed changes what the page says."""
    coverage = page.read(docs.COVERAGE)
    seeds = {"sensitivity": page.runs(docs.TRUST_RUNS, "sensitivity"),
             "measures": page.runs(docs.TRUST_RUNS, "measures")}
    assert list(seeds["sensitivity"]) == list(seeds["measures"]) == [0, 1, 2]
    held = coverage.loc["coverage/model2/block/held_out", "reproduced"]
    assert "| model 2 | " in "\n".join(page.coverage(coverage))
    assert f"/ {float(held):.2f} |" in "\n".join(page.coverage(coverage))

    changed = coverage.copy()
    changed.loc["coverage/model2/block/held_out", "reproduced"] = "0.5"
    assert "0.50 |" in "\n".join(page.coverage(changed))

    row = "finding/n_states/styles_far_apart"
    before = [line for line in page.findings(seeds["sensitivity"]) if "far apart" in line][0]
    assert before.endswith("**3 of 3** |")
    failing = {s: f.copy() for s, f in seeds["sensitivity"].items()}
    failing[1].loc[row, "note"] = "the settings of n_states at which it holds: 2 of 3"
    after = [line for line in page.findings(failing) if "far apart" in line][0]
    assert "3 / 2 / 3 of 3" in after and after.endswith("**2 of 3** |")

    flipped = {s: f.copy() for s, f in seeds["measures"].items()}
    for frame in flipped.values():
        frame.loc["spearman/rms/stan/preview", "reproduced"] = "-0.6"
    line = [r for r in page.validity(flipped) if r.startswith("| Stan, preview")][0]
    assert line.split(" | ")[-1] == "**-0.6 / -0.6 / -0.6 (3)** |"


def _edited(folder: Path, to: Path, seed: int, quantity: str, value: str) -> Path:
    """A copy of a committed run folder with one cell of one seed's results changed."""
    shutil.copytree(folder, to)
    path = to / f"validate_seed{seed}.csv"
    frame = pd.read_csv(path, keep_default_na=False, dtype=str)
    assert (frame["quantity"] == quantity).sum() == 1
    frame.loc[frame["quantity"] == quantity, "value"] = value
    frame.to_csv(path, index=False)
    return to


def test_the_own_data_examples_read_their_runs(tmp_path):
    """Seed 0's table, power and verdicts are its rows, the counts over the seeds and the
    reach case's truth follow every seed, and an edited p-value or verdict in a CSV
    changes the page and the README's lines."""
    seeds = own_data_page.runs(docs.EXAMPLE_RUNS)
    reaches = own_data_page.runs(docs.REACH_RUNS)
    assert list(seeds) == list(reaches) == [0, 1, 2, 3, 4]
    first = seeds[0]
    p, effect = (float(first.loc[f"{q}/policy", "value"]) for q in ("p_value", "effect"))
    table = "\n".join(own_data_page.set_table(first))
    assert f"| policy | {p:.3g} | {effect:.2f} [" in table
    assert all(first.loc[f"verdict/{n}", "value"] in table for n in ("policy", "other"))
    power = own_data_page.power_table(first)
    assert power[4].startswith("| no change (the error rate) |")
    assert power[4].endswith(f"| {float(first.loc['power/none', 'value']):.2f} |")
    differs = sum(own_data_page.said(f, "policy") == "differs" for f in seeds.values())
    assert f'policy: "differs" in {differs} of 5' in own_data_page.verdicts(seeds)

    sections = own_data_page.sections(docs.EXAMPLE_RUNS, docs.REACH_RUNS)
    right = own_data_page.true_counts(reaches)
    assert set(right) == set(REACH_CASE)
    row = [r for r in sections["reaches"] if r.startswith("| new_seed |")][0]
    assert row.endswith(f"| indistinguishable | {right['new_seed']} of 5 |")

    example = _edited(docs.EXAMPLE_RUNS, tmp_path / "p", 0, "p_value/policy", "0.0421")
    edited = "\n".join(own_data_page.sections(example, docs.REACH_RUNS)["example"])
    assert "| policy | 0.0421 |" in edited
    example = _edited(docs.EXAMPLE_RUNS, tmp_path / "verdict", 2, "verdict/other",
                      "indistinguishable from the source at alpha 0.05 (p = 0.5)")
    said = own_data_page.verdicts(own_data_page.runs(example))
    assert '"indistinguishable" in 1 of 5 (seed 2)' in said
    reach = _edited(docs.REACH_RUNS, tmp_path / "reach", 3, "verdict/new_seed",
                    "differs from the source (p = 0.01 <= alpha 0.05)")
    edited = own_data_page.sections(docs.EXAMPLE_RUNS, reach)["reaches"]
    row = [r for r in edited if r.startswith("| new_seed |")][0]
    assert row.endswith(f"| {right['new_seed'] - 1} of 5 |")
    total = f"{sum(right.values()) - 1} of {5 * len(right)} verdicts are true"
    assert total in edited[-1]
    reach = _edited(docs.REACH_RUNS, tmp_path / "readme", 0, "verdict/new_seed",
                    "indistinguishable (p = 0.777)")
    readme = own_data_page.readme(docs.EXAMPLE_RUNS, reach)
    assert "- `new_seed`: indistinguishable (p = 0.777)" in readme
    assert f"- `policy`: {first.loc['verdict/policy', 'value']}" in readme


def test_numbers_read_as_written():
    row = pd.Series({"holds": "", "median": 3749.0, "min": 3749.0, "max": 3749.0})
    assert docs.ours(row) == "3749 (every seed)"
    row = pd.Series({"holds": "", "median": 0.32776, "min": 0.2064, "max": 0.7493})
    assert docs.ours(row) == "0.328 [0.206, 0.749]"
    assert docs.ours(pd.Series({"holds": "4/5"})) == "4/5 seeds"
    assert docs.cell("P(a | b)") == "P(a \\| b)"


def test_the_readme_is_short_and_no_document_mentions_issues():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    documents = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    offenders = [p.relative_to(ROOT).as_posix() for p in documents
                 if re.search(r"\bissues?\b", p.read_text(), re.IGNORECASE)]
    assert offenders == []


def test_every_document_the_readme_names_exists():
    readme = (ROOT / "README.md").read_text()
    named = set(re.findall(r"`(docs/[\w./-]+)`", readme))
    assert named and all((ROOT / path).exists() for path in named)


def test_the_readmes_times_are_the_last_recorded_runs():
    suites = pd.read_csv(docs.SUITE_TIMES, keep_default_na=False)
    last = suites[suites["command"] == ".ci/run"].iloc[-1]
    (line,) = docs.times_text()
    assert f"{last['passed']} tests in {docs.minutes(float(last['pytest_seconds']))}" in line
    assert f"at {last['commit']} through" in line
    assert docs.minutes(243.12) == "4 min 3 s" and docs.minutes(568) == "9 min 28 s"
