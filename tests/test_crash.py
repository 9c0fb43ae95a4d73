"""A collector killed with SIGKILL loses at most the epoch in progress, and the dataset stays valid."""

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import puppy
from collect.collector import SimRunSpec, collect_run
from puppy_data.dataset import Dataset
from puppy_data.errors import RunFileError
from puppy_data.runfile import open_run_file


def test_sigkill_mid_run_keeps_the_dataset_valid_and_the_finished_epochs_readable(tmp_path):
    dataset_path = tmp_path / "ds"
    command = [sys.executable, "-m", "puppy_data.cli", "collect", "sim", "--ground", "foil", "--epochs", "400",
               "--seed", "3", "--quiet", "--out", str(dataset_path)]
    returncode = kill_after(command, dataset_path, 5)
    assert returncode == -signal.SIGKILL
    # The dataset is as it was: valid, no run half-added.
    dataset = Dataset(dataset_path)
    assert dataset.run_ids == [] and dataset.problems() == []
    assert puppy("validate", dataset_path).returncode == 0
    # The run file holds every epoch finished before the kill, sample for sample as an uninterrupted run.
    cut = open_run_file(dataset.partial_files("sim-foil-random-s3-e400")[-1])
    assert not cut.complete and cut.checkpoint["loop"]["epoch"] == len(cut.run.epoch_starts())
    k = len(cut.run.epoch_starts())
    assert k >= 5 and cut.run.n_samples == 100 * k
    whole = Dataset(tmp_path / "whole", create=True)
    run_id, _ = collect_run(SimRunSpec("foil", k + 1, seed=3), whole.path)
    whole.reload()
    reference = whole.read_run(run_id)
    for name, values in cut.run.channels.items():
        assert np.array_equal(values, reference.channels[name][:100 * k]), name


def epochs_written(dataset_path):
    for path in (dataset_path / ".tmp").glob("*.mcap") if (dataset_path / ".tmp").exists() else []:
        try:
            return len(open_run_file(path).run.epoch_starts())
        except RunFileError:
            pass  # just created, nothing complete in it yet
    return 0


def kill_after(command, dataset_path, epochs):
    """Start a collector, SIGKILL its process group once its run file holds ``epochs`` complete epochs;
    return its exit code."""
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while epochs_written(dataset_path) < epochs:
            assert time.monotonic() < deadline, "the collector wrote too few epochs within 2 minutes"
            assert child.poll() is None, "the collector ended before it could be killed"
            time.sleep(0.1)
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
    return child.returncode


@pytest.mark.parametrize("agent", [["--agent", "random"], ["--agent", "esmc", "--calibration-epochs", "10"]],
                         ids=["random", "esmc"])
def test_resume_continues_a_killed_run_and_equals_an_uninterrupted_one(tmp_path, agent):
    n = 40  # killed after 15, past the eSMC agent's calibration: both halves of the run hold epochs
    args = ["collect", "sim", "--ground", "foil", "--epochs", str(n), "--seed", "4", "--quiet", *agent]
    killed, whole = tmp_path / "killed", tmp_path / "whole"
    assert kill_after([sys.executable, "-m", "puppy_data.cli", *args, "--out", str(killed)], killed, 15) < 0
    assert Dataset(killed).run_ids == []
    resumed = puppy(*args, "--resume", "--out", killed)
    assert resumed.returncode == 0, resumed.stderr
    assert puppy(*args, "--out", whole).returncode == 0
    a, b = Dataset(killed), Dataset(whole)
    assert a.run_ids == b.run_ids and not list((killed / ".tmp").glob("*.mcap"))
    run_id = a.run_ids[0]
    ra, rb = a.read_run(run_id), b.read_run(run_id)
    assert ra.n_samples == rb.n_samples == 100 * n
    for name in rb.channels:
        assert np.array_equal(ra.channels[name], rb.channels[name]), name
    assert ra.events == rb.events
    assert a.attachments(run_id) == b.attachments(run_id)  # the eSMC agent ends with the same model


def _status(pid):
    """(state, parent pid) of a process, or None once it has ended."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in "ZX" else (fields[0], int(fields[1]))


def _children(pid):
    """Pids of the live processes whose parent is ``pid``."""
    return [int(p) for p in os.listdir("/proc") if p.isdigit() and (_status(int(p)) or (0, 0))[1] == pid]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_workers_end_when_the_collector_is_killed(tmp_path, sig):
    dataset_path = tmp_path / "ds"
    args = ["collect", "sim", "--ground", "foil,rubber", "--epochs", "60", "--jobs", "2", "--quiet",
            "--out", str(dataset_path)]
    child = subprocess.Popen([sys.executable, "-m", "puppy_data.cli", *args],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while epochs_written(dataset_path) < 2:
            assert time.monotonic() < deadline and child.poll() is None, "the collector did not get going"
            time.sleep(0.1)
        workers = [w for w in _children(child.pid) if b"spawn_main" in Path(f"/proc/{w}/cmdline").read_bytes()]
        assert len(workers) == 2, "expected two worker processes"
        child.send_signal(sig)  # the collector alone, not its process group
        child.wait()
        deadline = time.monotonic() + 15
        while any(_status(w) for w in workers):
            assert time.monotonic() < deadline, f"workers {[w for w in workers if _status(w)]} outlived the collector"
            time.sleep(0.2)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(child.pid, signal.SIGKILL)
    assert Dataset(dataset_path).problems() == []
    assert puppy("validate", dataset_path).returncode == 0
    # What the workers had written resumes.
    assert Dataset(dataset_path).partial_files("sim-foil-random-s0-e60")
    resumed = puppy(*args, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert len(Dataset(dataset_path).run_ids) == 2 and not list((dataset_path / ".tmp").glob("*.mcap"))


def test_an_interrupted_run_keeps_its_file_for_resume_and_the_progress_adds_up(tmp_path, monkeypatch):
    import collect.collector

    dataset = Dataset(tmp_path / "ds", create=True)
    spec = SimRunSpec("foil", 30, seed=2)

    def interrupt(n):
        raise KeyboardInterrupt  # as Ctrl-C would, at the first progress report

    with monkeypatch.context() as m:
        m.setattr(collect.collector, "PROGRESS_EVERY", 10)  # so 10 epochs are kept: not a multiple of the next
        with pytest.raises(KeyboardInterrupt):
            collect_run(spec, dataset.path, on_epochs=interrupt)
    kept = dataset.partial_files(spec.run_id)
    assert len(kept) == 1 and open_run_file(kept[0]).checkpoint is not None
    assert len(open_run_file(kept[0]).run.epoch_starts()) == 10
    reports = []
    assert collect_run(spec, dataset.path, resume=True, on_epochs=reports.append) == (spec.run_id, True)
    assert reports[0] == 10 and sum(reports) == 30  # the bar ends at 100%, not past it
    assert dataset.partial_files(spec.run_id) == []
