"""A collector killed with SIGKILL loses at most the epoch in progress, and the dataset stays valid."""

import os
import signal
import subprocess
import sys
import time

import numpy as np

from conftest import puppy
from collect.collector import SimRunSpec, collect_run
from puppy_data.dataset import Dataset
from puppy_data.runfile import open_run_file


def test_sigkill_mid_run_keeps_the_dataset_valid_and_the_finished_epochs_readable(tmp_path):
    dataset_path = tmp_path / "ds"
    command = [sys.executable, "-m", "puppy_data.cli", "collect", "sim", "--ground", "foil", "--epochs", "400",
               "--seed", "3", "--quiet", "--out", str(dataset_path)]
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    partial = None
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            files = list((dataset_path / ".tmp").glob("*.mcap")) if (dataset_path / ".tmp").exists() else []
            if files and len(open_run_file(files[0]).run.epoch_starts()) >= 5:
                partial = files[0]
                break
            time.sleep(0.2)
        assert partial is not None, "the collector wrote no epochs within 2 minutes"
    finally:
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
    assert child.returncode == -signal.SIGKILL
    # The dataset is as it was: valid, no run half-added.
    dataset = Dataset(dataset_path)
    assert dataset.run_ids == [] and dataset.problems() == []
    assert puppy("validate", dataset_path).returncode == 0
    # The run file holds every epoch finished before the kill, sample for sample as an uninterrupted run.
    cut = open_run_file(partial)
    assert not cut.complete
    k = len(cut.run.epoch_starts())
    assert k >= 5 and cut.run.n_samples == 100 * k
    whole = Dataset(tmp_path / "whole", create=True)
    run_id, _ = collect_run(SimRunSpec("foil", k + 1, seed=3), whole.path)
    whole.reload()
    reference = whole.read_run(run_id)
    for name, values in cut.run.channels.items():
        assert np.array_equal(values, reference.channels[name][:100 * k]), name
