"""Writing a file whole: under a unique staging name, fsynced, then renamed into place.

Every writer of the toolkit (dataset tables and manifest, eSMC models,
exports, the report) goes through :func:`atomic_path` or :func:`atomic_write`,
so a reader never sees half a file, two writers never share a staging name,
and a failed write leaves nothing behind.

``tempfile.mkstemp`` would give unique names, but its files are private
(mode 0600), and the files it stands in for are shared like any file the
user creates. A file opened exclusively under a fresh random name gets the
umask's permissions as any other does, without reading the process-wide
umask (which cannot be read without changing it).
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


def new_file(folder: Path, *, prefix: str = "", suffix: str = "") -> tuple[BinaryIO, Path]:
    """A new file ``folder/<prefix><random><suffix>``, open for writing bytes, and its path.

    Raises OSError as ``open`` does (a missing folder, a full or read-only disk).
    """
    while True:
        path = folder / f"{prefix}{secrets.token_hex(8)}{suffix}"
        try:
            return open(path, "xb"), path
        except FileExistsError:  # 64 random bits: next to never
            continue


@contextmanager
def atomic_path(path: str | os.PathLike[str], *, staging: str | os.PathLike[str] | None = None,
                make_folder: bool = False) -> Iterator[Path]:
    """A fresh staging path to write ``path``'s content to; on success it is fsynced and renamed to ``path``.

    For writers that need a file name (HDF5, matplotlib). The staging file
    exists (empty) when the block starts. If the block raises, the staging
    file is removed and ``path`` is left as it was.

    Parameters
    ----------
    path : path-like
        The file to write.
    staging : path-like, optional
        Folder of the staging file (on the same file system as ``path``);
        default ``path``'s folder, under the name ``.<name>.<random>.tmp``.
    make_folder : bool, default False
        Create ``path``'s folder if it is missing (else a missing folder is
        an OSError, before anything is written).

    Raises
    ------
    OSError
        As opening, syncing or renaming do.
    """
    path = Path(path)
    if make_folder:
        path.parent.mkdir(parents=True, exist_ok=True)
    folder = path.parent if staging is None else Path(staging)
    f, tmp = new_file(folder, prefix=f".{path.name}.", suffix=".tmp")
    f.close()
    try:
        yield tmp
        commit(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def commit(staged: Path, path: Path) -> None:
    """Put a written staging file in place: fsync it (its bytes reach the disk before its name does),
    then rename it over ``path`` (atomic within one file system)."""
    with open(staged, "rb+") as written:
        os.fsync(written.fileno())
    os.replace(staged, path)


@contextmanager
def atomic_write(path: str | os.PathLike[str], *, staging: str | os.PathLike[str] | None = None) -> Iterator[BinaryIO]:
    """A binary file to write ``path``'s content to, renamed into place when the block ends without error.

    As :func:`atomic_path`, with the staging file open for writing bytes.
    """
    with atomic_path(path, staging=staging) as tmp, open(tmp, "wb") as f:
        yield f


__all__ = ["atomic_path", "atomic_write", "commit", "new_file"]
