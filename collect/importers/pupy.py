"""Logs of the PuPy framework (the Zurich lab's Python framework for Puppy), as HDF5.

Each group (``/0``, ``/1``, ...) is one experiment and becomes one run: one 1-D dataset
per channel, 50 Hz, 2-s epochs from the first sample, legs 0..3 FL, FR, HL, HR.

======================================  ================================  ======
PuPy dataset or group attribute         canonical channel or parameter    needed
======================================  ================================  ======
``knee0`` .. ``knee3``                  ``knee_fl`` .. ``knee_hr``        yes
``touch0`` .. ``touch3``                ``foot_fl`` .. ``foot_hr``        yes
``accelerometer_x/_y/_z``               ``acc_x``, ``acc_y``, ``acc_z``   yes
``trg0`` .. ``trg3``                    ``hip_target_fl`` ..              no
``hip0`` .. ``hip3``                    ``hip_fl`` .. ``hip_hr``          no
``puppyGPS_x/_y/_z``                    ``pos_x``, ``pos_y``, ``pos_z``   no
``gait`` (per sample or per epoch)      the epochs' gaits                 no
``gait_idx``, attribute ``gait_names``  the epochs' gaits                 no
``frequency_FL`` .. ``phase_HR``        the epochs' gaits (matched)       no
``ground``, ``tumble``, ``reset``       the epochs' labels and flags      no
attribute ``time`` (``time.ctime()``)   ``start_time_ns``, ``pupy_time``  no
======================================  ================================  ======

The gaits are ``--gait`` or ``--labels``, else ``gait_idx`` named by ``gait_names``, else
``gait``, else the parameters matched to one repertoire gait within :data:`PARAMETER_TOLERANCE`;
every other source present must agree. ``time`` reads as UTC; the accelerometer and GPS triples
turn into the canonical Z-up frame (``y = -pupy_y``); a group of :func:`collect.exporters.export_pupy`
imports back to the same samples. ``docs/importing.md`` ("PuPy HDF5 logs") gives each rule and why.
"""

from __future__ import annotations

import calendar
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from puppy_data.run import Run
from puppy_data.runfile import file_sha256
from puppy_data.schema import EPOCH_SAMPLES, LEGS, SENSOR_NAMES, TRUTH_NAMES

from collect.gaits import GAITS_FILE, load_gaits, read_gait_file

from .common import (Importer, ImportLogError, LabelOptions, build_run, label_text, per_epoch, resolve_labels,
                     run_id_for, unix_ns)

#: PuPy dataset name -> canonical channel, for the channels taken over as they are.
DIRECT = {
    **{f"knee{i}": f"knee_{leg}" for i, leg in enumerate(LEGS)},
    **{f"touch{i}": f"foot_{leg}" for i, leg in enumerate(LEGS)},
    **{f"trg{i}": f"hip_target_{leg}" for i, leg in enumerate(LEGS)},
    **{f"hip{i}": f"hip_{leg}" for i, leg in enumerate(LEGS)},
}
#: Triples and their canonical prefix; the axis convention maps their components.
TRIPLES = {"accelerometer": "acc", "puppyGPS": "pos"}
#: Canonical axis <- (PuPy axis, sign).
AXES = {"x": ("x", 1.0), "y": ("y", -1.0), "z": ("z", 1.0)}
LABELS = ("gait", "ground", "tumble", "reset")
GAIT_INDEX = "gait_idx"
#: PuPy's gait parameters, the repertoire's f (Hz), A (rad), B (rad) and phi (cycles).
PUPY_PARAMETERS = ("frequency", "amplitude", "offset", "phase")
#: GaitParametersCollector's datasets, ``<parameter>_<leg>``: each parameter for FL, FR, HL, HR
#: (the order of :data:`LEGS`), in the order of :func:`_gait_vector`.
GAIT_PARAMETERS = tuple(f"{p}_{leg.upper()}" for p in PUPY_PARAMETERS for leg in LEGS)
#: How far (Hz, rad, cycles) a logged parameter may be from the repertoire's to match. PuPy logs
#: the floats of its table, which equal the repertoire's for a row kept as stored; the margin
#: takes a log stored in single precision (1e-7 off at these magnitudes) and is far below the
#: smallest difference between two gaits of the repertoire (0.18).
PARAMETER_TOLERANCE = 1e-6
#: The file's gait sources in their order of precedence (as ``labels_from`` names them), and their datasets.
GAIT_SOURCES = {GAIT_INDEX: (GAIT_INDEX,), "gait": ("gait",), "gait parameters": GAIT_PARAMETERS}
#: The ``time.ctime()`` form of PuPy's ``time`` attribute. Its day and month names are English, which
#: ``time.strptime`` reads in the C time locale Python starts in.
CTIME_FORMAT = "%a %b %d %H:%M:%S %Y"
IGNORED_PREFIXES = ("gyro_", "compass_")
EXTRAS_GROUP = "puppy_smc"
AXIS_CONVENTION = "x = pupy_x, y = -pupy_y, z = pupy_z (PuPy's _z is up; Webots' Y-up frame rotated to Z-up)"


def load_h5py():
    """h5py, imported on first use: ``puppy`` starts without it."""
    import h5py

    return h5py


def _experiments(f, path: Path) -> list[str]:
    h5py = load_h5py()
    keys = [k for k in f.keys() if isinstance(f[k], h5py.Group)]
    if not keys:
        raise ImportLogError(path, "no experiment groups (/0, /1, ...): not a PuPy log")
    return sorted(keys, key=lambda k: (not k.isdigit(), int(k) if k.isdigit() else 0, k))


def read_pupy(path: str | Path, options: LabelOptions) -> list[Run]:
    """Every experiment of a PuPy HDF5 log as a canonical run (``source`` from ``options``)."""
    h5py = load_h5py()
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except (OSError, ValueError) as err:
        raise ImportLogError(path, f"not a readable HDF5 file: {err}") from None
    sha = file_sha256(path)
    runs = []
    with f:
        try:
            # (group, names): GaitIndexCollector writes gait_names to the group it is writing only when
            # its list grows, so a later episode's group names its indices by an earlier group's list.
            gait_names = None
            for key in _experiments(f, path):
                if "gait_names" in f[key].attrs:
                    gait_names = (key, f[key].attrs["gait_names"])
                runs.append(_read_experiment(f[key], key, path, sha, options, gait_names))
        except ImportLogError:
            raise
        except (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError) as err:
            # HDF5 reports a damaged file in many ways, at any read.
            raise ImportLogError(path, f"corrupt HDF5 data: {err}") from None
    return runs


def _dataset(group, name: str, path: Path, key: str) -> np.ndarray:
    item = group[name]
    h5py = load_h5py()
    if not isinstance(item, h5py.Dataset):
        raise ImportLogError(path, f"/{key}/{name} is not a dataset")
    data = item[()]
    if np.ndim(data) != 1:
        raise ImportLogError(path, f"/{key}/{name} has shape {np.shape(data)}; PuPy channels are 1-D")
    return data


def _read_experiment(group, key: str, path: Path, sha: str, options: LabelOptions,
                     gait_names: tuple[str, Any] | None) -> Run:
    h5py = load_h5py()
    names = [n for n in group.keys() if isinstance(group[n], h5py.Dataset)]
    channels: dict[str, np.ndarray] = {}
    numeric = {}
    for name in names:
        if name in LABELS:
            continue
        data = _dataset(group, name, path, key)
        if not np.issubdtype(data.dtype, np.number):
            raise ImportLogError(path, f"/{key}/{name} holds {data.dtype} values, expected numbers")
        numeric[name] = data.astype(np.float64)
    for pupy_name, canonical in DIRECT.items():
        if pupy_name in numeric:
            channels[canonical] = numeric[pupy_name]
    for prefix, canonical in TRIPLES.items():
        present = [a for a in "xyz" if f"{prefix}_{a}" in numeric]
        if present and len(present) < 3:
            absent = [f"{prefix}_{a}" for a in "xyz" if a not in present]
            raise ImportLogError(path, f"/{key}: missing channel {', '.join(absent)}")
        for axis, (source, sign) in AXES.items():
            if f"{prefix}_{source}" in numeric:
                channels[f"{canonical}_{axis}"] = sign * numeric[f"{prefix}_{source}"]
    if EXTRAS_GROUP in group and isinstance(group[EXTRAS_GROUP], h5py.Group):
        extras = group[EXTRAS_GROUP]
        for name in TRUTH_NAMES:
            if name in extras:
                channels[name] = _dataset(extras, name, path, f"{key}/{EXTRAS_GROUP}").astype(np.float64)
    missing = [p for p, c in {**DIRECT, **{f"accelerometer_{a}": f"acc_{a}" for a in "xyz"}}.items()
               if c in SENSOR_NAMES and c not in channels]
    if missing:
        raise ImportLogError(path, f"/{key}: missing channel {', '.join(missing)}")
    lengths = {n: len(v) for n, v in numeric.items()}
    if len(set(lengths.values())) > 1:
        counts = ", ".join(f"{n}: {k}" for n, k in sorted(lengths.items()))
        raise ImportLogError(path, f"/{key}: channels of different lengths ({counts})")
    n = next(iter(lengths.values()))
    own = {name: _dataset(group, name, path, key) for name in LABELS if name in names and name != "gait"}
    given = options.labels is not None or options.gait is not None
    gaits, read, logged = (None, [], {}) if given else _own_gaits(group, key, path, n, names, numeric, gait_names,
                                                                   options.gait_table)
    labels = resolve_labels(path, key, n, options, gait=gaits, **own)
    used = (set(DIRECT) | {f"{p}_{a}" for p in TRIPLES for a in "xyz"} | set(own)
            | {name for source in read for name in GAIT_SOURCES[source]})
    ignored = sorted(n for n in names if n not in used)
    labels_from = ("labels file" if options.labels else "options") if given else f"file: {read[0]}"
    parameters = {"experiment": f"/{key}", "axis_convention": AXIS_CONVENTION, "ignored_channels": ignored,
                  "labels_from": labels_from, **_start_time(group)}
    return build_run(path, run_id_for(path.stem, key), channels, labels, importer="pupy", sha256=sha,
                     options=options, parameters=parameters, gait_parameters=logged)


def _own_gaits(group, key: str, path: Path, n: int, names: list[str], numeric: Mapping[str, np.ndarray],
               gait_names: tuple[str, Any] | None, gait_table: Path | None
               ) -> tuple[list[str] | None, list[str], dict[str, dict[str, Any]]]:
    """The experiment's gait per epoch from its own datasets (None without any), the sources read,
    and each gait's logged parameters (empty without them).

    The first of :data:`GAIT_SOURCES` present gives the gaits; the others present are checked
    against it (``gait`` is read first, to check ``gait_idx`` against).
    """
    gaits: list[str] | None = None
    read: list[str] = []
    logged: dict[str, dict[str, Any]] = {}
    width = None
    if "gait" in names:
        stored = _dataset(group, "gait", path, key)
        # GaitNameCollector cuts names to the width of its |S strings
        width = stored.dtype.itemsize if stored.dtype.kind == "S" else None
        gaits = [label_text(g) for g in per_epoch(stored, n, f"/{key}/gait", path)]
        read.append("gait")
    if GAIT_INDEX in names:
        indexed = per_epoch(_indexed_gaits(group, key, path, gait_names), n, f"/{key}/{GAIT_INDEX}", path)
        if gaits is not None:
            _check_names(path, key, gaits, indexed, width)
        gaits = indexed  # the names in full, where the gait dataset's may be cut: the source used
        read.insert(0, GAIT_INDEX)
    absent = [p for p in GAIT_PARAMETERS if p not in numeric]
    if 0 < len(absent) < len(GAIT_PARAMETERS):
        raise ImportLogError(path, f"/{key}: missing channel {', '.join(absent)}")
    if not absent:
        # One row per distinct parameter set: a gait logs the same floats in every sample.
        rows, row_of = np.unique(np.column_stack([numeric[p] for p in GAIT_PARAMETERS]), axis=0,
                                 return_inverse=True)
        what = f"/{key}: the gait from {GAIT_PARAMETERS[0]} .. {GAIT_PARAMETERS[-1]}"
        if gaits is None:
            gaits = per_epoch(_matched_gaits(path, key, rows, row_of, gait_table), n, what, path)
        else:
            _check_parameters(path, key, read[0], gaits, per_epoch(row_of, n, what, path))
        read.append("gait parameters")
        for name, row in zip(gaits, row_of[::EPOCH_SAMPLES]):
            logged.setdefault(name, _logged_gait(rows[row]))
    return gaits, read, logged


def _indexed_gaits(group, key: str, path: Path, gait_names: tuple[str, Any] | None) -> np.ndarray:
    """Each sample's gait name from ``gait_idx`` and the ``gait_names`` it indexes."""
    index = _dataset(group, GAIT_INDEX, path, key)
    if not np.issubdtype(index.dtype, np.integer):
        raise ImportLogError(path, f"/{key}/{GAIT_INDEX} holds {index.dtype} values, expected integer indices")
    if gait_names is None:
        raise ImportLogError(path, f"/{key}/{GAIT_INDEX} has no gait_names attribute to name its indices "
                                   f"(on /{key} or an earlier group)")
    at, stored = gait_names
    table = np.asarray(stored)
    if table.ndim != 1 or table.dtype.kind not in "SUO":
        raise ImportLogError(path, f"/{at}: the gait_names attribute holds {table.dtype} values of shape "
                                   f"{table.shape}, expected a list of names")
    outside = np.flatnonzero((index < 0) | (index >= len(table)))
    if outside.size:
        i = int(outside[0])
        raise ImportLogError(path, f"/{key}/{GAIT_INDEX}: sample {i} is gait {index[i]}, but the gait_names "
                                   f"of /{at} has {len(table)} names")
    return np.array([label_text(g) for g in table], dtype=object)[index]


def _check_names(path: Path, key: str, named: list[str], indexed: list[str], width: int | None) -> None:
    """``gait`` and ``gait_idx`` name the same gait in every epoch (``gait`` maybe cut to its width)."""
    for k, (name, full) in enumerate(zip(named, indexed)):
        if name != full and not (width and len(full.encode()) > width and full.encode()[:width] == name.encode()):
            raise ImportLogError(path, f"/{key}: gait and {GAIT_INDEX} disagree at epoch {k} ({name!r} and "
                                       f"{full!r}); give --gait NAME or --labels FILE.csv")


def _check_parameters(path: Path, key: str, source: str, names: list[str], rows: list[int]) -> None:
    """Each gait name of ``source`` comes with one set of gait parameters in every epoch."""
    first: dict[str, int] = {}
    for k, (name, row) in enumerate(zip(names, rows)):
        j = first.setdefault(name, k)
        if rows[j] != row:
            raise ImportLogError(path, f"/{key}: {source} and the gait parameters disagree: epoch {k} is "
                                       f"{name!r} as epoch {j} is, with other parameters; "
                                       "give --gait NAME or --labels FILE.csv")


def _gait_vector(gait) -> list[float]:
    """A repertoire gait's parameters in the order of :data:`GAIT_PARAMETERS`."""
    return [gait.f] * len(LEGS) + [*gait.A, *gait.B, *gait.phi]


def _logged_gait(row: np.ndarray) -> dict[str, Any]:
    """One row of logged parameters (the order of :data:`GAIT_PARAMETERS`) as a gait's run metadata:
    f (Hz; the four legs' when they differ), A and B (rad), phi (cycles) per leg."""
    f, a, b, phi = (row[i * len(LEGS):(i + 1) * len(LEGS)].tolist() for i in range(len(PUPY_PARAMETERS)))
    return {"f": f[0] if len(set(f)) == 1 else f, "A": a, "B": b, "phi": phi}


#: PuPy's whole gait table as stored, which logged parameters are matched against after the repertoire.
PUPY_GAIT_TABLE = GAITS_FILE.parent / "pupy_gait_table.toml"


def _matched_gaits(path: Path, key: str, rows: np.ndarray, row_of: np.ndarray, gait_table: Path | None
                   ) -> np.ndarray:
    """Each sample's gait: the one gait whose parameters its row matches, in the repertoire and then in
    PuPy's whole table (:data:`PUPY_GAIT_TABLE`), or in ``gait_table`` alone when given."""
    tables = ([("the repertoire (collect/data/gaits.toml)", load_gaits()),
               ("PuPy's whole table (collect/data/pupy_gait_table.toml)", read_gait_file(PUPY_GAIT_TABLE))]
              if gait_table is None else [(f"the gait table {gait_table}", read_gait_file(gait_table))])
    names = np.full(len(rows), None, dtype=object)
    several: dict[int, tuple[str, list[str]]] = {}  # row -> the first table that holds it more than once
    for what, table in tables:
        vectors = np.array([_gait_vector(g) for g in table.values()])
        matches = np.abs(rows[:, None, :] - vectors[None, :, :]).max(axis=2) <= PARAMETER_TOLERANCE
        open_rows = np.array([n is None and r not in several for r, n in enumerate(names)], dtype=bool)
        single = open_rows & (matches.sum(axis=1) == 1)
        names[single] = np.array(list(table), dtype=object)[matches[single].argmax(axis=1)]
        for r in np.flatnonzero(open_rows & (matches.sum(axis=1) > 1)):
            several[int(r)] = (what, list(np.array(list(table))[matches[r]]))
    bad = np.flatnonzero(names[row_of] == None)  # noqa: E711 (an array's elementwise test)
    if bad.size:
        i = int(bad[0])
        per_leg = rows[row_of[i]].reshape(len(PUPY_PARAMETERS), len(LEGS))
        values = ", ".join(f"{p} [{', '.join(f'{v:g}' for v in legs)}]" for p, legs in zip(PUPY_PARAMETERS, per_leg))
        if int(row_of[i]) in several:
            what, found = several[int(row_of[i])]
            matched = f"several gaits ({', '.join(found)}) of {what}"
        else:
            matched = f"no gait of {' nor of '.join(t for t, _ in tables)}"
        raise ImportLogError(path, f"/{key}: the gait parameters of sample {i} ({values}) match {matched}; give "
                                   "--gait NAME, --labels FILE.csv or --gait-table FILE.toml")
    return names[row_of]


def _start_time(group) -> dict[str, Any]:
    """``start_time_ns`` and ``pupy_time`` from the group's ``time`` (``time.ctime()`` read as UTC, or
    Unix seconds; an exact ``start_time_ns`` attribute, as an export writes, wins), and
    ``ignored_attributes`` naming a time attribute that could not be read (docs/importing.md)."""
    found: dict[str, Any] = {}
    ignored = []
    if "time" in group.attrs:
        stored = group.attrs["time"]
        if isinstance(stored, (bytes, str)):
            found["pupy_time"] = label_text(stored)
            try:
                found["start_time_ns"] = calendar.timegm(time.strptime(found["pupy_time"], CTIME_FORMAT)) * 10**9
            except ValueError:
                ignored.append("time")
        elif isinstance(stored, (float, np.floating)):  # the PyTables collector's time.time()
            found["pupy_time"] = float(stored)
            found["start_time_ns"] = unix_ns(float(stored), 1e9)
        else:
            ignored.append("time")
    if "start_time_ns" in group.attrs:
        exact = group.attrs["start_time_ns"]
        if isinstance(exact, np.integer):
            found["start_time_ns"] = int(exact)
        else:
            ignored.append("start_time_ns")
    return {**found, "ignored_attributes": ignored} if ignored else found


def _read(path: Path, options: LabelOptions, mapping: Path | None) -> list[Run]:
    return read_pupy(path, options)


IMPORTER = Importer("pupy", _read, "HDF5 logs of the PuPy framework (one group per experiment)", "FILE.h5",
                    example="puppy import pupy logs/*.h5 --into my-dataset --ground foil", matches_gaits=True)


__all__ = ["AXIS_CONVENTION", "GAIT_PARAMETERS", "IMPORTER", "PARAMETER_TOLERANCE", "read_pupy"]
