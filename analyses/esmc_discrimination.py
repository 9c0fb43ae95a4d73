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
- **Likelihood.** The model's counts give P(ao(t+1) | c^h(t)) only for
  pairs seen after a context; a held-out sequence needs a probability for
  every pair. Each conditional is smoothed towards the next shorter
  context's (interpolated Dirichlet smoothing, as in variable-order Markov
  models)::

      P_h(x | c_h) = (N(c_h, x) + alpha * P_{h-1}(x | c_{h-1})) / (N(c_h) + alpha)
      P_{-1}(x)    = (N(x) + 1) / (N + K)

  with N(.) the model's counts (N(x): how often x followed any context), K
  the number of possible pairs (gaits x 2^10) and h up to the longest
  history available within the sequence (at most the model's H). The first
  epoch of a sequence contributes P_{-1}; sequence log-likelihoods are sums.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pandas as pd
from sklearn.model_selection import StratifiedGroupKFold

from puppy_models.esmc import AO, EsmcModel, ao_pairs, context_of
from puppy_models.features import FEATURE_NAMES, usable_epochs
from puppy_models.quantizer import FeatureQuantizer

#: Sequence lengths reported by default, epochs.
DEFAULT_LENGTHS = (1, 2, 3, 5)
#: Smoothing weight: a context's own counts outweigh its shorter context's
#: distribution once it was met about this many times. On the paper-scale
#: random dataset 10 and 50 give within a point of each other; 1 costs 6
#: points at 3 epochs (the pair space is large, most long contexts are rare).
DEFAULT_ALPHA = 10.0


class SmoothedEsmc:
    """An EsmcModel's counts as a smoothed probability of any next pair (see the module docstring).

    Parameters
    ----------
    model : EsmcModel
        Fitted.
    n_pairs : int
        K, the number of possible pairs.
    alpha : float
        Weight of the shorter context's distribution.
    """

    def __init__(self, model: EsmcModel, n_pairs: int, alpha: float = DEFAULT_ALPHA):
        self.model = model
        self.alpha = alpha
        self.n_pairs = n_pairs
        self._unigram: dict[AO, int] = {}
        for nexts in model.transitions_[0].values():
            for ao, count in nexts.items():
                self._unigram[ao] = self._unigram.get(ao, 0) + count
        self._total = sum(self._unigram.values())
        self._context_totals = [{c: sum(n.values()) for c, n in level.items()} for level in model.transitions_]

    def log_prob(self, ao: AO, history: tuple[AO, ...]) -> float:
        """log P(ao | history), natural log; ``history`` oldest first (may be empty)."""
        p = (self._unigram.get(ao, 0) + 1.0) / (self._total + self.n_pairs)
        for h in range(min(len(history), self.model.max_history + 1)):
            context = context_of(history, h)
            total = self._context_totals[h].get(context)
            if total is None:
                break  # longer contexts were not seen either
            p = (self.model.transitions_[h][context].get(ao, 0) + self.alpha * p) / (total + self.alpha)
        return math.log(p)

    def log_likelihood(self, aos: tuple[AO, ...]) -> float:
        """log P of a sequence of pairs (oldest first)."""
        return sum(self.log_prob(ao, aos[:i]) for i, ao in enumerate(aos))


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


__all__ = ["DEFAULT_ALPHA", "DEFAULT_LENGTHS", "SmoothedEsmc", "esmc_ground_discrimination"]
