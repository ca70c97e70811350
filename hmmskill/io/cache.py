"""A disk cache of arrays keyed by the settings that made them.

An entry is a folder named by a hash of its key; it is built in a temporary folder and
renamed into place when complete, so an interrupted run leaves no entry at all and a
rerun (or a sweep restarted after a crash) redoes only what was not finished. Arrays are
stored as ``.npz`` without pickle, beside a ``key.json`` saying what made them.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from .atomic import atomic_dir

log = logging.getLogger(__name__)

Arrays = dict[str, np.ndarray]


def cache_key(key: Mapping) -> str:
    """A stable hash of a JSON-able mapping (order of keys does not matter)."""
    text = json.dumps(key, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class ArrayCache:
    """``get_or_make(kind, key, make)``: load the entry for ``key`` or make and store it."""

    def __init__(self, root: str | Path, enabled: bool = True):
        self.root = Path(root)
        self.enabled = enabled

    def entry(self, kind: str, key: Mapping) -> Path:
        return self.root / kind / cache_key(key)

    def get_or_make(self, kind: str, key: Mapping, make: Callable[[], Arrays]) -> Arrays:
        if not self.enabled:
            return make()
        folder = self.entry(kind, key)
        if (folder / "arrays.npz").exists():
            log.info("cache hit: %s %s", kind, folder.name)
            with np.load(folder / "arrays.npz", allow_pickle=False) as data:
                return {name: data[name] for name in data.files}
        arrays = make()
        with atomic_dir(folder) as tmp:
            np.savez(tmp / "arrays.npz", **arrays)
            (tmp / "key.json").write_text(json.dumps(key, sort_keys=True, indent=1,
                                                     default=str))
        log.info("cached: %s %s", kind, folder.name)
        return arrays
