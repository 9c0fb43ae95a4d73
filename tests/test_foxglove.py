"""``puppy export foxglove``: a JSON message per sample, the robot's frames and solids, the events as logs.

The export is read back with the MCAP library's reader, and every Foxglove message is checked against
Foxglove's own definitions (the foxglove-schemas-protobuf package), which our writer does not use.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from google.protobuf import json_format
from mcap.reader import make_reader

from conftest import puppy
from puppy_data.dataset import Dataset
from puppy_data.foxglove import ARENA_TOPIC, FIXED_ORIGIN_NS, write_foxglove
from puppy_data.runfile import EVENT_JSON_SCHEMA, EVENT_SCHEMA_NAME, EVENTS_TOPIC, SAMPLES_TOPIC, write_run
from puppy_data.schema import SENSOR_NAMES, TILE_RGBA, EventKind, Source, layout_tile
from signals import make_run

LAYOUT = Path(__file__).parent.parent / "docs" / "foxglove-layout.json"


def read_export(path):
    """topic -> schema name, and topic -> [(log time, message)], by the MCAP library's reader."""
    messages, schemas = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            schemas[channel.topic] = schema.name
            messages.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    return schemas, messages


def foxglove_class(name):
    """Foxglove's protobuf message class of a schema name (``foxglove.Log`` -> foxglove.Log_pb2.Log)."""
    import importlib

    short = name.removeprefix("foxglove.")
    return getattr(importlib.import_module(f"foxglove_schemas_protobuf.{short}_pb2"), short)


def as_protobuf_json(value, key=None):
    """Our JSON with Foxglove's times and durations ({sec, nsec}; a duration is an entity's ``lifetime``)
    as protobuf's JSON writes them."""
    if isinstance(value, dict) and set(value) == {"sec", "nsec"}:
        if key == "lifetime":
            return f"{value['sec']}.{value['nsec']:09d}s"
        return np.datetime_as_string(np.datetime64(value["sec"] * 10**9 + value["nsec"], "ns")) + "Z"
    if isinstance(value, dict):
        return {k: as_protobuf_json(v, k) for k, v in value.items()}
    if isinstance(value, list):
        return [as_protobuf_json(v, key) for v in value]
    return value


def check_against_foxglove(schemas, messages):
    """Every message of a foxglove.* schema parses into Foxglove's definition, no field unknown."""
    checked = set()
    for topic, name in schemas.items():
        if name.startswith("foxglove."):
            cls = foxglove_class(name)
            for t, m in messages[topic][:50]:
                json_format.ParseDict(as_protobuf_json(m), cls())  # raises on an unknown field or a wrong type
            checked.add(name)
    return checked


#: The (schema, message) encodings Foxglove decodes without an extension (docs.foxglove.dev, "Custom
#: schema encodings"; ROS 2 messages as ``ros2msg`` text, MCAP's registry name).
FOXGLOVE_ENCODINGS = {("jsonschema", "json"), ("ros2msg", "cdr"), ("protobuf", "protobuf")}


def read_as_foxglove(path):
    """Check ``path`` as Foxglove needs it and return [(topic, log time, decoded message)].

    Foxglove seeks by the summary (so it must be there) and decodes each channel by its encodings (so each
    must be one it knows, a JSON schema an object); messages are decoded as it does: ROS 2 CDR from the
    schema text in the file (the ``mcap_ros2`` decoder), JSON checked against the file's JSON schema.
    """
    import jsonschema
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes, f"{path}: no summary to seek by"
        names = [s.name for s in summary.schemas.values()]
        assert len(names) == len(set(names)), f"{path}: a schema is recorded twice: {sorted(names)}"
        validators = {}  # one per channel: jsonschema.validate would check the schema itself at every message
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert (schema.encoding, channel.message_encoding) in FOXGLOVE_ENCODINGS, channel.topic
            if schema.encoding == "jsonschema":
                loaded = json.loads(schema.data)
                assert loaded["type"] == "object"
                kind = jsonschema.validators.validator_for(loaded)
                kind.check_schema(loaded)
                validators[channel.id] = kind(loaded)
        out = []
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.id in validators:
                decoded = json.loads(message.data)
                validators[channel.id].validate(decoded)
            else:
                decoded = DecoderFactory().decoder_for(channel.message_encoding, schema)(message.data)
            out.append((channel.topic, message.log_time, decoded))
        assert summary.statistics.message_count == len(out)
    return out


def check_clock(raw, export, origin):
    """The raw file and its export stamp every message at ``origin`` plus its time in the run."""
    stamped = read_as_foxglove(raw)
    samples = [(t, m) for topic, t, m in stamped if topic == SAMPLES_TOPIC]
    assert samples[0][0] == origin
    assert all(t == origin + m.t_ns[0] for t, m in samples)
    assert all(t == origin + m["t_ns"] for topic, t, m in stamped if topic == EVENTS_TOPIC)
    sensors = {t for topic, t, _ in read_as_foxglove(export) if topic == "/puppy/sensors"}
    assert min(sensors) == origin and {t for t, _ in samples} <= sensors


def test_a_raw_file_opens_as_foxglove_reads_it_on_the_documented_clock(sim_run, tmp_path):
    dataset, run = sim_run
    export = write_foxglove(run, tmp_path / "sim.mcap")
    check_clock(dataset.raw_path(run.meta.run_id), export, FIXED_ORIGIN_NS)
    # an imported run is stamped from its logged start, on both files
    start = 1_354_320_000 * 10**9 + 123_456_789  # 2012-12-01, when the paper's robot walked
    logged = make_run(3, run_id="real-foil-log", source=Source.REAL, tumble_every=2)
    logged = type(logged)(dataclasses.replace(logged.meta, parameters={"start_time_ns": start}),
                          logged.t_ns, logged.channels, logged.events)
    raw = write_run(logged, tmp_path / "real.mcap")
    check_clock(raw, write_foxglove(logged, tmp_path / "real-view.mcap"), start)


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    from collect.collector import SimRunSpec, collect_run

    root = tmp_path_factory.mktemp("sim")
    dataset = Dataset(root / "ds", create=True)
    collect_run(SimRunSpec("foil", 4, seed=3), dataset.path)
    dataset.reload()
    return dataset, dataset.read_run(dataset.run_ids[0])


def test_the_export_holds_every_sample_pose_and_event_and_the_layout_names_its_topics(tmp_path):
    run = make_run(3, tumble_every=2)
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(run)
    out = tmp_path / "view.mcap"
    result = puppy("export", "foxglove", dataset.path, "--out", out)
    assert result.returncode == 0, result.stderr
    schemas, messages = read_export(out)
    # one name per schema: the events keep the run file's own
    assert schemas["/puppy/events"] == EVENT_SCHEMA_NAME and schemas["/puppy/sensors"] == "puppy_msgs/Sensors"
    assert schemas["/puppy/trunk"] == "foxglove.PoseInFrame" and schemas["/puppy/log"] == "foxglove.Log"
    # a run without a real start is placed at the documented origin
    sensors = messages["/puppy/sensors"]
    assert [t for t, _ in sensors] == (FIXED_ORIGIN_NS + run.t_ns).tolist()
    for name in SENSOR_NAMES:
        assert np.array_equal([m[name] for _, m in sensors], run.channels[name])
    poses = [m["pose"]["position"]["x"] for _, m in messages["/puppy/trunk"]]
    assert np.array_equal(poses, run.channels["pos_x"])
    events = [e for e in run.events if e.kind is not EventKind.DECISION]
    assert [m["kind"] for _, m in messages["/puppy/events"]] == [e.kind.value for e in events]
    assert [m["t_ns"] for _, m in messages["/puppy/events"]] == [e.t_ns for e in events]
    # the events again as log lines: a tumble is a warning, an epoch start says its gait
    logs = [m for _, m in messages["/puppy/log"]]
    assert len(logs) == len(events)
    tumble = next(m for m in logs if "tumble" in m["message"])
    assert tumble["level"] == 3 and tumble["name"] == run.meta.run_id
    assert logs[0] == {**logs[0], "level": 2, "message": f"epoch 0: {run.epoch_starts()[0].gait}"}
    layout = json.loads(LAYOUT.read_text())
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    assert sorted(p.split(".")[1] for p in paths) == sorted(SENSOR_NAMES)  # the 11 channels are plotted
    assert all(p.startswith("/puppy/sensors.") for p in paths)
    shown = {t for c in layout["configById"].values() for t in c.get("topics", {})}
    shown |= {c.get("topicPath", c.get("topicToRender")) for c in layout["configById"].values()}
    assert shown >= {"/puppy/trunk", "/puppy/robot", "/puppy/gait", "/puppy/arena", "/puppy/log", "/puppy/events"}
    assert EVENT_JSON_SCHEMA["title"] == EVENT_SCHEMA_NAME


def test_a_run_on_a_mixed_arena_shows_its_tiles_where_the_layout_puts_them(tmp_path):
    run = make_run(2)
    layout = {"arena": "strips", "tile_m": 5.0, "tiles": [["rubber", "foil", "rubber"], ["foil", "foil", "cardboard"]],
              "grounds": {}}
    on_arena = type(run)(dataclasses.replace(run.meta, parameters={**run.meta.parameters, "ground": layout}),
                         run.t_ns, run.channels, run.events)
    schemas, messages = read_export(write_foxglove(on_arena, tmp_path / "arena.mcap"))
    assert check_against_foxglove(schemas, messages) >= {"foxglove.SceneUpdate"}
    ((t, scene),) = messages[ARENA_TOPIC]
    assert t == FIXED_ORIGIN_NS
    (entity,) = scene["entities"]
    assert entity["frame_id"] == "world"
    names = [text["text"] for text in entity["texts"]]
    assert names == [name for row in layout["tiles"] for name in row]  # north-west first, as the layout reads
    centres = np.array([[c["pose"]["position"][a] for a in "xy"] for c in entity["cubes"]])
    rows, cols = layout_tile(layout, centres[:, 0], centres[:, 1])
    assert [layout["tiles"][r][c] for r, c in zip(rows, cols)] == names  # each tile where the simulator has it
    assert all(c["size"]["x"] == c["size"]["y"] == 5.0 for c in entity["cubes"])
    assert all(c["pose"]["position"]["z"] + c["size"]["z"] / 2 == 0.0 for c in entity["cubes"])  # top at the floor
    colour = {name: tuple(c["color"].values()) for name, c in zip(names, entity["cubes"])}
    assert colour == {name: TILE_RGBA[i] for i, name in enumerate(["rubber", "foil", "cardboard"])}
    # a run on one ground has no arena to draw
    assert ARENA_TOPIC not in read_export(write_foxglove(run, tmp_path / "one.mcap"))[0]


def test_an_imported_run_keeps_its_real_start_time(tmp_path, monkeypatch):
    import puppy_data.foxglove

    monkeypatch.setattr(puppy_data.foxglove, "_BLOCK", 33)  # samples are written in blocks: cross a few
    run = make_run(2, truth=False)
    start = 1_363_256_467_000_000_000  # 2013-03-14 10:21:07 UTC
    run = type(run)(dataclasses.replace(run.meta, parameters={**run.meta.parameters, "start_time_ns": start}),
                    run.t_ns, run.channels, run.events)
    out = write_foxglove(run, tmp_path / "real.mcap")
    schemas, messages = read_export(out)
    assert [t for t, _ in messages["/puppy/sensors"]] == (start + run.t_ns).tolist()
    assert np.array_equal([m["knee_hl"] for _, m in messages["/puppy/sensors"]], run.channels["knee_hl"])
    assert messages["/puppy/sensors"][0][1]["timestamp"] == {"sec": 1_363_256_467, "nsec": 0}
    assert "/puppy/trunk" not in schemas and "/tf" not in schemas  # no truth: no pose, no robot


def test_a_log_with_gps_but_no_orientation_is_drawn_level(tmp_path):
    from collect.exporters.foxglove import robot_model

    run = make_run(2)
    channels = {**run.channels, **{f"quat_{a}": np.full(run.n_samples, np.nan) for a in "wxyz"}}
    out = write_foxglove(type(run)(run.meta, run.t_ns, channels, run.events), tmp_path / "gps.mcap", robot_model())
    schemas, messages = read_export(out)
    assert "foxglove.PoseInFrame" in check_against_foxglove(schemas, messages)  # no null orientation
    level = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    assert all(m["pose"]["orientation"] == level for _, m in messages["/puppy/trunk"])
    trunk = [t for _, m in messages["/tf"] for t in m["transforms"] if t["child_frame_id"] == "trunk"]
    assert len(trunk) == run.n_samples and all(t["rotation"] == level for t in trunk)


def test_the_robot_frames_put_each_body_where_mujoco_puts_it(sim_run, tmp_path):
    import mujoco

    from collect.exporters.foxglove import robot_model
    from collect.model import ROBOT_FILE

    dataset, run = sim_run
    out = tmp_path / "sim.mcap"
    assert puppy("export", "foxglove", dataset.path, "--out", out).returncode == 0
    schemas, messages = read_export(out)
    assert schemas["/tf"] == "foxglove.FrameTransforms" and schemas["/puppy/robot"] == "foxglove.SceneUpdate"
    assert check_against_foxglove(schemas, messages) == {"foxglove.FrameTransforms", "foxglove.SceneUpdate",
                                                         "foxglove.Log", "foxglove.PoseInFrame"}
    robot = robot_model()
    # the solids: one entity per moving frame, locked to it
    (scene,) = [m for _, m in messages["/puppy/robot"]]
    assert {e["frame_id"] for e in scene["entities"]} == {"trunk", *(link.frame for link in robot.links)}
    assert all(e["frame_locked"] for e in scene["entities"])
    # one gait label per epoch, saying the epoch's gait
    assert [m["entities"][0]["texts"][0]["text"] for _, m in messages["/puppy/gait"]] == \
        [e.gait for e in run.epoch_starts()]
    m = mujoco.MjModel.from_xml_path(str(ROBOT_FILE))
    d = mujoco.MjData(m)
    tf = messages["/tf"]
    assert len(tf) == run.n_samples
    for i in np.linspace(0, run.n_samples - 1, 7).astype(int):
        pose = {}
        for t in tf[i][1]["transforms"]:  # parents come first: compose down the tree
            v, q = t["translation"], t["rotation"]
            v, q = np.array([v["x"], v["y"], v["z"]]), np.array([q["w"], q["x"], q["y"], q["z"]])
            if t["parent_frame_id"] != "world":
                pv, pq = pose[t["parent_frame_id"]]
                rotated, composed = np.zeros(3), np.zeros(4)
                mujoco.mju_rotVecQuat(rotated, v, pq)
                mujoco.mju_mulQuat(composed, pq, q)
                v, q = pv + rotated, composed
            pose[t["child_frame_id"]] = v, q
        # MuJoCo's forward kinematics of the same state: the root from the trunk frame, the joints'
        # angles from the run's channels
        quat = [run.channels[c][i] for c in ("quat_w", "quat_x", "quat_y", "quat_z")]
        assert np.allclose(np.abs(pose["trunk"][1] @ quat), 1, atol=1e-9)  # the trunk turned as the truth says
        d.qpos[:7] = np.concatenate(pose["trunk"])
        for link in robot.links:
            d.qpos[m.jnt_qposadr[m.joint(link.channel).id]] = run.channels[link.channel][i]
        mujoco.mj_kinematics(m, d)
        imu = d.site("imu").xpos
        assert np.allclose(imu, [run.channels[c][i] for c in ("pos_x", "pos_y", "pos_z")], atol=1e-9)
        for link in robot.links:
            assert np.allclose(pose[link.frame][0], d.body(link.frame).xpos, atol=1e-9), link.frame
            assert np.allclose(np.abs(pose[link.frame][1] @ d.body(link.frame).xquat), 1, atol=1e-9)
