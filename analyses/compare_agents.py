"""Every agent of a dataset against the others (beyond the paper): value over time, per ground.

The paper compares its eSMC agent with random gait selection only (Fig. 3).
Here every arm of the adaptation study (:class:`analyses.adaptation.Arm`:
random, the eSMC agent in each reading, the learning baselines, and any
recorded agent) is measured the same way, on the same ground:

- the smoothed value over the run (:func:`analyses.adaptation.run_curves`);
- the mean value over the first and the last ``window`` epochs (the paper:
  5,000) with circular-block-bootstrap 95% intervals (blocks chosen from the
  data), and the most selected gaits of the last window
  (:func:`analyses.adaptation.window_summary`); over the seeds too, where the
  dataset holds several runs of an arm (the summary's ``seeds``);
- ``epochs_to_90``: the first epoch at which the smoothed value has covered
  90% of the way from the first window's mean to the last window's (None
  when the two means are equal or the curve never gets there): how fast an
  agent gets most of what it will get;
- per ground, the arms ranked by their last-window mean over their seeds,
  each with the difference from the next arm over the seeds both ran (a
  paired t interval) and within the first seed's runs (a block-bootstrap
  interval, :func:`analyses.adaptation.window_difference`): within each
  reading of the value's irregularity (the default's arms first), since the
  two readings' values lie on other scales.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_models.value import IRREGULARITY_READINGS

from .adaptation import PAPER_SPAN, _arm_rng, _last_window, adaptation_study, seeds_difference, window_difference


def epochs_to_fraction(curve: pd.DataFrame, first: float | None, last: float | None,
                       fraction: float = 0.9) -> int | None:
    """The first epoch at which ``curve["value_smooth"]`` has covered ``fraction`` of the way from
    ``first`` to ``last`` (value units), or None (never, or the two equal)."""
    # equal to the float rounding of a mean (1e-9 of a value unit): there is no way to cover
    if first is None or last is None or math.isclose(first, last, rel_tol=0.0, abs_tol=1e-9):
        return None
    target = first + fraction * (last - first)
    smooth = curve["value_smooth"].to_numpy(np.float64)
    reached = smooth >= target if last > first else smooth <= target
    hits = np.flatnonzero(reached & np.isfinite(smooth))
    return int(curve["epoch"].iloc[hits[0]]) if hits.size else None


def compare_agents(dataset: Dataset, *, span: int = PAPER_SPAN, window: int = PAPER_SPAN, block: int | None = None,
                   n_boot: int = 2000, seed: int = 0, baseline: str = "random",
                   agents: Iterable[str] | None = None,
                   grounds: Iterable[str] | None = None) -> tuple[dict[str, Any], dict[str, dict[str, pd.DataFrame]]]:
    """The comparison over every ground (of ``grounds`` if given) of the runs of every agent (of ``agents``
    if given), learning or not, as :func:`~analyses.adaptation.adaptation_study` takes them
    (``span``, ``window``, ``block`` in epochs; ``block`` None: chosen from the data).

    Returns
    -------
    summary : dict
        :func:`~analyses.adaptation.adaptation_study`'s summary, with per arm
        ``epochs_to_90`` and per ground ``ranking``: the arms by last-window
        mean value over their seeds (``last_mean_over_seeds``), best first
        within each reading of the irregularity, each ``{"arm",
        "irregularity_reading", "last_mean_over_seeds", "last_mean_value",
        "last_ci95", "to_next", "above_next", "to_next_over_seeds"}``
        (``last_mean_value`` and ``last_ci95`` the first seed's): ``to_next`` the
        difference from the next arm of its reading
        (:func:`~analyses.adaptation.window_difference`, within the first
        seed's runs), ``above_next`` whether its interval lies above 0,
        ``to_next_over_seeds`` that difference over the seeds both arms ran
        (:func:`~analyses.adaptation.seeds_difference`, the seeds as units;
        all None for the last of a reading).
    curves : dict
        Per ground, per arm, :func:`~analyses.adaptation.run_curves`.
    """
    summary, curves = adaptation_study(dataset, span=span, window=window, block=block, n_boot=n_boot, seed=seed,
                                       baseline=baseline, agents=agents, grounds=grounds, any_agent=True)
    for ground, entry in summary["grounds"].items():
        for arm in entry["runs"]:
            entry[arm]["epochs_to_90"] = epochs_to_fraction(curves[ground][arm], entry[arm]["first_mean_value"],
                                                            entry[arm]["last_mean_value"])
        ranking = _ranking(entry)
        entry["ranking"] = [{**rank, **d} for rank, d in zip(ranking, _to_next(
            ground, ranking, curves[ground], entry["seeds"], window=window, block=block, n_boot=n_boot, seed=seed))]
    return summary, curves


def _over_seeds(entry: dict[str, Any], arm: str) -> float | None:
    """An arm's last-window mean value averaged over all its seeds' runs (None if no run has one); the
    difference from the next arm is paired over the seeds both ran, so with unequal seeds the two can
    disagree in sign."""
    values = [v for v in entry["seeds"][arm]["last_mean_values"] if v is not None]
    return float(np.mean(values)) if values else None


def _ranking(entry: dict[str, Any]) -> list[dict[str, Any]]:
    """A ground's arms (``entry``: its summary) ranked by last-window mean value over their seeds, within
    each reading of the irregularity (the default's first): never one reading's value against the
    other's, on another scale. The seeds, not one run, are the units: a ranking by the first seed alone
    could put an arm first that is behind on the others."""
    ranking = []
    for reading in IRREGULARITY_READINGS:
        arms = [a for a in entry["runs"] if entry[a]["irregularity_reading"] == reading]
        over = {a: _over_seeds(entry, a) for a in arms}
        ranked = sorted(arms, key=lambda a: -np.inf if over[a] is None else over[a], reverse=True)
        ranking += [{"arm": arm, "irregularity_reading": reading, "last_mean_over_seeds": over[arm],
                     "last_mean_value": entry[arm]["last_mean_value"], "last_ci95": entry[arm]["last_ci95"]}
                    for arm in ranked]
    return ranking


def _to_next(ground: str, ranking: list[dict[str, Any]], curves: dict[str, pd.DataFrame],
             seeds: dict[str, dict[str, Any]], *, window: int, block: int | None, n_boot: int,
             seed: int) -> list[dict[str, Any]]:
    """Per arm of a ground's ranking (:func:`_ranking`), its last window against the next arm's of its
    reading: ``to_next`` within the first seed's runs (:func:`~analyses.adaptation.window_difference`),
    ``above_next`` whether that interval lies above 0, and ``to_next_over_seeds`` over the seeds both ran
    (``seeds``: the summary's, :func:`~analyses.adaptation.seeds_difference`); all None for the last of
    a reading."""
    last = {arm: dict(zip(s["seeds"], s["last_mean_values"])) for arm, s in seeds.items()}
    out: list[dict[str, Any]] = []
    for rank, after in zip(ranking, ranking[1:] + [None]):
        if after is None or after["irregularity_reading"] != rank["irregularity_reading"]:
            out.append({"to_next": None, "above_next": None, "to_next_over_seeds": None})
            continue
        d = window_difference(_last_window(curves[rank["arm"]], window), _last_window(curves[after["arm"]], window),
                              block=block, n_boot=n_boot, rng=_arm_rng(seed, ground, f"{rank['arm']}-{after['arm']}"))
        out.append({"to_next": d, "above_next": bool(d["ci95"][0] > 0),
                    "to_next_over_seeds": seeds_difference(last[rank["arm"]], last[after["arm"]])})
    return out


__all__ = ["compare_agents", "epochs_to_fraction"]
