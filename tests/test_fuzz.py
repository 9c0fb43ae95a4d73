"""Fuzzed readers: every mutated input ends in a valid result or one clear error (a PuppyError).

Never another exception, a hang (each example has a deadline) or a
half-written dataset. CI runs a fast subset; the full run is

    PUPPY_FUZZ_EXAMPLES=1000 .venv/bin/python -m pytest -q tests/test_fuzz.py
"""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collect.importers import LabelOptions, read_csv_log, read_pupy, read_ros2_bag
from collect.exporters import export_pupy
from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from puppy_data.runfile import open_run_file, write_run
from signals import make_run

EXAMPLES = int(os.environ.get("PUPPY_FUZZ_EXAMPLES", "25"))
FUZZ = settings(max_examples=EXAMPLES, deadline=5000, derandomize=EXAMPLES <= 25,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@st.composite
def mutations(draw, data: bytes):
    """``data`` with a few bytes overwritten, a slice removed or duplicated, or cut short."""
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "cut", "drop", "repeat", "insert"]))
        if not out:
            break
        i = draw(st.integers(0, len(out) - 1))
        if kind == "flip":
            out[i] = draw(st.integers(0, 255))
        elif kind == "cut":
            del out[i:]
        elif kind == "drop":
            del out[i:i + draw(st.integers(1, 64))]
        elif kind == "repeat":
            out[i:i] = out[i:i + draw(st.integers(1, 64))]
        else:
            out[i:i] = draw(st.binary(min_size=1, max_size=16))
    return bytes(out)


def fixture_bytes(tmp_path_factory, name, make) -> bytes:
    path = tmp_path_factory.mktemp("fuzz") / name
    make(path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def mcap_bytes(tmp_path_factory):
    return fixture_bytes(tmp_path_factory, "run.mcap", lambda p: write_run(make_run(3, tumble_every=2), p))


@pytest.fixture(scope="module")
def h5_bytes(tmp_path_factory):
    return fixture_bytes(tmp_path_factory, "log.h5", lambda p: export_pupy([make_run(2)], p))


@FUZZ
@given(data=st.data())
def test_the_run_file_reader_and_ingest(mcap_bytes, tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("m")
    path = tmp / "run.mcap"
    path.write_bytes(data.draw(mutations(mcap_bytes)))
    try:
        found = open_run_file(path)
    except PuppyError:
        pass
    else:  # what the reader returns is a valid run, or, for a file cut before its first samples, an empty one
        assert found.run.problems() in ([], ["the run holds no samples"])
    dataset = Dataset(tmp / "ds", create=True)
    try:
        dataset.ingest(path)
    except PuppyError:
        pass
    assert Dataset(tmp / "ds").problems() == []  # added whole, or not at all
    assert not list((tmp / "ds" / ".tmp").glob("*"))


@FUZZ
@given(data=st.data())
def test_the_pupy_reader(h5_bytes, tmp_path_factory, data):
    path = tmp_path_factory.mktemp("h") / "log.h5"
    path.write_bytes(data.draw(mutations(h5_bytes)))
    try:
        runs = read_pupy(path, LabelOptions(ground="foil", gait="walk"))
    except PuppyError:
        pass
    else:
        assert runs and all(run.problems() == [] for run in runs)


CSV_MAP = """
[time]
rate_hz = 50
[channels]
knee_fl = "a"
knee_fr = "a"
knee_hl = "a"
knee_hr = "a"
foot_fl = "b"
foot_fr = "b"
foot_hl = "b"
foot_hr = "b"
acc_x = { column = "c", scale = 1.0 }
acc_y = "c"
acc_z = "c"
[labels]
gait = "g"
"""


@FUZZ
@given(data=st.data())
def test_the_csv_reader_and_its_mapping(tmp_path_factory, data):
    rng = np.random.default_rng(0)
    rows = "\n".join(f"{rng.normal():.4f},{rng.normal():.4f},{9.8 + rng.normal():.4f},walk" for _ in range(120))
    csv_text = ("a,b,c,g\n" + rows + "\n").encode()
    tmp = tmp_path_factory.mktemp("c")
    (tmp / "log.csv").write_bytes(data.draw(mutations(csv_text)))
    (tmp / "map.toml").write_bytes(data.draw(st.one_of(st.just(CSV_MAP.encode()), mutations(CSV_MAP.encode()))))
    try:
        run = read_csv_log(tmp / "log.csv", tmp / "map.toml", LabelOptions(ground="foil"))
    except PuppyError:
        pass
    else:
        assert run.problems() == []


@pytest.fixture(scope="module")
def bag_folder(tmp_path_factory):
    from test_import import ros_bag

    root = tmp_path_factory.mktemp("bag")
    mapping = ros_bag(root / "bag")
    return root / "bag", mapping


@FUZZ
@given(data=st.data())
def test_the_ros2_bag_reader(bag_folder, tmp_path_factory, data):
    bag, mapping = bag_folder
    copy = tmp_path_factory.mktemp("b") / "bag"
    shutil.copytree(bag, copy)
    target = data.draw(st.sampled_from(sorted(p.name for p in copy.iterdir())))
    (copy / target).write_bytes(data.draw(mutations((copy / target).read_bytes())))
    try:
        run = read_ros2_bag(copy, mapping, LabelOptions(ground="foil"))
    except PuppyError:
        pass
    else:
        assert run.problems() == []


@pytest.fixture(scope="module")
def dataset_folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("d") / "ds"
    Dataset(path, create=True).add_run(make_run(2))
    return path


@FUZZ
@given(data=st.data())
def test_the_dataset_manifest(dataset_folder, tmp_path_factory, data):
    copy = tmp_path_factory.mktemp("dm") / "ds"
    shutil.copytree(dataset_folder, copy)
    manifest = copy / "manifest.json"
    manifest.write_bytes(data.draw(mutations(manifest.read_bytes())))
    try:
        dataset = Dataset(copy)
        dataset.runs()
        dataset.epochs()
        dataset.problems()
    except PuppyError:
        pass
    for p in copy.rglob("*"):  # nothing reached outside the folder
        assert Path(os.path.realpath(p)).is_relative_to(os.path.realpath(copy))
