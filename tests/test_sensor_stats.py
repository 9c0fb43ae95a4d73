"""Sensor statistics of a dataset beside PuPy's Webots figures (a diagnostic beside the paper)."""

import numpy as np
import pytest

from analyses.sensor_stats import CHANNELS, load_webots_stats, sensor_statistics
from puppy_data.dataset import Dataset
from signals import make_run


def test_pupys_webots_figures_cover_every_compared_channel():
    webots = load_webots_stats()
    assert set(webots.index) == set(CHANNELS) and (webots["std"] > 0).all()
    assert webots.loc["knee_fl", "pupy"] == "knee0" and webots.loc["acc_z", "mean"] == pytest.approx(9.1285, abs=1e-4)


def test_the_statistics_are_over_every_sample_of_the_chosen_runs(tmp_path):
    ds = Dataset(tmp_path / "ds", create=True)
    ds.add_run(make_run(6, run_id="a", tumble_every=3))
    ds.add_run(make_run(4, run_id="b", seed=2))
    table = sensor_statistics(ds, runs=["a"])
    run = ds.read_run("a")
    for channel in ("knee_hl", "foot_fr", "acc_z", "hip_hr"):
        values = run.channels[channel]
        assert table.loc[channel, "mean"] == pytest.approx(values.mean())
        assert table.loc[channel, "std"] == pytest.approx(values.std())
    assert table.loc["acc_z", "std_ratio"] == pytest.approx(table.loc["acc_z", "std"] / 3.9537216197680531)
    both = sensor_statistics(ds)
    pooled = np.concatenate([ds.read_run(r).channels["knee_fl"] for r in ("a", "b")])
    assert both.loc["knee_fl", "std"] == pytest.approx(pooled.std())
