"""ROS 2 bags (MCAP or SQLite ``.db3``) without a ROS install, read with the ``rosbags`` library.

A mapping file (TOML; ``docs/examples/ros2-map.toml`` is one to copy) names the topics:
``[knees]`` a ``sensor_msgs/msg/JointState`` topic and ``joints``, each knee channel's joint
name; ``[imu]`` a ``sensor_msgs/msg/Imu`` topic (``linear_acceleration`` -> ``acc_x``,
``acc_y``, ``acc_z``); ``[feet]`` each foot channel's ``topic`` and ``field``, the field that
holds the number (dots for nesting); optionally ``[gait]``, the gait command ``topic`` and
``field`` (each message names the gait from then on), and ``[resample]`` ``max_gap_s``.

A message's time is its ``header.stamp`` when it has a header, else the time
the bag recorded it. **Resampling**: each stream is linearly interpolated
(``numpy.interp``) onto the 50 Hz grid t0 + k * 20 ms, from the latest first
message to the earliest last message of all streams, so that no value is
extrapolated. A stream whose messages are further apart than ``max_gap_s``
anywhere in that span, or whose times go backwards, is refused with the
positions. An epoch's gait is the last gait command at or before its start
(a ``--labels`` file or ``--gait`` replaces the topic).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from puppy_data.run import Run
from puppy_data.runfile import file_sha256
from puppy_data.schema import EPOCH_SAMPLES, LEGS, SAMPLE_PERIOD_NS

from .common import Importer, ImportLogError, LabelOptions, build_run, resolve_labels, run_id_for
from .mapping import load_mapping, section

DEFAULT_MAX_GAP_S = 0.1
KNEES = tuple(f"knee_{leg}" for leg in LEGS)
FEET = tuple(f"foot_{leg}" for leg in LEGS)


class _Stream:
    """Times (ns) and values of one scalar signal taken from a topic."""

    def __init__(self, topic: str, what: str):
        self.topic, self.what = topic, what
        self.t: list[int] = []
        self.v: list[float] = []


def _field(msg: Any, dotted: str, topic: str, path: Path) -> float:
    value = msg
    for part in dotted.split("."):
        if not hasattr(value, part):
            raise ImportLogError(path, f"messages on {topic} have no field {dotted!r}")
        value = getattr(value, part)
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ImportLogError(path, f"field {dotted!r} on {topic} is not a number: {value!r}") from None


def _stamp(msg: Any, bag_time: int) -> int:
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return int(bag_time)
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_ros2_bag(path: str | Path, mapping_path: str | Path, options: LabelOptions) -> Run:
    """One ROS 2 bag (a folder with metadata.yaml, or a single .mcap/.db3 file) as a canonical run."""
    path, mapping_path = Path(path), Path(mapping_path)
    topics = _Topics.from_mapping(mapping_path)
    streams, gait_changes = _read_streams(path, topics)
    grid, channels = _resample(path, streams, topics.max_gap_s)
    gaits = None
    if gait_changes and options.labels is None and options.gait is None:
        gaits = _epoch_gaits(path, grid, gait_changes, topics.gait_topic)
    labels = resolve_labels(path, path.stem, len(grid), options, gait=gaits)
    parameters = {"mapping_file": str(mapping_path), "mapping": topics.mapping, "start_time_ns": int(grid[0]),
                  "resampling": "linear interpolation onto the 50 Hz grid within the span of every stream"}
    sha = file_sha256(path) if path.is_file() else _folder_sha(path)
    return build_run(path, run_id_for(path.stem), channels, labels, importer="ros2", sha256=sha,
                     options=options, parameters=parameters, t_ns=grid - grid[0])


@dataclass(frozen=True)
class _Topics:
    """Where a mapping file says the channels are: topics, joint names, fields."""

    mapping: dict[str, Any]
    knees_topic: str
    joints: dict[str, str]  #: knee channel -> joint name in the JointState messages
    imu_topic: str
    feet: dict[str, tuple[str, str]]  #: foot channel -> (topic, dotted field)
    gait_topic: str | None
    gait_field: str
    max_gap_s: float

    @classmethod
    def from_mapping(cls, mapping_path: Path) -> _Topics:
        mapping = load_mapping(mapping_path)
        knees = section(mapping_path, mapping, "knees")
        imu = section(mapping_path, mapping, "imu")
        feet = section(mapping_path, mapping, "feet")
        gait = section(mapping_path, mapping, "gait", required=False)
        resample = section(mapping_path, mapping, "resample", required=False)
        joints = knees.get("joints")
        if not isinstance(knees.get("topic"), str) or not isinstance(joints, dict) or set(joints) != set(KNEES):
            raise ImportLogError(mapping_path, f"[knees] needs topic = \"...\" and joints = {{{', '.join(KNEES)}}} "
                                               "(each the joint's name in the JointState messages)")
        if not isinstance(imu.get("topic"), str):
            raise ImportLogError(mapping_path, "[imu] needs topic = \"...\" (sensor_msgs/msg/Imu)")
        if set(feet) != set(FEET) or not all(isinstance(e, dict) and isinstance(e.get("topic"), str)
                                             and isinstance(e.get("field"), str) for e in feet.values()):
            raise ImportLogError(mapping_path, f"[feet] needs {', '.join(FEET)}, each {{topic = \"...\", "
                                               "field = \"...\"}}")
        max_gap_s = resample.get("max_gap_s", DEFAULT_MAX_GAP_S)
        if isinstance(max_gap_s, bool) or not isinstance(max_gap_s, (int, float)) or max_gap_s <= 0:
            raise ImportLogError(mapping_path, f"[resample] max_gap_s must be a positive number, got {max_gap_s!r}")
        if gait and not isinstance(gait.get("topic"), str):
            raise ImportLogError(mapping_path, "[gait] needs topic = \"...\" (and field, default \"data\")")
        return cls(mapping, knees["topic"], dict(joints), imu["topic"],
                   {f: (feet[f]["topic"], feet[f]["field"]) for f in FEET},
                   gait["topic"] if gait else None, gait.get("field", "data") if gait else "data", float(max_gap_s))

    @property
    def all(self) -> set[str]:
        return {self.knees_topic, self.imu_topic, *(t for t, _ in self.feet.values())} | \
            ({self.gait_topic} if self.gait_topic else set())


def _read_streams(path: Path, topics: _Topics) -> tuple[dict[str, _Stream], list[tuple[int, str]]]:
    """Every mapped signal of the bag, as it was logged, and the gait commands (time ns, gait)."""
    from rosbags.highlevel import AnyReader

    streams: dict[str, _Stream] = {k: _Stream(topics.knees_topic, f"joint {topics.joints[k]!r}") for k in KNEES}
    streams.update({f"acc_{a}": _Stream(topics.imu_topic, f"linear_acceleration.{a}") for a in "xyz"})
    streams.update({f: _Stream(topic, f"field {field!r}") for f, (topic, field) in topics.feet.items()})
    gait_changes: list[tuple[int, str]] = []
    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as err:  # rosbags raises its own error types per storage format
        raise ImportLogError(path, f"not a readable ROS 2 bag: {err}") from None
    try:
        present = {c.topic: c.msgtype for c in reader.connections}
        absent = sorted(t for t in topics.all if t not in present)
        if absent:
            raise ImportLogError(path, f"no topic {', '.join(absent)} in the bag (it has {', '.join(sorted(present))})")
        for topic, expected in ((topics.knees_topic, "sensor_msgs/msg/JointState"),
                                (topics.imu_topic, "sensor_msgs/msg/Imu")):
            if present[topic] != expected:
                raise ImportLogError(path, f"{topic} carries {present[topic]}, expected {expected}")
        connections = [c for c in reader.connections if c.topic in topics.all]
        for connection, bag_time, raw in _messages(reader, connections, path):
            try:
                msg = reader.deserialize(raw, connection.msgtype)
            except Exception as err:  # rosbags' deserialisers raise many kinds on damaged data
                raise ImportLogError(path, f"cannot decode a message on {connection.topic}: {err}") from None
            _take(path, topics, connection.topic, msg, _stamp(msg, bag_time), streams, gait_changes)
    finally:
        reader.close()
    return streams, gait_changes


def _take(path: Path, topics: _Topics, topic: str, msg: Any, t: int, streams: dict[str, _Stream],
          gait_changes: list[tuple[int, str]]) -> None:
    """Add what one message holds to the streams it feeds."""
    if topic == topics.knees_topic:
        names = list(msg.name)
        for k in KNEES:
            if topics.joints[k] not in names:
                raise ImportLogError(path, f"unknown joint name {topics.joints[k]!r} on {topic} "
                                           f"(the messages name {', '.join(names)})")
            streams[k].t.append(t)
            streams[k].v.append(float(msg.position[names.index(topics.joints[k])]))
    if topic == topics.imu_topic:
        for a in "xyz":
            streams[f"acc_{a}"].t.append(t)
            streams[f"acc_{a}"].v.append(float(getattr(msg.linear_acceleration, a)))
    for f, (foot_topic, field) in topics.feet.items():
        if topic == foot_topic:
            streams[f].t.append(t)
            streams[f].v.append(_field(msg, field, topic, path))
    if topic == topics.gait_topic:
        value = msg
        for part in topics.gait_field.split("."):
            value = getattr(value, part, None)
        if not isinstance(value, str) or not value:
            raise ImportLogError(path, f"field {topics.gait_field!r} on {topic} does not hold a gait name: {value!r}")
        gait_changes.append((t, value))


def _epoch_gaits(path: Path, grid: np.ndarray, gait_changes: list[tuple[int, str]], topic: str) -> list[str]:
    """The gait of each epoch on the 50 Hz grid: the last command at or before its start."""
    gait_changes = sorted(gait_changes)
    times = np.array([t for t, _ in gait_changes], dtype=np.int64)
    starts = grid[::EPOCH_SAMPLES]
    index = np.searchsorted(times, starts, side="right") - 1
    if index[0] < 0:
        raise ImportLogError(path, f"no gait command on {topic} before the first epoch "
                                   f"(t = {starts[0] / 1e9:.3f} s); give --gait or --labels")
    return [gait_changes[i][1] for i in index]


def _messages(reader, connections, path: Path):
    """The bag's messages; a damaged bag becomes one clear error wherever the reading fails."""
    try:
        yield from reader.messages(connections=connections)
    except Exception as err:  # rosbags reports damaged storage with its own error types
        raise ImportLogError(path, f"damaged bag: {err}") from None


def _resample(path: Path, streams: dict[str, _Stream], max_gap_s: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    arrays = {}
    for name, s in streams.items():
        if len(s.t) < 2:
            raise ImportLogError(path, f"{s.topic} ({s.what}) has {len(s.t)} message(s): nothing to resample")
        t = np.array(s.t, dtype=np.int64)
        back = np.flatnonzero(np.diff(t) < 0)
        if back.size:
            i = int(back[0]) + 1
            raise ImportLogError(path, f"time goes backwards on {s.topic} at message {i} "
                                       f"({t[i] / 1e9:.6f} s after {t[i - 1] / 1e9:.6f} s)")
        arrays[name] = (t, np.array(s.v, dtype=np.float64))
    start = max(t[0] for t, _ in arrays.values())
    end = min(t[-1] for t, _ in arrays.values())
    if end - start < SAMPLE_PERIOD_NS:
        raise ImportLogError(path, "the streams do not overlap in time: nothing to resample")
    grid = start + np.arange((end - start) // SAMPLE_PERIOD_NS + 1, dtype=np.int64) * SAMPLE_PERIOD_NS
    limit = int(max_gap_s * 1e9)
    for name, (t, _) in arrays.items():
        inside = t[(t >= start - limit) & (t <= end + limit)]
        gaps = np.flatnonzero(np.diff(inside) > limit)
        if gaps.size:
            s = streams[name]
            where = ", ".join(f"{(inside[i] - start) / 1e9:.3f} s ({np.diff(inside)[i] / 1e9:.3f} s long)"
                              for i in gaps[:5])
            raise ImportLogError(path, f"{gaps.size} gap(s) longer than {max_gap_s:g} s on {s.topic} ({s.what}), "
                                       f"after {where} from the start")
    return grid, {name: np.interp(grid, t, v) for name, (t, v) in arrays.items()}


def _folder_sha(folder: Path) -> str:
    """SHA-256 over a bag folder's files, in name order (name and content)."""
    import hashlib

    h = hashlib.sha256()
    for f in sorted(p for p in folder.iterdir() if p.is_file()):
        h.update(f.name.encode() + b"\0" + file_sha256(f).encode())
    return h.hexdigest()


def _read(path: Path, options: LabelOptions, mapping: Path | None) -> list[Run]:
    return [read_ros2_bag(path, mapping, options)]


IMPORTER = Importer("ros2", _read, "a ROS 2 bag (MCAP or .db3, file or bag folder), through a mapping file", "BAG",
                    example="puppy import ros2 my_bag --map docs/examples/ros2-map.toml --into my-dataset",
                    needs_map=True)


__all__ = ["IMPORTER", "read_ros2_bag"]
