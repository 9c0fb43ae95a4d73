"""New files of unique names, for writing a file whole and renaming it into place.

``tempfile.mkstemp`` would do, but its files are private (mode 0600), and the
files it stands in for (dataset tables, run files, eSMC models) are shared
like any file the user creates. A file opened exclusively under a fresh
random name gets the umask's permissions as any other does, without reading
the process-wide umask (which cannot be read without changing it).
"""

from __future__ import annotations

import secrets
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
