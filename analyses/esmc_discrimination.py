"""Ground discrimination by the eSMC model itself: which ground's model finds a held-out sequence most likely?

Beyond the paper (its Section 4.1 classifies grounds with naive Bayes). Each
ground gets an :class:`~puppy_models.esmc.EsmcModel` learned from the
training time blocks of its runs, and a held-out sequence of L consecutive
usable epochs is given to the ground whose smoothed model
(:class:`~puppy_models.esmc.smoothed.SmoothedEsmc`) finds it most likely.

:func:`esmc_ground_discrimination` takes a feature table and returns one row
per sequence length, accuracies as fractions in [0, 1], the same for the
same seed. The classification study reports these rows under its grouped
scheme as ``ground|esmc-likelihood L``. The pairs, folds and likelihood are
explained in ``docs/classification.md``.
"""

from __future__ import annotations

import warnings
from typing import Any, NamedTuple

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


def _block_splits(f: pd.DataFrame, y: np.ndarray, n_splits: int, block_epochs: int,
                  seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Folds of the rows of ``f`` stratified by ground, no time block of ``block_epochs`` epochs on both sides."""
    groups = pd.factorize(f["run_id"].astype(str) + "/" + (f["epoch"] // block_epochs).astype(str))[0]
    folds = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    with warnings.catch_warnings():
        # a ground with fewer usable epochs than folds is simply absent from some test folds
        warnings.filterwarnings("ignore", message=".*least populated class.*")
        return list(folds.split(np.zeros((len(f), 1)), y, groups))


class _Stretches(NamedTuple):
    """Where each usable epoch sits: runs of consecutive epochs within one time block."""

    starts: np.ndarray  #: whether the row starts a stretch, shape (n,)
    stretch: np.ndarray  #: each row's stretch, numbered from 1, shape (n,)
    position: np.ndarray  #: rows since its stretch started, shape (n,)
    length: np.ndarray  #: rows of each stretch, indexed by stretch number, shape (n_stretches + 1,)


def _stretches(f: pd.DataFrame, block_epochs: int) -> _Stretches:
    """The stretches of ``f``: a new one at a new run, a gap in the epochs, or a new time block."""
    run = pd.factorize(f["run_id"])[0]
    epoch = f["epoch"].to_numpy(np.int64)
    starts = np.ones(len(f), dtype=bool)
    starts[1:] = (run[1:] != run[:-1]) | (epoch[1:] != epoch[:-1] + 1) | \
        (epoch[1:] // block_epochs != epoch[:-1] // block_epochs)
    stretch = np.cumsum(starts)
    position = np.arange(len(f)) - np.flatnonzero(starts)[stretch - 1]
    return _Stretches(starts, stretch, position, np.bincount(stretch))


def _fold_models(f: pd.DataFrame, train: np.ndarray, y: np.ndarray, grounds: list[str], starts: np.ndarray, *,
                 n_pairs: int, max_history: int, alpha: float) -> tuple[list, dict[str, SmoothedEsmc]]:
    """Every row's action-observation pair, quantized at the training rows' medians, and each ground's model."""
    quantizer = FeatureQuantizer().fit(f.loc[train, list(FEATURE_NAMES)])
    aos = ao_pairs(f["gait"].astype(str).tolist(), quantizer.transform(f[list(FEATURE_NAMES)]))
    models = {}
    for ground in grounds:
        rows = train[y[train] == ground]
        # a model's stretch breaks where the data's does and where its training rows skip test rows
        model = EsmcModel(max_history=max_history).fit([aos[i] for i in rows],
                                                       breaks=starts[rows] | np.r_[True, np.diff(rows) != 1])
        models[ground] = SmoothedEsmc(model, n_pairs, alpha)
    return aos, models


def _test_sequences(test: np.ndarray, stretches: _Stretches, n_epochs: int) -> np.ndarray:
    """The test rows that start a sequence of ``n_epochs`` rows inside one stretch (so inside one test block)."""
    return test[stretches.position[test] + n_epochs <= stretches.length[stretches.stretch[test]]]


def _hits(models: dict[str, SmoothedEsmc], aos: list, first: np.ndarray, n_epochs: int, y: np.ndarray,
          grounds: list[str]) -> int:
    """How many of the sequences starting at ``first`` the most likely ground's model gets right."""
    hits = 0
    for i in first:
        seq = tuple(aos[i:i + n_epochs])
        scores = [models[g].log_likelihood(seq) for g in grounds]
        hits += grounds[int(np.argmax(scores))] == y[i]
    return hits


def _length_row(n_epochs: int, accuracy: list[float], counts: list[int], truth: list[str]) -> dict[str, Any]:
    """The result row of one sequence length from its folds' accuracies, test counts and true grounds."""
    share = pd.Series(truth).value_counts(normalize=True)
    acc = np.array(accuracy, dtype=float)
    return {"condition": f"ground|esmc-likelihood {n_epochs}", "n_epochs": n_epochs,
            "accuracy_mean": float(np.nanmean(acc)) if np.isfinite(acc).any() else np.nan,
            "accuracy_std": float(np.nanstd(acc)) if np.isfinite(acc).any() else np.nan,
            "n_examples": int(sum(counts)), "chance": float(share.iloc[0]) if len(share) else np.nan}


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
    n_pairs = len(f["gait"].astype(str).unique()) * 2 ** len(FEATURE_NAMES)
    stretches = _stretches(f, block_epochs)
    y = f["ground"].astype(str).to_numpy()
    accuracy: dict[int, list[float]] = {L: [] for L in lengths}
    counts: dict[int, list[int]] = {L: [] for L in lengths}
    truth: dict[int, list[str]] = {L: [] for L in lengths}
    for train, test in _block_splits(f, y, n_splits, block_epochs, seed):
        aos, models = _fold_models(f, train, y, grounds, stretches.starts, n_pairs=n_pairs, max_history=max_history,
                                   alpha=alpha)
        for L in lengths:
            first = _test_sequences(test, stretches, L)
            accuracy[L].append(_hits(models, aos, first, L, y, grounds) / len(first) if len(first) else np.nan)
            counts[L].append(len(first))
            truth[L].extend(y[first])
    return pd.DataFrame([{**_length_row(L, accuracy[L], counts[L], truth[L]), "n_splits": n_splits,
                          "block_epochs": block_epochs, "seed": seed} for L in lengths])


__all__ = ["DEFAULT_LENGTHS", "esmc_ground_discrimination"]
