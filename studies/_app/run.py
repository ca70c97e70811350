"""Run one study inside Hydra's run directory and write what a person needs to judge it.

Every run writes ``recording.rrd`` (rerun), ``figures/*.png`` and, last of all,
``results.csv``: a run directory with a ``results.csv`` is complete. Each of them is
written atomically, so an interrupted run leaves none of them half-written, and each is
entered in the folder's record of what the run wrote (``runfolder``), so that a rerun
there removes an earlier run's outputs and nothing else.

A full disk, or a folder that cannot be written, ends a run with one ``error:`` line
naming the file (``OutputError``); a cache that cannot be written costs time, not the
run (``hmmskill.io.cache``).
"""

from __future__ import annotations

import contextlib
import errno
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
from .runfolder import LOCK_NAME, begin_outputs  # also registers ${unique:}, ${safe_name:}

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


class OutputError(InputError):
    """A file of the run could not be written (a full disk, a read-only folder): the
    message names it. Not the code's fault, so the app reports it as it reports an
    InputError: one ``error:`` line, exit status 1, no traceback."""


#: what an OSError is when the place, not the code, is at fault
PLACE_ERRORS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EACCES,
                          errno.EPERM, errno.EIO})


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


def _open_cache(cfg: DictConfig) -> ArrayCache:
    """The run's cache. A cache_dir through a file is a mistake: an InputError now.
    One that cannot be written (a read-only folder) only makes the run slower: a warning
    before the work, and the run goes on reading the entries there and storing none,
    since the cache never changes a number, and a read-only cache (shared, archived)
    still answers what it holds."""
    _check_cache_dir(cfg)
    cache = ArrayCache(cfg.cache_dir, enabled=cfg.use_cache)
    reason = cache.unwritable() if cfg.use_cache else None
    if reason is not None:
        cache.read_only = reason
        log.warning("cache_dir=%s: %s; the run goes on: entries already there are used, "
                    "new ones are not stored (use_cache=false, or a writable cache_dir, "
                    "to silence this)", cfg.cache_dir, reason)
    return cache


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
        try:
            _run(cfg, output_dir)
        except OSError as error:
            if error.errno not in PLACE_ERRORS:
                raise
            raise OutputError(f"{error.filename or output_dir}: {error.strerror}; the run "
                              f"in {output_dir} is incomplete (no results.csv)") from error
    except (InputError, TrajectoryError) as error:  # the user's settings or data
        if fresh and not isinstance(error, OutputError):  # nothing to keep
            _remove_run_folder(output_dir)
        raise
    return output_dir


def _run(cfg: DictConfig, output_dir: Path) -> None:
    begin_outputs(output_dir)  # Hydra has written this run's config already
    cache = _open_cache(cfg)
    study, scale = resolve(cfg)
    _progress_line(HydraConfig.get())
    entry = all_studies()[study.name]
    log.info("study %s at scale %s, seed %d -> %s", study.name, scale.name, cfg.seed,
             output_dir)
    started = time.perf_counter()
    with Recording(output_dir / "recording.rrd", "hmmskill",
                   recording_id=f"{study.name}-{scale.name}-seed{cfg.seed}",
                   blueprint=entry.blueprint(study)) as recording:
        ctx = RunContext(output_dir, cfg.seed, scale.name, cache, recording,
                         results=ResultTable(entry.value_column))
        entry.run(study, ctx)
    ctx.results.write(output_dir / "results.csv")
    log.info("study %s done in %.1f s: %d results in %s", study.name,
             time.perf_counter() - started, len(ctx.results), output_dir / "results.csv")
