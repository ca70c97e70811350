"""Write files and folders so that a half-written result never looks complete.

An error while writing names the file that was to be written (not the temporary file
beside it), and leaves no temporary file behind. ``watch_writes`` lets a run folder keep
a record of the files put into it (``studies._app.runfolder``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path


def _read_umask() -> int:
    # os.umask can only read it by setting it: do that once, at import, not per write
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: mkstemp and mkdtemp make 0600 files and 0700 folders; the final ones get the mode a
#: plain open() or mkdir() would give them
_UMASK = _read_umask()
FILE_MODE = 0o666 & ~_UMASK
DIR_MODE = 0o777 & ~_UMASK


def _check_target(path: Path) -> None:
    """A file can be written at ``path``: else an error naming ``path`` (not the
    temporary file beside it) and what is in the way."""
    if path.is_dir():
        raise IsADirectoryError(f"cannot write {path}: it is a folder; give a file name "
                                "inside it")
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise NotADirectoryError(f"cannot write {path}: {parent} is a file, not "
                                         "a folder")
            break


#: (before, after) pairs: ``before(path)`` just before a file is put at ``path``,
#: ``after(path)`` once it is there
_WATCHERS: list[tuple[Callable[[Path], None], Callable[[Path], None]]] = []


def watch_writes(before: Callable[[Path], None], after: Callable[[Path], None]) -> None:
    """Call ``before(path)`` just before ``atomic_path`` puts a file at ``path`` (the old
    file, if any, still there) and ``after(path)`` once the new one is in place."""
    _WATCHERS.append((before, after))


@contextmanager
def _naming(path: Path) -> Iterator[None]:
    """An OSError raised for a temporary file of ``path`` (or for no file) is raised
    for ``path``: a full disk names the file being written, not ``.NAME.xyz.part``."""
    try:
        yield
    except OSError as error:
        name = os.path.basename(error.filename) if isinstance(error.filename, str) else ""
        ours = name.startswith(f".{path.name}.") and name.endswith(".part")
        if error.strerror is None or not (error.filename is None or ours):
            raise
        raise OSError(error.errno, error.strerror, str(path)) from error  # same subclass


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it into place only on success."""
    path = Path(path)
    _check_target(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _naming(path):
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    tmp = Path(tmp)
    try:
        with _naming(path):
            yield tmp
            tmp.chmod(FILE_MODE)
        for before, _ in _WATCHERS:
            before(path)
        with _naming(path):
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    for _, after in _WATCHERS:
        after(path)


@contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; rename it to ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part"))
    try:
        yield tmp
        if path.exists():  # another process finished the same entry first: keep theirs
            return
        tmp.chmod(DIR_MODE)
        os.rename(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write a text file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write a binary file atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
