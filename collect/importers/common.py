"""What every importer shares: labels, epochs and the canonical run they all end in.

An importer reads its format into per-sample arrays under the canonical
channel names (``puppy_data.schema``) and per-epoch labels, and hands them to
:func:`build_run`, which cuts the samples into 2-s epochs of 100 samples from
the first sample on, adds the epoch events, records the provenance and checks
the result against the data contract. Nothing is written until every run of
an import has been built, so a bad file leaves the dataset untouched.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from puppy_data import __version__
from puppy_data.errors import PuppyError
from puppy_data.run import Run, timing_faults
from puppy_data.schema import (
    DISCARD_AFTER_TUMBLE,
    EPOCH_SAMPLES,
    SAMPLE_PERIOD_NS,
    SENSOR_NAMES,
    TRUTH_NAMES,
    Event,
    EventKind,
    RunMeta,
    Source,
    check_name,
)


class ImportLogError(PuppyError):
    """A log cannot be imported: names the file and the problem."""


@dataclass(frozen=True)
class Importer:
    """A log format ``puppy import`` reads (an entry of :data:`collect.importers.IMPORTERS`).

    Attributes
    ----------
    name : str
        The command's name for it: ``puppy import <name>``.
    read : callable (path, options, mapping) -> list of Run
        Reads one log: a file or bag folder, the :class:`LabelOptions`, the
        mapping file (None for a format that needs none). Every run it
        returns has passed :func:`build_run`'s checks; a log it cannot read
        is an :class:`ImportLogError` naming the file.
    help : str
        One line for ``puppy import --help``.
    files : str
        What the command line calls its logs (``FILE.h5``, ``BAG``, ...).
    example : str
        Its most common use, a whole command, shown by its ``--help``.
    needs_map : bool
        Whether ``--map`` is required.
    matches_gaits : bool
        Whether the format can log gaits by their parameters alone, to be
        matched to a gait table (``--gait-table``, :attr:`LabelOptions.gait_table`).
    """

    name: str
    read: Callable[[Path, LabelOptions, Path | None], list[Run]]
    help: str
    files: str
    example: str
    needs_map: bool = False
    matches_gaits: bool = False


@dataclass
class LabelOptions:
    """Labels given on the command line, used where a file has none of its own.

    ``labels`` is a CSV file with one row per epoch and the columns ``gait``
    and optionally ``ground``, ``tumble``, ``reset`` and ``run`` (which run
    of the import a row belongs to; without it, every run takes the rows).
    ``gait_table`` is a gait file in the form of ``collect/data/gaits.toml``
    whose rows a log's gait parameters are matched against, instead of the
    repertoire's.
    """

    ground: str | None = None
    gait: str | None = None
    labels: Path | None = None
    source: Source = Source.REAL
    gait_table: Path | None = None
    _table: pd.DataFrame | None = field(default=None, repr=False)

    def table(self) -> pd.DataFrame | None:
        if self.labels is None:
            return None
        if self._table is None:
            try:
                table = pd.read_csv(self.labels, dtype=str, keep_default_na=False)
            except (OSError, ValueError, pd.errors.ParserError) as err:
                raise ImportLogError(self.labels, f"cannot read the label file: {err}") from err
            if "gait" not in table.columns:
                raise ImportLogError(self.labels, f"the label file needs a 'gait' column, has {list(table.columns)}")
            self._table = table
        return self._table

    def for_run(self, key: str) -> pd.DataFrame | None:
        """The label rows of one run (by its key in the import), or None without a label file."""
        table = self.table()
        if table is None:
            return None
        if "run" in table.columns:
            rows = table[table["run"] == key]
            if rows.empty:
                raise ImportLogError(self.labels, f"no rows for run {key!r} in the 'run' column")
            return rows.reset_index(drop=True)
        return table


def run_id_for(stem: str, key: str | None = None) -> str:
    """A valid run id from a file stem and, for files with several runs, the run's key."""
    text = stem if key is None else f"{stem}-{key}"
    text = re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-.") or "run"
    text = re.sub(r"\.{2,}", ".", text)
    return check_name("run id", text[:128])


def per_epoch(values: Sequence[Any] | np.ndarray, n_samples: int, what: str, path: Path) -> list[Any]:
    """Labels per epoch from per-sample labels (constant within each epoch) or per-epoch ones."""
    n_epochs = math.ceil(n_samples / EPOCH_SAMPLES)
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ImportLogError(path, f"{what} must be one-dimensional, has shape {arr.shape}")
    if len(arr) == n_epochs:
        return arr.tolist()
    if len(arr) != n_samples:
        raise ImportLogError(path, f"{what} has {len(arr)} entries: expected one per sample ({n_samples}) "
                                   f"or one per epoch ({n_epochs})")
    firsts = arr[::EPOCH_SAMPLES]
    epoch_of = np.arange(n_samples) // EPOCH_SAMPLES
    changed = np.flatnonzero(arr != firsts[epoch_of])
    if changed.size:
        i = int(changed[0])
        raise ImportLogError(path, f"{what} changes within epoch {i // EPOCH_SAMPLES} (at sample {i}); "
                                   "labels must be constant over each 2-s epoch")
    return firsts.tolist()


def _flag(value: Any) -> bool:
    if isinstance(value, (bytes, np.bytes_)):
        value = value.decode()
    if isinstance(value, str):
        return value.strip().lower() in ("1", "true", "yes", "y", "t")
    return bool(value)


def label_text(value: Any) -> str:
    """A label as text: bytes (HDF5's fixed-length strings) decoded, anything else as ``str``."""
    return value.decode() if isinstance(value, (bytes, np.bytes_)) else str(value)


def unix_ns(value: float, unit_ns: float) -> int:
    """A Unix time of ``value`` units of ``unit_ns`` ns each, in integer ns: whole units and the
    fraction apart, since float64 ns since 1970 would round the last digits (to 256 ns today)."""
    whole = math.floor(value)
    return whole * int(unit_ns) + round((value - whole) * unit_ns)


@dataclass
class EpochLabels:
    """Labels of one run: a gait per epoch, one ground, optional tumble/reset flags per epoch."""

    gaits: list[str]
    ground: str
    tumble: list[bool]
    reset: list[bool]


def resolve_labels(path: Path, key: str, n_samples: int, options: LabelOptions, *,
                   gait: Sequence[Any] | None = None, ground: Sequence[Any] | None = None,
                   tumble: Sequence[Any] | None = None, reset: Sequence[Any] | None = None) -> EpochLabels:
    """The run's labels: from the file's own columns first, then the label file, then --gait/--ground."""
    n_epochs = math.ceil(n_samples / EPOCH_SAMPLES)
    table = options.for_run(key)
    if table is not None and len(table) != n_epochs:
        raise ImportLogError(options.labels, f"{len(table)} label rows for run {key!r}, which has {n_epochs} epochs")

    def column(name: str, own: Sequence[Any] | None) -> list[Any] | None:
        if own is not None:
            return per_epoch(own, n_samples, f"the {name} column", path)
        if table is not None and name in table.columns:
            return table[name].tolist()
        return None

    gaits = column("gait", gait)
    if gaits is None:
        if options.gait is None:
            raise ImportLogError(path, "no gait labels: the file has none; give --gait NAME or --labels FILE.csv")
        gaits = [options.gait] * n_epochs
    gaits = [label_text(g).strip() for g in gaits]
    empty = [i for i, g in enumerate(gaits) if not g]
    if empty:
        raise ImportLogError(path, f"epoch {empty[0]} has an empty gait label")
    grounds = column("ground", ground)
    if grounds is None:
        if options.ground is None:
            raise ImportLogError(path, "no ground label: the file has none; give --ground NAME or --labels FILE.csv")
        grounds = [options.ground]
    names = sorted({label_text(g).strip() for g in grounds})
    if len(names) != 1:
        raise ImportLogError(path, f"run {key!r} walks on several grounds ({', '.join(names)}); a run has one "
                                   "ground: split the log")
    try:
        check_name("ground", names[0])
    except ValueError as err:
        raise ImportLogError(path, str(err)) from None
    flags = {}
    for name, own in (("tumble", tumble), ("reset", reset)):
        values = column(name, own)
        flags[name] = [False] * n_epochs if values is None else [_flag(v) for v in values]
    return EpochLabels(gaits, names[0], flags["tumble"], flags["reset"])


def check_timestamps(path: Path, t_ns: np.ndarray, what: str = "row") -> None:
    """Refuse timestamps that go backwards, are not at 50 Hz, or leave gaps (listing where)."""
    t = np.asarray(t_ns, dtype=np.int64)
    if t.size < 2:
        return
    timing = timing_faults(t)
    dt = timing.dt
    if timing.backwards.size:
        i = int(timing.backwards[0]) + 1
        raise ImportLogError(path, f"time goes backwards (or stands still) at {what} {i}: "
                                   f"{t[i] / 1e9:.6f} s after {t[i - 1] / 1e9:.6f} s")
    if timing.off_rate:
        raise ImportLogError(path, f"the sample rate is {1e9 / timing.period:.4g} Hz, expected 50 Hz "
                                   f"(median spacing {timing.period / 1e6:.3f} ms)")
    gaps = timing.gaps
    if gaps.size:
        where = ", ".join(f"{t[i] / 1e9:.3f} s ({what} {i}, {dt[i] / 1e9:.3f} s long)" for i in gaps[:5])
        raise ImportLogError(path, f"{gaps.size} gap(s) in the 50 Hz stream, after {where}"
                                   + (" ..." if gaps.size > 5 else ""))


def build_run(path: Path, run_id: str, channels: Mapping[str, np.ndarray], labels: EpochLabels, *,
              importer: str, sha256: str, options: LabelOptions, parameters: Mapping[str, Any] | None = None,
              t_ns: np.ndarray | None = None, gait_parameters: Mapping[str, Mapping[str, Any]] | None = None) -> Run:
    """The canonical run of imported samples, checked against the data contract.

    Parameters
    ----------
    channels : mapping of canonical channel name to array of shape (n_samples,)
        Every sensor channel; truth channels optional (missing ones are NaN
        when any is given).
    t_ns : array of int64, optional
        Sample times, ns from the first sample; default the 50 Hz grid.
    parameters : mapping
        Importer-specific provenance (the mapping used, the axis convention, ...).
    gait_parameters : mapping of gait name to mapping, optional
        The parameters the log gives of its gaits (:meth:`collect.gaits.Gait.to_dict`'s form):
        the run's ``meta.gaits`` holds them; a gait without any has ``{}``.
    """
    gait_parameters = gait_parameters or {}
    data = _sample_channels(path, channels)
    n = len(data[SENSOR_NAMES[0]])
    t = np.arange(n, dtype=np.int64) * SAMPLE_PERIOD_NS if t_ns is None else np.asarray(t_ns, dtype=np.int64)
    if len(t) != n:
        raise ImportLogError(path, f"{len(t)} timestamps for {n} samples")
    t = t - t[0]
    meta = RunMeta(run_id=run_id, source=options.source, ground=labels.ground, seed=None,
                   gaits={g: dict(gait_parameters.get(g, {})) for g in sorted(set(labels.gaits))},
                   parameters={"importer": importer, "source_file": str(path), "source_name": path.name,
                               "source_sha256": sha256, **(parameters or {})},
                   software_version=__version__)
    try:
        run = Run(meta, t, data, _epoch_events(t, labels))
    except ValueError as err:
        raise ImportLogError(path, str(err)) from None
    problems = run.problems()
    if problems:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise ImportLogError(path, f"run {run_id}: {problems[0]}{more}")
    return run


def _sample_channels(path: Path, channels: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The channels as float64 arrays of one length, the truth channels filled with NaN where some are
    given; ImportLogError for a missing sensor channel, unequal lengths or no samples."""
    missing = [n for n in SENSOR_NAMES if n not in channels]
    if missing:
        raise ImportLogError(path, f"missing channel {', '.join(missing)}")
    lengths = {n: len(np.asarray(v)) for n, v in channels.items()}
    if len(set(lengths.values())) > 1:
        counts = ", ".join(f"{n}: {k}" for n, k in lengths.items())
        raise ImportLogError(path, f"channels of different lengths ({counts})")
    n = next(iter(lengths.values()))
    if n == 0:
        raise ImportLogError(path, "no samples")
    data = {name: np.asarray(values, dtype=np.float64) for name, values in channels.items()}
    if any(name in data for name in TRUTH_NAMES):
        for name in TRUTH_NAMES:
            data.setdefault(name, np.full(n, np.nan))
    return data


def _epoch_events(t: np.ndarray, labels: EpochLabels) -> list[Event]:
    """The events of the labelled epochs of samples at times ``t`` (ns from the first): each epoch's
    start, its reset and tumble, and the epochs a tumble discards; in time order."""
    n = len(t)
    n_epochs = math.ceil(n / EPOCH_SAMPLES)
    starts = [int(t[k * EPOCH_SAMPLES]) for k in range(n_epochs)]
    ends = [int(t[min((k + 1) * EPOCH_SAMPLES, n) - 1]) for k in range(n_epochs)]
    events = [Event(starts[k], EventKind.EPOCH_START, k, labels.gaits[k]) for k in range(n_epochs)]
    discard_until = -1
    for k in range(n_epochs):
        if labels.reset[k]:
            events.append(Event(starts[k], EventKind.RESET, k))
        if k <= discard_until:
            events.append(Event(starts[k], EventKind.DISCARDED, k))
        if labels.tumble[k]:
            events.append(Event(ends[k], EventKind.TUMBLE, k))
            discard_until = k + DISCARD_AFTER_TUMBLE
    events.sort(key=lambda e: (e.t_ns, e.epoch))
    return events


def add_runs(dataset_path: Path, runs: Sequence[tuple[Path, Run]]) -> list[tuple[Path, str, bool]]:
    """Add built runs to the dataset (created if needed): (source file, run id, added) per run."""
    from puppy_data.dataset import Dataset

    dataset = Dataset(dataset_path, create=True)
    return [(path, *dataset.add_run(run)) for path, run in runs]


__all__ = ["EpochLabels", "ImportLogError", "Importer", "LabelOptions", "add_runs", "build_run",
           "check_timestamps", "label_text", "per_epoch", "resolve_labels", "run_id_for", "unix_ns"]
