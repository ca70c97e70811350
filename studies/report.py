"""After a multirun: ``report.md`` in the sweep dir, every study's results beside the paper's."""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from hmmskill.io.atomic import write_text

log = logging.getLogger(__name__)


class ReportCallback(Callback):
    """Hydra callback: writes the sweep's report once all its jobs have ended."""

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        path = write_report(Path(config.hydra.sweep.dir))
        log.info("report: %s", path)


def _cell(value) -> str:
    if isinstance(value, float):
        return "" if pd.isna(value) else f"{value:.4g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def _job_dirs(sweep_dir: Path) -> list[Path]:
    jobs = [d for d in sweep_dir.iterdir() if (d / ".hydra" / "config.yaml").is_file()]
    # Hydra numbers a sweep's jobs: "<num>_<study>"; order by that number.
    def number(d: Path):
        head = d.name.split("_", 1)[0]
        return (int(head), d.name) if head.isdigit() else (float("inf"), d.name)

    return sorted(jobs, key=number)


def _section(job: Path, sweep_dir: Path) -> list[str]:
    cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
    overrides = OmegaConf.load(job / ".hydra" / "overrides.yaml")
    study, scale = cfg.study.name, cfg.scale.name
    lines = [f"## {study} ({scale})", "", f"Run dir: `{job.relative_to(sweep_dir)}`; "
             f"overrides: `{' '.join(overrides) or '(none)'}`", ""]
    results = job / "results.csv"
    if not results.is_file():
        return lines + ["**Incomplete: no results.csv** (the job failed or was interrupted; "
                        f"see `{job.relative_to(sweep_dir)}/study.log`).", ""]
    table = pd.read_csv(results, keep_default_na=False)
    lines += ["| quantity | paper | reproduced | note |", "|---|---|---|---|"]
    for row in table.itertuples(index=False):
        lines.append("| " + " | ".join(_cell(v) for v in
                                        (row.quantity, row.paper, row.reproduced, row.note))
                     + " |")
    lines.append("")
    for fig in sorted((job / "figures").glob("*.png")):
        rel = fig.relative_to(sweep_dir)
        lines += [f"![{fig.stem}]({rel.as_posix()})", ""]
    if (job / "recording.rrd").is_file():
        lines += [f"Recording: `rerun {(job / 'recording.rrd').relative_to(sweep_dir)}`", ""]
    return lines


def write_report(sweep_dir: Path) -> Path:
    """Collect every job of the sweep into ``report.md``; returns its path."""
    sweep_dir = Path(sweep_dir)
    jobs = _job_dirs(sweep_dir)
    lines = ["# hmmskill: results beside the papers'", "",
             "Each section is one study run. `paper` is the value the paper printed (empty "
             "where it printed none); `note` says how to read the difference.", ""]
    lines += ["| run | study | scale | status |", "|---|---|---|---|"]
    for job in jobs:
        cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
        status = "complete" if (job / "results.csv").is_file() else "**incomplete**"
        lines.append(f"| `{job.name}` | {cfg.study.name} | {cfg.scale.name} | {status} |")
    lines.append("")
    for job in jobs:
        lines += _section(job, sweep_dir)
    path = sweep_dir / "report.md"
    write_text(path, "\n".join(lines))
    return path
