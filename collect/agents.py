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

from puppy_data.esmc_agent import DEFAULT_CALIBRATION_EPOCHS, DEFAULT_SELECTION, EsmcLearner
from puppy_data.features import epoch_feature_vector
from puppy_data.schema import EventKind
from puppy_data.value import ValueFunction

from collect.checkpoint import decode_rng_state, encode_rng_state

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

    def checkpoint(self) -> dict:
        """The generator's state (JSON-serialisable), to resume the run."""
        return {"rng": encode_rng_state(self._rng.bit_generator.state)}

    def restore(self, checkpoint: dict, epochs: Sequence["EpochResult"] = ()) -> None:
        self._rng.bit_generator.state = decode_rng_state(checkpoint["rng"])


class FixedAgent:
    """Runs the same gait in every epoch (for tests and per-gait surveys)."""

    def __init__(self, gait: str):
        self.gait = gait

    def first_gait(self) -> str:
        return self.gait

    def next_gait(self, result: "EpochResult") -> str:
        return self.gait


class EsmcAgent:
    """The paper's adaptive agent (Sections 3.3, 3.4): learns eSMCs online and
    picks the gait with the best expected value.

    A thin adapter from the runner's epochs to
    :class:`puppy_data.esmc_agent.EsmcLearner`, which holds the model and the
    action selection (so that replaying a logged run rebuilds the very same
    model). After every epoch it computes the epoch's features and value
    from the logged channels, lets the learner observe them and decide, and
    keeps the decision for the run's DECISION event (:meth:`decision_info`).

    Parameters
    ----------
    gaits : sequence of str
        The repertoire.
    seed : int
        Seed of the learner's generator.
    value_function : ValueFunction, optional
        Default: the paper's.
    calibration_epochs, max_history, selection
        Passed to the learner.
    random_values : (float, float), optional
        The learner's ``value_range``; default the value function's bounds.
    """

    def __init__(self, gaits: Sequence[str], *, seed: int = 0, value_function: ValueFunction | None = None,
                 calibration_epochs: int = DEFAULT_CALIBRATION_EPOCHS, max_history: int = 4,
                 selection: str = DEFAULT_SELECTION, random_values: tuple[float, float] | None = None):
        self.value_function = value_function or ValueFunction()
        self.learner = EsmcLearner(
            gaits, seed=seed, max_history=max_history, calibration_epochs=calibration_epochs, selection=selection,
            value_range=self.value_function.bounds if random_values is None else random_values)
        self._decision: dict | None = None

    def first_gait(self) -> str:
        return self.learner.decide().gait

    def _observe(self, result: "EpochResult") -> float:
        value = self.value_function({**result.sensors, **result.truth})
        self.learner.observe(result.gait, epoch_feature_vector(result.sensors), value,
                             reset=result.has(EventKind.RESET), discarded=result.has(EventKind.DISCARDED))
        return value

    def next_gait(self, result: "EpochResult") -> str:
        value = self._observe(result)
        decision = self.learner.decide()
        self._decision = {"value": value, **decision.to_dict()}
        return decision.gait

    def decision_info(self) -> dict | None:
        """How the last gait was chosen: the epoch's value and the decision (JSON-serialisable)."""
        return self._decision

    def checkpoint(self) -> dict:
        """The learner's generator (JSON-serialisable); the model is rebuilt from the epochs on restore."""
        return {"rng": encode_rng_state(self.learner.rng_state)}

    def restore(self, checkpoint: dict, epochs: Sequence["EpochResult"] = ()) -> None:
        """Continue after ``epochs``, the run's epochs so far: the learner observes them again (exactly
        as it did online), then takes the generator's state from the checkpoint."""
        for result in epochs:
            self._observe(result)
        self.learner.rng_state = decode_rng_state(checkpoint["rng"])
