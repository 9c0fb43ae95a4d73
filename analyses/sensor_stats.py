"""Sensor statistics of a dataset beside the lab's Webots simulations of Puppy (a diagnostic, not in the paper).

PuPy ships the mean and standard deviation of every channel of its Webots
runs (``analyses/data/webots_sensor_stats.toml`` says where from and how the
channels map). Beside ours they show how the simulated robots differ in what
they sense: the spread of the knees, the spikiness of the foot readings, the
shaking of the trunk. Which gaits and grounds PuPy's figures come from is not
stated, so they are a reference for the shape of the distributions, not a
target.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Iterable
from importlib.resources import files

import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.schema import SENSOR_NAMES

WEBOTS_STATS_FILE = "webots_sensor_stats.toml"
#: The channels compared: the 11 sensors and the hip angles (truth channels of simulated runs).
CHANNELS = (*SENSOR_NAMES, "hip_fl", "hip_fr", "hip_hl", "hip_hr")


def load_webots_stats() -> pd.DataFrame:
    """PuPy's Webots statistics: index our channel names, columns ``pupy`` (its name), ``mean``, ``std``."""
    text = files("analyses").joinpath("data", WEBOTS_STATS_FILE).read_text(encoding="utf-8")
    table = pd.DataFrame.from_dict(tomllib.loads(text)["channels"], orient="index")
    table.index.name = "channel"
    return table[["pupy", "mean", "std"]]


def sensor_statistics(data: Dataset | str | os.PathLike[str], *, runs: Iterable[str] | None = None) -> pd.DataFrame:
    """Mean and standard deviation of every channel of :data:`CHANNELS` over all samples of ``runs``
    (default: every run), beside PuPy's Webots figures.

    Every sample counts, discarded epochs and tumbles included, as a
    normalisation over whole runs would take them. Standard deviations are
    population ones (ddof = 0).

    Returns
    -------
    DataFrame
        Index the channel; columns ``mean``, ``std``, ``webots_mean``,
        ``webots_std`` and ``std_ratio`` (ours over Webots'), in the channels'
        units (rad, N, m/s^2). Hip angles are NaN for runs without truth channels.
    """
    dataset = data if isinstance(data, Dataset) else Dataset(data)
    samples = dataset.samples(run=None if runs is None else list(runs), columns=list(CHANNELS))
    ours = pd.DataFrame({"mean": samples.mean(), "std": samples.std(ddof=0)}).reindex(list(CHANNELS))
    webots = load_webots_stats().reindex(list(CHANNELS))
    table = ours.assign(webots_mean=webots["mean"], webots_std=webots["std"])
    table["std_ratio"] = table["std"] / table["webots_std"]
    table.index.name = "channel"
    return table


__all__ = ["CHANNELS", "load_webots_stats", "sensor_statistics"]
