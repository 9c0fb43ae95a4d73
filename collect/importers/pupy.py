"""Logs of the PuPy framework (the Zurich lab's Python framework for Puppy), as HDF5.

Layout: one group per experiment (``/0``, ``/1``, ...), one 1-D dataset per
channel, 50 Hz, 2-s epochs from the first sample. Legs 0..3 are FL, FR, HL,
HR.

=====================================  ============================  ==========
PuPy dataset                           canonical channel             needed
=====================================  ============================  ==========
``knee0`` .. ``knee3``                 ``knee_fl`` .. ``knee_hr``    yes
``touch0`` .. ``touch3``               ``foot_fl`` .. ``foot_hr``    yes
``accelerometer_x/_y/_z``              ``acc_x``, ``acc_y``, ``acc_z``  yes
``trg0`` .. ``trg3``                   ``hip_target_fl`` ..          no
``hip0`` .. ``hip3``                   ``hip_fl`` .. ``hip_hr``      no
``puppyGPS_x/_y/_z``                   ``pos_x``, ``pos_y``, ``pos_z``  no
``gait``, ``ground``, ``tumble``,      the epochs' labels and flags  no
``reset`` (per sample or per epoch)
=====================================  ============================  ==========

``gyro_*`` and ``compass_*`` have no canonical channel and are left out (the
run's provenance lists what was left out).

**Axis convention.** PuPy's Webots readout turns the simulator's Y-up
triples (X, Y, Z) into the order (X, Z, Y): its ``_z`` columns are the
vertical axis, up. Reordering two axes mirrors the frame, so to get the
canonical right-handed, Z-up frame the importer applies

    x = pupy_x,   y = -pupy_y,   z = pupy_z

to the accelerometer and the GPS triples (a proper rotation of Webots'
frame: 90 degrees about X). An upright robot at rest reads +9.81 m/s^2 on
``acc_z``. Angles are taken as they are (rad); foot forces in the file's
unit.

If any of the position, target or hip channels is present, the run gets the
truth channels; those the log lacks (the orientation, and the velocity unless
exported by :func:`collect.exporters.export_pupy`) are NaN. Runs exported by this toolkit carry
the remaining truth channels in a ``puppy_smc`` subgroup of each experiment,
which PuPy tools ignore and this importer reads back, so that importing an
export gives back the same samples.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from puppy_data.run import Run
from puppy_data.runfile import file_sha256
from puppy_data.schema import LEGS, SENSOR_NAMES, TRUTH_NAMES

from .common import Importer, ImportLogError, LabelOptions, build_run, resolve_labels, run_id_for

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
            for key in _experiments(f, path):
                runs.append(_read_experiment(f[key], key, path, sha, options))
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


def _read_experiment(group, key: str, path: Path, sha: str, options: LabelOptions) -> Run:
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
    own = {name: _dataset(group, name, path, key) for name in LABELS if name in names}
    labels = resolve_labels(path, key, n, options, **own)
    used = set(DIRECT) | {f"{p}_{a}" for p in TRIPLES for a in "xyz"} | set(LABELS)
    ignored = sorted(n for n in names if n not in used)
    parameters = {"experiment": f"/{key}", "axis_convention": AXIS_CONVENTION, "ignored_channels": ignored,
                  "labels_from": "file" if "gait" in own else ("labels file" if options.labels else "options")}
    return build_run(path, run_id_for(path.stem, key), channels, labels, importer="pupy", sha256=sha,
                     options=options, parameters=parameters)


def _read(path: Path, options: LabelOptions, mapping: Path | None) -> list[Run]:
    return read_pupy(path, options)


IMPORTER = Importer("pupy", _read, "HDF5 logs of the PuPy framework (one group per experiment)", "FILE.h5")


__all__ = ["AXIS_CONVENTION", "IMPORTER", "read_pupy"]
