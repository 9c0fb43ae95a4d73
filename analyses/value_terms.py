"""Which term of the value decides a ground's preferred gaits.

Each gait's mean value on each ground, from random-gait runs, split into
the value's terms (``puppy_models.value``: v = -w_t tumbled - w_i
irregularity + w_s speed + offset), under each reading of the irregularity
(:data:`puppy_models.value.IRREGULARITY_READINGS`). The eSMC agent learns to
prefer the gaits of highest mean value, so the table shows which term puts
a gait first, and how the reading of the irregularity moves it. Epochs the
robot was put back upright in (DISCARDED) are left out, as the adaptation
study leaves them out of the value.
"""

from __future__ import annotations

from typing import Iterable

import pandas as pd

from puppy_data.dataset import Dataset
from puppy_models.value import IRREGULARITY_READINGS, ValueFunction, epoch_values, recorded_value_function

from .recognition import one_ground

#: Columns of :func:`value_terms`: the mean of each term as it enters v (weights applied), and the
#: means of the three components (tumbled share, irregularity, speed, each in [0, 1]).
TERM_COLUMNS = ("value", "tumble_term", "irregularity_term", "speed_term", "offset",
                "tumbled", "irregularity", "speed")


def value_terms(dataset: Dataset, *, agent: str = "random", grounds: Iterable[str] | None = None,
                runs: Iterable[str] | None = None) -> pd.DataFrame:
    """One row per (reading, ground, gait) over the one-ground runs of ``agent`` in ``dataset``
    (or, with ``runs``, over those runs).

    Each run is valued by the value function it recorded, with the irregularity taken in each reading.
    Columns: ``reading``, ``ground``, ``gait``, ``n_epochs``, :data:`TERM_COLUMNS` (means over the
    epochs; unitless, speed as a share of the value's top speed) and ``rank`` (1 = the gait of highest
    mean value on that ground in that reading).
    """
    chosen = dataset.runs(run=runs) if runs is not None else dataset.runs(agent=agent, ground=grounds)
    chosen = one_ground(dataset, chosen)
    if chosen.empty:
        raise ValueError(f"{dataset.path}: no one-ground runs of agent {agent!r}")
    frames = []
    for run_id in chosen["run_id"]:
        run = dataset.read_run(run_id)
        epochs = dataset.epochs(run=run_id)[["epoch", "gait", "discarded"]]
        recorded = recorded_value_function(run.meta.parameters)
        for reading in IRREGULARITY_READINGS:
            function = ValueFunction(**{**recorded.to_dict(), "irregularity_reading": reading})
            values = epochs.merge(epoch_values(run, function), on="epoch", validate="one_to_one")
            values = values[~values["discarded"].to_numpy(bool)]
            frames.append(pd.DataFrame({
                "reading": reading, "ground": run.meta.ground, "gait": values["gait"].to_numpy(),
                "value": values["value"].to_numpy(),
                "tumble_term": -function.tumble_weight * values["value_tumbled"].to_numpy(),
                "irregularity_term": -function.irregularity_weight * values["irregularity"].to_numpy(),
                "speed_term": function.speed_weight * values["speed"].to_numpy(),
                "offset": function.offset, "tumbled": values["value_tumbled"].to_numpy(),
                "irregularity": values["irregularity"].to_numpy(), "speed": values["speed"].to_numpy()}))
    epochs = pd.concat(frames, ignore_index=True)
    table = epochs.groupby(["reading", "ground", "gait"], sort=True)[list(TERM_COLUMNS)].mean()
    table.insert(0, "n_epochs", epochs.groupby(["reading", "ground", "gait"], sort=True).size())
    table = table.reset_index()
    table["rank"] = table.groupby(["reading", "ground"])["value"].rank(ascending=False, method="min").astype(int)
    return table.sort_values(["reading", "ground", "rank", "gait"]).reset_index(drop=True)


def term_spreads(table: pd.DataFrame) -> pd.DataFrame:
    """Per reading and ground of :func:`value_terms`' table: the three gaits of highest mean value, best
    first, and how far each term spreads over the gaits (highest minus lowest gait mean): how much each
    term can move a gait up or down the ranking."""
    rows = []
    for (reading, ground), g in table.groupby(["reading", "ground"], sort=True):
        spreads = {f"{term}_spread": float(g[term].max() - g[term].min())
                   for term in ("tumble_term", "irregularity_term", "speed_term")}
        rows.append({"reading": reading, "ground": ground,
                     "best_gaits": ", ".join(g.sort_values("rank")["gait"].head(3)), **spreads})
    return pd.DataFrame(rows)


def format_markdown(table: pd.DataFrame, reading: str) -> str:
    """One reading's table as Markdown: per ground, its gaits by rank, the value and its terms."""
    rows = table[table["reading"] == reading]
    lines = ["| ground | rank | gait | value | tumbles | irregularity | speed |", "|---|---|---|---|---|---|---|"]
    for r in rows.itertuples():
        lines.append(f"| {r.ground} | {r.rank} | {r.gait} | {r.value:+.3f} | {r.tumble_term:+.3f} | "
                     f"{r.irregularity_term:+.3f} | {r.speed_term:+.3f} |")
    return "\n".join(lines)


__all__ = ["TERM_COLUMNS", "format_markdown", "term_spreads", "value_terms"]
