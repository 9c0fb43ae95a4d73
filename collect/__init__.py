"""Producers of Puppy runs: the MuJoCo simulation (robot model, gait
repertoire, ground catalog, epoch runner, agents).

Pure library code: nothing here writes files or prints. A run is a sequence
of ``EpochResult`` from ``run_epochs(PuppySim(ground, seed=...), agent, n)``.
"""

from collect.agents import Agent, FixedAgent, RandomAgent
from collect.gaits import Gait, GaitError, load_gaits
from collect.grounds import Arena, Bumps, Ground, GroundError, load_arena, load_grounds
from collect.model import PuppyModel
from collect.runner import EpochResult, PuppySim, RunConfig, rate_limit, run_epochs

__all__ = [
    "Agent", "Arena", "Bumps", "EpochResult", "FixedAgent", "Gait", "GaitError", "Ground", "GroundError",
    "PuppyModel", "PuppySim", "RandomAgent", "RunConfig", "load_arena", "load_gaits", "load_grounds",
    "rate_limit", "run_epochs",
]
