"""``report.md``: every run's results beside the paper's, a sweep's summary on top.

After a multirun the sweep folder gets ``summary.csv`` (``studies._app.summary``), a figure
per study of ours across seeds beside the paper (``summary_STUDY.png``), a figure per
swept key (``sweep_STUDY_KEY.png``) and ``report.md``, which starts with the summary.
A single run gets a ``report.md`` of its own in its run folder.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import pandas as pd
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from hmmskill.io.atomic import write_text
from hmmskill.io.figures import save_figure
from hmmskill.io.results import value_column

from .registry import all_studies
from .runfolder import safe_name
from .summary import (
    CONFIDENCE,
    Run,
    grouping,
    is_binary,
    load_runs,
    summarize,
    swept_keys,
    values,
    write_summary,
)
from .summary_figures import spread_figure, sweep_figure

log = logging.getLogger(__name__)

TITLE = "# hmmskill: results beside the papers'"


class ReportCallback(Callback):
    """Hydra callback: the sweep's report once all its jobs have ended; a run's after it."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        sweep_dir = Path(config.hydra.sweep.dir)
        path = write_report(sweep_dir)
        log.info("report: %s", path)
        failed = [run.folder.name for run in load_runs(sweep_dir) if not run.complete]
        if failed:
            print(f"error: {len(failed)} job(s) of the sweep failed ({', '.join(failed)}): "
                  f"see their study.log and {path}", file=sys.stderr)
            raise SystemExit(1)  # not an Exception: Hydra would turn that into a warning

    def on_run_end(self, config: DictConfig, job_return=None, **kwargs) -> None:
        run_dir = Path(config.hydra.runtime.output_dir)
        if (run_dir / ".hydra" / "config.yaml").is_file():
            path = write_run_report(run_dir)
            log.info("report: %s", path)


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if pd.isna(value) else f"{value:.4g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def _row(cells) -> str:
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _heading(run: Run) -> str:
    """``toy (smoke): study=toy scale=smoke seed=1``: a sweep's sections differ."""
    return f"{run.study} ({run.scale}): {' '.join(run.overrides) or 'no overrides'}"


# ------------------------------------------------------------------ the summary
def _summary_table(rows: pd.DataFrame, with_paper: bool) -> list[str]:
    head = ["quantity"] + (["paper"] if with_paper else []) + [
        "median", "range", "holds", "mean", "std", "t95 of the mean", "n"]
    lines = [_row(head), "|" + "---|" * len(head)]
    for r in rows.itertuples(index=False):
        interval = "" if pd.isna(r.t95_low) else f"[{r.t95_low:.4g}, {r.t95_high:.4g}]"
        lines.append(_row([r.quantity] + ([r.paper] if with_paper else []) + [
            float(r.median), f"[{r.min:.4g}, {r.max:.4g}]", r.holds, float(r.mean),
            float(r.std), interval, int(r.n)]))
    return lines + [""]


def _frame_table(table: pd.DataFrame) -> list[str]:
    """A small table (a study's ``summary_tables``) as markdown, its index first."""
    lines = [_row([table.index.name or "", *table.columns]),
             "|" + "---|" * (len(table.columns) + 1)]
    lines += [_row([index, *map(float, values)]) for index, values in
              zip(table.index, table.to_numpy())]
    return lines + [""]


def _summary_section(runs: list[Run], summary: pd.DataFrame,
                     figures: dict[str, list[Path]], sweep_dir: Path) -> list[str]:
    complete = [r for r in runs if r.complete]
    groups = summary.groupby(["study", "group"], sort=False)
    lines = ["## Summary across runs", "",
             f"{len(complete)} complete runs of {len(runs)} in {groups.ngroups} groups. A "
             "group is the runs whose overrides differ only in `seed` (and `cache_dir`, "
             "`use_cache`); `summary.csv` beside this report holds these tables. `paper`: "
             "the paper's value; median and range: ours over the group's runs; `holds`: in "
             "how many runs a finding or an expected ordering came out; `t95 of the mean`: "
             f"the {CONFIDENCE:.0%} Student-t interval of the mean over the runs (sigma "
             "rows; a bootstrap over 3-10 seeds would be too narrow).", ""]
    incomplete = [r for r in runs if not r.complete]
    if incomplete:
        lines += ["**Incomplete runs, left out:** " + ", ".join(
            f"`{r.folder.name}`" for r in incomplete), ""]
    studies = all_studies()
    for study in dict.fromkeys(summary["study"]):
        lines += [f"### {study}", ""]
        for fig in figures.get(study, []):
            lines += [f"![{fig.stem}]({fig.relative_to(sweep_dir).as_posix()})", ""]
        for (s, group), rows in groups:
            if s != study:
                continue
            seeds = sorted({r.seed for r in complete if r.study == s and r.group == group})
            lines += [f"#### `{group}`: {len(seeds)} seeds "
                      f"({', '.join(map(str, seeds))})", ""]
            hook = studies[study].summary_tables if study in studies else None
            for title, table in hook(rows) if hook else ():
                lines += [f"{title}:", ""] + _frame_table(table)
            paper = (rows["paper"] != "") | rows["quantity"].map(is_binary)
            if paper.any():
                lines += ["Beside the paper, and findings:", ""]
                lines += _summary_table(rows[paper], with_paper=True)
            if (~paper).any():
                lines += ["Other quantities:", ""]
                lines += _summary_table(rows[~paper], with_paper=False)
    return lines


def _write_figures(runs: list[Run], long: pd.DataFrame, sweep_dir: Path) -> dict:
    """The spread figure of every study and one figure per swept key; paths by study."""
    figures: dict[str, list[Path]] = {}
    for study in dict.fromkeys(long["study"]):
        overrides_of = {r.group: grouping(r.overrides) for r in runs
                        if r.complete and r.study == study}
        made = [(f"summary_{study}.png", spread_figure(long, study, overrides_of))]
        for key in swept_keys(list(overrides_of.values())):
            made.append((f"sweep_{safe_name(study, key)}.png",
                         sweep_figure(long, study, key, overrides_of)))
        for name, fig in made:
            if fig is not None:
                save_figure(fig, sweep_dir / name)
                figures.setdefault(study, []).append(sweep_dir / name)
    return figures


# ------------------------------------------------------------------ each run
def _section(run: Run, base: Path) -> list[str]:
    rel = run.folder.relative_to(base).as_posix() or "."
    lines = [f"## {_heading(run)}", "", f"Run dir: `{rel}`; overrides: "
             f"`{' '.join(run.overrides) or '(none)'}`", ""]
    if not run.complete:
        return lines + ["**Incomplete: no results.csv** (the job failed or was interrupted; "
                        f"see `{rel}/study.log`).", ""]
    table = run.results
    column = value_column(table)
    lines += [f"| quantity | paper | {column} | note |", "|---|---|---|---|"]
    for row in table.itertuples(index=False):
        lines.append(_row((row.quantity, row.paper, _number(getattr(row, column)),
                           row.note)))
    lines.append("")
    for fig in sorted((run.folder / "figures").glob("*.png")):
        lines += [f"![{fig.stem}]({fig.relative_to(base).as_posix()})", ""]
    if (run.folder / "recording.rrd").is_file():
        lines += [f"Recording: `rerun {(run.folder / 'recording.rrd').relative_to(base)}`",
                  ""]
    return lines


def _number(text: str):
    """A results cell as written, numbers shortened to 4 significant digits."""
    try:
        return float(text)
    except ValueError:
        return text


def write_report(sweep_dir: Path) -> Path:
    """``summary.csv``, the summary figures and ``report.md`` of a sweep; returns the report."""
    sweep_dir = Path(sweep_dir)
    runs = load_runs(sweep_dir)
    long = values(runs)
    summary = summarize(long)
    write_summary(summary, sweep_dir / "summary.csv")
    figures = _write_figures(runs, long, sweep_dir)
    lines = [TITLE, ""] + _summary_section(runs, summary, figures, sweep_dir)
    lines += ["## Runs", "",
              "Each section below is one study run. `paper` is the value the paper printed "
              "(empty where it printed none); `note` says how to read the difference.", "",
              "| run | study | scale | overrides | status |", "|---|---|---|---|---|"]
    for run in runs:
        status = "complete" if run.complete else "**incomplete**"
        lines.append(f"| `{run.folder.name}` | {run.study} | {run.scale} | "
                     f"`{' '.join(run.overrides)}` | {status} |")
    lines.append("")
    for run in runs:
        lines += _section(run, sweep_dir)
    path = sweep_dir / "report.md"
    write_text(path, "\n".join(lines))
    return path


def write_run_report(run_dir: Path) -> Path:
    """``report.md`` of a single run, in its run folder; returns its path."""
    run_dir = Path(run_dir)
    lines = [TITLE, "", "`paper` is the value the paper printed (empty where it printed "
             "none); `note` says how to read the difference.", ""]
    lines += _section(Run(run_dir), run_dir)
    path = run_dir / "report.md"
    write_text(path, "\n".join(lines))
    return path
