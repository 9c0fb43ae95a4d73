"""A hostile environment: a full disk, a read-only dataset, a dataset another process holds.

The full disk and the read-only dataset are staged on a small tmpfs mounted
for the test (root can mount one; permissions alone would not stop root).
Where mounting is not allowed the tests skip and say so.
"""

import errno
import subprocess
import sys
from pathlib import Path

import pytest

from collect.collector import SimRunSpec, collect_sim
from puppy_data import dataset as dataset_module
from puppy_data.dataset import LOCK_FILE, Dataset
from puppy_data.errors import DatasetError
from puppy_data.runfile import open_run_file, write_run
from puppy_models.features import EPOCH_FEATURES
from signals import make_run

from conftest import assert_one_line_error, puppy, stored_files


def _staging_is_empty(ds: Dataset) -> bool:
    tmp = ds.path / ".tmp"
    return not tmp.exists() or not any(tmp.iterdir())


@pytest.fixture
def small_fs(tmp_path):
    """A 2 MiB tmpfs, unmounted after the test."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("staging a full disk needs to mount a small tmpfs (root): "
                    + mounted.stderr.decode(errors="replace").strip())
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(folder: Path) -> Path:
    """Write zeros into ``folder`` until its filesystem is full; the filler file."""
    filler = folder / "filler"
    with open(filler, "wb") as f:
        try:
            while True:
                f.write(b"\0" * 65536)
                f.flush()
        except OSError as err:
            assert err.errno == errno.ENOSPC
    return filler


def test_a_full_disk_gives_one_clear_line_and_loses_nothing(small_fs, tmp_path):
    ds = Dataset(small_fs / "ds", create=True)
    ds.add_run(make_run(3, run_id="kept", seed=0))
    before = stored_files(ds.path)
    big = write_run(make_run(40, run_id="big", seed=1), tmp_path / "big.mcap")
    filler = _fill(small_fs)
    try:
        result = puppy("ingest", big, "--into", ds.path)
        assert_one_line_error(result, ds.path, "No space left")
        assert stored_files(ds.path) == before
        assert _staging_is_empty(ds)
    finally:
        filler.unlink()
    assert puppy("validate", ds.path).returncode == 0
    assert Dataset(ds.path).runs()["run_id"].tolist() == ["kept"]
    # With room again, the same ingest goes through: the failure left nothing in its way.
    assert puppy("ingest", big, "--into", ds.path).returncode == 0
    assert sorted(Dataset(ds.path).runs()["run_id"]) == ["big", "kept"]


def test_a_collector_on_a_full_disk_stops_with_one_clear_line(small_fs):
    ds = Dataset(small_fs / "ds", create=True)
    ds.add_run(make_run(2, run_id="kept", seed=0))
    before = stored_files(ds.path)
    filler = _fill(small_fs)
    try:
        result = puppy("collect", "sim", "--ground", "foil", "--epochs", "3", "--out", ds.path)
        assert_one_line_error(result, ds.path, "collecting 3 epochs needs about 0.1 MB and 0.0 MB are free")
        assert stored_files(ds.path) == before
        assert _staging_is_empty(ds)  # failed before its first epoch: no file for --resume to consider
    finally:
        filler.unlink()
    assert puppy("validate", ds.path).returncode == 0


def test_a_disk_that_fills_mid_run_keeps_the_finished_epochs_for_resume(small_fs):
    ds = Dataset(small_fs / "ds", create=True)
    ds.add_run(make_run(2, run_id="kept", seed=0))
    before = stored_files(ds.path)
    args = ["collect", "sim", "--ground", "foil", "--epochs", "150", "--quiet", "--out", ds.path]
    # about 4.5 MB of run file on a 2 MiB filesystem: the command would refuse the plan, the collector runs out
    with pytest.raises(DatasetError, match="No space left"):
        collect_sim(ds.path, [SimRunSpec("foil", 150, 0)], progress=False)
    assert stored_files(ds.path) == before
    partial = open_run_file(ds.partial_files("sim-foil-random-s0-e150")[-1])
    assert partial.checkpoint is not None and 10 < len(partial.run.epoch_starts()) < 150
    subprocess.run(["mount", "-o", "remount,size=64m", str(small_fs)], check=True)
    resumed = puppy(*args, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert sorted(Dataset(ds.path).runs()["run_id"]) == ["kept", "sim-foil-random-s0-e150"]
    assert _staging_is_empty(ds) and puppy("validate", ds.path).returncode == 0


def test_a_read_only_dataset_is_read_and_refuses_writes_with_one_clear_line(small_fs, tmp_path):
    ds = Dataset(small_fs / "ds", create=True)
    ds.add_run(make_run(3, run_id="kept", seed=0))
    before = stored_files(ds.path)
    other = write_run(make_run(2, run_id="other", seed=1), tmp_path / "other.mcap")
    subprocess.run(["mount", "-o", "remount,ro", str(small_fs)], check=True)
    try:
        info = puppy("info", ds.path)
        assert info.returncode == 0 and "kept" in info.stdout, info.stderr
        assert puppy("validate", ds.path).returncode == 0
        read = Dataset(ds.path)
        assert len(read.samples(run="kept")) == 300
        with pytest.warns(UserWarning, match="cannot cache the features"):
            assert len(read.epochs(derived=[EPOCH_FEATURES])) == 3  # computed in memory when they cannot be cached
        assert_one_line_error(puppy("ingest", other, "--into", ds.path), ds.path, "Read-only")
    finally:
        subprocess.run(["mount", "-o", "remount,rw", str(small_fs)], check=True)
    assert stored_files(ds.path) == before


def test_a_dataset_another_process_holds_gives_a_clear_error_and_stays_as_it_was(tmp_path, monkeypatch):
    ds = Dataset(tmp_path / "ds", create=True)
    ds.add_run(make_run(2, run_id="kept", seed=0))
    before = stored_files(ds.path)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import filelock, sys, time\n"
                               f"lock = filelock.FileLock({str(ds.path / LOCK_FILE)!r}); lock.acquire()\n"
                               "print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        monkeypatch.setattr(dataset_module, "LOCK_TIMEOUT_S", 0.5)
        with pytest.raises(DatasetError, match="locked by another process"):
            ds.add_run(make_run(2, run_id="other", seed=1))
    finally:
        holder.kill()
        holder.wait()
    assert stored_files(ds.path) == before
    assert _staging_is_empty(ds)
    assert ds.add_run(make_run(2, run_id="other", seed=1)) == ("other", True)


def test_readers_see_a_whole_dataset_while_another_process_ingests(tmp_path):
    ds = Dataset(tmp_path / "ds", create=True)
    files = [write_run(make_run(2, run_id=f"r{i}", seed=i), tmp_path / f"r{i}.mcap") for i in range(10)]
    writer = subprocess.Popen([sys.executable, "-m", "puppy_data.cli", "ingest", *map(str, files),
                               "--into", str(ds.path)], stderr=subprocess.PIPE, text=True)
    seen = set()
    while writer.poll() is None:
        reader = Dataset(ds.path)
        runs = reader.runs()["run_id"].tolist()
        samples = reader.samples(columns=["run_id"]) if runs else None
        # Every run the manifest lists has its whole table, and no table shows a run it does not list.
        assert samples is None or sorted(set(samples["run_id"])) == sorted(runs)
        assert samples is None or len(samples) == 200 * len(runs)
        seen.add(len(runs))
    assert writer.returncode == 0, writer.stderr.read()
    assert len(Dataset(ds.path).runs()) == 10
    assert any(0 < n < 10 for n in seen), "the reader never saw the dataset mid-ingest"
