"""Exporters: a dataset's runs written in another tool's format (``puppy export <name>``).

Each is an :class:`Exporter` in :data:`EXPORTERS`, the registry the command
line is built from; a new format is a module and one line below.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from puppy_data.run import Run

from .pupy import export_pupy


class ExportOption(NamedTuple):
    """A command-line option of one format: ``flag`` (``--root``) reaches its ``write`` as the keyword of
    its name (``root``), None when not given."""

    flag: str
    metavar: str
    help: str
    type: Callable[[str], Any] = str

    @property
    def keyword(self) -> str:
        return self.flag.lstrip("-").replace("-", "_")


@dataclass(frozen=True)
class Exporter:
    """A format ``puppy export`` writes.

    Attributes
    ----------
    name : str
        ``puppy export <name>``.
    write : callable (runs, out, **options) -> str
        Writes the runs (a sequence that may read each run when reached) to
        ``out`` atomically (nothing is left of a failed write); returns the
        line the command prints.
    help : str
        One line for ``puppy export --help``.
    out : str
        What the command line calls what ``--out`` names.
    example : str
        Its most common use, a whole command, shown by its ``--help``.
    one_run : bool
        Whether the format holds one run (the dataset's first by default) rather than all.
    out_type : callable str -> object
        What ``--out`` is made into for ``write``: a path (the default), or
        the text itself where it names no file (a Minari dataset id).
    options : tuple of ExportOption
        The format's own options, handed to ``write`` as keywords.
    check : callable (out, **options) -> None, optional
        Refuses a bad ``--out`` or option (a PuppyError) before any run is
        read, so that such a mistake costs nothing. Errors ``write`` raises
        without a path are then about the runs, and name what they came from.
    """

    name: str
    write: Callable[..., str]
    help: str
    out: str
    example: str
    one_run: bool = False
    out_type: Callable[[str], Any] = Path
    options: tuple[ExportOption, ...] = ()
    check: Callable[..., None] | None = None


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


def _minari_check(dataset_id: str, *, root: Path | None, **_) -> None:
    from .minari import destination

    destination(dataset_id, root)


def _minari(runs: Sequence[Run], dataset_id: str, *, root: Path | None, author: str | None) -> str:
    from .minari import PROVENANCE_KEY, export_minari

    dataset = export_minari(runs, dataset_id, root=root, author=author)
    spec = dataset.spec.env_spec
    if spec is None:
        environment = f"no environment to recover: {dataset.storage.metadata[PROVENANCE_KEY]['why_not']}"
    elif "ground" in spec.kwargs:
        environment = f"recover_environment() makes {spec.id} on {spec.kwargs['ground']}"
    else:  # the runs walked several grounds
        environment = f"recover_environment(ground=...) makes {spec.id} on the ground asked for"
    return (f"{Path(dataset.spec.data_path).parent}: Minari dataset {dataset_id}, {dataset.total_episodes} "
            f"episode(s) of {dataset.total_steps} steps in all; {environment}")


#: Every format ``puppy export`` writes, by its command-line name.
EXPORTERS: dict[str, Exporter] = {e.name: e for e in (
    Exporter("pupy", _pupy, "the PuPy HDF5 layout, one experiment group per run", "FILE.h5",
             example="puppy export pupy my-dataset --out runs.h5"),
    Exporter("foxglove", _foxglove, "one run as an MCAP file for Foxglove: a JSON message per sample, the robot "
                                    "in 3D, the events as logs (see docs/foxglove.md)", "FILE.mcap",
             example="puppy export foxglove my-dataset --run sim-foil-random-s0-e1000 --out view.mcap", one_run=True),
    Exporter("minari", _minari, "an offline-RL dataset (Farama's Minari), one episode per run as steps of "
                                "puppy_smc/GaitSelection-v0; --out is a dataset id, [NAMESPACE/]NAME-vN "
                                "(docs/offline-rl.md; needs the extra minari)", "NAME-vN",
             example="puppy export minari my-dataset --out puppy/foil-random-v0", out_type=str,
             options=(ExportOption("--root", "DIR", "the Minari datasets' folder (default $MINARI_DATASETS_PATH, "
                                                    "else ~/.minari/datasets)", Path),
                      ExportOption("--author", "NAME", "recorded as the dataset's author")),
             check=_minari_check),
)}

__all__ = ["EXPORTERS", "ExportOption", "Exporter", "export_pupy"]
