"""The robot's 1-bit view of its epochs, shared by the eSMC learner and the tabular baselines.

A learner consumes the robot's epochs one at a time -- gait, the ten
features (:mod:`puppy_models.features`), the value (:mod:`puppy_models.value`)
and the epoch's flags -- through :meth:`OneBitLearner.observe`, and chooses the
next gait with ``decide()``. What every such learner shares (the paper's
Section 3.2, as read in ``docs/esmc.md``):

- **Calibration.** It first walks ``calibration_epochs`` usable epochs with
  random gaits, takes each feature's median over them as its threshold
  (:class:`~puppy_models.quantizer.FeatureQuantizer`), and only then learns:
  the calibration epochs are learned first, in order, so nothing is lost.
  The thresholds stay fixed afterwards.
- **Which epochs are learned.** DISCARDED epochs and epochs without complete
  features are not learned and break the history; a RESET starts a new
  history too. Each usable epoch becomes an action-observation pair
  (:class:`~puppy_models.esmc.model.AO`: the gait and the bits of its
  features, 1 strictly above the threshold) that a subclass learns in
  :meth:`OneBitLearner._learn_pair`, told whether a break came before it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, NamedTuple, Sequence

import numpy as np
import pandas as pd

from ..features import FEATURE_NAMES
from .model import AO, EsmcError, bit_weights

if TYPE_CHECKING:
    from ..quantizer import FeatureQuantizer

#: Usable epochs walked with random gaits before the quantization thresholds
#: are fixed and learning starts (about 17 minutes of walking).
DEFAULT_CALIBRATION_EPOCHS = 500

#: The sources of an expected value that mean no experience (:attr:`Decision.source`): drawn at random,
#: and every action's while the learner calibrates.
SOURCE_RANDOM, SOURCE_CALIBRATING = "random", "calibrating"


class Decision(NamedTuple):
    """One choice of the next gait.

    Attributes
    ----------
    gait : str
        The gait chosen for the next epoch.
    best : str
        The action with the highest expected value, a-hat.
    p_best : float
        The probability a-hat was given (the eSMC agent: v(a-hat) + 1 clipped to [0, 1]).
    explored : bool
        True when another action than a-hat was drawn (or while calibrating).
    expected : dict of str to float
        Every action's expected value (unitless), or the score it was ranked by.
    source : dict of str to str
        Where each expected value came from. The eSMC learner: ``"h0"`` ..
        ``"h4"`` (the recorded mean in the context of that history length),
        ``"last"`` (the last epoch's value) or ``"random"``; every learner:
        all ``"calibrating"`` before learning starts.
    """

    gait: str
    best: str
    p_best: float
    explored: bool
    expected: dict[str, float]
    source: dict[str, str]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form (for the run's DECISION events)."""
        return {"gait": self.gait, "best": self.best, "p_best": self.p_best, "explored": self.explored,
                "expected": dict(self.expected), "source": dict(self.source)}


class OneBitLearner:
    """Calibrates, quantizes and breaks the history of a stream of epochs; subclasses learn and choose.

    Parameters
    ----------
    gaits : sequence of str
        The repertoire (the actions), in a fixed order.
    seed : int
        Seed of the generator behind every random choice.
    calibration_epochs : int, default 500
        Usable epochs with random gaits before the thresholds are fixed.

    Attributes
    ----------
    quantizer_ : FeatureQuantizer or None
        None while calibrating.
    n_observed_ : int
        Epochs observed, usable or not.
    """

    def __init__(self, gaits: Sequence[str], *, seed: int = 0,
                 calibration_epochs: int = DEFAULT_CALIBRATION_EPOCHS):
        if not gaits:
            raise EsmcError(None, "the learner needs at least one gait, got an empty repertoire")
        if len(set(gaits)) != len(gaits):
            raise EsmcError(None, f"the repertoire names a gait twice: {list(gaits)}")
        if calibration_epochs < 1:
            raise EsmcError(None, f"calibration_epochs must be >= 1, got {calibration_epochs!r}")
        self.gaits = tuple(gaits)
        self.seed = seed
        self.calibration_epochs = calibration_epochs
        self._rng = np.random.default_rng(seed)
        self.quantizer_: FeatureQuantizer | None = None
        self._weights = bit_weights(len(FEATURE_NAMES))
        self._buffer: list[tuple[str, np.ndarray, float | None, bool]] = []
        self._break = False
        self.n_observed_ = 0

    @property
    def calibrated(self) -> bool:
        return self.quantizer_ is not None

    @property
    def rng_state(self) -> dict[str, Any]:
        """The state of the generator behind the choices (JSON-serialisable), to resume a run."""
        return self._rng.bit_generator.state

    @rng_state.setter
    def rng_state(self, state: dict[str, Any]) -> None:
        self._rng.bit_generator.state = state

    def observe(self, gait: str, features: Sequence[float] | np.ndarray, value: float | None, *,
                reset: bool = False, discarded: bool = False) -> None:
        """Learn from one finished epoch.

        Parameters
        ----------
        gait : str
            The gait the epoch ran.
        features : array of shape (10,)
            Its features, in the order and units of :data:`FEATURE_NAMES`.
        value : float or None
            Its value v (unitless); None or NaN for none.
        reset, discarded : bool
            The epoch's RESET and DISCARDED flags.
        """
        self.n_observed_ += 1
        x = np.asarray(features, dtype=np.float64)
        if x.shape != (len(FEATURE_NAMES),):
            raise EsmcError(None, f"expected {len(FEATURE_NAMES)} features, got shape {x.shape}")
        if reset:
            self._break = True
        if discarded or not np.isfinite(x).all():
            self._break = True
            return
        v = None if value is None or not math.isfinite(value) else float(value)
        entry = (str(gait), x, v, self._break)
        self._break = False
        if self.quantizer_ is not None:
            self._learn(*entry)
            return
        self._buffer.append(entry)
        if len(self._buffer) >= self.calibration_epochs:
            from ..quantizer import FeatureQuantizer  # scikit-learn: only once calibration ends

            self.quantizer_ = FeatureQuantizer().fit(pd.DataFrame([e[1] for e in self._buffer],
                                                                  columns=list(FEATURE_NAMES)))
            for buffered in self._buffer:
                self._learn(*buffered)
            self._buffer = []

    def _learn(self, gait: str, x: np.ndarray, value: float | None, break_before: bool) -> None:
        # FeatureQuantizer.transform's rule (1 strictly above the threshold),
        # without its input validation: this runs once per epoch, online.
        bits = int((x > self.quantizer_.thresholds_).astype(np.int64) @ self._weights)
        self._learn_pair(AO(gait, bits), value, break_before)

    def _learn_pair(self, ao: AO, value: float | None, break_before: bool) -> None:
        """Learn one usable epoch's pair and value (None for none); ``break_before``: a break came before it."""
        raise NotImplementedError

    def _calibrating_decision(self) -> Decision:
        """A uniformly random gait, as while calibrating (one draw of the generator)."""
        gait = self.gaits[int(self._rng.integers(len(self.gaits)))]
        return Decision(gait, gait, 0.0, True, dict.fromkeys(self.gaits, 0.0),
                        dict.fromkeys(self.gaits, SOURCE_CALIBRATING))


__all__ = ["DEFAULT_CALIBRATION_EPOCHS", "Decision", "OneBitLearner", "SOURCE_CALIBRATING", "SOURCE_RANDOM"]
