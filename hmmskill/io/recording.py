"""Rerun recordings written to ``.rrd`` files, complete only once closed.

One explicit ``RecordingStream`` per run, saved with a default blueprint. The stream
writes to a temporary file that is renamed into place on ``close`` (after
``disconnect``, which writes the footer), so a crashed run leaves no ``recording.rrd``
that looks finished.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb


class Recording:
    """Log time series in bulk and static scene parts; ``close()`` to finish the file."""

    def __init__(self, path: str | os.PathLike, application_id: str, recording_id: str,
                 blueprint: rrb.Blueprint | None = None):
        self.path = Path(path)
        self._tmp = self.path.with_name(f".{self.path.name}.part")
        self.stream = rr.RecordingStream(application_id, recording_id=recording_id)
        self.stream.save(self._tmp, default_blueprint=blueprint)

    def series(self, entity: str, values, steps=None, timeline: str = "step",
               seconds_per_step: float | None = None) -> None:
        """A scalar time series on the ``timeline`` sequence (and ``sim_time`` if timed)."""
        values = np.asarray(values, dtype=float)
        steps = np.arange(len(values)) if steps is None else np.asarray(steps)
        indexes = [rr.TimeColumn(timeline, sequence=steps)]
        if seconds_per_step is not None:
            indexes.append(rr.TimeColumn("sim_time", duration=steps * seconds_per_step))
        self.stream.send_columns(entity, indexes=indexes,
                                 columns=rr.Scalars.columns(scalars=values))

    def poses(self, entity: str, translations, quaternions_wxyz=None, steps=None,
              timeline: str = "step", seconds_per_step: float | None = None) -> None:
        """A moving frame: positions (n, 3) and MuJoCo (w, x, y, z) quaternions (n, 4)."""
        translations = np.asarray(translations, dtype=float)
        steps = np.arange(len(translations)) if steps is None else np.asarray(steps)
        indexes = [rr.TimeColumn(timeline, sequence=steps)]
        if seconds_per_step is not None:
            indexes.append(rr.TimeColumn("sim_time", duration=steps * seconds_per_step))
        kwargs = {"translation": translations}
        if quaternions_wxyz is not None:
            q = np.asarray(quaternions_wxyz, dtype=float)
            kwargs["quaternion"] = q[:, [1, 2, 3, 0]]  # rerun wants (x, y, z, w)
        self.stream.send_columns(entity, indexes=indexes,
                                 columns=rr.Transform3D.columns(**kwargs))

    def static(self, entity: str, archetype) -> None:
        self.stream.log(entity, archetype, static=True)

    def close(self) -> None:
        self.stream.disconnect()
        os.replace(self._tmp, self.path)

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.stream.disconnect()
            self._tmp.unlink(missing_ok=True)


def read_row_counts(path: str | os.PathLike) -> dict[str, int]:
    """Rows per entity path in a recording (for tests and checks)."""
    counts: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream().collect().stream():
        counts[chunk.entity_path] = counts.get(chunk.entity_path, 0) + chunk.num_rows
    return counts
