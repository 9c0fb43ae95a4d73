"""The gait-selection task's spaces: what the environment ``puppy_smc/GaitSelection-v0`` (``collect.envs``)
shows and takes, and what a learner that acts in it (:mod:`puppy_models.dqn`) sees, defined once.

An observation is the finished epoch's ten features
(:data:`puppy_models.features.FEATURE_NAMES`, in their units; or their 1-bit
levels) and the index of the gait it ran in the repertoire's order; an
action is the index of the next epoch's gait.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from .features import FEATURE_NAMES


def gait_selection_spaces(n_gaits: int, *, bits: bool = False) -> tuple[spaces.Dict, spaces.Discrete]:
    """(observation space, action space) of gait selection over ``n_gaits`` gaits: ``Dict(features=Box(-inf,
    inf, (10,), float64) or MultiBinary(10) with ``bits``, gait=Discrete(n_gaits))`` and ``Discrete(n_gaits)``."""
    features = (spaces.MultiBinary(len(FEATURE_NAMES)) if bits
                else spaces.Box(-np.inf, np.inf, (len(FEATURE_NAMES),), np.float64))
    return (spaces.Dict({"features": features, "gait": spaces.Discrete(n_gaits)}), spaces.Discrete(n_gaits))


def gait_selection_observation(features: np.ndarray, gait_index: int) -> dict[str, Any]:
    """The observation of an epoch: its features (as given: measured or 1-bit) and its gait's index."""
    return {"features": features, "gait": int(gait_index)}


__all__ = ["gait_selection_observation", "gait_selection_spaces"]
