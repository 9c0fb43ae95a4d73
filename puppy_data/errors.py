"""Errors of the data layer.

Every error names the file it is about, so that the command line can print
one line, ``FILE: problem``, and exit non-zero.
"""

from __future__ import annotations

import os


class PuppyError(Exception):
    """Base of all errors the toolkit reports to a user as one line."""

    def __init__(self, path: str | os.PathLike[str] | None, problem: str):
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path else problem)

    def __reduce__(self):
        # Rebuilt from (path, problem), so that an error raised in a worker
        # process reaches the command line as itself.
        return type(self), (self.path, self.problem)


class RunFileError(PuppyError):
    """A run file (canonical MCAP) cannot be read or breaks the data contract."""


class DatasetError(PuppyError):
    """A dataset folder is missing, malformed, locked or inconsistent."""
