"""Canonical MCAP run files: round trip, truncation, independent readers."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from puppy_data.dataset import Dataset
from puppy_data.errors import RunFileError
from puppy_data.run import Run
from puppy_data.runfile import SAMPLES_TOPIC, open_run_file, read_run, write_run
from puppy_data.schema import EPOCH_SAMPLES, SENSOR_NAMES, TRUTH_NAMES, Event, EventKind
from signals import make_run

from conftest import puppy


def assert_same_run(a: Run, b: Run) -> None:
    assert a.meta == b.meta
    assert np.array_equal(a.t_ns, b.t_ns)
    assert set(a.channels) == set(b.channels)
    for name in a.channels:
        # Bit-exact, so that -0.0 and every last digit survive.
        assert a.channels[name].tobytes() == b.channels[name].tobytes(), name
    assert a.events == b.events


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def runs(draw):
    n_epochs = draw(st.integers(1, 3))
    truth = draw(st.booleans())
    base = make_run(n_epochs, truth=truth, seed=draw(st.integers(0, 3)), tumble_every=draw(st.sampled_from([0, 2])))
    n = base.n_samples
    names = SENSOR_NAMES + (TRUTH_NAMES if truth else ())
    channels = {name: draw(arrays(np.float64, n, elements=finite)) for name in names[:3]}
    channels.update({name: base.channels[name] for name in names[3:]})
    info = draw(st.dictionaries(st.sampled_from(["value", "note"]), st.integers(-5, 5), max_size=2))
    events = [e._replace(info=info) if e.kind is EventKind.EPOCH_START else e for e in base.events]
    return Run(base.meta, base.t_ns, channels, events)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(run=runs())
def test_round_trip_run_mcap_dataset_read_gives_back_the_input_exactly(run, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rt")
    path = write_run(run, tmp / "run.mcap")
    assert_same_run(read_run(path), run)

    dataset = Dataset(tmp / "ds", create=True)
    dataset.ingest(path)
    samples = dataset.samples()
    assert np.array_equal(samples["t_ns"].to_numpy(), run.t_ns)
    for name in run.channels:
        assert samples[name].to_numpy().tobytes() == run.channels[name].tobytes(), name
    assert samples["epoch"].tolist() == run.sample_epochs().tolist()
    epochs = dataset.epochs()
    expected = run.epochs()
    for column in ("epoch", "gait", "tumbled", "reset", "reflex", "discarded", "n_samples"):
        assert epochs[column].tolist() == expected[column].tolist(), column
    assert_same_run(dataset.read_run(run.meta.run_id), run)


def test_an_independent_ros2_decoder_reads_the_sample_blocks(run_file):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    run = read_run(run_file)
    with open(run_file, "rb") as f:
        decoded = [msg for _, _, _, msg in make_reader(f, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=[SAMPLES_TOPIC])]
    assert len(decoded) == 4
    knee = np.concatenate([np.asarray(m.knee_fl) for m in decoded])
    pos = np.concatenate([np.asarray(m.pos_x) for m in decoded])
    t = np.concatenate([np.asarray(m.t_ns) for m in decoded])
    assert np.array_equal(knee, run.channels["knee_fl"])
    assert np.array_equal(pos, run.channels["pos_x"])
    assert np.array_equal(t, run.t_ns)


def test_the_file_is_chunked_compressed_and_indexed(run_file):
    from mcap.reader import make_reader

    with open(run_file, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) == 4  # one chunk per epoch
    assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
    assert {c.topic for c in summary.channels.values()} == {SAMPLES_TOPIC, "/puppy/events"}


@pytest.mark.parametrize("keep", [0.3, 0.55, 0.8, 0.97])
def test_a_cut_off_file_is_read_up_to_its_last_complete_message(run_file, tmp_path, keep):
    whole = read_run(run_file)
    data = run_file.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * keep)])

    result = open_run_file(cut)
    assert not result.complete
    n = result.run.n_samples
    assert n % EPOCH_SAMPLES == 0 and n <= whole.n_samples
    assert n < whole.n_samples or keep > 0.9  # near the end only the summary is lost
    assert np.array_equal(result.run.channels["acc_z"], whole.channels["acc_z"][:n])
    assert all(e.t_ns <= result.run.t_ns[-1] for e in result.run.events) if n else True
    with pytest.raises(RunFileError, match="truncated"):
        read_run(cut)

    out = puppy("validate", cut)
    assert out.returncode == 1
    assert "truncated" in out.stderr and f"{n} samples" in out.stderr and str(cut) in out.stderr


def test_writer_leaves_a_readable_cut_off_file_when_the_run_fails(tmp_path):
    from puppy_data.runfile import RunWriter

    run = make_run(3)
    path = tmp_path / "failed.mcap"
    with pytest.raises(RuntimeError):
        with RunWriter(path, run.meta, truth=True) as writer:
            for k in range(2):
                sl = slice(k * EPOCH_SAMPLES, (k + 1) * EPOCH_SAMPLES)
                writer.write_event(Event(int(run.t_ns[sl][0]), EventKind.EPOCH_START, k, "walk"))
                writer.write_block(run.t_ns[sl], {n: v[sl] for n, v in run.channels.items()})
                writer.end_epoch()
            raise RuntimeError("robot unplugged")
    result = open_run_file(path)
    assert not result.complete
    assert result.run.n_samples == 2 * EPOCH_SAMPLES


def test_a_run_file_of_the_first_schema_version_still_reads(tmp_path, monkeypatch):
    from mcap.reader import make_reader

    from puppy_data import runfile

    run = make_run(2)
    monkeypatch.setattr(runfile, "SCHEMA_VERSION", 1)
    old = write_run(run, tmp_path / "v1.mcap")
    monkeypatch.undo()
    with old.open("rb") as fh:
        (record,) = [m for m in make_reader(fh).iter_metadata() if m.name == "puppy_smc.run"]
    assert record.metadata["schema_version"] == "1"
    assert_same_run(read_run(old), run)
    dataset = Dataset(tmp_path / "ds", create=True)
    dataset.ingest(old)
    assert (dataset.epochs()["ground_under"] == run.meta.ground).all()
