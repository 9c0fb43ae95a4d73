"""Logs as CSV files, one run per file, read through a mapping file (TOML).

The mapping says which column holds which canonical channel (with an
optional linear unit conversion), where the time comes from, and which
columns hold labels::

    [time]
    column = "t"          # a time column ...
    unit = "s"            # ... in s, ms, us or ns
    # unix = true         # the column is Unix time: its first value is the run's start (start_time_ns)
    # rate_hz = 50        # or: no time column, samples at this rate

    [channels]            # canonical channel = column, or a table
    knee_fl = "knee0"
    knee_fr = { column = "knee1_deg", scale = 0.017453292519943295 }   # value = raw * scale + offset
    # ... every sensor channel; truth channels (pos_x, ...) optional

    [labels]              # optional: columns with per-sample or per-epoch labels
    gait = "gait"
    ground = "surface"
    tumble = "fallen"

Labels the file lacks come from ``--gait``, ``--ground`` or ``--labels``.
Timestamps must rise at 50 Hz (1% tolerance) without gaps; samples are cut
into 2-s epochs from the first one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from puppy_data.run import Run
from puppy_data.runfile import file_sha256
from puppy_data.schema import SAMPLE_RATE_HZ

from .common import (Importer, ImportLogError, LabelOptions, build_run, check_timestamps, resolve_labels,
                     run_id_for, unix_ns)
from .mapping import channel_entry, load_mapping, section

TIME_UNITS_NS = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}
LABEL_KEYS = ("gait", "ground", "tumble", "reset")


def read_csv_log(path: str | Path, mapping_path: str | Path, options: LabelOptions) -> Run:
    """One CSV file as a canonical run."""
    path, mapping_path = Path(path), Path(mapping_path)
    mapping = load_mapping(mapping_path)
    unknown = set(mapping) - {"time", "channels", "labels", "new"}
    if unknown:
        raise ImportLogError(mapping_path, f"unknown section(s) {sorted(unknown)}; expected time, channels, labels")
    channels_map = {c: channel_entry(mapping_path, c, e) for c, e in section(mapping_path, mapping, "channels").items()}
    time = section(mapping_path, mapping, "time")
    labels_map = section(mapping_path, mapping, "labels", required=False)
    bad = [k for k, v in labels_map.items() if k not in LABEL_KEYS or not isinstance(v, str)]
    if bad:
        raise ImportLogError(mapping_path, f"[labels] takes column names for {', '.join(LABEL_KEYS)}; got {bad}")
    try:
        table = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise ImportLogError(path, f"cannot read the CSV file: {err}") from None
    wanted = [src for src, _, _ in channels_map.values()] + list(labels_map.values())
    if "column" in time:
        wanted.append(time["column"])
    missing = [c for c in dict.fromkeys(wanted) if c not in table.columns]
    if missing:
        raise ImportLogError(path, f"missing column {', '.join(missing)} (named in {mapping_path.name})")
    n = len(table)
    channels = {}
    for channel, (source, scale, offset) in channels_map.items():
        values = pd.to_numeric(table[source], errors="coerce").to_numpy(np.float64)
        channels[channel] = values * scale + offset
    start = {}
    if "column" in time:
        unit = time.get("unit", "s")
        if unit not in TIME_UNITS_NS:
            raise ImportLogError(mapping_path, f"[time] unit {unit!r}: choose {', '.join(TIME_UNITS_NS)}")
        raw = pd.to_numeric(table[time["column"]], errors="coerce").to_numpy(np.float64)
        if not np.isfinite(raw).all():
            row = int(np.flatnonzero(~np.isfinite(raw))[0])
            raise ImportLogError(path, f"time column {time['column']!r} is not a number at row {row}")
        t_ns = np.round((raw - raw[0]) * TIME_UNITS_NS[unit]).astype(np.int64)
        if not isinstance(time.get("unix", False), bool):
            raise ImportLogError(mapping_path, f"[time] unix must be true or false, got {time['unix']!r}")
        if time.get("unix"):
            start = {"start_time_ns": unix_ns(float(raw[0]), TIME_UNITS_NS[unit])}
    elif "rate_hz" in time:
        rate = time["rate_hz"]
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or rate <= 0:
            raise ImportLogError(mapping_path, f"[time] rate_hz must be a positive number, got {rate!r}")
        if abs(rate - SAMPLE_RATE_HZ) > 0.01 * SAMPLE_RATE_HZ:
            raise ImportLogError(path, f"the sample rate is {rate:g} Hz (from {mapping_path.name}), expected 50 Hz")
        t_ns = np.round(np.arange(n) * 1e9 / rate).astype(np.int64)
    else:
        raise ImportLogError(mapping_path, "[time] needs a 'column' (with 'unit') or a 'rate_hz'")
    check_timestamps(path, t_ns)
    own = {key: table[column].to_numpy() for key, column in labels_map.items()}
    labels = resolve_labels(path, path.stem, n, options, **own)
    parameters = {"mapping_file": str(mapping_path), "mapping": mapping, **start}
    return build_run(path, run_id_for(path.stem), channels, labels, importer="csv", sha256=file_sha256(path),
                     options=options, parameters=parameters, t_ns=t_ns)


def _read(path: Path, options: LabelOptions, mapping: Path | None) -> list[Run]:
    return [read_csv_log(path, mapping, options)]


IMPORTER = Importer("csv", _read, "CSV files, one run each, through a mapping file", "FILE.csv",
                    example="puppy import csv walk.csv --map docs/examples/csv-map.toml --into my-dataset",
                    needs_map=True)


__all__ = ["IMPORTER", "read_csv_log"]
