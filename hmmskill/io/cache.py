"""A disk cache of arrays keyed by the settings and the code that made them.

An entry is a folder named by a hash of its key; it is built in a temporary folder and
renamed into place when complete, so an interrupted run leaves no entry at all and a
rerun (or a sweep restarted after a crash) redoes only what was not finished. Arrays are
stored as ``.npz`` without pickle, beside a ``key.json`` saying what made them and which
arrays the entry holds.

``code`` names the modules whose code made an entry (``"hmmskill.worlds.sm2"``, a
module object, or a function): their source is hashed into the key, as
``joblib.Memory`` hashes a function's code, so an edit to the simulation or the
training can never be answered with the old code's arrays. A package counts with all
its ``.py`` files; a module of another installed distribution counts by that
distribution's version (``mujoco 3.1.6``), since its source may not be at hand.

An entry that cannot be read back whole (a truncated or missing ``arrays.npz``, a
``key.json`` that does not match it) is logged as damaged, removed and rebuilt.

A cache that cannot store entries (a read-only folder, a full disk) costs time, never
the run: ``unwritable`` says so before any work, and an entry that fails to be stored
is logged once; from then on the cache only reads (``read_only``) and ``get_or_make``
returns what it made without storing it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import importlib.metadata
import inspect
import json
import logging
import os
import shutil
import uuid
import zipfile
import zlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import ModuleType

import numpy as np

from .atomic import atomic_dir

log = logging.getLogger(__name__)

Arrays = dict[str, np.ndarray]
Code = Iterable[ModuleType | str | Callable]

#: the distribution whose modules (hmmskill, studies) are hashed by their source
PROJECT = "hmmskill"
#: what reading a damaged entry can raise
DAMAGE = (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error)


def cache_key(key: Mapping) -> str:
    """A stable hash of a JSON-able mapping (order of keys does not matter)."""
    text = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _module_files(module: ModuleType) -> list[Path]:
    paths = getattr(module, "__path__", None)
    if paths:  # a package: every .py file under it
        return sorted(f for p in paths for f in Path(p).rglob("*.py"))
    return [Path(module.__file__)]


@functools.cache
def _installed() -> dict[str, list[str]]:
    """Top-level module -> installed distributions: one scan of every installed
    package's metadata, slow enough to do once per process."""
    return importlib.metadata.packages_distributions()


def _distributions(top: str) -> tuple[str, ...]:
    return tuple(_installed().get(top, ()))


def _by_source(module: ModuleType) -> bool:
    """Ours (or no installed distribution's): hashed by source, else by version."""
    dists = _distributions(module.__name__.partition(".")[0])
    return not dists or any(d.lower() == PROJECT for d in dists)


def _version(module: ModuleType) -> str:
    top = module.__name__.partition(".")[0]
    for dist in _distributions(top):
        try:
            return f"{dist} {importlib.metadata.version(dist)}"
        except importlib.metadata.PackageNotFoundError:
            continue
    return f"{top} {getattr(module, '__version__', 'unknown version')}"


def code_digest(code: Code) -> str:
    """A hash of the source of the given modules, packages or functions (see above)."""
    digest = hashlib.sha256()
    for item in code:
        if isinstance(item, str):
            item = importlib.import_module(item)
        if isinstance(item, ModuleType):
            name = item.__name__
            if not _by_source(item):
                digest.update(f"{name}: {_version(item)}\n".encode())
                continue
            paths = getattr(item, "__path__", None)
            root = Path(next(iter(paths))) if paths else Path(item.__file__).parent
            for path in _module_files(item):
                digest.update(f"{name}/{path.relative_to(root).as_posix()}\n".encode())
                digest.update(path.read_bytes())
        elif callable(item):
            digest.update(f"{item.__module__}.{item.__qualname__}\n".encode())
            digest.update(inspect.getsource(item).encode())
        else:
            raise TypeError(f"code must hold modules, module names or functions, got {item!r}")
    return digest.hexdigest()[:20]


def _code_names(code: Code) -> list[str]:
    return [item if isinstance(item, str) else
            item.__name__ if isinstance(item, ModuleType) else
            f"{item.__module__}.{item.__qualname__}" for item in code]


class ArrayCache:
    """``get_or_make(kind, key, make, code=...)``: load the entry or make and store it."""

    def __init__(self, root: str | Path, enabled: bool = True):
        self.root = Path(root)
        self.enabled = enabled
        #: why new entries are not stored (None: they are); entries found are still read
        self.read_only: str | None = None

    def unwritable(self) -> str | None:
        """Why no entry could be stored under ``root``, as far as can be told before
        writing (None: one could), from the nearest of its folders that exists."""
        path = next(p for p in (self.root, *self.root.parents) if p.exists())
        if not path.is_dir():
            return f"{path} is a file, not a folder"
        if os.access(path, os.W_OK | os.X_OK):
            return None
        read_only = os.statvfs(path).f_flag & os.ST_RDONLY
        return f"{path} is {'on a read-only file system' if read_only else 'not writable'}"

    def entry(self, kind: str, key: Mapping, code: Code = ()) -> Path:
        """The entry's folder; ``code`` as given to ``get_or_make``."""
        return self.root / kind / cache_key(self._full_key(key, tuple(code)))

    @staticmethod
    def _full_key(key: Mapping, code: tuple) -> dict:
        if not code:
            return dict(key)
        return {**key, "__code__": {"modules": _code_names(code), "hash": code_digest(code)}}

    def get_or_make(self, kind: str, key: Mapping, make: Callable[[], Arrays],
                    code: Code = ()) -> Arrays:
        """The arrays ``make()`` returned for this ``key`` and ``code``, made at most once.

        ``key``: the settings (JSON-able); ``code``: the modules whose source made the
        arrays (see the module docstring), hashed into the key.
        """
        if not self.enabled:
            return make()
        code = tuple(code)
        full = self._full_key(key, code)
        folder = self.root / kind / cache_key(full)
        if folder.exists():
            try:
                arrays = self._load(folder)
            except DAMAGE as error:
                log.warning("cache: damaged entry %s %s (%s: %s), rebuilding", kind,
                            folder.name, type(error).__name__, error)
                _remove(folder)
            else:
                log.info("cache hit: %s %s", kind, folder.name)
                return arrays
        arrays = make()
        if self.read_only is None:
            self._store(kind, folder, full, arrays)
        return arrays

    def _store(self, kind: str, folder: Path, full: dict, arrays: Arrays) -> None:
        try:
            with atomic_dir(folder) as tmp:
                np.savez(tmp / "arrays.npz", **arrays)
                manifest = {"key": full, "arrays": {name: [str(np.asarray(a).dtype),
                                                          list(np.shape(a))]
                                                    for name, a in arrays.items()}}
                (tmp / "key.json").write_text(json.dumps(manifest, sort_keys=True,
                                                         indent=1, default=str))
        except OSError as error:  # what was made is kept: only the time to remake is lost
            self.read_only = f"{error.filename or self.root}: {error.strerror or error}"
            log.warning("cache: cannot store %s %s (%s); the run goes on without storing "
                        "new entries", kind, folder.name, self.read_only)
            return
        log.info("cached: %s %s", kind, folder.name)

    @staticmethod
    def _load(folder: Path) -> Arrays:
        """Every array of an entry, read in full, checked against its manifest."""
        manifest = json.loads((folder / "key.json").read_text())
        with np.load(folder / "arrays.npz", allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}  # reads and CRC-checks all
        if "arrays" not in manifest:  # an entry of the layout before manifests: whole
            return arrays
        expected = {name: (dtype, tuple(shape))
                    for name, (dtype, shape) in manifest["arrays"].items()}
        found = {name: (str(a.dtype), a.shape) for name, a in arrays.items()}
        if found != expected:
            raise ValueError(f"arrays.npz holds {sorted(found)} with other shapes or types "
                             f"than key.json lists ({sorted(expected)})")
        return arrays


def _remove(folder: Path) -> None:
    """Move a damaged entry aside (atomically, so no reader sees half of it), then delete."""
    aside = folder.with_name(f".{folder.name}.{uuid.uuid4().hex[:6]}.damaged.part")
    try:
        os.rename(folder, aside)
    except FileNotFoundError:  # another process removed it first
        return
    except OSError as error:  # a read-only cache: rebuilt in memory, left as it is
        log.warning("cache: cannot remove damaged entry %s (%s)", folder, error.strerror)
        return
    shutil.rmtree(aside, ignore_errors=True)
