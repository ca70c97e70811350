"""Progress bars for long work, shown only where a person watches.

``progress(iterable, desc=...)`` is a ``tqdm`` bar on standard error when it is a
terminal, and nothing at all otherwise (logs, CI, a launcher's captured output).
``HMMSKILL_PROGRESS=0`` turns the bars off, ``=1`` on whatever the output. A sweep's
jobs each get their own line: the app calls ``set_job(label, position)`` once per job.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable

from tqdm import tqdm

_job = {"label": "", "position": None}


def set_job(label: str = "", position: int | None = None) -> None:
    """Prefix every bar with ``label`` and draw it on line ``position`` (a sweep's job)."""
    _job.update(label=label, position=position)


def _disabled() -> bool | None:
    setting = os.environ.get("HMMSKILL_PROGRESS", "")
    if setting in ("0", "1"):
        return setting == "0"
    return None  # tqdm's rule: off unless standard error is a terminal


def progress(iterable: Iterable | None = None, *, desc: str, total: int | None = None,
             unit: str = "it") -> tqdm:
    """A bar over ``iterable`` (or updated by hand up to ``total``); closes itself."""
    return tqdm(iterable, total=total, desc=f"{_job['label']}{desc}", unit=unit,
                disable=_disabled(), position=_job["position"], leave=False,
                file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
