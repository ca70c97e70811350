"""Run folders that never collide: a unique name, and one live owner per folder.

``${unique:}`` (in ``conf/config.yaml``) ends every run and sweep folder's name with a
short random suffix, so runs started in the same second get folders of their own. It is
cached on the config, and Hydra copies that cache into every job's config (workers of
the joblib and submitit launchers included), so all jobs of a sweep resolve one folder.

``ClaimCallback`` takes an exclusive lock (``fcntl.flock`` on ``.owner.lock``) on the run
or sweep folder before Hydra writes anything into it. A second run that finds the lock
held by a live process stops with one ``error:`` line; the kernel drops the lock when its
process dies, so the folder of a crashed run can be used again.
"""

from __future__ import annotations

import atexit
import fcntl
import hashlib
import os
import re
import socket
import sys
import time
import uuid
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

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


class ClaimCallback(Callback):
    """Hydra callback: own the run folder (or the sweep folder) before Hydra writes to it."""

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        _claim_or_exit(config.hydra.run.dir)

    def on_run_end(self, config: DictConfig, **kwargs) -> None:
        release(config.hydra.run.dir)

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        _claim_or_exit(config.hydra.sweep.dir)

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        release(config.hydra.sweep.dir)
