"""Action-observation pairs and contexts: the vocabulary of the eSMC model and of its file format.

A pair :class:`AO` is an epoch's gait and its quantized features packed into
one int (feature i as bit i, in the order of
:data:`puppy_models.features.FEATURE_NAMES`); a context is a tuple of pairs,
oldest first. :class:`EsmcError` is the one error of the eSMC package; it is
defined here, in the package's lowest module, so that the model
(:mod:`.model`) and its file format (:mod:`.modelfile`) both raise it without
importing each other.
"""

from __future__ import annotations

import numbers
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from puppy_data.errors import PuppyError


class EsmcError(PuppyError, ValueError):
    """An eSMC model file cannot be read, or what the model or its learner is given breaks its contract.

    Also a :class:`ValueError`, so that code written against scikit-learn's
    habit of raising ``ValueError`` on bad input catches it too.
    """


class AO(NamedTuple):
    """One action-observation pair ao(t): the epoch's gait and its quantized features.

    Attributes
    ----------
    gait : str
        The action: the gait run during the epoch.
    bits : int
        The observation: feature i's level (0 or 1) is bit i (value ``2**i``).
    """

    gait: str
    bits: int

    @classmethod
    def from_levels(cls, gait: str, levels: Sequence[int] | np.ndarray) -> AO:
        """The pair of ``gait`` and the levels (0/1) of shape (n_features,)."""
        return cls(gait, pack_bits(levels))

    def levels(self, n_features: int = 10) -> np.ndarray:
        """The feature levels as an int8 array of shape (n_features,)."""
        return unpack_bits(self.bits, n_features)


def bit_weights(n_features: int) -> np.ndarray:
    """2^i for feature i, int64 of shape (n_features,): levels @ bit_weights(n) packs them, feature i as bit i."""
    return np.int64(1) << np.arange(n_features, dtype=np.int64)


def pack_bits(levels: Sequence[int] | np.ndarray) -> int:
    """Pack feature levels of shape (n_features,) into one int, feature i as bit i."""
    arr = np.asarray(levels)
    if arr.ndim != 1:
        raise EsmcError(None, f"expected feature levels of shape (n_features,), got shape {arr.shape}")
    return ao_pairs([""], arr[None, :])[0].bits


def unpack_bits(bits: int, n_features: int = 10) -> np.ndarray:
    """The levels (int8, shape (n_features,)) packed in ``bits`` by :func:`pack_bits`."""
    return ((int(bits) >> np.arange(n_features)) & 1).astype(np.int8)


def ao_pairs(gaits: Sequence[str], levels: np.ndarray | Sequence[Sequence[int]]) -> list[AO]:
    """The pairs of a run: gaits of shape (n_epochs,), levels of shape (n_epochs, n_features).

    ``levels`` is what :meth:`puppy_models.quantizer.FeatureQuantizer.transform`
    returns: 0/1, one column per feature in the order of ``FEATURE_NAMES``.
    """
    lv = np.asarray(levels)
    if lv.ndim != 2:
        raise EsmcError(None, f"expected levels of shape (n_epochs, n_features), got shape {lv.shape}; "
                        "for one epoch use AO.from_levels")
    if len(gaits) != lv.shape[0]:
        raise EsmcError(None, f"got {len(gaits)} gaits but {lv.shape[0]} rows of levels")
    if lv.shape[1] > 62:
        raise EsmcError(None, f"at most 62 features can be packed into one int, got {lv.shape[1]}")
    if lv.size and not np.isin(lv, (0, 1)).all():
        raise EsmcError(None, f"feature levels must be 0 or 1, got {np.unique(lv).tolist()}")
    packed = lv.astype(np.int64) @ bit_weights(lv.shape[1])
    return [AO(str(g), int(b)) for g, b in zip(gaits, packed.tolist())]


Context = tuple[AO, ...]


def context_of(history: Sequence[AO], h: int) -> Context:
    """c^h(t): the last h + 1 pairs of ``history`` (oldest first, its last pair is ao(t))."""
    return tuple(history[len(history) - h - 1:])


def check_pair(ao: Any, n_features: int) -> AO:
    """``ao`` as an :class:`AO` of plain str and int whose bits fit ``n_features``; :class:`EsmcError` if not."""
    if type(ao) is AO and type(ao.gait) is str and type(ao.bits) is int and ao.gait:
        # The agent's per-epoch path: only the range is left to check.
        if 0 <= ao.bits < (1 << n_features):
            return ao
    try:
        gait, bits = ao
    except (TypeError, ValueError):
        raise EsmcError(None, f"expected an action-observation pair (gait, bits), got {ao!r}") from None
    if not isinstance(gait, str) or not gait:
        raise EsmcError(None, f"the gait of a pair must be a non-empty str, got {gait!r}")
    if isinstance(bits, (bool, np.bool_)) or not isinstance(bits, numbers.Integral):
        raise EsmcError(None, f"the bits of a pair must be an int (features packed with pack_bits), got {bits!r}")
    bits = int(bits)
    if not 0 <= bits < (1 << n_features):
        raise EsmcError(None, f"bits {bits} do not fit n_features={n_features} "
                        f"(expected 0 <= bits < {1 << n_features})")
    # Plain str and int, so that numpy scalars from a table hash, compare and serialise like the rest.
    return ao if type(ao) is AO and type(gait) is str and type(ao.bits) is int else AO(str(gait), bits)


__all__ = ["AO", "Context", "EsmcError", "ao_pairs", "bit_weights", "check_pair", "context_of", "pack_bits",
           "unpack_bits"]
