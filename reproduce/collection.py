"""The collection steps of the reproduction: which agents walk which grounds, for how long.

Each step is a :class:`CollectionStep`: an agent of ``collect.agents.AGENTS``
with its options, run on every ground of the catalog (or on the mixed arena)
for the number of epochs a key of the scale names. The steps build the same
``SimRunSpec`` as ``puppy collect sim`` with the same flags, so the runs,
their ids and their reuse are those of the command line.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from collect.collector import SimRunSpec, collect_sim
from collect.grounds import load_grounds
from puppy_models.esmc import DEFAULT_SELECTION, SELECTIONS
from puppy_models.value import DEFAULT_IRREGULARITY_READING, IRREGULARITY_READINGS

RANDOM_AGENT = "random"
ESMC_AGENT = "esmc"
#: The learning baselines beyond the paper, each as long as the eSMC runs.
BASELINE_AGENTS = ("qlearning", "ucb")
#: The mixed arena of the reproduction: the one whose tiles the robot crosses most often (5-m tiles).
ARENA = "checkerboard"


@dataclass(frozen=True)
class CollectionStep:
    """One agent on every ground (or on :data:`ARENA`) for ``scale[epochs]`` epochs per ground."""

    agent: str
    epochs: str  #: the scale's key of the epochs per ground
    options: dict[str, Any] = field(default_factory=dict)  #: the agent's options, as --option gives them
    irregularity: str = DEFAULT_IRREGULARITY_READING
    calibrated: bool = False  #: the agent takes the scale's calibration_epochs
    arena: bool = False

    def specs(self, scale: dict[str, int], seed: int) -> list[SimRunSpec]:
        options = {**self.options, **({"calibration_epochs": scale["calibration_epochs"]} if self.calibrated else {})}
        grounds = [ARENA] if self.arena else list(load_grounds())
        return [SimRunSpec(g, scale[self.epochs], seed, self.agent, options=options,
                           irregularity_reading=self.irregularity) for g in grounds]

    def describe(self, scale: dict[str, int]) -> str:
        what = ", ".join([f"{k} {v}" for k, v in self.options.items() if k != "recognizer"]
                         + ([] if self.irregularity == DEFAULT_IRREGULARITY_READING else [self.irregularity]))
        where = ARENA if self.arena else "each ground"
        return f"{self.agent}{f' ({what})' if what else ''}: {scale[self.epochs]} epochs on {where}"


def esmc_step(selection: str, irregularity: str = DEFAULT_IRREGULARITY_READING) -> CollectionStep:
    return CollectionStep(ESMC_AGENT, "esmc_epochs", {"selection": selection}, irregularity, calibrated=True)


#: The eSMC agent's closed loops: both action selections under the value's default reading of the
#: irregularity, the default selection under the other (three closed loops per ground).
CLOSED_LOOPS = tuple([esmc_step(s) for s in SELECTIONS]
                     + [esmc_step(DEFAULT_SELECTION, r) for r in IRREGULARITY_READINGS
                        if r != DEFAULT_IRREGULARITY_READING])
RANDOM_STEP = CollectionStep(RANDOM_AGENT, "random_epochs")
BASELINE_STEPS = tuple(CollectionStep(a, "esmc_epochs", calibrated=True) for a in BASELINE_AGENTS)


def arena_steps(recognizer_file: Path) -> tuple[CollectionStep, ...]:
    """Random gaits on the arena, then the paper's and the ground-aware eSMC agent (with ``recognizer_file``)."""
    return (CollectionStep(RANDOM_AGENT, "arena_random_epochs", arena=True),
            CollectionStep(ESMC_AGENT, "arena_esmc_epochs", calibrated=True, arena=True),
            CollectionStep("esmc-aware", "arena_esmc_epochs", {"recognizer": str(recognizer_file.resolve())},
                           calibrated=True, arena=True))


def collect_steps(data: Path, steps: tuple[CollectionStep, ...], scale: dict[str, int], seeds: range, *,
                  progress: bool, say: Callable[[str], None]) -> list[tuple[str, bool]]:
    """Collect every step for every seed into the dataset ``data``, the scale's jobs at a time; (run id,
    added) per run, reused runs left as they are."""
    specs = []
    for step in steps:
        say(f"      {step.describe(scale)}" + (f", seeds {seeds[0]}-{seeds[-1]}" if len(seeds) > 1 else ""))
        specs += [spec for seed in seeds for spec in step.specs(scale, seed)]
    return collect_sim(data, specs, jobs=scale["jobs"], progress=progress)
