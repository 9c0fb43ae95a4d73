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
- **baselines on the same usable epochs**: majority chance (the share of
  the most frequent true ground); the *memoryless* eSMC likelihood (the
  recogniser's own emissions, argmax per epoch, no persistence prior);
  per-gait Gaussian naive Bayes on the ten features, alone and through the
  recogniser's hidden Markov model (same switch rate, same filter);
- **warnings** when the recogniser is at or below chance, or learned from
  fewer than :data:`MIN_TRAINING_EPOCHS_PER_GROUND` epochs of some ground.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from sklearn.naive_bayes import GaussianNB

from puppy_models.features import EPOCH_FEATURES, FEATURE_NAMES, usable_epochs
from puppy_models.recognition import GroundRecognizer, forward_filter, training_epochs

#: A recogniser that learned from fewer usable epochs than this on some ground is flagged as trained on
#: little data. Our rule, set before measuring: about 110 epochs per gait and ground for the 9 gaits, where
#: the paper's 7,200 epochs per ground give about 6,000 usable ones and the quick scale's 400 about 350.
MIN_TRAINING_EPOCHS_PER_GROUND = 1000

#: The naive Bayes baseline gives a gait its own model only when every ground has at least this many
#: training epochs of it: with fewer, a ground's variances rest on one or two epochs and are near zero.
#: Other gaits take the model pooled over all gaits.
MIN_NB_EPOCHS_PER_GAIT = 5


class RecognitionError(PuppyError):
    """The runs or the models cannot be used for recognition."""


def is_mixed(meta) -> bool:
    """Whether a run walked a mixed arena (its ground parameters name one)."""
    return isinstance(meta.parameters.get("ground"), dict) and "arena" in meta.parameters["ground"]


def one_ground(dataset: Dataset, runs: pd.DataFrame | None = None) -> pd.DataFrame:
    """The rows of ``runs`` (:meth:`Dataset.runs` rows; default every run) that walked one ground, not a
    mixed arena: an arena's ``ground`` names the arena, not a ground to classify or value."""
    runs = dataset.runs() if runs is None else runs
    return runs[[not is_mixed(dataset.run_meta(r)) for r in runs["run_id"]]]


def one_ground_epochs(models: Dataset, *, agent: str | None = None) -> pd.DataFrame:
    """The epochs with features of the one-ground runs of ``models`` (of ``agent`` only, when given)."""
    runs = [r for r in models.run_ids if not is_mixed(models.run_meta(r))
            and (agent is None or models.run_meta(r).agent == agent)]
    if not runs:
        raise RecognitionError(models.path, f"no run on one ground{f' by agent {agent}' if agent else ''} "
                                            "to learn the grounds from")
    return models.epochs(run=runs, derived=[EPOCH_FEATURES])


def train_recognizer(models: Dataset, *, agent: str | None = None, **params: Any) -> GroundRecognizer:
    """A recognizer fitted on the one-ground runs of ``models`` (of ``agent`` only, when given)."""
    return GroundRecognizer(**params).fit(one_ground_epochs(models, agent=agent))


class GaitNaiveBayes:
    """The naive Bayes baseline's emission: per gait, scikit-learn's GaussianNB over the ten epoch features.

    Each gait whose training epochs hold at least ``min_per_ground`` of every
    ground gets a model of its own (the paper's naive Bayes classifies per
    gait); the other gaits, and gaits never trained on, take the model
    pooled over all gaits. The priors are uniform, so a model's log
    posterior is the features' log likelihood under each ground up to a
    constant per epoch, which is what the hidden Markov model needs.
    """

    def __init__(self, grounds: list[str], *, min_per_ground: int = MIN_NB_EPOCHS_PER_GAIT):
        self.grounds = list(grounds)
        self.min_per_ground = min_per_ground

    def fit(self, epochs: pd.DataFrame, labels: np.ndarray) -> GaitNaiveBayes:
        """Learn from usable ``epochs`` (gait and features) of grounds ``labels``, one per row."""
        labels = np.asarray(labels, dtype=object)
        x, gaits = epochs[list(FEATURE_NAMES)].to_numpy(np.float64), epochs["gait"].astype(str).to_numpy()
        self.pooled_ = self._model(x, labels)
        self.models_ = {}
        for gait in sorted(set(gaits)):
            mine = gaits == gait
            counts = pd.Series(labels[mine]).value_counts()
            if all(counts.get(g, 0) >= self.min_per_ground for g in self.grounds):
                self.models_[gait] = self._model(x[mine], labels[mine])
        self.pooled_gaits_ = sorted(set(gaits) - set(self.models_))
        return self

    def _model(self, x: np.ndarray, labels: np.ndarray) -> GaussianNB:
        missing = sorted(set(self.grounds) - set(labels))
        if missing:
            raise RecognitionError(None, f"naive Bayes: no training epoch of {', '.join(missing)}")
        model = GaussianNB(priors=np.full(len(self.grounds), 1.0 / len(self.grounds))).fit(x, labels)
        assert list(model.classes_) == self.grounds  # both sorted
        return model

    def log_likelihood(self, epochs: pd.DataFrame) -> np.ndarray:
        """Per row the log likelihood of its features under each ground (up to a constant per row),
        shape (n_rows, n_grounds); NaN for a row without evidence (not usable)."""
        out = np.full((len(epochs), len(self.grounds)), np.nan)
        usable = usable_epochs(epochs)
        x, gaits = epochs[list(FEATURE_NAMES)].to_numpy(np.float64), epochs["gait"].astype(str).to_numpy()
        for gait in sorted(set(gaits[usable])):
            rows = usable & (gaits == gait)
            out[rows] = self.models_.get(gait, self.pooled_).predict_log_proba(x[rows])
        return out


def recognize(dataset: Dataset, recognizer: GroundRecognizer, *, runs: list[str] | None = None,
              training: pd.DataFrame | None = None) -> dict[str, Any]:
    """Filter every mixed-arena run of ``dataset`` (or ``runs``) and score the posteriors and the baselines.

    ``training``: the epochs the recognizer learned from, for the naive
    Bayes baseline (which learns from the same ones); default its training
    runs (``trained_on_["runs"]``) read from ``dataset``, and no naive Bayes
    baseline, with the reason in the summary, when they are not there.

    Returns a dict: ``epochs`` (DataFrame, one row per epoch: run_id, epoch,
    ground_under, ground_changed, usable, recognised, p_<ground>, the
    baselines' recognised_memoryless and, when there is one,
    recognised_naive_bayes (None on unusable epochs), the mean trunk
    position x_m, y_m), ``crossings`` (DataFrame: run_id, epoch, from, to,
    latency_epochs, NaN when censored), ``confusion`` (DataFrame) and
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
    proba, log_lik = recognizer.filter_epochs(epochs)
    grounds = np.asarray(recognizer.grounds_, dtype=object)
    out = epochs[["run_id", "epoch", "ground", "ground_under", "ground_changed"]].copy()
    out["usable"] = usable = usable_epochs(epochs)
    out["recognised"] = grounds[proba.argmax(axis=1)]
    for k, g in enumerate(recognizer.grounds_):
        out[f"p_{g}"] = proba[:, k]
    # the baselines, on the same epochs: the recogniser's emissions alone, and naive Bayes alone and filtered
    out["recognised_memoryless"] = np.where(usable, grounds[np.nan_to_num(log_lik, nan=0.0).argmax(axis=1)], None)
    nb, nb_unavailable = _naive_bayes(dataset, recognizer, training)
    if nb is not None:
        nb_lik = nb.log_likelihood(epochs)
        nb_post = np.empty_like(nb_lik)
        for _, index in out.groupby("run_id", sort=False).indices.items():  # rows in epoch order per run
            nb_post[index] = forward_filter(nb_lik[index], recognizer.switch_rate)
        out["recognised_naive_bayes_memoryless"] = np.where(
            usable, grounds[np.nan_to_num(nb_lik, nan=0.0).argmax(axis=1)], None)
        out["recognised_naive_bayes"] = np.where(usable, grounds[nb_post.argmax(axis=1)], None)
    out = out.merge(epoch_positions(dataset, runs), on=["run_id", "epoch"], how="left", validate="one_to_one")
    crossings = crossing_latencies(out)
    scored = out[out["usable"]]
    truth, guess = scored["ground_under"].astype(str), scored["recognised"].astype(str)
    confusion = pd.crosstab(pd.Categorical(truth, recognizer.grounds_), pd.Categorical(guess, recognizer.grounds_),
                            rownames=["true"], colnames=["recognised"], dropna=False)
    within = ~scored["ground_changed"]
    caught = crossings["latency_epochs"].dropna()
    majority = truth.value_counts().index[0] if len(scored) else None
    baselines = {"majority": {"ground": majority, **_scores(truth, pd.Series(majority, index=truth.index), within)},
                 "esmc_memoryless": _scores(truth, scored["recognised_memoryless"].astype(str), within)}
    if nb is None:
        for name in ("naive_bayes_hmm", "naive_bayes_memoryless"):
            baselines[name] = {"accuracy": None, "accuracy_within_tiles": None, "unavailable": nb_unavailable}
    else:
        for name, column in (("naive_bayes_hmm", "recognised_naive_bayes"),
                             ("naive_bayes_memoryless", "recognised_naive_bayes_memoryless")):
            baselines[name] = {**_scores(truth, scored[column].astype(str), within),
                               "gaits_pooled": nb.pooled_gaits_}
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
        "baselines": baselines,
    }
    summary["warnings"] = recognition_warnings(summary)
    return {"epochs": out, "crossings": crossings, "confusion": confusion, "summary": summary}


def _scores(truth: pd.Series, guess: pd.Series, within: pd.Series) -> dict[str, float]:
    """Accuracy of ``guess`` over the scored epochs and over those of them ``within`` tiles (fractions)."""
    right = truth.to_numpy() == guess.to_numpy()
    within = within.to_numpy(bool)
    return {"accuracy": float(right.mean()) if len(right) else float("nan"),
            "accuracy_within_tiles": float(right[within].mean()) if within.any() else float("nan")}


def _naive_bayes(dataset: Dataset, recognizer: GroundRecognizer,
                 training: pd.DataFrame | None) -> tuple[GaitNaiveBayes | None, str | None]:
    """The naive Bayes baseline fitted on the recognizer's training epochs, or None and why not."""
    if training is None:
        runs = list(recognizer.trained_on_.get("runs", []))
        if not runs or not set(runs) <= set(dataset.run_ids):
            return None, ("the recogniser's training runs are not in this dataset (give --models the dataset "
                          "of its one-ground runs)")
        training = dataset.epochs(run=runs, derived=[EPOCH_FEATURES])
    rows, labels = training_epochs(training)
    counts = pd.Series(labels).value_counts()
    learned = recognizer.trained_on_.get("epochs_per_ground")
    if learned is not None and {g: int(counts.get(g, 0)) for g in recognizer.grounds_} != learned:
        return None, "the training runs give other epochs per ground than the recogniser learned from"
    return GaitNaiveBayes(recognizer.grounds_).fit(rows, labels), None


def recognition_warnings(summary: dict[str, Any]) -> dict[str, Any]:
    """What the recognition's readers must be told: at or below chance, or trained on little data.

    Returns ``at_or_below_chance`` (accuracy <= majority chance on the same
    epochs), ``little_training_data`` (fewer than
    :data:`MIN_TRAINING_EPOCHS_PER_GROUND` usable training epochs on some
    ground; None when the recogniser does not say what it learned from),
    the rule's ``min_training_epochs_per_ground`` and the ``messages``, one
    line each.
    """
    messages = []
    accuracy, chance = summary["accuracy"], summary["chance"]
    below = bool(summary["n_usable"]) and accuracy <= chance
    if below:
        messages.append(f"the recogniser is at or below chance: {100 * accuracy:.1f}% against "
                        f"{100 * chance:.1f}% for always naming the most frequent ground")
    per_ground = summary["recognizer"]["trained_on"].get("epochs_per_ground")
    little = None
    if per_ground:
        few = {g: n for g, n in per_ground.items() if n < MIN_TRAINING_EPOCHS_PER_GROUND}
        little = bool(few)
        if few:
            messages.append("the recogniser learned from little data: "
                            + ", ".join(f"{n} usable epochs of {g}" for g, n in sorted(few.items()))
                            + f" (fewer than {MIN_TRAINING_EPOCHS_PER_GROUND} per ground)")
    else:
        messages.append("the recogniser does not record how many epochs of each ground it learned from")
    return {"at_or_below_chance": below, "little_training_data": little,
            "min_training_epochs_per_ground": MIN_TRAINING_EPOCHS_PER_GROUND, "messages": messages}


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


__all__ = ["MIN_NB_EPOCHS_PER_GAIT", "MIN_TRAINING_EPOCHS_PER_GROUND", "GaitNaiveBayes", "RecognitionError",
           "crossing_latencies", "epoch_positions", "is_mixed", "one_ground", "one_ground_epochs", "recognize",
           "recognition_warnings", "train_recognizer"]
