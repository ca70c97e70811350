"""Symbol sequences checked for a model's streams before any work: hmmlearn's layouts
(a list of arrays, or all samples in one array cut by ``lengths``), integer symbols in
each stream's alphabet, no masked arrays; an error names the sequence, sample and
stream. ``DiscreteHMM`` checks every input through here."""

from __future__ import annotations

import numpy as np


def refuse_masked(X, name: str) -> None:
    """A masked array's mask would be dropped silently by ``np.asarray``: refuse it."""
    if isinstance(X, np.ma.MaskedArray):
        raise TypeError(
            f"{name} is a masked array; DiscreteHMM does not model missing samples: "
            "drop them (cut the sequence there) or fill them before fitting or scoring"
        )


def as_symbols(sequence, alphabet_sizes: tuple[int, ...], name: str = "sequence") -> np.ndarray:
    """One sequence of a model with these streams' alphabets as an int64 (T, R) array,
    or a ValueError naming what is wrong."""
    refuse_masked(sequence, name)
    arr = np.asarray(sequence)
    R = len(alphabet_sizes)
    if arr.ndim == 1 and R == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[1] != R:
        expected = "(T,) or (T, 1)" if R == 1 else f"(T, {R})"
        raise ValueError(
            f"{name} has shape {arr.shape}; this model has {R} stream(s), so each "
            f"sequence must be {expected}"
        )
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty")
    if not np.issubdtype(arr.dtype, np.integer):
        if arr.dtype == bool or not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"{name} must hold integer symbols, got dtype {arr.dtype}")
        bad = ~np.isfinite(arr) | (arr != np.round(arr))
        if bad.any():
            t, r = np.argwhere(bad)[0]
            raise ValueError(
                f"{name} must hold integer symbols; sample {t}, stream {r} is {arr[t, r].item()!r}"
            )
    arr = arr.astype(np.int64)
    for r, m in enumerate(alphabet_sizes):
        col = arr[:, r]
        bad = (col < 0) | (col >= m)
        if bad.any():
            t = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{name}: symbol {col[t]} at sample {t}, stream {r} is out of range "
                f"[0, {m})"
            )
    return arr

def validated(X, lengths, alphabet_sizes: tuple[int, ...], name: str = "X"
              ) -> tuple[np.ndarray, np.ndarray]:
    """All sequences as one int64 (sum T, R) array and their lengths, checked.

    X is a list of sequences, or all samples in one array cut by ``lengths`` (see the
    class docstring). The common case (integer arrays of the right shape, symbols in
    range) is checked on the joined array in one pass; only when something is wrong
    does each sequence get the slow, precise check that names it.
    """
    refuse_masked(X, name)
    if lengths is not None or not isinstance(X, (list, tuple)):
        X = cut(np.asarray(X), lengths, name)
    if len(X) == 0:
        raise ValueError(f"{name} is empty: no sequence to fit or score")
    for i, x in enumerate(X):
        if isinstance(x, np.ma.MaskedArray):  # the name formatted only when needed
            refuse_masked(x, f"{name}[{i}]")
    R = len(alphabet_sizes)
    arrays = [np.asarray(s) for s in X]
    plain = all(a.dtype.kind in "iu" and a.size and
                (a.shape[1:] == (R,) if a.ndim == 2 else (a.ndim == 1 and R == 1))
                for a in arrays)
    if plain:
        # One sequence is viewed, not copied: scoring 1e7 symbols adds no 80 MB.
        if len(arrays) == 1:
            flat = arrays[0].reshape(len(arrays[0]), R)
        elif all(a.ndim == 1 for a in arrays):  # joined first, shaped once
            flat = np.concatenate(arrays).reshape(-1, R)
        else:
            flat = np.concatenate([a.reshape(len(a), R) for a in arrays])
        flat = flat.astype(np.int64, copy=False)
        sizes = np.asarray(alphabet_sizes)
        if flat.min(initial=0) >= 0 and np.all(flat.max(axis=0) < sizes):
            return flat, np.array([len(a) for a in arrays], dtype=np.int64)
    checked = [as_symbols(a, alphabet_sizes, f"{name}: sequence {i}")
               for i, a in enumerate(arrays)]
    return np.concatenate(checked), np.array([len(a) for a in checked], dtype=np.int64)

def cut(X: np.ndarray, lengths, name: str) -> list[np.ndarray]:
    """hmmlearn's layout: the sequences of X (n,) or (n, R), ``lengths`` long."""
    if X.ndim not in (1, 2):
        raise ValueError(f"{name} must be (n,) or (n, n_streams) with lengths, got "
                         f"shape {X.shape}")
    if lengths is None:
        return [X]
    lens = np.asarray(lengths)
    if (lens.ndim != 1 or lens.size == 0 or not np.issubdtype(lens.dtype, np.integer)
            or (lens < 1).any()):
        raise ValueError(f"lengths must be a non-empty list of ints >= 1, got {lengths!r}")
    if lens.sum() != len(X):
        raise ValueError(f"lengths sum to {int(lens.sum())}, but {name} has {len(X)} samples")
    return np.split(X, np.cumsum(lens)[:-1])
