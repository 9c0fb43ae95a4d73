"""``puppy analyze sensor-stats``: every channel's mean and spread beside the lab's Webots runs."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from puppy_data.dataset import Dataset

from ..study import Section, Study
from .classify import study_runs


@dataclass(frozen=True)
class SensorStatsOptions:
    agent: str | None = None  #: the one-ground runs of this agent (default random), or "all"
    runs: tuple[str, ...] | None = None  #: these runs instead


@dataclass
class SensorStatsResult:
    """:func:`analyses.sensor_stats.sensor_statistics`: one row per channel."""

    table: pd.DataFrame


class SensorStats(Study):
    name = "sensor-stats"
    help = "mean and standard deviation of every channel beside PuPy's Webots runs (a diagnostic)"
    files = ("sensor_stats.csv",)

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        p.add_argument("--agent", metavar="NAME|all", help="the runs of this agent, or all; default random")

    def options(self, args: argparse.Namespace) -> SensorStatsOptions:
        return SensorStatsOptions(agent=args.agent)

    def run(self, dataset: Dataset, options: SensorStatsOptions) -> SensorStatsResult:
        from ..sensor_stats import sensor_statistics

        runs = options.runs
        if runs is None:
            runs = tuple(study_runs(dataset, options.agent, None)[0]["run_id"])
        return SensorStatsResult(sensor_statistics(dataset, runs=runs))

    def write(self, result: SensorStatsResult, out: Path, *, figures: Path | None = None) -> list[Path]:
        from ..report import write_csv

        write_csv(out / "sensor_stats.csv", result.table)
        return [out / "sensor_stats.csv"]

    def summary(self, result: SensorStatsResult) -> list[str]:
        return [result.table.to_string(float_format="{:.4g}".format)]

    def report(self, result: SensorStatsResult, figures: Path) -> list[Section]:
        from ..report import table_html

        return [Section("Diagnostics (not in the paper): sensor statistics beside the lab's Webots simulations",
                        "<p>Mean and standard deviation of every channel over all samples of the random-gait runs, "
                        "beside those PuPy ships for its Webots runs (gaits and grounds not stated; its knee angles "
                        "are zero at the spring's rest, ours at the straight leg). Units: rad, N, m/s^2.</p>"
                        + table_html(result.table.reset_index()))]


STUDY = SensorStats()
