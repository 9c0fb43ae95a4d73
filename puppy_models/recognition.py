"""Recognising the ground while walking: a hidden Markov model over grounds with eSMC likelihoods.

Beyond the paper, whose ground discrimination is an offline study of single
grounds: here the robot walks across patches of grounds (a mixed arena) and
after every epoch holds a posterior over the grounds it may be on, from its
own action-observation pairs.

- **Models.** One :class:`~puppy_models.esmc.EsmcModel` per ground, learned
  from epochs labelled with their ground (``ground_under``) that did not
  cross an edge, each stretch of a run its own history, the pairs quantized
  at one set of label-free thresholds
  (:class:`~puppy_models.quantizer.FeatureQuantizer`).
- **Emission.** The likelihood of epoch t's pair under ground g's model given
  the pairs before it (at most H), smoothed
  (:class:`~puppy_models.esmc.smoothed.SmoothedEsmc`).
- **Persistence prior.** The ground stays with probability 1 - ``switch_rate``
  and moves to each other ground with ``switch_rate / (G - 1)``.
- **Forward filter.** b_t(g) is proportional to e_g(t) * sum over g' of
  T(g' -> g) b_{t-1}(g'), from a uniform belief. Discarded epochs and those
  without complete features move it through the prior only and, like a
  RESET, break the history.

``docs/recognition.md`` ("The recogniser") explains each part, and its
"Recogniser file format" section the JSON file :meth:`GroundRecognizer.save` writes.
"""

from __future__ import annotations

import gzip
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import orjson
import pandas as pd

from puppy_data import libm
from puppy_data.tempfiles import atomic_write

from .esmc.model import AO, EsmcError, EsmcModel, bit_weights
from .esmc.smoothed import DEFAULT_ALPHA, SmoothedEsmc
from .features import FEATURE_NAMES, usable_epochs

#: Probability per epoch that the ground changes, the persistence prior's
#: default: one change in 100 epochs (200 s). The choice is ours, made before
#: measuring: the random-gait robot crossed an edge every 44 epochs on the
#: checkerboard's 5-m tiles and every 185 on the quadrants (docs/recognition.md).
DEFAULT_SWITCH_RATE = 0.01

FORMAT_NAME = "puppy-ground-recognizer"
FORMAT_VERSION = 1

#: The columns :meth:`GroundRecognizer.fit` and :meth:`GroundRecognizer.predict_proba` read.
EPOCH_COLUMNS = ("run_id", "epoch", "gait", "reset", "discarded", *FEATURE_NAMES)


class GroundRecognizer:
    """Posterior over the grounds after every epoch (see the module docstring).

    Parameters
    ----------
    switch_rate : float, default 0.01
        Probability per epoch that the ground changes (0 <= s < 1).
    max_history : int, default 4
        H of the per-ground eSMC models (contexts of up to H + 1 epochs).
    alpha : float, default 10
        The likelihood's smoothing weight.

    Attributes
    ----------
    grounds_ : list of str
        The grounds, sorted; the columns of :meth:`predict_proba`.
    gaits_ : list of str
        The gaits of the training epochs.
    quantizer_ : FeatureQuantizer
    models_ : dict of str to EsmcModel
    trained_on_ : dict
        Run ids and epochs per ground the models learned from.
    """

    def __init__(self, *, switch_rate: float = DEFAULT_SWITCH_RATE, max_history: int = 4,
                 alpha: float = DEFAULT_ALPHA):
        self.switch_rate = switch_rate
        self.max_history = max_history
        self.alpha = alpha

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        return {"switch_rate": self.switch_rate, "max_history": self.max_history, "alpha": self.alpha}

    def _check_params(self) -> None:
        if not (isinstance(self.switch_rate, (int, float)) and 0 <= self.switch_rate < 1):
            raise EsmcError(None, f"switch_rate must lie in [0, 1), got {self.switch_rate!r}")
        if not (isinstance(self.alpha, (int, float)) and self.alpha > 0):
            raise EsmcError(None, f"alpha must be > 0, got {self.alpha!r}")

    # -- learning -------------------------------------------------------------------

    def fit(self, epochs: pd.DataFrame) -> GroundRecognizer:
        """Learn the per-ground models from labelled epochs.

        ``epochs``: one row per epoch with :data:`EPOCH_COLUMNS` and the label,
        ``ground_under`` (else ``ground``); rows with ``ground_changed`` are
        left out, as are unusable ones, and each left-out row, reset, new run
        or change of label starts a new history.
        """
        from .quantizer import FeatureQuantizer

        self._check_params()
        f, keep, labels = _training_table(epochs)
        if not keep.any():
            raise EsmcError(None, "no usable epoch to learn the grounds from")
        run = pd.factorize(f["run_id"])[0]
        epoch = f["epoch"].to_numpy(np.int64)
        # A new stretch: a new run, a gap (left-out rows), a reset or another label.
        starts = np.ones(len(f), dtype=bool)
        starts[1:] = (run[1:] != run[:-1]) | (epoch[1:] != epoch[:-1] + 1) | (labels[1:] != labels[:-1]) \
            | ~keep[:-1]
        starts |= f["reset"].to_numpy(bool)
        kept = f.loc[keep]
        self.quantizer_ = FeatureQuantizer().fit(kept[list(FEATURE_NAMES)])
        self.gaits_ = sorted(kept["gait"].astype(str).unique())
        self.grounds_ = sorted(set(labels[keep]))
        if len(self.grounds_) < 2:
            raise EsmcError(None, f"the training epochs walked {len(self.grounds_)} ground(s): "
                                  "recognition needs at least two")
        aos = self._pairs(kept["gait"].astype(str).tolist(), kept[list(FEATURE_NAMES)].to_numpy(np.float64))
        rows = np.flatnonzero(keep)
        self.models_ = {}
        for ground in self.grounds_:
            mine = labels[rows] == ground
            self.models_[ground] = EsmcModel(max_history=self.max_history).fit(
                [a for a, m in zip(aos, mine) if m], breaks=starts[rows[mine]])
        self.trained_on_ = {"runs": sorted(f["run_id"].astype(str).unique()),
                            "epochs_per_ground": {g: int((labels[rows] == g).sum()) for g in self.grounds_}}
        self._smoothed = None
        return self

    def _pairs(self, gaits: Sequence[str], features: np.ndarray) -> list[AO]:
        bits = (features > self.quantizer_.thresholds_).astype(np.int64) @ bit_weights(len(FEATURE_NAMES))
        return [AO(g, int(b)) for g, b in zip(gaits, bits)]

    @property
    def smoothed_(self) -> list[SmoothedEsmc]:
        """The models as smoothed likelihoods, in the order of :attr:`grounds_`."""
        if getattr(self, "_smoothed", None) is None:
            n_pairs = len(self.gaits_) * 2 ** len(FEATURE_NAMES)
            self._smoothed = [SmoothedEsmc(self.models_[g], n_pairs, self.alpha) for g in self.grounds_]
        return self._smoothed

    # -- recognising ------------------------------------------------------------------

    def filter(self) -> GroundFilter:
        """A fresh online filter (uniform belief, no history)."""
        if not hasattr(self, "models_"):
            raise EsmcError(None, "the recognizer is not fitted: call fit() or load() first")
        return GroundFilter(self)

    def predict_proba(self, epochs: pd.DataFrame) -> np.ndarray:
        """The filter's posterior after each epoch, shape (n_rows, n_grounds), rows as given.

        Each run (``run_id``) is filtered on its own, in epoch order, from a
        uniform belief; the posterior of a row uses that epoch and the ones
        before it only.
        """
        return self.filter_epochs(epochs)[0]

    def filter_epochs(self, epochs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """The posterior after each epoch (as :meth:`predict_proba`) and each epoch's emission, rows as given.

        The emission, shape (n_rows, n_grounds), is the natural log of the
        likelihood of the epoch's pair under each ground's model given the
        pairs before it in its run (:attr:`GroundFilter.log_likelihood_`):
        the evidence the filter weighs against its prior; NaN for an epoch
        without evidence (discarded or with incomplete features).
        """
        _check_columns(epochs, EPOCH_COLUMNS)
        out = np.empty((len(epochs), len(self.grounds_)))
        log_lik = np.empty_like(out)
        features = epochs[list(FEATURE_NAMES)].to_numpy(np.float64)
        gaits = epochs["gait"].astype(str).to_numpy()
        reset, discarded = epochs["reset"].to_numpy(bool), epochs["discarded"].to_numpy(bool)
        for _, index in epochs.groupby("run_id", sort=False).indices.items():
            index = index[np.argsort(epochs["epoch"].to_numpy()[index], kind="stable")]
            tracker = self.filter()
            for i in index:
                out[i] = tracker.observe(gaits[i], features[i], reset=bool(reset[i]), discarded=bool(discarded[i]))
                log_lik[i] = tracker.log_likelihood_
        return out, log_lik

    def predict(self, epochs: pd.DataFrame) -> np.ndarray:
        """The most probable ground after each epoch (see :meth:`predict_proba`)."""
        return np.asarray(self.grounds_, dtype=object)[self.predict_proba(epochs).argmax(axis=1)]

    # -- files ----------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, "params": self.get_params(),
                "grounds": list(self.grounds_), "gaits": list(self.gaits_),
                "thresholds": dict(zip(FEATURE_NAMES, map(float, self.quantizer_.thresholds_))),
                "models": {g: self.models_[g].to_dict() for g in self.grounds_},
                "trained_on": self.trained_on_}

    @classmethod
    def from_dict(cls, doc: Any, path: str | os.PathLike[str] | None = None) -> GroundRecognizer:
        """The recognizer of a :meth:`to_dict` document; :class:`EsmcError` naming ``path`` if it is not one."""
        from .quantizer import FeatureQuantizer

        if not isinstance(doc, dict) or doc.get("format") != FORMAT_NAME:
            raise EsmcError(path, f"is not a ground recognizer file (format {FORMAT_NAME!r})")
        if doc.get("format_version") != FORMAT_VERSION:
            raise EsmcError(path, f"recognizer format version {doc.get('format_version')!r}: this software reads "
                                  f"{FORMAT_VERSION}")
        try:
            rec = cls(**doc["params"])
            rec._check_params()
            rec.grounds_ = [str(g) for g in doc["grounds"]]
            rec.gaits_ = [str(g) for g in doc["gaits"]]
            rec.quantizer_ = FeatureQuantizer.from_thresholds({k: float(v) for k, v in doc["thresholds"].items()})
            rec.models_ = {g: EsmcModel.from_dict(doc["models"][g], path) for g in rec.grounds_}
            rec.trained_on_ = dict(doc.get("trained_on", {}))
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, EsmcError):
                raise
            raise EsmcError(path, f"broken recognizer file: {type(err).__name__}: {err}") from err
        rec._smoothed = None
        return rec

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the recognizer (atomically; gzip when ``path`` ends in ``.gz``)."""
        path = Path(path)
        data = orjson.dumps(self.to_dict())
        if path.suffix == ".gz":
            data = gzip.compress(data, mtime=0)
        with atomic_write(path) as fh:
            fh.write(data)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GroundRecognizer:
        """Read a file :meth:`save` wrote."""
        try:
            data = Path(path).read_bytes()
            if data[:2] == b"\x1f\x8b":
                data = gzip.decompress(data)
            doc = orjson.loads(data)
        except OSError as err:
            raise EsmcError(path, f"cannot read: {getattr(err, 'strerror', None) or err}") from err
        except (orjson.JSONDecodeError, gzip.BadGzipFile, EOFError) as err:
            raise EsmcError(path, f"is not a ground recognizer file: {err}") from err
        return cls.from_dict(doc, path)


class GroundFilter:
    """The recognizer's forward filter, online: :meth:`observe` after every epoch.

    Attributes
    ----------
    posterior_ : ndarray of shape (n_grounds,)
        The belief after the last epoch, over the recognizer's ``grounds_``.
    history_ : tuple of AO
        The pairs since the last break (at most H + 1).
    log_likelihood_ : ndarray of shape (n_grounds,)
        The last epoch's emission: the natural log of its pair's likelihood
        under each ground's model given :attr:`history_` before it; NaN when
        the epoch gave no evidence (discarded or incomplete features).
    """

    def __init__(self, recognizer: GroundRecognizer):
        self.recognizer = recognizer
        n = len(recognizer.grounds_)
        s = recognizer.switch_rate
        self._log_transition = libm.log(np.where(np.eye(n, dtype=bool), 1.0 - s, s / (n - 1)) + 1e-300)
        self.posterior_ = np.full(n, 1.0 / n)
        self.history_: tuple[AO, ...] = ()
        self.log_likelihood_ = np.full(n, np.nan)

    @property
    def ground(self) -> str:
        """The most probable ground now (the first of equal ones)."""
        return self.recognizer.grounds_[int(np.argmax(self.posterior_))]

    def observe(self, gait: str, features: Sequence[float] | np.ndarray, *, reset: bool = False,
                discarded: bool = False) -> np.ndarray:
        """Update the belief with one finished epoch (its gait, its ten features, its flags); return it."""
        x = np.asarray(features, dtype=np.float64)
        log_prior = _logsumexp(libm.log(self.posterior_ + 1e-300)[:, None] + self._log_transition, axis=0)
        if reset:
            self.history_ = ()
        if discarded or not np.isfinite(x).all():
            self.history_ = ()
            self.log_likelihood_ = np.full(len(self.posterior_), np.nan)
            self.posterior_ = libm.exp(log_prior - _logsumexp(log_prior))
            return self.posterior_.copy()
        (ao,) = self.recognizer._pairs([str(gait)], x[None])
        log_lik = np.array([m.log_prob(ao, self.history_) for m in self.recognizer.smoothed_])
        self.log_likelihood_ = log_lik
        log_post = log_prior + log_lik
        self.posterior_ = libm.exp(log_post - _logsumexp(log_post))
        self.history_ = (*self.history_, ao)[-(self.recognizer.max_history + 1):]
        return self.posterior_.copy()


def training_epochs(epochs: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray]:
    """The rows :meth:`GroundRecognizer.fit` learns from and their grounds, in run and epoch order.

    The usable rows of ``epochs`` that did not cross an edge, and their label
    (``ground_under``, else ``ground``), as strings. A baseline trained on
    these sees the recogniser's own training epochs.
    """
    f, keep, labels = _training_table(epochs)
    return f.loc[keep].reset_index(drop=True), labels[keep]


def _training_table(epochs: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """``epochs`` in run and epoch order, which of its rows a fit keeps, and every row's label."""
    label = "ground_under" if "ground_under" in epochs else "ground"
    _check_columns(epochs, (*EPOCH_COLUMNS, label))
    f = epochs.sort_values(["run_id", "epoch"], kind="stable").reset_index(drop=True)
    keep = usable_epochs(f)
    if "ground_changed" in f:
        keep &= ~f["ground_changed"].to_numpy(bool)
    return f, keep, f[label].astype(str).to_numpy()


def forward_filter(log_likelihood: np.ndarray, switch_rate: float) -> np.ndarray:
    """The persistence prior's forward filter over one run's emissions, from a uniform belief.

    ``log_likelihood``: shape (n_epochs, n_grounds), the run's epochs in
    order, natural logs of any per-ground likelihood (a row may be shifted
    by a constant); a row with a NaN is an epoch without evidence, which
    moves the belief through the prior only. Returns the posterior after
    each epoch, shape (n_epochs, n_grounds). With the recogniser's own
    emissions (:meth:`GroundRecognizer.filter_epochs`) it gives
    :meth:`GroundRecognizer.predict_proba`, operation for operation as
    :class:`GroundFilter` does; other emissions (a baseline's) go through
    the same hidden Markov model.
    """
    log_likelihood = np.asarray(log_likelihood, dtype=np.float64)
    n_epochs, n = log_likelihood.shape
    if not 0 <= switch_rate < 1:
        raise EsmcError(None, f"switch_rate must lie in [0, 1), got {switch_rate!r}")
    log_transition = libm.log(np.where(np.eye(n, dtype=bool), 1.0 - switch_rate, switch_rate / (n - 1)) + 1e-300)
    posterior = np.full(n, 1.0 / n)
    out = np.empty((n_epochs, n))
    for t in range(n_epochs):
        log_prior = _logsumexp(libm.log(posterior + 1e-300)[:, None] + log_transition, axis=0)
        log_post = log_prior if np.isnan(log_likelihood[t]).any() else log_prior + log_likelihood[t]
        posterior = libm.exp(log_post - _logsumexp(log_post))
        out[t] = posterior
    return out


def _logsumexp(a: np.ndarray, axis: int | None = None) -> np.ndarray:
    top = np.max(a, axis=axis, keepdims=True)
    out = top + libm.log(np.sum(libm.exp(a - top), axis=axis, keepdims=True))
    return out.squeeze() if axis is None else np.squeeze(out, axis=axis)


def _check_columns(epochs: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in epochs]
    if missing:
        raise EsmcError(None, f"the epochs lack the columns {missing}")


__all__ = ["DEFAULT_SWITCH_RATE", "EPOCH_COLUMNS", "GroundFilter", "GroundRecognizer", "forward_filter",
           "training_epochs"]
