"""Agents: what chooses the gait of the next epoch.

An agent is any object with

- ``first_gait() -> str``: the gait of the run's first epoch, and
- ``next_gait(result: EpochResult) -> str``: called at the end of every
  epoch with that epoch's result; returns the gait of the next epoch.

The runner may override the choice (the wall reflex); the result of the next
epoch then carries a ``REFLEX`` event and the gait actually run. An agent
owns its random state, seeded at construction, so a run is reproducible.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, Sequence

import numpy as np

if TYPE_CHECKING:
    from collect.runner import EpochResult


class Agent(Protocol):
    """Chooses gaits, one per epoch."""

    def first_gait(self) -> str: ...

    def next_gait(self, result: "EpochResult") -> str: ...


class RandomAgent:
    """Picks every gait uniformly at random from ``gaits`` (the paper's data
    collection, Section 4.1), with its own seeded generator.

    Parameters
    ----------
    gaits : sequence of str
        The repertoire to choose from.
    seed : int
        Seed of the agent's generator (independent of the simulator's seed).
    """

    def __init__(self, gaits: Sequence[str], *, seed: int = 0):
        if not gaits:
            raise ValueError("RandomAgent needs at least one gait, got an empty repertoire")
        self.gaits = tuple(gaits)
        self.seed = seed
        self._rng = np.random.default_rng(seed)

    def first_gait(self) -> str:
        return self.gaits[int(self._rng.integers(len(self.gaits)))]

    def next_gait(self, result: "EpochResult") -> str:
        return self.gaits[int(self._rng.integers(len(self.gaits)))]


class FixedAgent:
    """Runs the same gait in every epoch (for tests and per-gait surveys)."""

    def __init__(self, gait: str):
        self.gait = gait

    def first_gait(self) -> str:
        return self.gait

    def next_gait(self, result: "EpochResult") -> str:
        return self.gait
