"""Producers of Puppy runs: the MuJoCo simulation (robot model, gait
repertoire, ground catalog, epoch runner, agents).

Pure library code: nothing here writes files or prints. A run is a sequence
of ``EpochResult`` from ``run_epochs(PuppySim(ground, seed=...), agent, n)``.
"""

import os

# MuJoCo picks its OpenGL backend when it is imported. With no display,
# offscreen rendering (puppy render) needs OSMesa; choose it unless the user
# chose another backend.
if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "osmesa"
    os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

from collect.agents import Agent, FixedAgent, RandomAgent  # noqa: E402
from collect.gaits import Gait, GaitError, load_gaits  # noqa: E402
from collect.grounds import Arena, Bumps, Ground, GroundError, load_arena, load_grounds  # noqa: E402
from collect.model import PuppyModel  # noqa: E402
from collect.runner import EpochResult, PuppySim, RunConfig, rate_limit, run_epochs  # noqa: E402

__all__ = [
    "Agent", "Arena", "Bumps", "EpochResult", "FixedAgent", "Gait", "GaitError", "Ground", "GroundError",
    "PuppyModel", "PuppySim", "RandomAgent", "RunConfig", "load_arena", "load_gaits", "load_grounds",
    "rate_limit", "run_epochs",
]
