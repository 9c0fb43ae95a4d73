"""Exporters: a dataset's runs written in another tool's format (``puppy export <name>``).

Each is an :class:`Exporter` in :data:`EXPORTERS`, the registry the command
line is built from; a new format is a module and one line below.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from puppy_data.run import Run

from .pupy import export_pupy


@dataclass(frozen=True)
class Exporter:
    """A format ``puppy export`` writes.

    Attributes
    ----------
    name : str
        ``puppy export <name>``.
    write : callable (runs, path) -> str
        Writes the runs to ``path`` atomically (nothing is left of a failed
        write); returns the line the command prints.
    help : str
        One line for ``puppy export --help``.
    out : str
        What the command line calls the file written.
    one_run : bool
        Whether the format holds one run (the dataset's first by default) rather than all.
    """

    name: str
    write: Callable[[Sequence[Run], Path], str]
    help: str
    out: str
    one_run: bool = False


def _pupy(runs: Sequence[Run], path: Path) -> str:
    export_pupy(runs, path)
    return f"{path}: {len(runs)} run(s) in the PuPy layout (groups /0 .. /{len(runs) - 1})"


def _foxglove(runs: Sequence[Run], path: Path) -> str:
    from puppy_data.foxglove import write_foxglove
    from puppy_data.schema import DEFAULT_ROBOT

    from .foxglove import robot_model

    (run,) = runs
    # The 3D robot is this toolkit's Puppy; a run of another robot gets its trunk pose only.
    write_foxglove(run, path, robot_model() if run.meta.robot == DEFAULT_ROBOT else None)
    return (f"{path}: run {run.meta.run_id} for Foxglove ({run.n_samples} samples); "
            "open it with the layout docs/foxglove-layout.json")


#: Every format ``puppy export`` writes, by its command-line name.
EXPORTERS: dict[str, Exporter] = {e.name: e for e in (
    Exporter("pupy", _pupy, "the PuPy HDF5 layout, one experiment group per run", "FILE.h5"),
    Exporter("foxglove", _foxglove, "one run as an MCAP file for Foxglove: a JSON message per sample, the robot "
                                    "in 3D, the events as logs (see docs/foxglove.md)", "FILE.mcap", one_run=True),
)}

__all__ = ["EXPORTERS", "Exporter", "export_pupy"]
