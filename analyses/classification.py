"""The sensorimotor classification study (the paper's Section 4.1 and Fig. 2).

Gaussian naive Bayes on the paper's ten features (:mod:`puppy_models.features`),
discarded epochs left out, under the :data:`CONDITIONS`: the gait or the
ground from one epoch's features, and the ground given the gaits of one, two
or three consecutive epochs of a run, with one classifier per gait or gait
sequence (:class:`PerKeyClassifier`).

:func:`classification_study` takes a dataset or a feature table and returns
one row per condition and cross-validation scheme, columns
:data:`RESULT_COLUMNS`, accuracies as fractions in [0, 1]; the same seed
gives the same rows, whatever ``n_jobs``. It raises :class:`StudyError` for
data or arguments it cannot use. The schemes are objects of the
:class:`CVScheme` protocol, parsed once from their names by
:func:`cv_schemes`: :class:`StratifiedCV`, the paper's (each key folded at
its own sample size, with a label-permutation null), and :class:`GroupedCV`
(folds grouped by run or time block, so that no test epoch is in, or next
to, the training folds).

:func:`confusion_matrices`, :func:`gait_diagnostics` and
:func:`collection_spread` look further, beyond the paper. The conditions,
the schemes, their choices and the results are explained in
``docs/classification.md``.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np
import pandas as pd
import scipy.sparse as sp
from sklearn.base import BaseEstimator, ClassifierMixin, MetaEstimatorMixin, clone
from sklearn.model_selection import (BaseCrossValidator, LeaveOneOut, StratifiedGroupKFold, StratifiedKFold,
                                     cross_val_predict, cross_validate)
from sklearn.naive_bayes import GaussianNB
from sklearn.utils.multiclass import check_classification_targets, unique_labels
from sklearn.utils.validation import check_array, check_is_fitted, column_or_1d

from puppy_data.dataset import Dataset
from puppy_data.errors import PuppyError
from puppy_data.progress import progress_bar
from puppy_models.features import EPOCH_FEATURES, FEATURE_NAMES, usable_epochs

from .esmc_discrimination import esmc_ground_discrimination


class StudyError(PuppyError):
    """A dataset cannot carry the classification study (no epochs, one ground, ...)."""


class Condition(NamedTuple):
    """One row of the study: what is predicted from what."""

    name: str
    target: str  #: "gait" or "ground"
    n_epochs: int  #: consecutive epochs whose features are concatenated
    per_key: bool  #: accuracy read per gait (sequence) and averaged over them
    #: "per-key": the paper's literal reading, one classifier per gait (sequence);
    #: "epochwise": one model of every epoch given its own gait, shared by all sequences (:class:`EpochwiseNB`)
    protocol: str = "per-key"


#: The epochwise conditions' names end so.
EPOCHWISE = " epochwise"

CONDITIONS: tuple[Condition, ...] = (
    Condition("gait|sensors", "gait", 1, False),
    Condition("ground|sensors", "ground", 1, False),
    Condition("ground|sensors+gait", "ground", 1, True),
    Condition("ground|sensors+gait2", "ground", 2, True),
    Condition("ground|sensors+gait3", "ground", 3, True),
    Condition("ground|sensors+gait" + EPOCHWISE, "ground", 1, True, "epochwise"),
    Condition("ground|sensors+gait2" + EPOCHWISE, "ground", 2, True, "epochwise"),
    Condition("ground|sensors+gait3" + EPOCHWISE, "ground", 3, True, "epochwise"),
)
CONDITION_NAMES = tuple(c.name for c in CONDITIONS)
#: How a per-key condition folds each key under the stratified scheme.
PER_KEY_CV = ("kfold", "loo")
#: Fewest examples of a key on every ground for the stratified per-key study:
#: two, so that every training fold holds each ground at least once.
MIN_PER_GROUND = 2

#: The columns of :func:`classification_study`'s result, in order.
RESULT_COLUMNS = (
    "condition", "target", "cv", "cv_groups", "n_splits", "folds", "accuracy_mean", "accuracy_weighted",
    "accuracy_std", "spread_over", "fold_accuracy_std", "n_groups", "n_skipped", "best_group", "best_accuracy",
    "best_n_examples", "chance", "n_examples", "n_reflex_examples", "best_n_reflex", "n_permutations",
    "null_mean_low", "null_mean_high", "null_best_low", "null_best_high", "p_mean", "p_best", "n_features", "seed",
    "null_block_epochs", "block_null_mean_low", "block_null_mean_high", "block_null_best_low", "block_null_best_high",
    "block_p_mean", "block_p_best",
)
#: The block null's columns, as :func:`_null_columns` names them with the prefix "block_".
BLOCK_NULL_COLUMNS = RESULT_COLUMNS[RESULT_COLUMNS.index("block_null_mean_low"):]

KEY_SEPARATOR = ">"


# -- the meta-estimator -----------------------------------------------------------------------------------------
class PerKeyClassifier(MetaEstimatorMixin, ClassifierMixin, BaseEstimator):
    """One clone of a base classifier per value of a key column of X.

    The key (a gait, a gait pair "a>b", ...) travels as a column of X, so the
    estimator works with :func:`~sklearn.model_selection.cross_val_score`,
    :func:`~sklearn.model_selection.cross_validate` and
    :func:`~sklearn.model_selection.cross_val_predict` unchanged: the folds
    cut X's rows and with them the keys.

    Parameters
    ----------
    estimator : classifier, default GaussianNB()
        The base estimator, cloned for each key value.
    key : str or int, default "key"
        The key column: a column name of a DataFrame X, or a column position
        of an array X. The other columns are the features.
    unknown_key : {"error"}, default "error"
        What predicting for a key value not seen in fit does: raise ValueError.

    Attributes
    ----------
    estimators_ : dict of key value to fitted estimator
    keys_ : ndarray of shape (n_keys,)
        The key values seen in fit, sorted.
    classes_ : ndarray of shape (n_classes,)
        All labels seen in fit (a key's estimator may know fewer).
    n_features_in_ : int
        Columns of X in fit, the key column included.
    feature_names_in_ : ndarray of str
        When X was a DataFrame.
    """

    def __init__(self, estimator=None, *, key: str | int = "key", unknown_key: str = "error"):
        self.estimator = estimator
        self.key = key
        self.unknown_key = unknown_key

    def _split(self, X, n_expected: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The key values, shape (n_samples,), and the feature array, shape (n_samples, n_features - 1).

        ``n_expected``: the number of columns fit saw, checked first (predicting)."""
        if not hasattr(X, "columns"):
            if sp.issparse(X):
                raise TypeError("sparse input is not supported: pass a dense array or a DataFrame with the key column")
            X = np.asarray(X)
            if X.ndim != 2:
                raise ValueError(f"Expected 2D array, got {X.ndim}D array instead. Reshape your data: the key is a "
                                 "column of X")
        if n_expected is not None and X.shape[1] != n_expected:
            raise ValueError(f"X has {X.shape[1]} features, but {type(self).__name__} is expecting {n_expected} "
                             "features as input (the key column included)")
        if X.shape[1] == 0:
            raise ValueError(f"0 feature(s) (shape={X.shape}) while a minimum of 1 is required: X holds no key column")
        if hasattr(X, "columns"):
            columns = list(X.columns)
            if isinstance(self.key, str):
                if self.key not in columns:
                    raise ValueError(f"key column {self.key!r} is not among X's columns {columns}")
                position = columns.index(self.key)
            else:
                position = int(self.key)
            keys = X.iloc[:, position].to_numpy()
            features = X.drop(columns=X.columns[position]).to_numpy()
        else:
            if isinstance(self.key, str):
                raise ValueError(f"key={self.key!r} names a column, but X is an array without column names: "
                                 "pass a DataFrame or an integer key")
            position = int(self.key)
            keys = X[:, position]
            features = np.delete(X, position, axis=1)
        if features.shape[1] == 0:
            raise ValueError(f"X has only the key column (n_features = {features.shape[1] + 1}): no feature to "
                             "classify by")
        if keys.dtype.kind == "f" and not np.isfinite(keys).all():
            raise ValueError("Input X contains NaN or infinity in the key column")
        # scikit-learn's own checks and messages: samples present, numbers, no NaN or infinity
        return keys, check_array(features, dtype=np.float64, ensure_min_samples=1)

    def fit(self, X, y):
        """Fit one clone of ``estimator`` per key value.

        Parameters
        ----------
        X : DataFrame or array of shape (n_samples, n_features)
            The features and the key column.
        y : array-like of shape (n_samples,)
        """
        if self.unknown_key != "error":
            raise ValueError(f"unknown_key must be 'error', got {self.unknown_key!r}")
        if y is None:
            raise ValueError(f"{type(self).__name__} requires y to be passed, but the target y is None")
        y = column_or_1d(y, warn=True)
        check_classification_targets(y)
        keys, features = self._split(X)
        if len(y) != len(keys):
            raise ValueError(f"X has {len(keys)} rows but y has {len(y)}")
        base = GaussianNB() if self.estimator is None else self.estimator
        self.classes_ = unique_labels(y)
        self.keys_, inverse = np.unique(keys, return_inverse=True)
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(len(self.keys_) + 1))
        self.estimators_ = {}
        for i, value in enumerate(self.keys_):
            rows = order[bounds[i]:bounds[i + 1]]
            self.estimators_[value] = clone(base).fit(features[rows], y[rows])
        self.n_features_in_ = features.shape[1] + 1
        if hasattr(X, "columns"):
            self.feature_names_in_ = np.asarray(X.columns, dtype=object)
        return self

    def _per_key(self, X) -> tuple[int, list[tuple[np.ndarray, Any, np.ndarray]]]:
        """The number of rows of X, and per key value in X: its rows, its estimator, its features."""
        check_is_fitted(self, "estimators_")
        keys, features = self._split(X, self.n_features_in_)
        values, inverse = np.unique(keys, return_inverse=True)
        unknown = [v for v in values if v not in self.estimators_]
        if unknown:
            raise ValueError(f"key value(s) {unknown[:5]} were not seen in fit; known: {list(self.keys_)[:10]}")
        groups = []
        for i, value in enumerate(values):
            rows = np.flatnonzero(inverse == i)
            groups.append((rows, self.estimators_[value], features[rows]))
        return len(keys), groups

    def predict(self, X) -> np.ndarray:
        """Each row's label, from its key's estimator; shape (n_samples,)."""
        n, groups = self._per_key(X)
        out = np.empty(n, dtype=self.classes_.dtype)
        for rows, est, features in groups:
            out[rows] = est.predict(features)
        return out

    def predict_proba(self, X) -> np.ndarray:
        """Class probabilities of shape (n_samples, n_classes), columns as ``classes_``.

        A class that a key's estimator never saw gets probability 0.
        """
        n, groups = self._per_key(X)
        out = np.zeros((n, len(self.classes_)))
        for rows, est, features in groups:
            cols = np.searchsorted(self.classes_, est.classes_)
            out[np.ix_(rows, cols)] = est.predict_proba(features)
        return out


class EpochwiseNB(ClassifierMixin, BaseEstimator):
    """Gaussian naive Bayes over a sequence of epochs, each epoch's features modelled given its own gait.

    The class-conditional density of a sequence of L epochs with gaits
    g_1..g_L is the product over its epochs of a per-gait diagonal Gaussian,
    N(x_j; mean[class, g_j], var[class, g_j]): one mean and variance per
    class, gait and feature, fitted on every training epoch of that gait,
    whichever sequence it sits in. It is naive Bayes' own assumption
    (features independent given the class), with the parameters of an
    epoch's features depending on that epoch's gait only, not on the whole
    key; so a key with a handful of examples borrows the estimates of all
    sequences that share its gaits. The class prior is the training
    sequences' class shares. An epoch of a gait that fit never saw (small
    data: no training epoch of it in a fold) adds nothing to the likelihood.

    X is a DataFrame with a ``key`` column (the gaits joined by ">") and the
    features of each epoch, named ``<feature>@<j>`` (plain names for one
    epoch), as :func:`sequence_examples` makes them.

    Parameters
    ----------
    var_smoothing : float, default 1e-9
        As GaussianNB's: this times the largest feature variance over all
        training epochs is added to every variance.

    Attributes
    ----------
    classes_ : ndarray of shape (n_classes,)
    gaits_ : ndarray of shape (n_gaits,)
    theta_, var_ : ndarray of shape (n_gaits, n_classes, n_features)
        Per gait and class; NaN where a gait has no training epoch of a class
        (that class then gets likelihood 0 for such an epoch).
    class_log_prior_ : ndarray of shape (n_classes,)
    """

    def __init__(self, var_smoothing: float = 1e-9):
        self.var_smoothing = var_smoothing

    @staticmethod
    def _epochs(X: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """The gaits, shape (n, L), and the features, shape (n, L, d), of each sequence's epochs."""
        if not hasattr(X, "columns") or "key" not in X.columns:
            raise ValueError("EpochwiseNB takes a DataFrame with a 'key' column and the epochs' features")
        features = [c for c in X.columns if c != "key"]
        position = [int(c.rsplit("@", 1)[1]) if "@" in c else 0 for c in features]
        n_epochs = max(position) + 1
        by_position = [[c for c, j in zip(features, position) if j == i] for i in range(n_epochs)]
        codes, distinct = pd.factorize(X["key"].astype(str))  # split each distinct key once
        parts = [k.split(KEY_SEPARATOR) for k in distinct]
        if any(len(p) != n_epochs for p in parts):
            raise ValueError(f"the keys must name {n_epochs} gait(s) each, as the features' positions do")
        gaits = np.array(parts, dtype=object).reshape(len(parts), n_epochs)[codes]
        values = np.stack([X[cols].to_numpy(np.float64) for cols in by_position], axis=1)
        return gaits.astype(str), check_array(values.reshape(len(X), -1)).reshape(values.shape)

    def fit(self, X, y):
        y = column_or_1d(y)
        check_classification_targets(y)
        gaits, values = self._epochs(X)
        c, self.classes_ = pd.factorize(y, sort=True)  # as np.unique, faster on strings
        flat_g, self.gaits_ = pd.factorize(gaits.ravel(), sort=True)
        self.classes_, self.gaits_ = np.asarray(self.classes_), np.asarray(self.gaits_)
        self.theta_, self.var_, self.class_log_prior_ = _epochwise_fit(
            flat_g.reshape(gaits.shape), values, c, len(self.gaits_), len(self.classes_), self.var_smoothing)
        return self

    def predict_joint_log_proba(self, X) -> np.ndarray:
        """log P(class) + log p(x_1..x_L | class, gaits), shape (n_samples, n_classes)."""
        check_is_fitted(self, "theta_")
        gaits, values = self._epochs(X)
        index = pd.Index(self.gaits_).get_indexer(gaits.ravel()).reshape(gaits.shape)
        return _epochwise_jll(index, values, self.theta_, self.var_, self.class_log_prior_)

    def predict(self, X) -> np.ndarray:
        return self.classes_[self.predict_joint_log_proba(X).argmax(axis=1)]


def _epochwise_fit(gaits: np.ndarray, values: np.ndarray, c: np.ndarray, n_gaits: int, n_classes: int,
                   var_smoothing: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:class:`EpochwiseNB`'s parameters from gait codes (n, L), features (n, L, d) and class codes (n,):
    ``theta_`` and ``var_`` (n_gaits, n_classes, d; NaN for a cell without epochs) and the log prior."""
    d = values.shape[2]
    flat_c = np.repeat(c, gaits.shape[1])
    flat_x = values.reshape(-1, d)
    cell = gaits.ravel() * n_classes + flat_c
    count = np.bincount(cell, minlength=n_gaits * n_classes).astype(float)
    s1 = np.stack([np.bincount(cell, flat_x[:, i], minlength=n_gaits * n_classes) for i in range(d)], axis=1)
    shift = flat_x.mean(axis=0)  # centred sums keep the variances exact in float64
    s2 = np.stack([np.bincount(cell, (flat_x[:, i] - shift[i]) ** 2, minlength=n_gaits * n_classes)
                   for i in range(d)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s1 / count[:, None]
        var = s2 / count[:, None] - (mean - shift) ** 2
    epsilon = var_smoothing * flat_x.var(axis=0).max()
    log_prior = np.log(np.bincount(c, minlength=n_classes) / len(c))
    return mean.reshape(n_gaits, n_classes, d), np.maximum(var, 0).reshape(n_gaits, n_classes, d) + epsilon, log_prior


def _epochwise_jll(index: np.ndarray, values: np.ndarray, theta: np.ndarray, var: np.ndarray,
                   log_prior: np.ndarray) -> np.ndarray:
    """:meth:`EpochwiseNB.predict_joint_log_proba` from gait codes (n, L; -1 for a gait fit never saw)
    and features (n, L, d)."""
    jll = np.tile(log_prior, (len(values), 1))
    for j in range(index.shape[1]):
        g = np.maximum(index[:, j], 0)
        term = -0.5 * (np.log(2 * np.pi * var[g]) + (values[:, j, None, :] - theta[g]) ** 2 / var[g]).sum(axis=-1)
        term = np.where(np.isnan(term), -np.inf, term)
        jll += np.where(index[:, j, None] >= 0, term, 0.0)  # an unseen gait's epoch tells nothing
    return jll


# -- the examples --------------------------------------------------------------------------------------------------
def _as_features(data: Dataset | str | os.PathLike[str] | pd.DataFrame) -> pd.DataFrame:
    if isinstance(data, pd.DataFrame):
        feats = data
    else:
        dataset = data if isinstance(data, Dataset) else Dataset(data)
        feats = dataset.epochs(derived=[EPOCH_FEATURES])
    needed = ["run_id", "epoch", "gait", "ground", "discarded", *FEATURE_NAMES]
    missing = [c for c in needed if c not in feats.columns]
    if missing:
        raise StudyError(None, f"the feature table lacks the columns {missing}")
    return feats


def sequence_examples(feats: pd.DataFrame, n_epochs: int, *, block_epochs: int | None = None) -> pd.DataFrame:
    """Examples of ``n_epochs`` consecutive, usable epochs of one run.

    An epoch is usable when it is not discarded and its features are complete.
    Sequences overlap (each usable epoch starts one).

    Parameters
    ----------
    feats : DataFrame
        As ``Dataset.epochs(derived=[EPOCH_FEATURES])`` returns.
    n_epochs : int
    block_epochs : int, optional
        Keep only sequences within one time block (``epoch // block_epochs``)
        that do not use the block's last epoch: that epoch is the gap that
        keeps two blocks from holding neighbouring epochs.

    Returns
    -------
    DataFrame, one row per sequence
        ``run_id``, ``epoch`` (of the first epoch), ``block``, ``ground``,
        ``gait`` (of the first epoch), ``key`` (the gaits joined by ">"),
        ``reflex`` (some epoch of the sequence is a wall-reflex epoch, whose
        gait the reflex chose; False when ``feats`` has no ``reflex``
        column) and the features of each epoch, named ``<feature>@<i>`` for
        i = 0..n-1 (plain feature names when n = 1).
    """
    f = feats.sort_values(["run_id", "epoch"], kind="stable").reset_index(drop=True)
    values = f[list(FEATURE_NAMES)].to_numpy(np.float64)
    usable = usable_epochs(f)
    run = pd.factorize(f["run_id"])[0]
    epoch = f["epoch"].to_numpy(np.int64)
    n = len(f)
    ok = usable.copy()
    for j in range(1, n_epochs):
        ok[: max(n - j, 0)] &= (usable[j:] & (run[j:] == run[:-j]) & (epoch[j:] == epoch[:-j] + j))
        ok[max(n - j, 0):] = False
    if block_epochs is not None:
        last = np.minimum(np.arange(n) + n_epochs - 1, n - 1)
        ok &= ((epoch // block_epochs) == (epoch[last] // block_epochs)) & ((epoch[last] + 1) % block_epochs != 0)
    start = np.flatnonzero(ok)
    gaits = f["gait"].astype(str).to_numpy()
    reflex = f["reflex"].to_numpy(bool) if "reflex" in f.columns else np.zeros(n, dtype=bool)
    out = {"run_id": f["run_id"].to_numpy()[start], "epoch": epoch[start],
           "block": epoch[start] // (block_epochs or 1), "ground": f["ground"].astype(str).to_numpy()[start],
           "gait": gaits[start],
           "key": gaits[start] if n_epochs == 1 else
           np.array([KEY_SEPARATOR.join(t) for t in zip(*(gaits[start + j] for j in range(n_epochs)))], dtype=object),
           "reflex": np.logical_or.reduce([reflex[start + j] for j in range(n_epochs)])}
    for j in range(n_epochs):
        for i, name in enumerate(FEATURE_NAMES):
            out[name if n_epochs == 1 else f"{name}@{j}"] = values[start + j, i]
    return pd.DataFrame(out)


# -- the cross-validation schemes ----------------------------------------------------------------------------------
Splits = list[tuple[np.ndarray, np.ndarray]]


@runtime_checkable
class CVScheme(Protocol):
    """How the study folds its examples: :class:`StratifiedCV` or :class:`GroupedCV`.

    A scheme holds its own configuration; the number of folds and the seed
    are the study's, shared by its schemes, and passed to each method.
    """

    #: The scheme's name, as the results' ``cv`` column records it.
    name: str
    #: Whether :func:`evaluate_condition` measures the label-permutation null of per-key conditions.
    permutation_null: bool

    def splitter(self, n_splits: int, seed: int) -> BaseCrossValidator:
        """The scikit-learn splitter of a pooled condition's examples."""

    def time_blocks(self, usable: pd.DataFrame, n_splits: int, path=None) -> int | None:
        """Epochs per time block that the examples must keep within, or None for no blocks.

        ``usable`` holds the usable epochs. Raises StudyError if they are too
        few for ``n_splits`` folds under this scheme.
        """

    def groups(self, examples: pd.DataFrame, time_blocks: int | None) -> tuple[np.ndarray, str]:
        """Each example's CV group, shape (n_examples,), and their description for the ``cv_groups`` column."""

    def pooled_splits(self, y: np.ndarray, groups: np.ndarray, n_splits: int, seed: int) -> Splits:
        """The folds of a condition with one classifier, stratified by ``y``."""

    def per_key_splits(self, keys: np.ndarray, y: np.ndarray, groups: np.ndarray, n_splits: int,
                       seed: int) -> tuple[np.ndarray, Splits]:
        """The examples of the keys this scheme can fold (a boolean mask) and their folds (:func:`condition_splits`)."""

    def folds(self, n_splits: int, per_key: bool) -> str:
        """How the folds are described in the ``folds`` column."""


def _per_key_support(keys: np.ndarray, y: np.ndarray, counted: np.ndarray) -> pd.DataFrame:
    """Per key (rows) and class (columns, all of y's), the distinct values of ``counted`` among their examples."""
    table = pd.DataFrame({"key": keys, "y": y, "counted": counted})
    return (table.groupby(["key", "y"])["counted"].nunique().unstack(fill_value=0)
            .reindex(columns=np.unique(y), fill_value=0))


def _keys_with(support: pd.DataFrame, needed: int, keys: np.ndarray) -> np.ndarray:
    """Whether each example's key has at least ``needed`` of ``support`` on every class."""
    return pd.Series(keys).isin(support.index[(support >= needed).all(axis=1)]).to_numpy()


@dataclass(frozen=True)
class StratifiedCV:
    """The paper's scheme: stratified k-fold over examples, neighbours on both sides of a split.

    A per-key condition folds each key at its own sample size, k =
    min(``n_splits``, the key's smallest per-class count), and skips a key
    with fewer than :data:`MIN_PER_GROUND` examples of some class.

    Parameters
    ----------
    leave_one_out : bool, default False
        Fold each key of a per-key condition leave-one-out instead.
    """

    leave_one_out: bool = False
    name: ClassVar[str] = "stratified"
    permutation_null: ClassVar[bool] = True

    def splitter(self, n_splits: int, seed: int) -> StratifiedKFold:
        return StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)

    def time_blocks(self, usable: pd.DataFrame, n_splits: int, path=None) -> None:
        return None

    def groups(self, examples: pd.DataFrame, time_blocks: int | None) -> tuple[np.ndarray, str]:
        return np.arange(len(examples)), "none"

    def pooled_splits(self, y: np.ndarray, groups: np.ndarray, n_splits: int, seed: int) -> Splits:
        # StratifiedKFold warns when given groups, which it ignores
        return list(self.splitter(n_splits, seed).split(np.zeros((len(y), 1)), y))

    def per_key_splits(self, keys: np.ndarray, y: np.ndarray, groups: np.ndarray, n_splits: int,
                       seed: int) -> tuple[np.ndarray, Splits]:
        support = _per_key_support(keys, y, np.arange(len(y)))  # examples per key and class
        keep = _keys_with(support, MIN_PER_GROUND, keys)
        if not keep.any():
            return keep, []
        return keep, self._merged_key_folds(keys[keep].astype(str), y[keep], support.min(axis=1), n_splits, seed)

    def folds(self, n_splits: int, per_key: bool) -> str:
        if not per_key:
            return str(n_splits)
        return "loo per key" if self.leave_one_out else f"min({n_splits}, smallest ground count) per key"

    def _key_splitter(self, smallest: int, n_splits: int, seed: int) -> BaseCrossValidator:
        if self.leave_one_out:
            return LeaveOneOut()
        return StratifiedKFold(int(min(n_splits, smallest)), shuffle=True, random_state=seed)

    def _merged_key_folds(self, keys: np.ndarray, y: np.ndarray, smallest: pd.Series, n_splits: int,
                          seed: int) -> Splits:
        """Each key's own folds, merged fold by fold: fold j trains on the other rows of the keys it tests."""
        fold = np.empty(len(keys), dtype=np.int64)
        n_folds = np.empty(len(keys), dtype=np.int64)
        for key, rows in pd.Series(np.arange(len(keys))).groupby(keys):
            rows = rows.to_numpy()
            splitter = self._key_splitter(smallest[key], n_splits, seed)
            for j, (_, test) in enumerate(splitter.split(rows, y[rows])):
                fold[rows[test]] = j
            n_folds[rows] = splitter.get_n_splits(rows)
        return [(np.flatnonzero((n_folds > j) & (fold != j)), np.flatnonzero(fold == j))
                for j in range(n_folds.max())]


@dataclass(frozen=True)
class GroupedCV:
    """Folds that keep neighbouring epochs together: :class:`~sklearn.model_selection.StratifiedGroupKFold`.

    The groups are runs when every ground has at least ``n_splits`` runs,
    else time blocks of ``block_epochs`` consecutive epochs of a run; with
    time blocks the examples keep within one block and leave its last epoch
    out (:func:`sequence_examples`), so that no test epoch is in, or next to
    an epoch in, the training folds. A per-key condition skips a key with
    fewer than ``n_splits`` groups of some class.

    Parameters
    ----------
    block_epochs : int, default 60
        Epochs per time block (60 epochs are 2 min).
    """

    block_epochs: int = 60
    name: ClassVar[str] = "grouped"
    permutation_null: ClassVar[bool] = False

    def __post_init__(self):
        if self.block_epochs < 1:
            raise StudyError(None, f"block_epochs must be at least 1, got {self.block_epochs}")

    def splitter(self, n_splits: int, seed: int) -> StratifiedGroupKFold:
        return StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)

    def time_blocks(self, usable: pd.DataFrame, n_splits: int, path=None) -> int | None:
        per_ground = usable.groupby(usable["ground"].astype(str))
        runs_per_ground = int(per_ground["run_id"].nunique().min())
        if runs_per_ground >= n_splits:
            return None
        blocks = per_ground.apply(lambda g: (g["run_id"].astype(str) + "/" +
                                             (g["epoch"] // self.block_epochs).astype(str)).nunique(),
                                  include_groups=False)
        if blocks.min() < n_splits:
            raise StudyError(path, f"grouped CV: ground {blocks.idxmin()} has only {blocks.min()} time blocks of "
                                   f"{self.block_epochs} epochs (and {runs_per_ground} run(s)), fewer than the "
                                   f"{n_splits} folds; use shorter blocks or more epochs")
        return self.block_epochs

    def groups(self, examples: pd.DataFrame, time_blocks: int | None) -> tuple[np.ndarray, str]:
        if time_blocks is None:
            return pd.factorize(examples["run_id"])[0], "run"
        return (pd.factorize(examples["run_id"].astype(str) + "/" + examples["block"].astype(str))[0],
                f"time block of {time_blocks} epochs")

    def pooled_splits(self, y: np.ndarray, groups: np.ndarray, n_splits: int, seed: int) -> Splits:
        return list(self.splitter(n_splits, seed).split(np.zeros((len(y), 1)), y, groups))

    def per_key_splits(self, keys: np.ndarray, y: np.ndarray, groups: np.ndarray, n_splits: int,
                       seed: int) -> tuple[np.ndarray, Splits]:
        keep = _keys_with(_per_key_support(keys, y, groups), n_splits, keys)  # the leakage check
        if not keep.any():
            return keep, []
        # stratified by key and class, so that every key's classes spread over the folds
        strata = np.char.add(np.char.add(keys[keep].astype(str), "|"), y[keep].astype(str))
        return keep, list(self.splitter(n_splits, seed).split(np.zeros((keep.sum(), 1)), strata, groups[keep]))

    def folds(self, n_splits: int, per_key: bool) -> str:
        return str(n_splits)


#: The schemes' names, as the results' ``cv`` column records them.
CV_SCHEMES = (StratifiedCV.name, GroupedCV.name)


def cv_schemes(cv: str | CVScheme | Iterable[CVScheme] = "both", *, block_epochs: int = 60,
               per_key_cv: str = "kfold") -> tuple[CVScheme, ...]:
    """The CV schemes that ``cv`` names, or ``cv``'s scheme objects as given.

    Parameters
    ----------
    cv : {"stratified", "grouped", "both"}, CVScheme or iterable of CVScheme
    block_epochs : int, default 60
        :class:`GroupedCV`'s, when ``cv`` is a name.
    per_key_cv : {"kfold", "loo"}, default "kfold"
        :class:`StratifiedCV`'s folds of each key ("loo": leave-one-out), when ``cv`` is a name.

    Raises
    ------
    StudyError
        For an unknown name or an object that is not a :class:`CVScheme`.
    """
    if isinstance(cv, str):
        if per_key_cv not in PER_KEY_CV:
            raise StudyError(None, f"unknown per-key cv {per_key_cv!r}: choose {' or '.join(PER_KEY_CV)}")
        build = {StratifiedCV.name: lambda: StratifiedCV(leave_one_out=per_key_cv == "loo"),
                 GroupedCV.name: lambda: GroupedCV(block_epochs)}
        names = CV_SCHEMES if cv == "both" else (cv,)
        if any(n not in build for n in names):
            raise StudyError(None, f"unknown cv scheme {cv!r}: choose stratified, grouped or both")
        return tuple(build[n]() for n in names)
    schemes = (cv,) if isinstance(cv, CVScheme) else tuple(cv)
    wrong = [s for s in schemes if not isinstance(s, CVScheme)]
    if wrong or not schemes:
        raise StudyError(None, f"not a CV scheme: {wrong[0] if wrong else 'none given'!r}")
    return schemes


def _one_scheme(scheme: str | CVScheme, per_key_cv: str) -> CVScheme:
    """The one scheme a single condition is evaluated under."""
    if scheme == "both":
        raise StudyError(None, "a condition is evaluated under one scheme: stratified or grouped")
    (found,) = cv_schemes(scheme, per_key_cv=per_key_cv)
    return found


def _one_classifier(mean: float, std: float, n_examples: int, chance: float) -> dict[str, Any]:
    """The result columns of a condition with one classifier (no keys): its folds' mean and spread."""
    return {"accuracy_mean": mean, "accuracy_weighted": mean, "accuracy_std": std, "spread_over": "folds",
            "fold_accuracy_std": std, "n_groups": 1, "n_skipped": 0, "best_group": "all", "best_accuracy": mean,
            "best_n_examples": n_examples, "chance": chance, "n_examples": n_examples}


def _majority_share(y: pd.Series | np.ndarray) -> float:
    counts = pd.Series(y).value_counts()
    return float(counts.iloc[0] / counts.sum()) if len(counts) else float("nan")


# -- one condition -----------------------------------------------------------------------------------------------
def condition_splits(examples: pd.DataFrame, condition: Condition, *, scheme: str | CVScheme, groups: np.ndarray,
                     n_splits: int = 10, seed: int = 0,
                     per_key_cv: str = "kfold") -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """The examples a condition uses and its folds.

    Parameters
    ----------
    scheme : {"stratified", "grouped"} or CVScheme
    groups : ndarray of shape (n_examples,)
        Each example's CV group (the scheme's :meth:`CVScheme.groups`).
    per_key_cv : {"kfold", "loo"}, default "kfold"
        How a ``scheme="stratified"`` named folds each key of a per-key
        condition: stratified k-fold with k = min(``n_splits``, the key's
        smallest per-ground count), or leave-one-out.

    Returns
    -------
    keep : ndarray of bool, shape (n_examples,)
        The examples used: all, or for a per-key condition those of the keys
        with enough examples on every ground: :data:`MIN_PER_GROUND` under
        :class:`StratifiedCV`, ``n_splits`` CV groups under :class:`GroupedCV`.
    splits : list of (train, test) index arrays into ``examples[keep]``
        Stratified by the target. Per key and stratified: fold j holds fold j
        of every key that has one, and its training rows are the other rows
        of those keys (the only ones the per-key classifier uses). Per key and
        grouped: folds stratified by key and target, no group on both sides.
    """
    scheme = _one_scheme(scheme, per_key_cv)
    y = examples[condition.target].astype(str).to_numpy()
    if not condition.per_key:
        return np.ones(len(y), dtype=bool), scheme.pooled_splits(y, groups, n_splits, seed)
    return scheme.per_key_splits(examples["key"].to_numpy(), y, groups, n_splits, seed)


class _FoldLayout(NamedTuple):
    """Where each fold's and class's rows are, shared by every permutation of :func:`_gaussian_nb_null`."""

    c: np.ndarray  #: each row's class index, shape (n,)
    n_train: np.ndarray  #: training rows per fold and class, shape (k, C)
    log_prior: np.ndarray  #: GaussianNB's class priors of each fold, shape (k, C)
    by_fold: np.ndarray  #: the rows ordered by fold, shape (n,)
    bounds: np.ndarray  #: fold j's rows are ``by_fold[bounds[j]:bounds[j + 1]]``, shape (k + 1,)
    order: np.ndarray  #: the rows ordered by (fold, class) cell, shape (n,)
    present: np.ndarray  #: the cells (fold * C + class) that hold test rows
    starts: np.ndarray  #: where each present cell's rows begin in ``order``


def _fold_layout(y: np.ndarray, fold: np.ndarray) -> _FoldLayout:
    _, c = np.unique(y, return_inverse=True)
    n_classes, n_folds = c.max() + 1, fold.max() + 1
    cell = fold * n_classes + c
    n_test = np.bincount(cell, minlength=n_folds * n_classes).reshape(n_folds, n_classes)
    n_train = np.bincount(c, minlength=n_classes) - n_test
    log_prior = np.log(n_train / n_train.sum(axis=1, keepdims=True))
    by_fold = np.argsort(fold, kind="stable")
    bounds = np.searchsorted(fold[by_fold], np.arange(n_folds + 1))
    order = np.argsort(cell, kind="stable")
    present = np.flatnonzero(n_test.ravel())
    return _FoldLayout(c, n_train, log_prior, by_fold, bounds, order, present, np.searchsorted(cell[order], present))


def _gaussian_nb_null(X: np.ndarray, y: np.ndarray, fold: np.ndarray, perms: np.ndarray,
                      var_smoothing: float) -> np.ndarray:
    """Out-of-fold accuracy of :class:`~sklearn.naive_bayes.GaussianNB` with the rows of X permuted.

    For each permutation p, GaussianNB is fitted on the training rows of
    every fold of ``X[perms[p]]`` against the unchanged labels ``y`` and
    folds ``fold`` and predicts the fold's test rows, as cross_val_predict
    would; permuting the rows against fixed, stratified labels is a label
    permutation that keeps the folds stratified. Rather than refitting, all
    permutations of a key are one array computation (the class sums of
    every fold from those of the whole key); ``tests/test_classification.py``
    checks it against GaussianNB itself.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    y : ndarray of shape (n,)
        Every class has at least one training row in every fold.
    fold : ndarray of int, shape (n,)
        Each row's test fold, 0..k-1.
    perms : ndarray of int, shape (n_permutations, n)
    var_smoothing : float
        GaussianNB's: this times the training rows' largest feature variance
        is added to every variance.

    Returns
    -------
    ndarray of shape (n_permutations,), the share of rows predicted right.
    """
    X = X - X.mean(axis=0)  # a shift changes no prediction and keeps the variances below exact in float64
    n, d = X.shape
    layout = _fold_layout(y, fold)
    chunk = max(1, 4_000_000 // (n * layout.n_train.shape[1] * d))  # permutations per array pass: about 32 MB
    return np.concatenate([_permuted_accuracy(X[perms[at:at + chunk]], layout, var_smoothing)
                           for at in range(0, len(perms), chunk)])


def _permuted_accuracy(Xp: np.ndarray, layout: _FoldLayout, var_smoothing: float) -> np.ndarray:
    """:func:`_gaussian_nb_null` of the permuted copies ``Xp``, shape (p, n, d): the share right of each copy."""
    c, n_train, log_prior, by_fold, bounds, order, present, starts = layout
    (p, n, d), (n_folds, n_classes) = Xp.shape, n_train.shape
    test = np.zeros((p, n_folds * n_classes, 2, d))
    test[:, present, 0] = np.add.reduceat(Xp[:, order], starts, axis=1)
    test[:, present, 1] = np.add.reduceat(Xp[:, order] ** 2, starts, axis=1)
    test = test.reshape(p, n_folds, n_classes, 2, d)
    train = test.sum(axis=1, keepdims=True) - test  # (p, k, C, 2, d): sums over each fold's training rows
    mean = train[..., 0, :] / n_train[..., None]
    var = train[..., 1, :] / n_train[..., None] - mean ** 2
    pooled = train.sum(axis=2) / n_train.sum(axis=1)[None, :, None, None]  # (p, k, 2, d)
    var += var_smoothing * (pooled[..., 1, :] - pooled[..., 0, :] ** 2).max(axis=-1)[..., None, None]
    # sum over features of (x - mean)^2 / var, expanded into two matrix products per fold
    w = 1.0 / var
    const = log_prior - 0.5 * (np.log(2 * np.pi * var).sum(-1) + (mean ** 2 * w).sum(-1))  # (p, k, C)
    right = np.zeros(p)
    for j in range(n_folds):
        rows = by_fold[bounds[j]:bounds[j + 1]]
        x = Xp[:, rows]  # (p, n_j, d)
        jll = const[:, j, None] - 0.5 * (x ** 2 @ w[:, j].swapaxes(1, 2)) + x @ (mean * w)[:, j].swapaxes(1, 2)
        right += (jll.argmax(-1) == c[rows]).sum(axis=1)
    return right / n


def _pooled_columns(base, X: np.ndarray, y: np.ndarray, splits: Splits, reflex: np.ndarray,
                    n_jobs: int | None) -> dict[str, Any]:
    """The result columns of a condition with one classifier."""
    scores = cross_validate(clone(base), X, y, cv=splits, scoring="accuracy", n_jobs=n_jobs)["test_score"]
    return {**_one_classifier(float(scores.mean()), float(scores.std()), len(y), _majority_share(y)),
            "n_reflex_examples": int(reflex.sum()), "best_n_reflex": int(reflex.sum())}


#: The accuracy columns of a per-key condition that no key could be folded for.
_NO_KEY_COLUMNS = {"accuracy_mean": np.nan, "accuracy_weighted": np.nan, "accuracy_std": np.nan,
                   "spread_over": "groups", "fold_accuracy_std": np.nan, "best_group": "", "best_accuracy": np.nan,
                   "best_n_examples": 0, "chance": np.nan, "n_examples": 0, "n_reflex_examples": 0,
                   "best_n_reflex": 0}


def _key_summary(correct: np.ndarray, y: np.ndarray, keys: np.ndarray, reflex: np.ndarray,
                 tests: list[np.ndarray]) -> dict[str, Any]:
    """The accuracy columns of a per-key condition from its out-of-fold hits: the mean over keys (the
    paper's), the best key, the spread; ``tests`` are the folds' test rows."""
    correct = pd.Series(correct)
    per_key = correct.groupby(keys).agg(["mean", "size"])
    per_class = pd.DataFrame({"key": keys, "y": y}).groupby(["key", "y"]).size().unstack(fill_value=0)
    chance = per_class.max(axis=1) / per_class.sum(axis=1)  # each key's majority share
    fold_scores = np.array([correct.iloc[test].mean() for test in tests])
    best = per_key.sort_values(["mean", "size"], ascending=False).index[0]
    return {"accuracy_mean": float(per_key["mean"].mean()), "accuracy_weighted": float(correct.mean()),
            "accuracy_std": float(per_key["mean"].std(ddof=0)), "spread_over": "groups",
            "fold_accuracy_std": float(fold_scores.std()), "best_group": str(best),
            "best_accuracy": float(per_key.loc[best, "mean"]), "best_n_examples": int(per_key.loc[best, "size"]),
            "chance": float(chance.mean()), "n_examples": len(y), "n_reflex_examples": int(reflex.sum()),
            "best_n_reflex": int(reflex[keys == best].sum())}


def _per_key_columns(base, X: pd.DataFrame, y: np.ndarray, keys: np.ndarray, reflex: np.ndarray, splits: Splits,
                     n_jobs: int | None) -> tuple[dict[str, Any], np.ndarray]:
    """The accuracy columns of a per-key condition (:func:`_key_summary`), and each example's hit."""
    pred = cross_val_predict(PerKeyClassifier(base, key="key"), X, y, cv=splits, n_jobs=n_jobs)
    return _key_summary(pred == y, y, keys, reflex, [test for _, test in splits]), pred == y


def _test_fold(splits: Splits, n: int) -> np.ndarray:
    """Each of ``n`` rows' test fold, shape (n,); -1 for a row no fold tests."""
    fold = np.full(n, -1, dtype=np.int64)
    for j, (_, test) in enumerate(splits):
        fold[test] = j
    return fold


def _epochwise_hits(examples: pd.DataFrame, features: list[str], y: np.ndarray, scheme: CVScheme,
                    groups: np.ndarray, n_splits: int, seed: int,
                    n_jobs: int | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:class:`EpochwiseNB` on the scheme's folds of all sequences (stratified by ground; grouped by run or
    time block): the rows read (keys with :data:`MIN_PER_GROUND` examples on every ground), each row's
    out-of-fold hit and its test fold."""
    keys = examples["key"].to_numpy()
    keep = _keys_with(_per_key_support(keys, y, np.arange(len(y))), MIN_PER_GROUND, keys)
    if not keep.any():
        return keep, np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64)
    splits = scheme.pooled_splits(y, groups, n_splits, seed)
    X = examples[["key", *features]].reset_index(drop=True)
    pred = cross_val_predict(EpochwiseNB(), X, y, cv=splits, n_jobs=n_jobs)
    return keep, pred[keep] == y[keep], _test_fold(splits, len(y))[keep]


def _epochwise_columns(examples: pd.DataFrame, features: list[str], y: np.ndarray, reflex: np.ndarray,
                       scheme: CVScheme, groups: np.ndarray, n_splits: int, seed: int, n_jobs: int | None, *,
                       n_permutations: int = 0, null_block_epochs: int | None = None) -> dict[str, Any]:
    """The columns of an epochwise condition (:func:`_epochwise_hits`), read per key as the literal
    condition is; with ``null_block_epochs`` and ``n_permutations``, its block null's too."""
    keys = examples["key"].to_numpy()
    keep, hits, fold = _epochwise_hits(examples, features, y, scheme, groups, n_splits, seed, n_jobs)
    n_kept = len(np.unique(keys[keep]))
    counts = {"n_groups": n_kept, "n_skipped": len(np.unique(keys)) - n_kept}
    if not n_kept:
        return {**counts, **_NO_KEY_COLUMNS}
    tests = [np.flatnonzero(fold == j) for j in range(fold.max() + 1)]
    row = {**counts, **_key_summary(hits, y[keep], keys[keep], reflex[keep], tests)}
    if null_block_epochs is not None and n_permutations > 0:
        from .resampling import block_ids

        block = block_ids(examples["run_id"].to_numpy(), examples["epoch"].to_numpy(), null_block_epochs)
        X = examples[["key", *features]].reset_index(drop=True)
        null = _epochwise_block_null(X, y, scheme.pooled_splits(y, groups, n_splits, seed), keep, block,
                                     n_permutations, seed)
        row.update(null_block_epochs=null_block_epochs,
                   **_null_columns(null, row["accuracy_mean"], row["best_accuracy"], prefix="block_"))
    return row


def _epochwise_block_null(X: pd.DataFrame, y: np.ndarray, splits: Splits, keep: np.ndarray, block: np.ndarray,
                          n_permutations: int, seed: int, var_smoothing: float = 1e-9) -> np.ndarray:
    """Each kept key's accuracy (rows, keys sorted) under each permutation of the grounds by blocks
    (columns): :class:`EpochwiseNB` fitted again on every fold with the permuted labels, as
    cross_val_predict would (``tests/test_classification.py`` checks it against that). Each
    permutation's training sums come from one pass over all epochs (a fold's are the total's less its
    own), not from a fit per fold."""
    from .resampling import permuted_block_labels

    gaits, values = EpochwiseNB._epochs(X)
    g, distinct = pd.factorize(gaits.ravel(), sort=True)
    n, L, d = values.shape
    G = len(distinct)
    classes, c = np.unique(y, return_inverse=True)
    C = len(classes)
    Y = permuted_block_labels(block, c, n_permutations, np.random.default_rng([seed, 2]))
    fold = _test_fold(splits, n)
    if (fold < 0).any():
        raise ValueError("the epochwise null needs folds that test every sequence once")
    k = fold.max() + 1
    flat_x = values.reshape(-1, d) - values.reshape(-1, d).mean(axis=0)  # centred: exact variances in float64
    flat_fold, flat_g = np.repeat(fold, L), g
    # label-free per fold: var_smoothing times the training epochs' largest feature variance
    epsilon = np.array([var_smoothing * flat_x[flat_fold != j].var(axis=0).max() for j in range(k)])
    key_code, _ = pd.factorize(X["key"].to_numpy()[keep], sort=True)
    n_keys = key_code.max() + 1
    size = np.bincount(key_code, minlength=n_keys)
    row_g = g.reshape(n, L)
    null = np.empty((n_keys, n_permutations))
    for p in range(n_permutations):
        cell = (flat_fold * G + flat_g) * C + np.repeat(Y[p], L)
        sums = np.stack([np.bincount(cell, minlength=k * G * C)]
                        + [np.bincount(cell, flat_x[:, i], minlength=k * G * C) for i in range(d)]
                        + [np.bincount(cell, flat_x[:, i] ** 2, minlength=k * G * C) for i in range(d)], axis=-1)
        sums = sums.reshape(k, G, C, 1 + 2 * d)
        train = sums.sum(axis=0, keepdims=True) - sums  # (k, G, C, .): each fold's training epochs
        count = train[..., 0]
        with np.errstate(invalid="ignore", divide="ignore"):
            theta = train[..., 1:1 + d] / count[..., None]
            var = np.maximum(train[..., 1 + d:] / count[..., None] - theta ** 2, 0) + epsilon[:, None, None, None]
        sequences = np.bincount(fold * C + Y[p], minlength=k * C).reshape(k, C)
        with np.errstate(divide="ignore"):
            prior = np.log((sequences.sum(axis=0) - sequences) / (n - sequences.sum(axis=1, keepdims=True)))
        seen = count.sum(axis=2) > 0  # (k, G): gaits with a training epoch of some class
        # per (fold, gait, class), not per sequence: the normal's log normaliser and its precision
        log_norm = -0.5 * np.log(2 * np.pi * var).sum(-1)  # (k, G, C)
        precision = 1.0 / var
        jll = prior[fold].copy()
        for j in range(L):
            gj = row_g[:, j]
            deviation = flat_x.reshape(n, L, d)[:, j, None, :] - theta[fold, gj]  # (n, C, d)
            term = log_norm[fold, gj] - 0.5 * (deviation ** 2 * precision[fold, gj]).sum(-1)
            term = np.where(np.isnan(term), -np.inf, term)
            jll += np.where(seen[fold, gj][:, None], term, 0.0)
        right = jll.argmax(axis=1) == Y[p]
        null[:, p] = np.bincount(key_code, right[keep], minlength=n_keys) / size
    return null


def _permutation_null(base, X: np.ndarray, y: np.ndarray, keys: np.ndarray, splits: Splits, n_permutations: int,
                      seed: int) -> np.ndarray:
    """Each key's accuracy (rows, keys sorted) under each label permutation (columns) within the key."""
    if type(base) is not GaussianNB or base.priors is not None:
        raise StudyError(None, "the permutation null is computed for GaussianNB without fixed priors only; "
                               "pass n_permutations=0 for another estimator")
    fold = np.empty(len(y), dtype=np.int64)
    for j, (_, test) in enumerate(splits):
        fold[test] = j
    by_key = pd.Series(np.arange(len(y))).groupby(keys)
    null = np.empty((by_key.ngroups, n_permutations))
    for i, (_, rows) in enumerate(by_key):
        rows = rows.to_numpy()
        rng = np.random.default_rng([seed, i])
        perms = rng.permuted(np.tile(np.arange(len(rows)), (n_permutations, 1)), axis=1)
        null[i] = _gaussian_nb_null(X[rows], y[rows], fold[rows], perms, base.var_smoothing)
    return null


def _relabelled_nb_accuracy(X: np.ndarray, Y: np.ndarray, fold: np.ndarray, n_classes: int,
                            var_smoothing: float) -> np.ndarray:
    """Out-of-fold accuracy of GaussianNB with the labels replaced, one label vector at a time.

    For each row p of ``Y``, GaussianNB is fitted on the training rows of
    every fold of X against the labels ``Y[p]`` and predicts the fold's test
    rows, as cross_val_predict on the fixed folds ``fold`` would; a class
    with no training row in a fold is never predicted in it. Computed for
    all label vectors at once from the class sums of each fold (one
    bincount per feature), not by refitting; ``tests/test_classification.py`` checks it
    against GaussianNB itself.

    Parameters
    ----------
    X : ndarray of shape (n, d)
    Y : ndarray of int, shape (p, n)
        Class indices 0..n_classes-1.
    fold : ndarray of int, shape (n,)
        Each row's test fold, 0..k-1.
    n_classes : int
    var_smoothing : float

    Returns
    -------
    ndarray of shape (p,), the share of rows predicted right.
    """
    X = X - X.mean(axis=0)
    n, d = X.shape
    k, C = int(fold.max()) + 1, n_classes
    # GaussianNB's epsilon: var_smoothing times the training rows' largest feature variance, label-free
    epsilon = np.array([var_smoothing * X[fold != j].var(axis=0).max() for j in range(k)])
    by_fold = [np.flatnonzero(fold == j) for j in range(k)]
    chunk = max(1, 2_000_000 // (n * max(d, k * C)))
    right = np.zeros(len(Y))
    for at in range(0, len(Y), chunk):
        Yc = Y[at:at + chunk]
        q = len(Yc)
        # each (permutation, fold, class) cell's count and sums, one bincount per feature over all permutations
        cell = (np.arange(q)[:, None] * (k * C) + fold[None, :] * C + Yc).ravel()
        size = q * k * C
        n_test = np.bincount(cell, minlength=size).reshape(q, k, C).astype(float)
        s1 = np.stack([np.bincount(cell, np.tile(X[:, i], q), minlength=size) for i in range(d)], axis=-1)
        s2 = np.stack([np.bincount(cell, np.tile(X[:, i] ** 2, q), minlength=size) for i in range(d)], axis=-1)
        s1, s2 = s1.reshape(q, k, C, d), s2.reshape(q, k, C, d)
        n_train = n_test.sum(axis=1, keepdims=True) - n_test
        t1 = s1.sum(axis=1, keepdims=True) - s1
        t2 = s2.sum(axis=1, keepdims=True) - s2
        present = n_train > 0
        safe = np.where(present, n_train, 1.0)[..., None]
        mean = t1 / safe
        var = np.maximum(t2 / safe - mean ** 2, 0.0) + epsilon[None, :, None, None]
        w = 1.0 / var
        with np.errstate(divide="ignore"):
            log_prior = np.log(n_train / n_train.sum(axis=2, keepdims=True))
        const = np.where(present, log_prior - 0.5 * (np.log(2 * np.pi * var).sum(-1) + (mean ** 2 * w).sum(-1)),
                         -np.inf)  # (q, k, C)
        for j in range(k):
            x = X[by_fold[j]]  # (n_j, d)
            jll = const[:, j, None] - 0.5 * (x ** 2 @ w[:, j].swapaxes(1, 2)) + x @ (mean * w)[:, j].swapaxes(1, 2)
            right[at:at + q] += (jll.argmax(-1) == Yc[:, by_fold[j]]).sum(axis=1)
    return right / n


def _block_null(X: np.ndarray, y: np.ndarray, keys: np.ndarray, splits: Splits, block: np.ndarray,
                n_permutations: int, seed: int, var_smoothing: float) -> np.ndarray:
    """Each key's accuracy (rows, keys sorted) under each permutation of the labels by blocks (columns).

    One block permutation (:func:`analyses.resampling.permuted_block_labels`)
    relabels every key's examples alike, so that the keys' null accuracies
    are as dependent as the keys' observed ones; the keys and folds stay the
    observed study's."""
    from .resampling import permuted_block_labels

    classes, c = np.unique(y, return_inverse=True)
    Y = permuted_block_labels(block, c, n_permutations, np.random.default_rng([seed, 2]))
    fold = _test_fold(splits, len(y))
    by_key = pd.Series(np.arange(len(y))).groupby(keys)
    null = np.empty((by_key.ngroups, n_permutations))
    for i, (_, rows) in enumerate(by_key):
        rows = rows.to_numpy()
        null[i] = _relabelled_nb_accuracy(X[rows], Y[:, rows], fold[rows], len(classes), var_smoothing)
    return null


def _null_columns(null: np.ndarray, accuracy_mean: float, best_accuracy: float, *,
                  prefix: str = "") -> dict[str, Any]:
    """The null's 95% bands of the mean and the best key and the one-sided p-values of the observed ones
    (columns named with ``prefix``; ``n_permutations`` only without one)."""
    n_permutations = null.shape[1]
    null_mean, null_best = null.mean(axis=0), null.max(axis=0)
    columns = {"null_mean_low": float(np.quantile(null_mean, 0.025)),
               "null_mean_high": float(np.quantile(null_mean, 0.975)),
               "null_best_low": float(np.quantile(null_best, 0.025)),
               "null_best_high": float(np.quantile(null_best, 0.975)),
               "p_mean": float((1 + (null_mean >= accuracy_mean).sum()) / (1 + n_permutations)),
               "p_best": float((1 + (null_best >= best_accuracy).sum()) / (1 + n_permutations))}
    return {f"{prefix}{k}": v for k, v in columns.items()} | ({} if prefix else {"n_permutations": n_permutations})


def evaluate_condition(examples: pd.DataFrame, condition: Condition, *, scheme: str | CVScheme,
                       groups: np.ndarray, n_splits: int = 10, seed: int = 0, estimator=None, n_jobs: int | None = None,
                       per_key_cv: str = "kfold", n_permutations: int = 0,
                       null_block_epochs: int | None = None) -> dict[str, Any]:
    """Cross-validate one condition on prepared examples (see :func:`sequence_examples`).

    Parameters
    ----------
    scheme, groups, per_key_cv
        See :func:`condition_splits`.
    n_permutations : int, default 0
        For a per-key condition under a scheme with ``permutation_null``
        (:class:`StratifiedCV`), the size of the label-permutation null: the
        same study with the grounds shuffled within each key, this many times
        (GaussianNB only). Its 95% band of the mean and of the best key, and
        one-sided p-values (1 + #null >= observed) / (1 + n_permutations),
        are in the row.
    null_block_epochs : int, optional
        For a ground condition (one GaussianNB, one per key, or the
        epochwise model) under either scheme, also the null of the grounds
        permuted by blocks of this many consecutive epochs of a run
        (:func:`_block_null`), ``n_permutations`` times: its columns are
        :data:`BLOCK_NULL_COLUMNS`. An example belongs to the block of its
        first epoch. None for none.

    Returns a dict with the :data:`RESULT_COLUMNS` but ``condition``-independent
    bookkeeping (cv, cv_groups, seed) filled by the caller.
    """
    scheme = _one_scheme(scheme, per_key_cv)
    base = GaussianNB() if estimator is None else estimator
    features = [c for c in examples.columns if c.split("@")[0] in FEATURE_NAMES]
    y = examples[condition.target].astype(str).to_numpy()
    reflex = examples["reflex"].to_numpy(bool) if "reflex" in examples.columns else np.zeros(len(y), dtype=bool)
    row: dict[str, Any] = {"n_features": len(features), "n_splits": n_splits,
                           "folds": scheme.folds(n_splits, condition.per_key),
                           "n_permutations": 0, **dict.fromkeys(("null_mean_low", "null_mean_high", "null_best_low",
                                                                 "null_best_high", "p_mean", "p_best"), np.nan),
                           "null_block_epochs": 0, **dict.fromkeys(BLOCK_NULL_COLUMNS, np.nan)}
    if condition.protocol == "epochwise":
        row["folds"] = scheme.folds(n_splits, False)
        row.update(_epochwise_columns(examples, features, y, reflex, scheme, groups, n_splits, seed, n_jobs,
                                      n_permutations=n_permutations, null_block_epochs=null_block_epochs))
        return row
    keep, splits = condition_splits(examples, condition, scheme=scheme, groups=groups, n_splits=n_splits, seed=seed)
    block_null = (null_block_epochs is not None and n_permutations > 0 and condition.target == "ground"
                  and type(base) is GaussianNB and base.priors is None)
    if block_null:
        from .resampling import block_ids

        block = block_ids(examples["run_id"].to_numpy(), examples["epoch"].to_numpy(), null_block_epochs)
    if not condition.per_key:
        X = examples[features].to_numpy(np.float64)
        row.update(_pooled_columns(base, X, y, splits, reflex, n_jobs))
        if block_null:
            null = _block_null(X, y, np.zeros(len(y)), splits, block, n_permutations, seed, base.var_smoothing)
            row.update(null_block_epochs=null_block_epochs,
                       **_null_columns(null, row["accuracy_mean"], row["best_accuracy"], prefix="block_"))
        return row
    n_kept = examples.loc[keep, "key"].nunique()
    row.update(n_groups=n_kept, n_skipped=examples["key"].nunique() - n_kept)
    if not n_kept:
        row.update(_NO_KEY_COLUMNS)
        return row
    X = examples.loc[keep, ["key", *features]].reset_index(drop=True)
    yk, keys = y[keep], X["key"].to_numpy()
    columns, _ = _per_key_columns(base, X, yk, keys, reflex[keep], splits, n_jobs)
    row.update(columns)
    if scheme.permutation_null and n_permutations > 0:
        null = _permutation_null(base, X[features].to_numpy(np.float64), yk, keys, splits, n_permutations, seed)
        row.update(_null_columns(null, row["accuracy_mean"], row["best_accuracy"]))
    if block_null:
        null = _block_null(X[features].to_numpy(np.float64), yk, keys, splits, block[keep], n_permutations, seed,
                           base.var_smoothing)
        row.update(null_block_epochs=null_block_epochs,
                   **_null_columns(null, row["accuracy_mean"], row["best_accuracy"], prefix="block_"))
    return row


# -- the study -----------------------------------------------------------------------------------------------------
def _study_arguments(conditions: Iterable[str] | None, n_splits: int, n_permutations: int) -> tuple[str, ...]:
    """The study's condition names; StudyError for arguments it cannot use."""
    names = CONDITION_NAMES if conditions is None else tuple(conditions)
    unknown = [n for n in names if n not in CONDITION_NAMES]
    if unknown:
        raise StudyError(None, f"unknown condition(s) {unknown}: choose from {', '.join(CONDITION_NAMES)}")
    if n_splits < 2:
        raise StudyError(None, f"n_splits must be at least 2, got {n_splits}")
    if n_permutations < 0:
        raise StudyError(None, f"n_permutations must be at least 0, got {n_permutations}")
    return names


def _usable_study_data(feats: pd.DataFrame, path, n_splits: int) -> pd.DataFrame:
    """The usable epochs, after refusing data the study cannot fold (StudyError naming what is short)."""
    if feats.empty:
        raise StudyError(path, "the dataset holds no epochs")
    usable = feats.loc[usable_epochs(feats)]
    if usable.empty:
        raise StudyError(path, "every epoch is discarded or lacks complete features")
    for what in ("ground", "gait"):
        values = usable[what].astype(str).unique()
        if len(values) < 2:
            raise StudyError(path, f"the study needs at least two {what}s, the dataset has only "
                                   f"{', '.join(values)}")
    per_ground = usable.groupby(usable["ground"].astype(str))
    too_few = per_ground.size()[lambda s: s < n_splits]
    if len(too_few):
        raise StudyError(path, f"ground {too_few.index[0]} has only {too_few.iloc[0]} usable epochs, fewer than "
                               f"the {n_splits} folds")
    return usable


def _esmc_rows(feats: pd.DataFrame, lengths: tuple[int, ...], n_splits: int, scheme: GroupedCV,
               seed: int) -> list[dict[str, Any]]:
    """The study's rows of the eSMC model's own ground discrimination (grouped folds, beyond the paper)."""
    found = esmc_ground_discrimination(feats, lengths=lengths, n_splits=n_splits, block_epochs=scheme.block_epochs,
                                       seed=seed)
    return [{"condition": r.condition, "target": "ground", "cv": scheme.name,
             "cv_groups": f"time block of {scheme.block_epochs} epochs", "n_splits": n_splits,
             "folds": str(n_splits), "n_permutations": 0, "null_block_epochs": 0,
             "n_features": len(FEATURE_NAMES) * r.n_epochs, "seed": seed,
             **_one_classifier(r.accuracy_mean, r.accuracy_std, r.n_examples, r.chance)}
            for r in found.itertuples()]


def _scheme_rows(feats: pd.DataFrame, scheme: CVScheme, time_blocks: int | None, chosen: list[Condition], bar, *,
                 n_splits: int, seed: int, n_permutations: int, null_block_epochs: int | None,
                 n_jobs: int | None) -> list[dict[str, Any]]:
    """The study's rows of the chosen conditions under one scheme."""
    rows, cache = [], {}
    for condition in chosen:
        bar.set_postfix_str(f"{scheme.name} {condition.name}")
        if condition.n_epochs not in cache:
            cache[condition.n_epochs] = sequence_examples(feats, condition.n_epochs, block_epochs=time_blocks)
        examples = cache[condition.n_epochs]
        groups, described = scheme.groups(examples, time_blocks)
        row = evaluate_condition(examples, condition, scheme=scheme, groups=groups, n_splits=n_splits, seed=seed,
                                 n_jobs=n_jobs, n_permutations=n_permutations, null_block_epochs=null_block_epochs)
        row.update(condition=condition.name, target=condition.target, cv=scheme.name, cv_groups=described,
                   seed=seed)
        rows.append(row)
        bar.update()
    return rows


def _study_rows(feats: pd.DataFrame, schemes: list[tuple[CVScheme, int | None]], chosen: list[Condition],
                lengths: tuple[int, ...], *, progress: bool, n_splits: int, seed: int, n_permutations: int,
                null_block_epochs: int | None, n_jobs: int | None) -> list[dict[str, Any]]:
    """The study's rows under each (scheme, its time blocks), then the eSMC likelihood's under grouped folds."""
    rows = []
    bar = progress_bar(len(chosen) * len(schemes), desc="classify", unit="condition", enabled=progress, leave=False)
    with bar, warnings.catch_warnings():
        # Small per-key subsets make StratifiedGroupKFold warn that it cannot
        # balance them exactly; the skip rule already guards the folds.
        warnings.filterwarnings("ignore", message=".*least populated class.*")
        for scheme, time_blocks in schemes:
            rows += _scheme_rows(feats, scheme, time_blocks, chosen, bar, n_splits=n_splits, seed=seed,
                                 n_permutations=n_permutations, null_block_epochs=null_block_epochs, n_jobs=n_jobs)
        for scheme, _ in schemes:
            if isinstance(scheme, GroupedCV) and lengths:
                bar.set_postfix_str(f"{scheme.name} eSMC likelihood")
                rows += _esmc_rows(feats, lengths, n_splits, scheme, seed)
    return rows


def null_block_length(usable: pd.DataFrame, *, min_blocks_per_ground: int = 5) -> int:
    """The block null's block length, epochs, chosen from the data.

    :func:`analyses.resampling.block_length` of the usable epochs' ten
    features, each centred on its (run, gait) mean
    (:func:`analyses.resampling.residual_autocorrelation`): five integrated
    autocorrelation times. At most the usable epochs of the smallest ground
    over ``min_blocks_per_ground``, so that the permutation has blocks to
    move.
    """
    from .resampling import block_length, residual_autocorrelation

    acf = residual_autocorrelation(usable[list(FEATURE_NAMES)].to_numpy(np.float64), usable["run_id"].to_numpy(),
                                   usable["epoch"].to_numpy(), usable["gait"].to_numpy())
    smallest = int(usable.groupby(usable["ground"].astype(str)).size().min())
    return block_length(acf, longest=max(1, smallest // min_blocks_per_ground))


def classification_study(data: Dataset | str | os.PathLike[str] | pd.DataFrame,
                         cv: str | CVScheme | Iterable[CVScheme] = "both", *,
                         conditions: Iterable[str] | None = None, n_splits: int = 10, seed: int = 0,
                         block_epochs: int = 60, esmc_lengths: Iterable[int] = (1, 2, 3),
                         per_key_cv: str = "kfold", n_permutations: int = 200,
                         null_block_epochs: int | str | None = "auto",
                         progress: bool = False, n_jobs: int | None = None) -> pd.DataFrame:
    """Run the paper's classification study on a dataset.

    Parameters
    ----------
    data : Dataset, path or DataFrame
        A dataset, or a feature table as ``Dataset.epochs(derived=[EPOCH_FEATURES])`` returns.
    cv : {"stratified", "grouped", "both"}, CVScheme or iterable of CVScheme, default "both"
        The schemes, by name (with ``block_epochs`` and ``per_key_cv``) or
        as objects (:func:`cv_schemes`).
    conditions : names from :data:`CONDITION_NAMES`, default all
    n_splits : int, default 10
    seed : int, default 0
        Seeds the fold shuffling and the permutations (GaussianNB itself is deterministic).
    block_epochs : int, default 60
        Epochs per time block (2 min) of :class:`GroupedCV` named by ``cv``.
    esmc_lengths : iterable of int, default (1, 2, 3)
        Under each :class:`GroupedCV`, also the eSMC model's own ground
        discrimination (:func:`analyses.esmc_discrimination.esmc_ground_discrimination`,
        beyond the paper) of sequences of these lengths, epochs, as rows
        ``ground|esmc-likelihood L``; empty for none.
    per_key_cv : {"kfold", "loo"}, default "kfold"
        How :class:`StratifiedCV` named by ``cv`` folds each key of a per-key condition.
    n_permutations : int, default 200
        Size of the label-permutation null of the stratified per-key
        conditions (:func:`evaluate_condition`), and of the block null; 0 for none.
    null_block_epochs : "auto", int or None, default "auto"
        The block null of the literal ground conditions under every scheme
        (:func:`evaluate_condition`; columns :data:`BLOCK_NULL_COLUMNS`):
        the grounds permuted by blocks of this many consecutive epochs of a
        run. "auto" chooses them from the features' autocorrelation
        (:func:`null_block_length`); None for no block null.
    progress : bool
        Show a progress bar (on a terminal).
    n_jobs : int, optional
        Folds evaluated in parallel through joblib (scikit-learn's
        ``n_jobs``; a :class:`puppy_data.executor.Backend`'s ``joblib()`` picks
        local processes or Dask). The results do not depend on it.

    Returns
    -------
    DataFrame
        One row per condition and scheme, columns :data:`RESULT_COLUMNS`;
        accuracies and chance as fractions in [0, 1].

    Raises
    ------
    StudyError
        If the data hold no usable epochs, fewer than two grounds or gaits,
        or an unknown condition or scheme is asked for.
    """
    schemes = cv_schemes(cv, block_epochs=block_epochs, per_key_cv=per_key_cv)
    names = _study_arguments(conditions, n_splits, n_permutations)
    path = None if isinstance(data, pd.DataFrame) else getattr(data, "path", data)
    feats = _as_features(data)
    usable = _usable_study_data(feats, path, n_splits)
    blocks = [scheme.time_blocks(usable, n_splits, path) for scheme in schemes]
    chosen = [c for c in CONDITIONS if c.name in names]
    if null_block_epochs == "auto":
        null_block_epochs = null_block_length(usable)
    elif null_block_epochs is not None and (isinstance(null_block_epochs, str) or int(null_block_epochs) < 1):
        raise StudyError(None, f"null_block_epochs must be 'auto', a whole number of epochs >= 1 or None, "
                               f"got {null_block_epochs!r}")
    rows = _study_rows(feats, list(zip(schemes, blocks)), chosen, tuple(esmc_lengths), progress=progress,
                       n_splits=n_splits, seed=seed, n_permutations=n_permutations,
                       null_block_epochs=None if null_block_epochs is None else int(null_block_epochs),
                       n_jobs=n_jobs)
    return pd.DataFrame(rows, columns=list(RESULT_COLUMNS))



def collection_spread(dataset: Dataset | str | os.PathLike[str], runs: Iterable[str] | None = None,
                      cv: str | CVScheme | Iterable[CVScheme] = "stratified", *, agent: str = "random",
                      **study: Any) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The classification study on each collection of a dataset, and its spread over them.

    One paper-scale dataset is one draw: the same protocol on a collection
    made with another seed gives other figures. A collection is the runs
    (default: the random-gait runs) that share a seed, one per ground as
    ``puppy collect sim --ground all --seed S`` makes them.

    Parameters
    ----------
    dataset : Dataset or path
    runs : run ids, optional
        The runs to group by seed; default those of ``agent``.
    agent : str, default "random"
        The agent whose runs are grouped when ``runs`` is not given (the paper's random gaits).
    cv : {"stratified", "grouped", "both"}, CVScheme or iterable of CVScheme, default "stratified"
    **study
        Passed to :func:`classification_study` (``n_splits``, ``seed`` of the
        folds, ``block_epochs``, ...); the eSMC-likelihood rows and the
        permutation null are left out.

    Returns
    -------
    per_collection : DataFrame
        :func:`classification_study`'s rows with a ``collection_seed`` column.
    spread : DataFrame
        Per condition and scheme: ``n_collections``, ``accuracy_mean`` (mean
        over collections), ``accuracy_sd`` (their standard deviation,
        ddof = 1), ``accuracy_min``, ``accuracy_max``.

    Raises
    ------
    StudyError
        If fewer than two collections are found.
    """
    dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
    study = {**study, "esmc_lengths": (), "n_permutations": 0}
    rows = []
    for seed, ids in _collections(dataset, runs, agent):
        found = classification_study(dataset.epochs(run=ids, derived=[EPOCH_FEATURES]), cv, **study)
        rows.append(found.assign(collection_seed=seed))
    per_collection = pd.concat(rows, ignore_index=True)
    grouped = per_collection.groupby(["condition", "cv"], sort=False)["accuracy_mean"]
    spread = grouped.agg(n_collections="size", accuracy_mean="mean", accuracy_sd="std", accuracy_min="min",
                         accuracy_max="max").reset_index()
    return per_collection, spread


def _collections(dataset: Dataset, runs: Iterable[str] | None, agent: str) -> list[tuple[int, list[str]]]:
    """The collections of a dataset, (seed, run ids), seeds ascending: the runs (default ``agent``'s) of one seed."""
    table = dataset.runs() if runs is None else dataset.runs(run=list(runs))
    if runs is None:
        table = table[table["agent"] == agent]
    seeds = sorted(int(x) for x in table["seed"].dropna().unique())
    if len(seeds) < 2:
        raise StudyError(dataset.path, f"the spread over collections needs random-gait runs of at least two seeds, "
                                       f"found {len(seeds)}; collect more with puppy collect sim --seed S")
    return [(seed, list(table.loc[table["seed"] == seed, "run_id"])) for seed in seeds]


def key_accuracies(data: Dataset | str | os.PathLike[str] | pd.DataFrame,
                   cv: str | CVScheme | Iterable[CVScheme] = "stratified", *,
                   conditions: Iterable[str] | None = None, n_splits: int = 10, seed: int = 0,
                   block_epochs: int = 60, per_key_cv: str = "kfold",
                   n_jobs: int | None = None) -> pd.DataFrame:
    """Each key's out-of-fold accuracy in the per-key conditions, as :func:`classification_study` reads them.

    Parameters
    ----------
    data, cv, n_splits, seed, block_epochs, per_key_cv, n_jobs
        As :func:`classification_study`'s.
    conditions : names of per-key conditions, default all of them (literal and epochwise)

    Returns
    -------
    DataFrame
        ``condition``, ``cv``, ``key`` (a gait, or gaits joined by ">"),
        ``accuracy`` (fraction), ``n_examples``; one row per key read (the
        keys the condition's mean is over).
    """
    schemes = cv_schemes(cv, block_epochs=block_epochs, per_key_cv=per_key_cv)
    per_key = [c.name for c in CONDITIONS if c.per_key]
    names = _study_arguments(per_key if conditions is None else conditions, n_splits, 0)
    wrong = [n for n in names if n not in per_key]
    if wrong:
        raise StudyError(None, f"{wrong[0]} is not a per-key condition: choose from {', '.join(per_key)}")
    feats = _as_features(data)
    usable = _usable_study_data(feats, None if isinstance(data, pd.DataFrame) else getattr(data, "path", data),
                                n_splits)
    rows = []
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*least populated class.*")
        for scheme in schemes:
            time_blocks = scheme.time_blocks(usable, n_splits)
            for condition in (c for c in CONDITIONS if c.name in names):
                examples = sequence_examples(feats, condition.n_epochs, block_epochs=time_blocks)
                groups, _ = scheme.groups(examples, time_blocks)
                features = [c for c in examples.columns if c.split("@")[0] in FEATURE_NAMES]
                y = examples["ground"].astype(str).to_numpy()
                if condition.protocol == "epochwise":
                    keep, hits, _ = _epochwise_hits(examples, features, y, scheme, groups, n_splits, seed, n_jobs)
                else:
                    keep, splits = condition_splits(examples, condition, scheme=scheme, groups=groups,
                                                    n_splits=n_splits, seed=seed)
                    X = examples.loc[keep, ["key", *features]].reset_index(drop=True)
                    hits = (cross_val_predict(PerKeyClassifier(GaussianNB(), key="key"), X, y[keep], cv=splits,
                                              n_jobs=n_jobs) == y[keep]) if keep.any() else np.zeros(0, bool)
                found = pd.Series(hits, dtype=float).groupby(examples["key"].to_numpy()[keep]).agg(["mean", "size"])
                rows.append(pd.DataFrame({"condition": condition.name, "cv": scheme.name, "key": found.index,
                                          "accuracy": found["mean"].to_numpy(),
                                          "n_examples": found["size"].to_numpy()}))
    columns = ["condition", "cv", "key", "accuracy", "n_examples"]
    return pd.concat(rows, ignore_index=True)[columns] if rows else pd.DataFrame(columns=columns)


#: The columns of :func:`best_keys_out_of_sample`'s table, in order.
BEST_KEY_COLUMNS = ("condition", "cv", "chosen_on", "best_group", "n_examples_chosen", "accuracy_chosen",
                    "n_elsewhere", "accuracy_elsewhere_mean", "accuracy_elsewhere_min", "accuracy_elsewhere_max",
                    "mean_over_keys_elsewhere", "optimism")


def best_keys_out_of_sample(per_key: pd.DataFrame) -> pd.DataFrame:
    """The best gait, pair and triple chosen on one collection and read on the others.

    The best of hundreds of small classifiers is high by chance alone; read
    on the collection that chose it, it is an in-sample figure. This reads
    the chosen key on every other collection, where its accuracy is out of
    sample.

    Parameters
    ----------
    per_key : DataFrame
        :func:`key_accuracies`' rows with a ``collection_seed`` column, from
        two or more collections.

    Returns
    -------
    DataFrame, columns :data:`BEST_KEY_COLUMNS`
        Per condition, scheme and collection ``chosen_on`` (its seed): the
        key with the highest accuracy there (ties to the larger, then the
        first by name), ``best_group``; ``n_examples_chosen`` and
        ``accuracy_chosen`` there (in sample); ``n_elsewhere``, the other
        collections on which that key was read, and the mean, min and max of
        its accuracy on them (NaN when none); ``mean_over_keys_elsewhere``,
        the condition's mean over keys on those collections (what a key
        taken blindly gives); ``optimism``, in-sample minus out-of-sample
        accuracy. Accuracies are fractions in [0, 1].
    """
    if per_key["collection_seed"].nunique() < 2:
        raise StudyError(None, "best keys out of sample need key accuracies of at least two collections")
    rows = []
    for (condition, cv), table in per_key.groupby(["condition", "cv"], sort=False):
        means = table.groupby("collection_seed")["accuracy"].mean()
        for chosen_on, here in table.groupby("collection_seed"):
            best = here.sort_values(["accuracy", "n_examples", "key"], ascending=[False, False, True]).iloc[0]
            others = table[(table["collection_seed"] != chosen_on) & (table["key"] == best["key"])]
            elsewhere = others["accuracy"]
            rows.append({"condition": condition, "cv": cv, "chosen_on": int(chosen_on), "best_group": best["key"],
                         "n_examples_chosen": int(best["n_examples"]), "accuracy_chosen": float(best["accuracy"]),
                         "n_elsewhere": len(elsewhere),
                         "accuracy_elsewhere_mean": float(elsewhere.mean()) if len(elsewhere) else np.nan,
                         "accuracy_elsewhere_min": float(elsewhere.min()) if len(elsewhere) else np.nan,
                         "accuracy_elsewhere_max": float(elsewhere.max()) if len(elsewhere) else np.nan,
                         "mean_over_keys_elsewhere": float(means.drop(chosen_on).mean()),
                         "optimism": float(best["accuracy"] - elsewhere.mean()) if len(elsewhere) else np.nan})
    return pd.DataFrame(rows, columns=list(BEST_KEY_COLUMNS))


def best_keys_over_collections(dataset: Dataset | str | os.PathLike[str], runs: Iterable[str] | None = None,
                               cv: str | CVScheme | Iterable[CVScheme] = "stratified", *, agent: str = "random",
                               **study: Any) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`key_accuracies` on each collection of a dataset (as :func:`collection_spread` finds them) and
    :func:`best_keys_out_of_sample` of them.

    Parameters
    ----------
    dataset, runs, agent, cv
        As :func:`collection_spread`'s.
    **study
        Passed to :func:`key_accuracies` (``n_splits``, ``seed``, ``block_epochs``, ``conditions``, ...).

    Returns
    -------
    per_key : DataFrame
        :func:`key_accuracies`' rows with a ``collection_seed`` column.
    best : DataFrame
        :func:`best_keys_out_of_sample`'s table.
    """
    dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
    parts = [key_accuracies(dataset.epochs(run=ids, derived=[EPOCH_FEATURES]), cv, **study).assign(collection_seed=s)
             for s, ids in _collections(dataset, runs, agent)]
    per_key = pd.concat(parts, ignore_index=True)
    return per_key, best_keys_out_of_sample(per_key)


#: The steps of the paper's claim "more action context tells the ground better": (longer, shorter).
CONTEXT_STEPS = (("ground|sensors+gait2", "ground|sensors+gait"), ("ground|sensors+gait3", "ground|sensors+gait2"))


def context_gains(per_collection: pd.DataFrame) -> pd.DataFrame:
    """Whether longer action context tells the ground better, over independent collections.

    For each scheme, reading (literal, epochwise) and step of :data:`CONTEXT_STEPS`, the mean accuracy
    over keys of the longer condition minus the shorter's on each collection, and a paired t interval
    over the collections (:func:`analyses.adaptation.seeds_difference`: "above" needs its 95% interval
    above 0 and at least :data:`~analyses.adaptation.MIN_SEEDS` collections, else "undecided").

    ``per_collection`` is :func:`collection_spread`'s first table. Columns: ``cv``, ``reading``,
    ``longer``, ``shorter``, ``seeds``, ``differences`` (accuracy, 0-1, per seed), ``mean``,
    ``ci_low``, ``ci_high`` and ``verdict``.
    """
    from .adaptation import seeds_difference

    accuracy = per_collection.set_index(["cv", "condition", "collection_seed"])["accuracy_mean"].sort_index()
    rows = []
    for cv in per_collection["cv"].unique():
        for reading, suffix in (("literal", ""), ("epochwise", EPOCHWISE)):
            for longer, shorter in CONTEXT_STEPS:
                if (cv, longer + suffix) not in accuracy.index.droplevel(2):
                    continue
                d = seeds_difference(accuracy.loc[(cv, longer + suffix)].dropna().to_dict(),
                                     accuracy.loc[(cv, shorter + suffix)].dropna().to_dict())
                low, high = d["ci95"] or (np.nan, np.nan)
                rows.append({"cv": cv, "reading": reading, "longer": longer + suffix, "shorter": shorter + suffix,
                             "seeds": d["seeds"], "differences": d["differences"], "mean": d["mean"],
                             "ci_low": low, "ci_high": high, "verdict": d["verdict"]})
    return pd.DataFrame(rows)


@dataclass
class OverCollections:
    """The classification study read on each collection of a dataset (the runs of one seed):
    :func:`collection_spread`'s two tables, :func:`best_keys_over_collections`' best keys and
    :func:`context_gains`."""

    per_collection: pd.DataFrame
    spread: pd.DataFrame
    best_keys: pd.DataFrame
    gains: pd.DataFrame


def over_collections(dataset: Dataset | str | os.PathLike[str], runs: Iterable[str] | None = None, *,
                     agent: str = "random", **study: Any) -> OverCollections:
    """:class:`OverCollections` of the runs (default ``agent``'s) grouped by seed, stratified folds;
    ``study`` is passed to :func:`collection_spread` and :func:`best_keys_over_collections`."""
    dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
    per_collection, spread = collection_spread(dataset, runs, "stratified", agent=agent, **study)
    _, best = best_keys_over_collections(dataset, runs, "stratified", agent=agent, **study)
    return OverCollections(per_collection, spread, best, context_gains(per_collection))


def confusion_matrices(data: Dataset | str | os.PathLike[str] | pd.DataFrame, *,
                       conditions: Iterable[str] = ("gait|sensors", "ground|sensors", "ground|sensors+gait"),
                       n_splits: int = 10, seed: int = 0) -> dict[str, pd.DataFrame]:
    """Cross-validated confusion matrices (stratified folds, as the paper's), one per single-epoch condition.

    Returns condition -> DataFrame of counts, index the true labels, columns the predicted ones.
    """
    from sklearn.metrics import confusion_matrix

    feats = _as_features(data)
    examples = sequence_examples(feats, 1)
    out = {}
    for condition in (c for c in CONDITIONS if c.name in set(conditions)):
        if condition.n_epochs != 1:
            raise StudyError(None, f"confusion matrices are for single-epoch conditions, not {condition.name}")
        y = examples[condition.target].astype(str).to_numpy()
        keep, splits = condition_splits(examples, condition, scheme=StratifiedCV(), groups=np.arange(len(y)),
                                        n_splits=n_splits, seed=seed)
        X = examples.loc[keep, (["key"] if condition.per_key else []) + list(FEATURE_NAMES)].reset_index(drop=True)
        model = PerKeyClassifier(GaussianNB(), key="key") if condition.per_key else GaussianNB()
        pred = cross_val_predict(model, X if condition.per_key else X.to_numpy(np.float64), y[keep], cv=splits)
        labels = sorted(set(y[keep]))
        out[condition.name] = pd.DataFrame(confusion_matrix(y[keep], pred, labels=labels), index=labels,
                                           columns=labels)
    return out


# -- diagnostics (beyond the paper) ---------------------------------------------------------------------------------
def mirror_pairs(gaits: Iterable[str]) -> list[tuple[str, str]]:
    """Pairs of gaits whose names differ only by ``left`` and ``right`` (``bound_left``, ``bound_right``):
    mirror images of each other, which the sensors tell apart only by the sign of a sideways signal."""
    names = set(map(str, gaits))
    return sorted((g, g.replace("left", "right")) for g in names if "left" in g and g.replace("left", "right") in names)


def gait_diagnostics(data: Dataset | str | os.PathLike[str] | pd.DataFrame, *, n_splits: int = 10,
                     seed: int = 0) -> dict[str, Any]:
    """Where the gait|sensors classifier errs: diagnostics of the gait classes, not in the paper.

    Naive Bayes on one epoch's features, stratified folds, discarded epochs
    left out, as the paper's gait|sensors condition.

    Returns
    -------
    dict
        ``accuracy``: gait|sensors over all grounds (fraction);
        ``confusion``: DataFrame of counts, true gait (index) x predicted gait;
        ``per_ground``: DataFrame, one row per ground: ``accuracy`` of a gait
        classifier trained and tested within that ground, ``chance``,
        ``n_examples``, ``n_gaits`` (gaits with at least ``n_splits``
        epochs there; the others are left out);
        ``mirrors_merged``: ``"<left>+<right>"`` -> the pooled accuracy when
        that :func:`mirror_pairs` pair counts as one gait (and ``"all pairs"``
        for every pair merged, when there are several).
    """
    feats = _as_features(data)
    examples = sequence_examples(feats, 1)
    if examples["gait"].nunique() < 2:
        raise StudyError(None, "gait diagnostics need at least two gaits")
    confusion = confusion_matrices(feats, conditions=("gait|sensors",), n_splits=n_splits, seed=seed)["gait|sensors"]
    counts = confusion.to_numpy()
    total, correct = counts.sum(), np.trace(counts)
    merged, confused_within = {}, 0
    for left, right in mirror_pairs(confusion.index):
        within = int(confusion.loc[left, right] + confusion.loc[right, left])
        merged[f"{left}+{right}"] = float((correct + within) / total)
        confused_within += within
    if len(merged) > 1:
        merged["all pairs"] = float((correct + confused_within) / total)
    rows = []
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    for ground, group in examples.groupby("ground", sort=True):
        sizes = group["gait"].value_counts()
        kept = group[group["gait"].isin(sizes.index[sizes >= n_splits])]
        y = kept["gait"].to_numpy(str)
        accuracy = float("nan")
        if len(np.unique(y)) >= 2:
            pred = cross_val_predict(GaussianNB(), kept[list(FEATURE_NAMES)].to_numpy(np.float64), y, cv=cv)
            accuracy = float((pred == y).mean())
        rows.append({"ground": ground, "accuracy": accuracy, "chance": _majority_share(y), "n_examples": len(y),
                     "n_gaits": len(np.unique(y))})
    return {"accuracy": float(correct / total), "confusion": confusion, "per_ground": pd.DataFrame(rows),
            "mirrors_merged": merged}


__all__ = ["BEST_KEY_COLUMNS", "BLOCK_NULL_COLUMNS", "CONDITIONS", "CONDITION_NAMES", "CVScheme", "CV_SCHEMES",
           "Condition", "EPOCHWISE", "EpochwiseNB", "GroupedCV", "MIN_PER_GROUND", "PER_KEY_CV", "PerKeyClassifier",
           "RESULT_COLUMNS", "OverCollections", "StratifiedCV", "StudyError", "best_keys_out_of_sample",
           "best_keys_over_collections", "CONTEXT_STEPS", "classification_study", "collection_spread", "context_gains", "condition_splits", "confusion_matrices", "cv_schemes",
           "evaluate_condition", "gait_diagnostics", "key_accuracies", "mirror_pairs", "null_block_length",
           "over_collections", "sequence_examples"]
