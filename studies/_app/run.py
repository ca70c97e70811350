"""Run one study inside Hydra's run directory and write what a person needs to judge it.

Every run writes ``recording.rrd`` (rerun), ``figures/*.png`` and, last of all,
``results.csv``: a run directory with a ``results.csv`` is complete. Each of them is
written atomically, so an interrupted run leaves none of them half-written.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from hmmskill.io.cache import ArrayCache
from hmmskill.io.figures import save_figure
from hmmskill.io.progress import set_job
from hmmskill.io.recording import Recording
from hmmskill.io.results import ResultTable
from hmmskill.io.trajectories import TrajectoryError

from .config import check_model
from .registry import all_studies, settings
from .runfolder import LOCK_NAME  # also registers ${unique:} and ${safe_name:}

log = logging.getLogger(__name__)

@dataclass
class RunContext:
    """What a study gets: where to write, its seed, the cache, the results and recording."""

    output_dir: Path
    seed: int
    scale: str
    cache: ArrayCache
    recording: Recording
    results: ResultTable = field(default_factory=ResultTable)

    def rng(self, purpose: str) -> np.random.Generator:
        """A generator for one purpose, fixed by the run's seed and the purpose's name.

        Named streams keep each random draw independent of the others, so adding a draw
        for one purpose does not change any other, and parallel jobs agree with serial.
        """
        return np.random.default_rng([self.seed, _stable_int(purpose)])

    def seed_for(self, purpose: str) -> int:
        return int(self.rng(purpose).integers(2**31))

    def save_figure(self, fig, name: str) -> Path:
        path = self.output_dir / "figures" / name
        save_figure(fig, path)
        log.info("figure: %s", path)
        return path


def _stable_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


class InputError(ValueError):
    """Bad settings or bad data, found before any work: the message says what and where."""


def resolve(cfg: DictConfig):
    """The typed, checked study settings; raises InputError before any work."""
    OmegaConf.resolve(cfg)
    try:
        config = OmegaConf.to_object(cfg)  # checks the top-level keys (seed) too
        study = settings(all_studies()[cfg.study.name].schema, config)
        check_model(study)
    except ValueError as exc:  # a schema's __post_init__ check, naming the key
        raise InputError(str(exc)) from exc
    return study, config.scale


def _progress_line(hydra) -> None:
    """In a sweep, each job's bars get a label and, among parallel jobs, a line of their own."""
    if hydra.mode != RunMode.MULTIRUN:
        set_job()
        return
    n_jobs = hydra.launcher.get("n_jobs") if hydra.get("launcher") else None
    parallel = n_jobs if isinstance(n_jobs, int) and n_jobs > 0 else os.cpu_count() or 1
    num = int(hydra.job.num)
    set_job(f"job {num}: ", num % parallel if n_jobs is not None else None)


#: what a run writes in its folder (besides Hydra's .hydra/ and study.log)
RUN_OUTPUTS = ("results.csv", "report.md", "recording.rrd", "*.csv", "figures")


def _clear_earlier_results(output_dir: Path) -> None:
    """A run into a used folder first removes the earlier run's outputs, so that a
    rerun that fails (even on its settings) leaves no results that do not match the
    config Hydra has just written there."""
    earlier = sorted({p for pattern in RUN_OUTPUTS for p in output_dir.glob(pattern)})
    if not earlier:
        return
    log.info("%s held an earlier run's outputs: removed (%s)", output_dir,
             ", ".join(p.name for p in earlier))
    for path in earlier:
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


def _check_cache_dir(cfg: DictConfig) -> None:
    """The cache folder can be made: else an InputError now, not after the simulation."""
    if not cfg.use_cache:
        return
    cache = Path(cfg.cache_dir)
    for path in (cache, *cache.parents):
        if path.exists():
            if not path.is_dir():
                raise InputError(f"cache_dir={cfg.cache_dir}: {path} is a file, not a "
                                 "folder")
            return


def _is_fresh(output_dir: Path) -> bool:
    """Did Hydra make this run folder just now (its config, an empty log, the lock)?"""
    log_file = output_dir / "study.log"
    return ({p.name for p in output_dir.iterdir()} <= {".hydra", "study.log", LOCK_NAME}
            and (not log_file.exists() or log_file.stat().st_size == 0))


def _remove_run_folder(output_dir: Path) -> None:
    """A single run that failed on its settings or data leaves no folder behind (and
    no empty date folder above it)."""
    shutil.rmtree(output_dir, ignore_errors=True)
    with contextlib.suppress(OSError):  # only if empty
        output_dir.parent.rmdir()


def run_study(cfg: DictConfig) -> Path:
    output_dir = Path(HydraConfig.get().runtime.output_dir)
    fresh = _is_fresh(output_dir) and HydraConfig.get().mode != RunMode.MULTIRUN
    try:
        _run(cfg, output_dir)
    except (InputError, TrajectoryError):  # the user's settings or data: nothing to keep
        if fresh:
            _remove_run_folder(output_dir)
        raise
    return output_dir


def _run(cfg: DictConfig, output_dir: Path) -> None:
    _clear_earlier_results(output_dir)  # Hydra has written this run's config already
    _check_cache_dir(cfg)
    study, scale = resolve(cfg)
    _progress_line(HydraConfig.get())
    entry = all_studies()[study.name]
    log.info("study %s at scale %s, seed %d -> %s", study.name, scale.name, cfg.seed,
             output_dir)
    started = time.perf_counter()
    with Recording(output_dir / "recording.rrd", "hmmskill",
                   recording_id=f"{study.name}-{scale.name}-seed{cfg.seed}",
                   blueprint=entry.blueprint(study)) as recording:
        ctx = RunContext(output_dir, cfg.seed, scale.name,
                         ArrayCache(cfg.cache_dir, enabled=cfg.use_cache), recording,
                         results=ResultTable(entry.value_column))
        entry.run(study, ctx)
    ctx.results.write(output_dir / "results.csv")
    log.info("study %s done in %.1f s: %d results in %s", study.name,
             time.perf_counter() - started, len(ctx.results), output_dir / "results.csv")
