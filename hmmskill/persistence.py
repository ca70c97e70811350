"""A ``DiscreteHMM`` on disk: a versioned ``.npz`` of its header (format, version, sizes,
topology, training settings) and arrays, without pickle, written atomically; a file
whose parameters break its topology is refused on reading."""

from __future__ import annotations

import json
import os
import zipfile

import numpy as np

from .io.atomic import atomic_path

FORMAT_NAME = "hmmskill.DiscreteHMM"
FORMAT_VERSION = 1
#: Training settings a saved model keeps (the seed, backend and verbosity are the user's).
SAVED_SETTINGS = ("n_iter", "tol", "floor", "n_init", "params", "init_params")


def save(model, path: str | os.PathLike) -> None:
    """Write ``model`` (a ``DiscreteHMM``) as a portable ``.npz`` (no pickle), atomically."""
    model._check_params()
    header = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "n_states": int(model.n_states),
        "n_symbols": list(model.alphabet_sizes),
        "topology": model.topology,
        "max_jump": int(model.max_jump),
        "training": {name: getattr(model, name) for name in SAVED_SETTINGS},
    }
    arrays = {"header": np.array(json.dumps(header)),
              "startprob": model.startprob_, "transmat": model.transmat_}
    for r, B in enumerate(model.emissionprob_):
        arrays[f"emission_{r}"] = B
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:  # mode from the umask
        np.savez(fh, **arrays)


def load(cls, path: str | os.PathLike):
    """A ``cls`` (``DiscreteHMM``) read from a file ``save`` wrote; a corrupt or foreign
    file is a ValueError naming it."""
    def unreadable(exc):
        if "pickle" in str(exc):  # numpy's advice to load it with pickle: never that
            exc = "it holds pickled Python objects, which a saved model never does"
        return ValueError(f"{path} is not a readable hmmskill model file: {exc}")

    try:
        data = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise unreadable(exc) from exc
    if not isinstance(data, np.lib.npyio.NpzFile):  # a .npy: load promises ValueError
        raise ValueError(f"{path} is not an hmmskill DiscreteHMM file: it holds one "  # noqa: TRY004
                         "array, not a saved model's .npz archive")
    with data:
        try:
            header = json.loads(str(data["header"]))
            arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            raise unreadable(exc) from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise ValueError(f"{path} is not an hmmskill DiscreteHMM file")
    if header.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{path} has format version {header.get('version')!r}; this hmmskill "
            f"reads version {FORMAT_VERSION}"
        )
    try:
        sizes = header["n_symbols"]
        one = isinstance(sizes, list) and len(sizes) == 1
        training = header.get("training", {})
        if not isinstance(training, dict) or set(training) - set(SAVED_SETTINGS):
            raise ValueError(f"unknown training settings {training!r}")
        model = cls(header["n_states"], sizes[0] if one else sizes, header["topology"],
                    header["max_jump"], **training)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path} has a bad header ({exc!r})") from exc
    model.n_symbols_ = model.n_symbols
    try:
        model.startprob_ = arrays["startprob"]
        model.transmat_ = arrays["transmat"]
        model.emissionprob_ = [arrays[f"emission_{r}"] for r in range(model.n_streams)]
    except KeyError as exc:
        raise ValueError(f"{path} is missing array {exc}") from exc
    try:
        model._check_params()
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
    return model
