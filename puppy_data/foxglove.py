"""A run as a Foxglove-friendly MCAP file: one JSON message per 50 Hz sample, the trunk as a pose.

The canonical run file packs 100 samples into one CDR message per epoch
(fast to write and read, see ``runfile.py``); Foxglove's Plot panel plots one
value per message, so for viewing, :func:`write_foxglove` writes

- ``/puppy/sensors``: per sample, the 11 sensor channels (JSON, with a JSON schema);
- ``/puppy/trunk``: per sample, a ``foxglove.PoseInFrame`` in frame ``world``
  (runs with truth channels), which the 3D panel draws with its trail;
- ``/puppy/events``: the run's epoch events.

``docs/foxglove.md`` and ``docs/foxglove-layout.json`` (the panels) go with it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import orjson
from mcap.writer import CompressionType, Writer

from . import __version__
from .run import Run
from .schema import SENSOR_CHANNELS, SENSOR_NAMES, EventKind
from .tempfiles import atomic_write

SENSORS_TOPIC = "/puppy/sensors"
TRUNK_TOPIC = "/puppy/trunk"
EVENTS_TOPIC = "/puppy/events"

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_SENSORS_SCHEMA = {
    "title": "puppy_smc.Sensors", "type": "object",
    "properties": {"timestamp": _TIME, "epoch": {"type": "integer"}, "gait": {"type": "string"},
                   **{c.name: {"type": "number", "description": f"{c.description} ({c.unit})"}
                      for c in SENSOR_CHANNELS}},
}
_VEC = {"type": "object", "properties": {a: {"type": "number"} for a in "xyz"}}
_POSE_SCHEMA = {
    "title": "foxglove.PoseInFrame", "type": "object",
    "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                   "pose": {"type": "object", "properties": {
                       "position": _VEC,
                       "orientation": {"type": "object", "properties": {a: {"type": "number"} for a in "xyzw"}}}}},
}
_EVENT_SCHEMA = {"title": "puppy_smc.EpochEvent", "type": "object",
                 "properties": {"kind": {"type": "string"}, "epoch": {"type": "integer"}, "gait": {"type": "string"},
                                "info": {"type": "object"}}}


def write_foxglove(run: Run, path: str | os.PathLike[str]) -> Path:
    """Write ``run`` for Foxglove to ``path`` (via a temporary name); return the path."""
    path = Path(path)
    epoch = run.sample_epochs()
    gaits = {e.epoch: e.gait for e in run.epoch_starts()}
    with atomic_write(path) as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"puppy-smc {__version__}")

        def channel(topic: str, schema: dict) -> int:
            sid = writer.register_schema(schema["title"], "jsonschema", orjson.dumps(schema))
            return writer.register_channel(topic, "json", sid)

        sensors = channel(SENSORS_TOPIC, _SENSORS_SCHEMA)
        trunk = channel(TRUNK_TOPIC, _POSE_SCHEMA) if run.has_truth else None
        events = channel(EVENTS_TOPIC, _EVENT_SCHEMA)
        columns = np.column_stack([run.channels[n] for n in SENSOR_NAMES]).tolist()
        pose = (np.column_stack([run.channels[n] for n in ("pos_x", "pos_y", "pos_z", "quat_x", "quat_y",
                                                           "quat_z", "quat_w")]).tolist()
                if run.has_truth else None)
        for i, t in enumerate(run.t_ns.tolist()):
            stamp = {"sec": t // 1_000_000_000, "nsec": t % 1_000_000_000}
            k = int(epoch[i])
            record = {"timestamp": stamp, "epoch": k, "gait": gaits.get(k, ""),
                      **dict(zip(SENSOR_NAMES, columns[i]))}
            writer.add_message(sensors, t, orjson.dumps(record), t)
            if pose is not None:
                x, y, z, qx, qy, qz, qw = pose[i]
                message = {"timestamp": stamp, "frame_id": "world",
                           "pose": {"position": {"x": x, "y": y, "z": z},
                                    "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
                writer.add_message(trunk, t, orjson.dumps(message), t)
        for e in run.events:
            if e.kind is EventKind.DECISION:
                continue  # bulky; the canonical file keeps them
            writer.add_message(events, e.t_ns, orjson.dumps({"kind": e.kind.value, "epoch": e.epoch,
                                                             "gait": e.gait, "info": dict(e.info)},
                                                            option=orjson.OPT_SERIALIZE_NUMPY), e.t_ns)
        writer.finish()
    return path


__all__ = ["EVENTS_TOPIC", "SENSORS_TOPIC", "TRUNK_TOPIC", "write_foxglove"]
