"""Ground discrimination by the eSMC model itself: which ground's model finds a held-out sequence most likely?

Beyond the paper (its Section 4.1 classifies grounds with naive Bayes). Here
each ground gets an :class:`~puppy_models.esmc.EsmcModel` learned from the
training part of its runs, and a held-out sequence of L consecutive epochs is
given to the ground whose model assigns it the highest likelihood.

- **Pairs.** Each usable epoch (not discarded, complete features) becomes
  an action-observation pair: its gait and its ten features quantized at
  thresholds fitted, label-free, on the training epochs of all grounds
  (the medians, :class:`~puppy_models.quantizer.FeatureQuantizer`).
- **Folds.** Time blocks of ``block_epochs`` consecutive epochs of a run
  (the grouped scheme of :mod:`analyses.classification`) are split by
  :class:`~sklearn.model_selection.StratifiedGroupKFold`; the models learn
  from the training blocks, each block a stretch of its own (no context
  spans two blocks), and the test sequences lie inside one test block.
- **Likelihood.** Each model's counts smoothed into a probability of any
  next pair (:class:`~puppy_models.esmc.smoothed.SmoothedEsmc`), with the
  histories available within the sequence. The first epoch of a sequence
  contributes P_{-1}; sequence log-likelihoods are sums.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import pandas as pd
from sklearn.model_selection import StratifiedGroupKFold

from puppy_models.esmc import EsmcModel, ao_pairs
from puppy_models.esmc.smoothed import DEFAULT_ALPHA, SmoothedEsmc
from puppy_models.features import FEATURE_NAMES, usable_epochs
from puppy_models.quantizer import FeatureQuantizer

#: Sequence lengths reported by default, epochs.
DEFAULT_LENGTHS = (1, 2, 3, 5)


def _usable(feats: pd.DataFrame) -> pd.DataFrame:
    f = feats.sort_values(["run_id", "epoch"], kind="stable").reset_index(drop=True)
    return f.loc[usable_epochs(f)].reset_index(drop=True)


def _stretch_starts(f: pd.DataFrame, block_epochs: int) -> np.ndarray:
    """Whether each row starts a stretch: a new run, a gap in the epochs, or a new time block."""
    run = pd.factorize(f["run_id"])[0]
    epoch = f["epoch"].to_numpy(np.int64)
    start = np.ones(len(f), dtype=bool)
    start[1:] = (run[1:] != run[:-1]) | (epoch[1:] != epoch[:-1] + 1) | \
        (epoch[1:] // block_epochs != epoch[:-1] // block_epochs)
    return start


def esmc_ground_discrimination(feats: pd.DataFrame, *, lengths: tuple[int, ...] = DEFAULT_LENGTHS,
                               n_splits: int = 10, block_epochs: int = 60, seed: int = 0, max_history: int = 4,
                               alpha: float = DEFAULT_ALPHA) -> pd.DataFrame:
    """Cross-validated accuracy of the eSMC likelihood classifier, per sequence length.

    Parameters
    ----------
    feats : DataFrame
        As ``Dataset.epochs(derived=[EPOCH_FEATURES])`` returns (with ``ground``).
    lengths : tuple of int
        Sequence lengths L (epochs) to report.
    n_splits, block_epochs, seed
        The grouped folds (as the classification study's grouped scheme).
    max_history, alpha
        The models' H and the smoothing weight.

    Returns
    -------
    DataFrame, one row per length
        ``condition`` (``ground|esmc-likelihood L``), ``n_epochs`` (L),
        ``accuracy_mean`` and ``accuracy_std`` over folds, ``n_examples``,
        ``chance`` (majority share of the test sequences), ``n_splits``,
        ``block_epochs``, ``seed``.
    """
    f = _usable(feats)
    grounds = sorted(f["ground"].astype(str).unique())
    gaits = sorted(f["gait"].astype(str).unique())
    starts = _stretch_starts(f, block_epochs)
    stretch = np.cumsum(starts)  # stretch id of each row
    position = np.arange(len(f)) - np.flatnonzero(starts)[stretch - 1]  # rows since the stretch started
    groups = pd.factorize(f["run_id"].astype(str) + "/" + (f["epoch"] // block_epochs).astype(str))[0]
    y = f["ground"].astype(str).to_numpy()
    n_pairs = len(gaits) * 2 ** len(FEATURE_NAMES)
    folds = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    correct: dict[int, list[float]] = {L: [] for L in lengths}
    counts: dict[int, list[int]] = {L: [] for L in lengths}
    truth_all: dict[int, list[str]] = {L: [] for L in lengths}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*least populated class.*")
        splits = list(folds.split(np.zeros((len(f), 1)), y, groups))
    for train, test in splits:
        quantizer = FeatureQuantizer().fit(f.loc[train, list(FEATURE_NAMES)])
        levels = quantizer.transform(f[list(FEATURE_NAMES)])
        aos = ao_pairs(f["gait"].astype(str).tolist(), levels)
        models = {}
        for ground in grounds:
            rows = train[y[train] == ground]
            model = EsmcModel(max_history=max_history).fit([aos[i] for i in rows],
                                                           breaks=starts[rows] | np.r_[True, np.diff(rows) != 1])
            models[ground] = SmoothedEsmc(model, n_pairs, alpha)
        length = np.bincount(stretch)
        for L in lengths:
            # Sequences of L rows inside one stretch (so inside one test block), one per starting row.
            first = test[position[test] + L <= length[stretch[test]]]
            hits = 0
            for i in first:
                seq = tuple(aos[i:i + L])
                scores = [models[g].log_likelihood(seq) for g in grounds]
                hits += grounds[int(np.argmax(scores))] == y[i]
            correct[L].append(hits / len(first) if len(first) else np.nan)
            counts[L].append(len(first))
            truth_all[L].extend(y[first])
    rows: list[dict[str, Any]] = []
    for L in lengths:
        share = pd.Series(truth_all[L]).value_counts(normalize=True)
        acc = np.array(correct[L], dtype=float)
        rows.append({"condition": f"ground|esmc-likelihood {L}", "n_epochs": L,
                     "accuracy_mean": float(np.nanmean(acc)) if np.isfinite(acc).any() else np.nan,
                     "accuracy_std": float(np.nanstd(acc)) if np.isfinite(acc).any() else np.nan,
                     "n_examples": int(sum(counts[L])), "chance": float(share.iloc[0]) if len(share) else np.nan,
                     "n_splits": n_splits, "block_epochs": block_epochs, "seed": seed})
    return pd.DataFrame(rows)


__all__ = ["DEFAULT_LENGTHS", "esmc_ground_discrimination"]
