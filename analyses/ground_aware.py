"""The ground-aware eSMC agent against the ground-blind one on mixed arenas (beyond the paper).

For each mixed arena, the runs of the paper's eSMC agent (``esmc``, the
default reading) and of the ground-aware agent (``esmc-aware``, a model and
value table per ground, switched by the recogniser) that share a collection
seed and a length are paired: the same terrain, the same start, the same
learner seed. Measured, in the adaptation study's terms
(:mod:`analyses.adaptation`; discarded epochs left out):

- **value over time**: the mean value of consecutive windows of
  ``window_epochs``, averaged over the seeds, with a 95% interval from a
  stratified circular block bootstrap (each seed's run resampled on its
  own, the draws averaged: the interval of the seed average given these
  seeds, not of a new seed), and each run's smoothed curve;
- **the last window** (``last_epochs``): per agent its seed-averaged mean
  with the same interval; per seed the difference aware - blind with its
  interval (the two runs resampled independently); how many seeds favour
  the aware agent;
- **where the difference comes from**: over the last window, per ground
  under the robot (the patches of one ground pooled), each agent's mean
  value (interval as above), its share of the epochs, and its most chosen
  gaits; and per patch (tile) of the arena, each agent's mean value and
  epochs there (the tile of the trunk's mean position in the epoch);
- **recognition while acting**: how often the aware agent's belief (its
  DECISION events) was the ground under it.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import DatasetError
from puppy_data.schema import EventKind, layout_tile
from puppy_models.esmc.learner import DEFAULT_SELECTION
from puppy_models.value import EPOCH_VALUES, ValueFunction, recorded_value_function

from .adaptation import (
    ESMC_AGENT,
    PAPER_SPAN,
    Arm,
    agent_choices,
    block_bootstrap_means,
    loess,
    percentile_interval,
    scaled_block,
)
from .recognition import epoch_positions, is_mixed

#: The arms paired, of the value's default reading: the paper's agent and the ground-aware one.
BLIND_ARM = Arm(ESMC_AGENT, DEFAULT_SELECTION, selection=DEFAULT_SELECTION)
AWARE_ARM = Arm("esmc-aware")
#: The two agents of a pair, as the summary and the tables name them.
PAIR = ("blind", "aware")


def _paired_runs(dataset: Dataset) -> dict[str, list[dict[str, Any]]]:
    """The (seed, blind run, aware run) pairs by comparison: runs of one arena, length, calibration,
    reading of the action selection and of the value's irregularity, and, for the aware agent, one
    recogniser (its file's SHA-256).

    A comparison is named by its arena; where one arena has several, the name adds what tells them apart.
    """
    found: dict[tuple, dict[int, dict[Arm, list[tuple[str | None, str]]]]] = {}
    for r in dataset.runs().sort_values("run_id").itertuples():
        meta = dataset.run_meta(r.run_id)
        value_function = recorded_value_function(meta.parameters)
        # the arms of either reading of the value, paired only with their own reading's (in ``base``)
        arm = Arm.of_run(meta.parameters).with_reading(ValueFunction())
        if not is_mixed(meta) or meta.seed is None or arm not in (BLIND_ARM, AWARE_ARM):
            continue
        learner = meta.parameters.get("learner", {})
        if learner.get("selection", DEFAULT_SELECTION) != DEFAULT_SELECTION:
            continue
        base = (r.ground, int(r.n_epochs), learner.get("calibration_epochs"), value_function.irregularity_reading)
        sha = meta.parameters.get("recognizer_sha256") if arm == AWARE_ARM else None
        found.setdefault(base, {}).setdefault(meta.seed, {}).setdefault(arm, []).append((sha, r.run_id))
    comparisons: dict[tuple, list[dict[str, Any]]] = {}
    for base, by_seed in found.items():
        for seed, arms in sorted(by_seed.items()):
            if len(arms) < 2:
                continue
            for sha, aware in arms[AWARE_ARM]:
                comparisons.setdefault((*base, sha), []).append(
                    {"seed": seed, "n_epochs": base[1], "blind": arms[BLIND_ARM][0][1], "aware": aware,
                     "calibration_epochs": base[2], "irregularity_reading": base[3], "recognizer_sha256": sha})
    arenas = [key[0] for key in comparisons]
    return {(key[0] if arenas.count(key[0]) == 1 else
             f"{key[0]} ({key[1]} epochs, calibration {key[2]}, irregularity {key[3]}, recogniser "
             f"{str(key[4])[:8]})"): pairs
            for key, pairs in sorted(comparisons.items(), key=lambda item: str(item[0]))}


def _run_table(dataset: Dataset, run_id: str) -> pd.DataFrame:
    """One run's epochs: value (NaN when discarded), the chosen gait, the ground under the robot, the belief,
    and the tile of the trunk's mean position."""
    epochs = dataset.epochs(run=run_id, derived=[EPOCH_VALUES]).sort_values("epoch").reset_index(drop=True)
    events = dataset.read_run(run_id).events
    belief = {e.epoch: e.info.get("belief") for e in events if e.kind is EventKind.DECISION}
    centre = epoch_positions(dataset, [run_id]).set_index("epoch").reindex(epochs["epoch"])
    row, col = layout_tile(dataset.run_meta(run_id).parameters["ground"], centre["x_m"].to_numpy(),
                           centre["y_m"].to_numpy())
    return pd.DataFrame({
        "tile_row": row, "tile_col": col,
        "epoch": epochs["epoch"].to_numpy(),
        "value": np.where(epochs["discarded"].to_numpy(bool), np.nan, epochs["value"].to_numpy(np.float64)),
        "chosen": agent_choices(dataset, run_id, epochs, events).to_numpy(),
        "ground_under": epochs["ground_under"].astype(str).to_numpy(),
        "belief": [belief.get(int(k)) for k in epochs["epoch"]],
    })


def _seed_average(parts: list[np.ndarray], *, block: int, n_boot: int, rng: np.random.Generator) -> dict[str, Any]:
    """Mean over seeds of each part's mean (NaN dropped) and the stratified block-bootstrap 95% interval."""
    parts = [p[np.isfinite(p)] for p in parts]
    parts = [p for p in parts if p.size]
    if not parts:
        return {"mean": None, "ci95": [None, None], "n_epochs": 0}
    draws = np.mean([block_bootstrap_means(p, block=scaled_block(block, p.size), n_boot=n_boot, rng=rng)
                     for p in parts], axis=0)
    low, high = percentile_interval(draws)
    return {"mean": float(np.mean([p.mean() for p in parts])), "ci95": [low, high],
            "n_epochs": int(sum(p.size for p in parts))}


def ground_aware_study(dataset: Dataset, *, window: int = 2500, last: int = PAPER_SPAN, span: int = PAPER_SPAN,
                       block: int = 100, n_boot: int = 2000, seed: int = 0) -> tuple[dict[str, Any], dict]:
    """The study over every mixed arena with paired blind and aware runs (see the module docstring).

    ``window``, ``last``, ``span``, ``block``: epochs; ``n_boot`` bootstrap resamples.

    Returns
    -------
    summary : dict
        Per arena: ``pairs``, ``windows`` (per agent, per window of
        ``window`` epochs: start epoch, seed-averaged mean, ci95),
        ``last`` (per agent; per seed the difference), ``by_ground``,
        ``tiles`` and ``by_tile``, ``recognition`` (the aware agent's
        belief against the ground).
    tables : dict
        Per arena, per agent, the runs' epoch tables (value, chosen,
        ground_under, belief) with ``value_smooth`` (loess over ``span``).

    Raises
    ------
    DatasetError
        If no arena has a blind and an aware run of the same seed and length.
    """
    pairs = _paired_runs(dataset)
    if not pairs:
        raise DatasetError(dataset.path, "no mixed-arena runs of the esmc and the esmc-aware agents with the same "
                                         "seed and length: collect both with puppy collect sim --arena NAME")
    summary: dict[str, Any] = {"parameters": {"window_epochs": window, "last_epochs": last, "span_epochs": span,
                                              "block_epochs": block, "n_bootstrap": n_boot, "seed": seed},
                               "arenas": {}}
    tables: dict[str, dict[str, list[pd.DataFrame]]] = {}
    for arena, matched in pairs.items():
        tables[arena] = {agent: [_smoothed(_run_table(dataset, p[agent]), span) for p in matched]
                         for agent in PAIR}
        # one generator per arena, drawn from in a fixed order: windows and last window per agent,
        # the per-seed differences, then the grounds
        rng = np.random.default_rng([seed, zlib.crc32(arena.encode())])
        summary["arenas"][arena] = _arena_entry(dataset, matched, tables[arena], window=window, last=last,
                                                boot=_Bootstrap(block, n_boot, rng))
    return summary, tables


@dataclass(frozen=True)
class _Bootstrap:
    """How the study resamples: ``block`` epochs at a 5,000-epoch window (scaled), ``n_boot`` draws."""

    block: int
    n_boot: int
    rng: np.random.Generator

    def means(self, values: np.ndarray) -> np.ndarray:
        return block_bootstrap_means(values, block=scaled_block(self.block, values.size), n_boot=self.n_boot,
                                     rng=self.rng)

    def seed_average(self, parts: list[np.ndarray]) -> dict[str, Any]:
        return _seed_average(parts, block=self.block, n_boot=self.n_boot, rng=self.rng)


def _smoothed(table: pd.DataFrame, span: int) -> pd.DataFrame:
    """``table`` with ``value_smooth``: its value smoothed by :func:`~analyses.adaptation.loess` over ``span``."""
    table["value_smooth"] = loess(table["value"].to_numpy(), min(span, len(table)))
    return table


def _arena_entry(dataset: Dataset, matched: list[dict[str, Any]], runs: dict[str, list[pd.DataFrame]], *,
                 window: int, last: int, boot: _Bootstrap) -> dict[str, Any]:
    """One arena's summary entry (:func:`ground_aware_study`) from its pairs and their runs' tables."""
    n = matched[0]["n_epochs"]  # every pair of a comparison has the same length
    w_last = min(last, n // 2)
    tails = {agent: [t.iloc[n - w_last:] for t in tabs] for agent, tabs in runs.items()}  # the last windows
    entry: dict[str, Any] = {"pairs": matched, "n_epochs": n, "windows": {}, "last": {}, "by_ground": {}}
    for agent, tabs in runs.items():
        entry["windows"][agent] = [
            {"start_epoch": start, **boot.seed_average([t["value"].to_numpy()[start:start + window] for t in tabs])}
            for start in range(0, n - window + 1, window)]
        entry["last"][agent] = boot.seed_average([t["value"].to_numpy() for t in tails[agent]])
    per_seed = _per_seed_differences(matched, tails, boot)
    entry["last"]["per_seed"] = per_seed
    entry["last"]["seeds_favouring_aware"] = sum(d["ci95"][0] > 0 for d in per_seed)
    entry["last"]["seeds_favouring_blind"] = sum(d["ci95"][1] < 0 for d in per_seed)
    grounds = sorted({g for tabs in runs.values() for t in tabs for g in t["ground_under"].unique()})
    entry["by_ground"] = {ground: _ground_row(tails, ground, boot) for ground in grounds}
    layout = dataset.run_meta(matched[0]["blind"]).parameters["ground"]
    entry["tiles"] = layout["tiles"]
    entry["by_tile"] = _by_tile(layout["tiles"], tails)
    aware = pd.concat(runs["aware"], ignore_index=True)
    judged = aware[aware["belief"].notna()]
    entry["recognition"] = {
        "belief_right": float((judged["belief"] == judged["ground_under"]).mean()) if len(judged) else None}
    return entry


def _per_seed_differences(matched: list[dict[str, Any]], tails: dict[str, list[pd.DataFrame]],
                          boot: _Bootstrap) -> list[dict[str, Any]]:
    """Per pair, the last window's mean value aware - blind with its 95% interval (the runs resampled apart)."""
    per_seed = []
    for p, blind, aware in zip(matched, tails["blind"], tails["aware"]):
        b, a = (t["value"].to_numpy() for t in (blind, aware))
        b, a = b[np.isfinite(b)], a[np.isfinite(a)]
        low, high = percentile_interval(boot.means(a) - boot.means(b))
        per_seed.append({"seed": p["seed"], "difference": float(a.mean() - b.mean()), "ci95": [low, high]})
    return per_seed


def _ground_row(tails: dict[str, list[pd.DataFrame]], ground: str, boot: _Bootstrap) -> dict[str, Any]:
    """Over the last windows, on ``ground`` under the robot: per agent the seed-averaged mean value, the
    share of the epochs and the most chosen gaits; and the difference aware - blind."""
    row: dict[str, Any] = {}
    for agent, parts in tails.items():
        here = [p[p["ground_under"] == ground] for p in parts]
        row[agent] = boot.seed_average([h["value"].to_numpy() for h in here])
        row[agent]["share_of_epochs"] = float(sum(len(h) for h in here) / sum(len(p) for p in parts))
        chosen = pd.concat([h.loc[h["value"].notna(), "chosen"] for h in here])
        freq = chosen.value_counts(normalize=True)
        row[agent]["most_chosen_gaits"] = {g: round(float(f), 3) for g, f in freq.iloc[:3].items()}
    if row["blind"]["mean"] is not None and row["aware"]["mean"] is not None:
        row["difference"] = row["aware"]["mean"] - row["blind"]["mean"]
    return row


def _by_tile(tiles: list[list[str]], tails: dict[str, list[pd.DataFrame]]) -> list[dict[str, Any]]:
    """Per tile of the layout (rows north to south), per agent, the last windows' mean value there and
    how many valued epochs."""
    pooled = {agent: pd.concat(parts) for agent, parts in tails.items()}
    cells = []
    for (r, c), ground in np.ndenumerate(np.array(tiles, dtype=object)):
        cell: dict[str, Any] = {"row": r, "col": c, "ground": ground}
        for agent, here in pooled.items():
            here = here[(here["tile_row"] == r) & (here["tile_col"] == c)]["value"].dropna()
            cell[agent] = {"mean": float(here.mean()) if len(here) else None, "n_epochs": int(len(here))}
        cells.append(cell)
    return cells


__all__ = ["AWARE_ARM", "BLIND_ARM", "ground_aware_study"]
