"""``hmmskill study=NAME [scale=smoke] [overrides]`` (or ``python -m studies ...``);
add ``--multirun`` to sweep, ``--help`` for the studies and their keys.

The configuration is ``studies/conf`` (in the repository a link to the top-level
``conf/``; in a built wheel, a copy), so an installed package finds it too.

An own-data study's files are the top-level key ``data`` (``data.source='demos/*.csv'``,
``+data.compare.policy='rollouts/*.csv'``), so ``--cfg job`` and tab completion
(``eval "$(hmmskill -sc install=bash)"``) show them as Hydra shows any key.
"""

import logging
import os
import re
import signal
import sys
import weakref
from pathlib import Path

# One BLAS/OpenMP thread per study process, set before numpy loads: the same config and
# seed then give the same numbers whether a job runs alone or beside others (a
# launcher's workers get one thread each), and sweeps parallelize across jobs.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from hmmskill.io.trajectories import TrajectoryError
from studies._app.registry import register
from studies._app.run import InputError, run_study

log = logging.getLogger("studies")
_handlers = list(logging.root.handlers)
register()  # at import: launchers' worker processes compose configs too
# absl (imported by dm_control) calls logging.basicConfig() on its first message, which
# gives the root logger a second handler: every Hydra line (--info too) printed twice.
# Hydra configures the logging it wants; drop what the imports added.
for _handler in logging.root.handlers:
    if _handler not in _handlers:
        logging.root.removeHandler(_handler)

#: the form own-data keys had before they became a top-level key
_OLD_DATA_KEY = re.compile(r"^[+~]*study\.data\.")


def check_old_data_keys(args: list[str]) -> None:
    """``study.data.KEY=...`` is refused with the key's new name before Hydra starts."""
    for arg in args:
        if _OLD_DATA_KEY.match(arg):
            new = arg.replace("study.data.", "data.", 1)
            print(f"error: {arg!r}: an own-data study's files are the top-level key "
                  f"'data' now; write {new!r}", file=sys.stderr)
            raise SystemExit(1)


#: an absolute path: the console script is a module, for which Hydra would otherwise
#: look for an importable package ``studies.conf``
CONFIG_DIR = str(Path(__file__).resolve().parent / "conf")


#: the process the command started in; a launcher's job in another process (submitit,
#: joblib) that gets SIGTERM ends alone, as a failed job does, and the sweep goes on
_CLI_PID = [None]


class Terminated(BaseException):
    """SIGTERM (``kill``, ``timeout``, Slurm at a time limit) raised in the job, so that
    it unwinds as Ctrl-C does: not an Exception, so no ``except Exception`` holds it."""


#: the stop a signal asked for and that has not been raised yet (see _raise_stop)
_PENDING: list = [None]


def _in_finalizer(frame) -> bool:
    """Whether ``frame`` runs inside a finalizer (a ``__del__``, or a weakref.finalize)."""
    while frame is not None:
        if frame.f_code.co_name == "__del__" or frame.f_code is weakref.finalize.__call__.__code__:
            return True
        frame = frame.f_back
    return False


def _raise_stop(frame) -> None:
    """Raise the pending stop, unless ``frame`` is in a finalizer: an exception raised
    there is printed and lost (llvmlite's run by the thousand while numba compiles), so
    the stop waits 50 ms and tries again."""
    if _in_finalizer(frame):
        signal.setitimer(signal.ITIMER_REAL, 0.05)
        return
    stop, _PENDING[0] = _PENDING[0], None
    raise stop


def _on_stop(signum, frame):
    _PENDING[0] = Terminated if signum == signal.SIGTERM else KeyboardInterrupt
    _raise_stop(frame)


def _on_alarm(signum, frame):
    if _PENDING[0] is not None:
        _raise_stop(frame)


def _stopped(exc: BaseException) -> tuple[str, int]:
    """How a run stopped from outside is named, and the shell's status for it."""
    return ("terminated (SIGTERM)", 143) if isinstance(exc, Terminated) else ("interrupted", 130)


def _stop_on_signals() -> None:
    """SIGTERM and Ctrl-C raise Terminated and KeyboardInterrupt, never inside a finalizer."""
    try:
        for signum in (signal.SIGTERM, signal.SIGINT):
            signal.signal(signum, _on_stop)
        signal.signal(signal.SIGALRM, _on_alarm)
    except ValueError:  # not the main thread (a launcher's thread worker): keep the default
        pass


@hydra.main(version_base="1.3", config_path=CONFIG_DIR, config_name="config")
def main(cfg: DictConfig) -> None:
    # In a sweep, a failed job must not stop the others nor the report (Hydra skips
    # on_multirun_end once a job raises): the job logs why and ends without a
    # results.csv, the report marks it incomplete, and the sweep exits with status 1.
    sweeping = HydraConfig.get().mode == RunMode.MULTIRUN
    _stop_on_signals()
    try:
        run_study(cfg)
    except (KeyboardInterrupt, Terminated) as exc:
        # Stopped from outside: everything half-written was removed on the way out
        # (the recording's .part, the folder's lock); say so in one line, no traceback.
        what, status = _stopped(exc)
        folder = HydraConfig.get().runtime.output_dir
        print(f"{what}: the run in {folder} is incomplete (no results.csv); the same "
              "command again resumes from the cache", file=sys.stderr)
        log.error("run %s: incomplete, no results.csv", what)
        if isinstance(exc, Terminated) and sweeping and os.getpid() != _CLI_PID[0]:
            return  # a job of its own (a cluster's preemption): the sweep goes on
        raise SystemExit(status) from None
    except (InputError, TrajectoryError) as exc:
        # A user's mistake, not a bug: one clear line, no traceback, exit status 1.
        print(f"error: {exc}", file=sys.stderr)
        if not sweeping:
            raise SystemExit(1) from None
        log.error("job failed: %s", exc)
    except Exception:
        if not sweeping:
            raise
        log.exception("job failed")  # the traceback goes to the job's study.log


def cli() -> None:
    """The ``hmmskill`` command (a console script), the same as ``python -m studies``."""
    check_old_data_keys(sys.argv[1:])
    _CLI_PID[0] = os.getpid()
    _stop_on_signals()  # a sweep's launcher process too: it releases its folder
    try:
        main()
    except (KeyboardInterrupt, Terminated) as exc:  # stopped while launching or waiting
        what, status = _stopped(exc)
        print(f"{what}: stopped; a sweep's unfinished jobs have no results.csv, and the "
              "same command again resumes from the cache", file=sys.stderr)
        raise SystemExit(status) from None


if __name__ == "__main__":
    cli()
