"""Runs written in PuPy's HDF5 layout (the way back of :mod:`collect.importers.pupy`, whose table of
channels and axis convention it inverts)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import numpy as np

from puppy_data.run import Run
from puppy_data.schema import EPOCH_SAMPLES, TRUTH_NAMES
from puppy_data.tempfiles import atomic_path

from collect.importers.pupy import AXES, DIRECT, EXTRAS_GROUP, TRIPLES, load_h5py


def export_pupy(runs: Sequence[Run], path: str | Path) -> Path:
    """Write runs in the PuPy layout, one experiment group per run (``/0``, ``/1``, ... in order).

    Each group holds the PuPy channels (axis convention inverted), ``gait``,
    ``tumble`` and ``reset`` per epoch, ``ground`` per epoch, the run id as an
    attribute, and under ``puppy_smc/`` the truth channels PuPy has no name
    for. A run with a ``start_time_ns`` parameter gets PuPy's ``time``
    attribute (``time.ctime()``'s form, UTC, to the second) and the exact
    value as ``start_time_ns``. Written to a temporary name and renamed.
    """
    h5py = load_h5py()
    path = Path(path)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        for i, run in enumerate(runs):
            _write_experiment(f.create_group(str(i)), run)
    return path


def _write_experiment(group, run: Run) -> None:
    ch = run.channels
    for pupy_name, canonical in DIRECT.items():
        if canonical in ch:
            group.create_dataset(pupy_name, data=ch[canonical])
    for prefix, canonical in TRIPLES.items():
        if f"{canonical}_x" not in ch:
            continue
        for axis, (source, sign) in AXES.items():
            group.create_dataset(f"{prefix}_{source}", data=sign * ch[f"{canonical}_{axis}"])
    if run.has_truth:
        extras = group.create_group(EXTRAS_GROUP)
        written = set(DIRECT.values()) | {f"pos_{a}" for a in "xyz"}
        for name in TRUTH_NAMES:
            if name not in written:
                extras.create_dataset(name, data=ch[name])
    epochs = run.epochs()
    group.create_dataset("gait", data=np.array(epochs["gait"].tolist(), dtype=object),
                         dtype=load_h5py().string_dtype())
    group.create_dataset("ground", data=np.array([run.meta.ground] * len(epochs), dtype=object),
                         dtype=load_h5py().string_dtype())
    group.create_dataset("tumble", data=epochs["tumbled"].to_numpy(np.int8))
    group.create_dataset("reset", data=epochs["reset"].to_numpy(np.int8))
    group.attrs["run_id"] = run.meta.run_id
    group.attrs["epoch_samples"] = EPOCH_SAMPLES
    start_ns = run.meta.start_time_ns
    if start_ns is not None:
        # a fixed-length string, as PuPy's collector stores time.ctime(); the importer reads it as UTC
        group.attrs["time"] = np.bytes_(time.asctime(time.gmtime(start_ns // 10**9)))
        group.attrs["start_time_ns"] = np.int64(start_ns)


__all__ = ["export_pupy"]
