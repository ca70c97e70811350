"""Run folders that never collide: a unique name, and one live owner per folder.

``${unique:}`` (in ``conf/config.yaml``) ends every run and sweep folder's name with a
short random suffix, so runs started in the same second get folders of their own. It is
cached on the config, and Hydra copies that cache into every job's config (workers of
the joblib and submitit launchers included), so all jobs of a sweep resolve one folder.

``ClaimCallback`` takes an exclusive lock (``fcntl.flock`` on ``.owner.lock``) on the run
or sweep folder before Hydra writes anything into it. A second run that finds the lock
held by a live process stops with one ``error:`` line; the kernel drops the lock when its
process dies, so the folder of a crashed run can be used again.

A run keeps a record of the files it writes in its folder (through
``hmmskill.io.atomic``), ``.outputs.json``: each file's path relative to the folder,
its size and its modification time, rewritten atomically after every file. A rerun in
the same folder first removes the files of that record that are still as the earlier
run left them, and nothing else: a folder without a record (a user's own, or one from
before records were kept) loses nothing. Where a run is about to write over a file that
no run is proven to have written, that file is first renamed aside (``report.md`` ->
``report.orig.md``): no run destroys a file it did not write.
"""

from __future__ import annotations

import atexit
import fcntl
import hashlib
import json
import logging
import os
import re
import socket
import stat
import sys
import time
import uuid
from pathlib import Path, PurePosixPath

from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

from hmmskill.io.atomic import watch_writes, write_text

log = logging.getLogger(__name__)

LOCK_NAME = ".owner.lock"
MAX_NAME = 120  # characters of a job folder's name, hash included

_held: dict[Path, int] = {}  # folder -> open, locked file descriptor


def unique_suffix() -> str:
    """Six random hex digits: 16.7 million names, so two runs will not draw the same."""
    return uuid.uuid4().hex[:6]


def safe_name(*parts) -> str:
    """A folder name from ``parts`` joined by ``_``: no ``/``, ``*`` or spaces, bounded.

    Overrides can hold data globs (``data.source=runs/*.csv``); every character
    but letters, digits and ``.,=+-@%`` becomes ``-``. A name longer than ``MAX_NAME``
    is cut and ends with a hash of the whole, so different names stay different.
    """
    text = "_".join(str(p) for p in parts if str(p) != "")
    text = re.sub(r"[^A-Za-z0-9._,=+@%-]", "-", text)
    if len(text) > MAX_NAME:
        digest = hashlib.sha256(text.encode()).hexdigest()[:8]
        text = f"{text[:MAX_NAME - 9]}~{digest}"
    return text


#: Overrides a job folder does not name: the study is named anyway, the cache never
#: changes a number.
UNNAMED_KEYS = ("study", "cache_dir", "use_cache")
#: Longest value a job folder shows in full; a longer one is cut (the hash keeps names
#: of different jobs apart).
SHORT_VALUE = 24


def short_override(override: str) -> tuple[str, str]:
    """``(key, value)`` of one override as a folder name shows it: no ``+``/``~``
    prefix, ``study.`` dropped, and a
    path value by its last part (``data/runs/*.csv`` -> ``*.csv``), cut to
    ``SHORT_VALUE`` characters."""
    key, _, value = override.lstrip("+~").partition("=")
    key = key.removeprefix("study.")
    value = value.rstrip("/").rsplit("/", 1)[-1]
    if len(value) > SHORT_VALUE:
        value = value[:SHORT_VALUE - 1] + "~"
    return key, value


def job_folder(num, study, overrides) -> str:
    """A sweep job's folder: its number, the study and its overrides in short form, by
    key (as Hydra's ``override_dirname``), so that what a sweep varies stays readable
    beside long data paths. Bounded as ``safe_name``; where a value was shortened, a
    hash of the full overrides keeps two jobs whose short forms agree apart."""
    named = [o for o in overrides if o.lstrip("+~").partition("=")[0] not in UNNAMED_KEYS]
    short = [short_override(o) for o in named]
    name = safe_name(num, study, ",".join(f"{k}={v}" if v else k for k, v in sorted(short)))
    if all(v == o.lstrip("+~").partition("=")[2] for (_, v), o in zip(short, named)):
        return name
    digest = hashlib.sha256(",".join(sorted(named)).encode()).hexdigest()[:8]
    return f"{name[:MAX_NAME - 9]}~{digest}"


OmegaConf.register_new_resolver("unique", unique_suffix, use_cache=True, replace=True)
OmegaConf.register_new_resolver("safe_name", safe_name, replace=True)
OmegaConf.register_new_resolver("job_folder", job_folder, replace=True)


class FolderInUse(RuntimeError):
    """Another live process owns the folder."""


def claim(folder: str | os.PathLike) -> Path:
    """Create ``folder`` if needed and own it until ``release`` or this process ends.

    Raises FolderInUse, naming the owner, if another live process holds it.
    """
    folder = Path(folder).resolve()
    if folder in _held:
        return folder
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 200, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise FolderInUse(f"folder {folder} is in use by another live run ({owner}); "
                              "wait for it to end or choose another folder") from None
        try:  # the owner may have released (unlinked) the file between open and lock
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}, since "
                  f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n".encode(), 0)
    _held[folder] = fd
    return folder


def release(folder: str | os.PathLike) -> None:
    """Give up a folder taken by ``claim`` in this process (no-op otherwise)."""
    folder = Path(folder).resolve()
    fd = _held.pop(folder, None)
    if fd is None:
        return
    (folder / LOCK_NAME).unlink(missing_ok=True)
    os.close(fd)


@atexit.register
def _release_all() -> None:
    for folder in list(_held):
        release(folder)


def _claim_or_exit(folder) -> None:
    try:
        claim(folder)
    except FolderInUse as exc:
        # Callbacks' exceptions become warnings in Hydra: exit here, before any output.
        print(f"error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None
    except OSError as exc:  # a parent that is a file, no permission, a full disk
        print(f"error: cannot make or write the run folder {folder}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        raise SystemExit(1) from None


# ------------------------------------------------------------ a run's record of outputs
RECORD_NAME = ".outputs.json"
#: what Hydra and this module keep in a run folder: never a run's output
OWN_NAMES = frozenset({".hydra", "study.log", LOCK_NAME, RECORD_NAME})
#: names a log line lists before "and N more"
LISTED = 8

#: run folder -> the files this process has written in it: relative path -> [size, mtime_ns]
_outputs: dict[Path, dict[str, list[int]]] = {}


def _absolute(path) -> Path:
    return Path(os.path.abspath(path))  # not resolve(): no link followed, as written


def _names(names) -> str:
    names = sorted(names)
    more = f", and {len(names) - LISTED} more" if len(names) > LISTED else ""
    return ", ".join(names[:LISTED]) + more


def begin_outputs(folder) -> None:
    """Remove what an earlier run recorded it wrote in ``folder`` (and still as it left
    it), then record every file this process writes under ``folder``; the log says what
    was removed and what was kept."""
    folder = _absolute(folder)
    _outputs.pop(folder, None)
    removed, changed = _remove_earlier(folder)
    kept = sorted(f"{p.name}/" if p.is_dir() else p.name for p in folder.iterdir()
                  if p.name not in OWN_NAMES)
    if removed is None:
        if kept:
            log.info("%s has no record of an earlier run's outputs (%s): nothing removed, "
                     "kept (%s)", folder, RECORD_NAME, _names(kept))
    elif removed or changed or kept:
        log.info("%s held an earlier run's outputs: removed (%s)%s%s", folder,
                 _names(removed) or "none left",
                 f"; kept, changed since it wrote them ({_names(changed)})" if changed else "",
                 f"; kept what no run wrote ({_names(kept)})" if kept else "")
    _outputs[folder] = {}


def end_outputs(folder) -> None:
    """Stop recording what is written in ``folder``."""
    _outputs.pop(_absolute(folder), None)


def _remove_earlier(folder: Path) -> tuple[list[str] | None, list[str]]:
    """(removed, kept as changed) files of the earlier run's record; removed is None
    without a record. The record goes too: what it listed and is kept is no run's now."""
    record = folder / RECORD_NAME
    try:
        files = json.loads(record.read_text())["files"]
        files = {str(k): [int(v[0]), int(v[1])] for k, v in files.items()}
    except FileNotFoundError:
        return None, []
    except (OSError, ValueError, KeyError, TypeError, IndexError, AttributeError) as error:
        log.warning("%s: unreadable (%s): nothing removed", record, error)
        return None, []
    removed, changed = [], []
    for name, (size, mtime) in sorted(files.items()):
        path = _inside(folder, name)
        try:
            info = path.lstat() if path is not None else None
        except FileNotFoundError:
            continue
        if info is not None and stat.S_ISREG(info.st_mode) \
                and [info.st_size, info.st_mtime_ns] == [size, mtime]:
            path.unlink()
            removed.append(name)
            _remove_emptied(path.parent, folder)
        else:
            changed.append(name)
    record.unlink()
    return removed, changed


def _remove_emptied(parent: Path, folder: Path) -> None:
    """The folders (``figures/``) that removing a recorded file left empty: no data."""
    while parent != folder and parent.is_relative_to(folder):
        try:
            parent.rmdir()  # only if empty
        except OSError:
            return
        parent = parent.parent


def _inside(folder: Path, name: str) -> Path | None:
    """``folder / name`` if that is inside ``folder`` (no ``..``, no link out of it)."""
    parts = PurePosixPath(name).parts
    if not parts or PurePosixPath(name).is_absolute() or ".." in parts:
        return None
    path = folder.joinpath(*parts)
    return path if path.parent.resolve().is_relative_to(folder.resolve()) else None


def _recording(path: Path) -> tuple[Path, str] | None:
    """(run folder, path relative to it) if ``path`` is in a folder being recorded."""
    path = _absolute(path)
    for folder in _outputs:
        if path.is_relative_to(folder) and path != folder / RECORD_NAME:
            return folder, path.relative_to(folder).as_posix()
    return None


def _aside(path: Path) -> Path:
    """A free name beside ``path``: ``report.orig.md``, ``report.orig-2.md``, ..."""
    for n in range(1, 10_000):
        tag = "orig" if n == 1 else f"orig-{n}"
        candidate = path.with_name(f"{path.stem}.{tag}{path.suffix}")
        if not os.path.lexists(candidate):
            return candidate
    raise FileExistsError(f"no free name beside {path}")


def _before_write(path: Path) -> None:
    """A file about to be replaced that this run did not write, and an earlier run's
    record did not prove a run's (it removed those), is a user's: rename it aside."""
    found = _recording(path)
    if found is None or found[1] in _outputs[found[0]] or not os.path.lexists(path):
        return
    aside = _aside(Path(path))
    os.rename(path, aside)
    log.warning("%s: not a run's output; kept as %s, this run's file takes its name",
                path, aside.name)


def _after_write(path: Path) -> None:
    found = _recording(path)
    if found is None:
        return
    folder, name = found
    info = os.stat(path)
    _outputs[folder][name] = [info.st_size, info.st_mtime_ns]
    write_text(folder / RECORD_NAME, json.dumps(
        {"about": "the files a run of hmmskill wrote in this folder (size, mtime_ns): a "
                  "rerun here removes those still unchanged, and nothing else",
         "files": _outputs[folder]}, indent=1, sort_keys=True) + "\n")


watch_writes(_before_write, _after_write)


class ClaimCallback(Callback):
    """Hydra callback: own the run folder (or the sweep folder) before Hydra writes to it."""

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        _claim_or_exit(config.hydra.run.dir)

    def on_job_end(self, config: DictConfig, **kwargs) -> None:
        if config.hydra.mode == RunMode.MULTIRUN:  # a single run's report.md comes later
            end_outputs(config.hydra.runtime.output_dir)

    def on_run_end(self, config: DictConfig, **kwargs) -> None:
        end_outputs(config.hydra.runtime.output_dir)
        release(config.hydra.run.dir)

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        _claim_or_exit(config.hydra.sweep.dir)

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        release(config.hydra.sweep.dir)
