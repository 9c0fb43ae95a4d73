"""Two-level quantization of the features for the eSMC model (the paper's Section 3.2).

A scikit-learn transformer, kept apart from :mod:`puppy_models.features` so
that computing features does not import scikit-learn (a second of every
collector worker's start-up).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.utils.validation import check_is_fitted, validate_data

from puppy_data.errors import DatasetError

from .features import EPOCH_FEATURES, FEATURE_NAMES, FEATURES_VERSION, usable_epochs

if TYPE_CHECKING:
    from puppy_data.dataset import Dataset


class FeatureQuantizer(TransformerMixin, BaseEstimator):
    """Two-level quantization of each feature, for the eSMC model.

    A value becomes 1 when it is strictly above its feature's threshold, else 0.

    Parameters
    ----------
    quantile : float, default 0.5
        The threshold of each feature is this quantile of the values it is
        fitted on (0.5: the median, so that both levels are about equally
        frequent, the most informative split of one bit).

    Attributes
    ----------
    thresholds_ : ndarray of shape (n_features,)
        The learned thresholds, in the features' units.
    n_features_in_ : int
    feature_names_in_ : ndarray of str, shape (n_features,)
        Set when fitted on a DataFrame.
    """

    def __init__(self, *, quantile: float = 0.5):
        self.quantile = quantile

    def fit(self, X, y=None):
        """Learn the thresholds from X of shape (n_epochs, n_features); NaN rows are ignored."""
        if not 0.0 < self.quantile < 1.0:
            raise ValueError(f"quantile must lie strictly between 0 and 1, got {self.quantile!r}")
        X = validate_data(self, X, ensure_all_finite="allow-nan", reset=True)
        finite = np.isfinite(X).all(axis=1)
        if not finite.any():
            raise ValueError(f"no row of X of shape {X.shape} is free of NaN: cannot fit thresholds")
        self.thresholds_ = np.quantile(X[finite], self.quantile, axis=0)
        return self

    def transform(self, X):
        """Levels 0/1 (int8) of shape (n_epochs, n_features)."""
        check_is_fitted(self, "thresholds_")
        X = validate_data(self, X, ensure_all_finite="allow-nan", reset=False)
        return (X > self.thresholds_).astype(np.int8)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = True  # NaN rows (epochs without complete features) are left out of the fit
        tags.transformer_tags.preserves_dtype = []  # levels are int8 whatever the input's dtype
        return tags

    def get_feature_names_out(self, input_features=None):
        check_is_fitted(self, "thresholds_")
        names = getattr(self, "feature_names_in_", None)
        if input_features is not None:
            names = np.asarray(input_features, dtype=object)
        if names is None:
            names = np.array([f"x{i}" for i in range(self.n_features_in_)], dtype=object)
        return np.asarray([f"{n}_level" for n in names], dtype=object)

    @classmethod
    def from_thresholds(cls, thresholds: Mapping[str, float], names: Sequence[str] = FEATURE_NAMES, *,
                        quantile: float = 0.5) -> FeatureQuantizer:
        """A quantizer fitted before: the ``thresholds`` of the features ``names``, by name."""
        quantizer = cls(quantile=quantile)
        quantizer.thresholds_ = np.array([thresholds[n] for n in names], dtype=np.float64)
        quantizer.n_features_in_ = len(names)
        quantizer.feature_names_in_ = np.array(names, dtype=object)
        return quantizer


def dataset_quantizer(dataset: Dataset, *, quantile: float = 0.5) -> FeatureQuantizer:
    """The features' quantizer fitted on a dataset, and stored with it (``derived/thresholds.json``).

    The threshold of each feature is its ``quantile`` (the median) over all
    epochs of all runs that are usable (:func:`~puppy_models.features.usable_epochs`).
    The thresholds are refitted when the dataset's runs, the features' version
    or the quantile differ from those they were fitted with.

    Raises
    ------
    DatasetError
        If no epoch is left to fit on.
    """
    def fit() -> dict:
        feats = dataset.epochs(derived=[EPOCH_FEATURES])
        kept = feats.loc[usable_epochs(feats), list(FEATURE_NAMES)]
        if kept.empty:
            raise DatasetError(dataset.path, "no epoch that is not discarded and has complete features: "
                                             "cannot fit the quantization thresholds")
        fitted = FeatureQuantizer(quantile=quantile).fit(kept)
        return {"n_epochs": len(kept), "thresholds": dict(zip(FEATURE_NAMES, map(float, fitted.thresholds_)))}

    def complete(record: dict) -> bool:
        thresholds = record.get("thresholds")
        return isinstance(thresholds, dict) and all(isinstance(thresholds.get(n), float) for n in FEATURE_NAMES)

    record = dataset.cached_record("thresholds", {"features_version": FEATURES_VERSION, "quantile": quantile}, fit,
                                   valid=complete)
    return FeatureQuantizer.from_thresholds(record["thresholds"], quantile=quantile)


__all__ = ["FeatureQuantizer", "dataset_quantizer"]
