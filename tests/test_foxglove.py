"""``puppy export foxglove``: one JSON message per sample and the trunk pose, for Foxglove's panels."""

import json
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from conftest import puppy
from puppy_data.dataset import Dataset
from puppy_data.schema import SENSOR_NAMES
from signals import make_run

LAYOUT = Path(__file__).parent.parent / "docs" / "foxglove-layout.json"


def test_the_export_holds_every_sample_and_pose_and_the_layout_names_its_topics(tmp_path):
    run = make_run(3, tumble_every=2)
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.add_run(run)
    out = tmp_path / "view.mcap"
    result = puppy("export", "foxglove", dataset.path, "--out", out)
    assert result.returncode == 0, result.stderr
    messages = {}
    with open(out, "rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: reader.get_summary().schemas[c.schema_id].name
                   for c in reader.get_summary().channels.values()}
        for _, channel, message in reader.iter_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    assert schemas["/puppy/trunk"] == "foxglove.PoseInFrame"
    sensors = messages["/puppy/sensors"]
    assert [t for t, _ in sensors] == run.t_ns.tolist()
    for name in SENSOR_NAMES:
        assert np.array_equal([m[name] for _, m in sensors], run.channels[name])
    poses = [m["pose"]["position"]["x"] for _, m in messages["/puppy/trunk"]]
    assert np.array_equal(poses, run.channels["pos_x"])
    assert {m["kind"] for _, m in messages["/puppy/events"]} >= {"epoch_start", "tumble"}
    layout = json.loads(LAYOUT.read_text())
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    assert sorted(p.split(".")[1] for p in paths) == sorted(SENSOR_NAMES)  # the 11 channels are plotted
    assert all(p.startswith("/puppy/sensors.") for p in paths)
    assert "/puppy/trunk" in layout["configById"]["3D!trunk"]["topics"]
