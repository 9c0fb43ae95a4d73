"""Online ground recognition over logged runs on mixed arenas (beyond the paper).

Replays each run's epochs through a :class:`~puppy_models.recognition.GroundRecognizer`
(per-ground eSMC models learned from single-ground runs, a hidden Markov
model over grounds) exactly as an agent would hold the posterior while
walking, and scores it against the ground the robot was on
(``ground_under``, from the run's GROUND events):

- **accuracy** over the usable epochs (not discarded, complete features),
  and over those that did not cross an edge; the **confusion matrix**
  (rows: true ground, columns: recognised);
- the **latency** after each boundary crossing: at the first epoch whose
  ground differs from the epoch before, how many epochs until the most
  probable ground is the true one (0: already at that epoch). A crossing
  the recogniser never caught up with before the robot moved on again is
  *censored* (counted, no latency);
- **chance**: the share of the most frequent true ground.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from puppy_models.features import EPOCH_FEATURES, usable_epochs
from puppy_models.recognition import GroundRecognizer


class RecognitionError(PuppyError):
    """The runs or the models cannot be used for recognition."""


def is_mixed(meta) -> bool:
    """Whether a run walked a mixed arena (its ground parameters name one)."""
    return isinstance(meta.parameters.get("ground"), dict) and "arena" in meta.parameters["ground"]


def train_recognizer(models: Dataset, *, agent: str | None = None, **params: Any) -> GroundRecognizer:
    """A recognizer fitted on the one-ground runs of ``models`` (of ``agent`` only, when given)."""
    runs = [r for r in models.run_ids if not is_mixed(models.run_meta(r))
            and (agent is None or models.run_meta(r).agent == agent)]
    if not runs:
        raise RecognitionError(models.path, f"no run on one ground{f' by agent {agent}' if agent else ''} "
                                            "to learn the grounds from")
    return GroundRecognizer(**params).fit(models.epochs(run=runs, derived=[EPOCH_FEATURES]))


def recognize(dataset: Dataset, recognizer: GroundRecognizer, *, runs: list[str] | None = None) -> dict[str, Any]:
    """Filter every mixed-arena run of ``dataset`` (or ``runs``) and score the posteriors.

    Returns a dict: ``epochs`` (DataFrame, one row per epoch: run_id, epoch,
    ground_under, ground_changed, usable, recognised, p_<ground>, the mean
    trunk position x_m, y_m), ``crossings`` (DataFrame: run_id, epoch, from,
    to, latency_epochs, NaN when censored), ``confusion`` (DataFrame) and
    ``summary`` (JSON-serialisable).
    """
    if runs is None:
        runs = [r for r in dataset.run_ids if is_mixed(dataset.run_meta(r))]
        if not runs:
            raise RecognitionError(dataset.path, "no run on a mixed arena (collect one with "
                                                 "puppy collect sim --arena NAME)")
    epochs = dataset.epochs(run=runs, derived=[EPOCH_FEATURES]).sort_values(["run_id", "epoch"], kind="stable")
    epochs = epochs.reset_index(drop=True)
    unknown = sorted(set(epochs["ground_under"].astype(str)) - set(recognizer.grounds_))
    if unknown:
        raise RecognitionError(None, f"the runs walked {', '.join(unknown)}, which the recognizer has no model "
                                     f"of (it knows {', '.join(recognizer.grounds_)})")
    proba = recognizer.predict_proba(epochs)
    out = epochs[["run_id", "epoch", "ground", "ground_under", "ground_changed"]].copy()
    out["usable"] = usable_epochs(epochs)
    out["recognised"] = np.asarray(recognizer.grounds_, dtype=object)[proba.argmax(axis=1)]
    for k, g in enumerate(recognizer.grounds_):
        out[f"p_{g}"] = proba[:, k]
    out = out.merge(epoch_positions(dataset, runs), on=["run_id", "epoch"], how="left", validate="one_to_one")
    crossings = crossing_latencies(out)
    scored = out[out["usable"]]
    truth, guess = scored["ground_under"].astype(str), scored["recognised"].astype(str)
    confusion = pd.crosstab(pd.Categorical(truth, recognizer.grounds_), pd.Categorical(guess, recognizer.grounds_),
                            rownames=["true"], colnames=["recognised"], dropna=False)
    within = ~scored["ground_changed"]
    caught = crossings["latency_epochs"].dropna()
    summary = {
        "recognizer": {**recognizer.get_params(), "grounds": recognizer.grounds_,
                       "trained_on": recognizer.trained_on_},
        "runs": runs,
        "n_epochs": int(len(out)), "n_usable": int(len(scored)),
        "accuracy": float((truth == guess).mean()) if len(scored) else float("nan"),
        "accuracy_within_tiles": float((truth[within] == guess[within]).mean()) if within.any() else float("nan"),
        "chance": float(truth.value_counts(normalize=True).iloc[0]) if len(scored) else float("nan"),
        "per_run": {r: float((g["ground_under"] == g["recognised"]).mean())
                    for r, g in scored.groupby("run_id", sort=True)},
        "confusion": {t: {g: int(confusion.loc[t, g]) for g in confusion.columns} for t in confusion.index},
        "crossings": {"n": int(len(crossings)), "caught": int(len(caught)),
                      "median_latency_epochs": float(caught.median()) if len(caught) else None,
                      "mean_latency_epochs": float(caught.mean()) if len(caught) else None,
                      "latency_quantiles_epochs": {q: float(caught.quantile(float(q))) for q in ("0.25", "0.75", "0.9")}
                      if len(caught) else {}},
        "epochs_per_tile_visit": float(len(out) / max(len(crossings) + out["run_id"].nunique(), 1)),
    }
    return {"epochs": out, "crossings": crossings, "confusion": confusion, "summary": summary}


def epoch_positions(dataset: Dataset, runs: list[str]) -> pd.DataFrame:
    """The trunk's mean position in each epoch of ``runs``: ``run_id``, ``epoch``, ``x_m``, ``y_m`` (m)."""
    positions = dataset.samples(run=runs, columns=["run_id", "epoch", "pos_x", "pos_y"])
    centre = positions.groupby(["run_id", "epoch"], observed=True)[["pos_x", "pos_y"]].mean()
    return centre.rename(columns={"pos_x": "x_m", "pos_y": "y_m"}).reset_index()


def crossing_latencies(epochs: pd.DataFrame) -> pd.DataFrame:
    """Every boundary crossing of the runs and the epochs until the recognised ground was right.

    ``epochs``: per run in epoch order, with ``ground_under`` and
    ``recognised``. A crossing is an epoch whose ground differs from the
    epoch before it in the same run; its latency is the first k >= 0 for
    which epoch t + k is recognised right, looked for until the next
    crossing (NaN, censored, if none).
    """
    rows = []
    for run_id, g in epochs.groupby("run_id", sort=True):
        truth = g["ground_under"].astype(str).to_numpy()
        right = truth == g["recognised"].astype(str).to_numpy()
        epoch = g["epoch"].to_numpy()
        starts = np.flatnonzero(truth[1:] != truth[:-1]) + 1
        ends = np.r_[starts[1:], len(truth)]
        for t, end in zip(starts, ends):
            hit = np.flatnonzero(right[t:end])
            rows.append({"run_id": run_id, "epoch": int(epoch[t]), "from": truth[t - 1], "to": truth[t],
                         "latency_epochs": float(hit[0]) if hit.size else np.nan,
                         "stay_epochs": int(end - t)})
    return pd.DataFrame(rows, columns=["run_id", "epoch", "from", "to", "latency_epochs", "stay_epochs"])


__all__ = ["RecognitionError", "crossing_latencies", "epoch_positions", "is_mixed", "recognize", "train_recognizer"]
