"""Operations <-> a flat dict of numpy arrays (for `ArrayCache` and `.npz` files, no pickle).

Per-sample arrays of all operations are concatenated along the sample axis and cut
back with `n_samples`; mistake onsets likewise with `n_mistakes`. Qualities are stored
as indices into QUALITIES, body names once. `FORMAT_VERSION` is part of the arrays and
should be part of any cache key, so a change of layout never reads an old entry.
"""

import numpy as np

from hmmskill.worlds.sm2.operator import QUALITIES
from hmmskill.worlds.sm2.record import Operation

FORMAT_VERSION = 1
# Fields with one row per sample, concatenated over operations.
PER_SAMPLE = ("t", "joints", "z", "vz", "xy", "command_vz", "grip", "drive", "phase",
              "screw_angle", "unit_height", "body_positions", "body_quaternions")


def to_arrays(operations):
    """A dict of arrays holding `operations` exactly (see `from_arrays`)."""
    if len(operations) == 0:
        raise ValueError("operations is empty: nothing to store")
    names = {tuple(op.body_names) for op in operations}
    if len(names) != 1:
        raise ValueError(f"operations disagree on body_names: {sorted(names)}")
    arrays = {name: np.concatenate([np.asarray(getattr(op, name)) for op in operations])
              for name in PER_SAMPLE}
    arrays.update(
        format_version=np.array(FORMAT_VERSION),
        index=np.array([op.index for op in operations], dtype=np.int64),
        quality=np.array([QUALITIES.index(op.quality) for op in operations], dtype=np.int64),
        n_samples=np.array([len(op.t) for op in operations], dtype=np.int64),
        n_mistakes=np.array([len(op.mistake_onsets) for op in operations], dtype=np.int64),
        mistake_onsets=np.concatenate(
            [np.asarray(op.mistake_onsets, dtype=np.int64) for op in operations]),
        rest_posture=np.stack([op.rest_posture for op in operations]),
        body_names=np.array(operations[0].body_names),
    )
    return arrays


def from_arrays(arrays):
    """The list of Operations stored by `to_arrays`."""
    version = int(arrays["format_version"])
    if version != FORMAT_VERSION:
        raise ValueError(f"operation arrays have format_version {version}, "
                         f"this code reads {FORMAT_VERSION}")
    sample_cuts = np.cumsum(arrays["n_samples"])[:-1]
    per_sample = {name: np.split(arrays[name], sample_cuts) for name in PER_SAMPLE}
    onsets = np.split(arrays["mistake_onsets"], np.cumsum(arrays["n_mistakes"])[:-1])
    body_names = tuple(str(b) for b in arrays["body_names"])
    return [
        Operation(index=int(index), quality=QUALITIES[int(quality)],
                  mistake_onsets=onsets[i], rest_posture=arrays["rest_posture"][i],
                  body_names=body_names,
                  **{name: per_sample[name][i] for name in PER_SAMPLE})
        for i, (index, quality) in enumerate(zip(arrays["index"], arrays["quality"]))
    ]
