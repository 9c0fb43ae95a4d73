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

import importlib  # noqa: E402

# The names below load on first use (PEP 562), so that `puppy` commands that
# never simulate (analyses, import, info) do not pay for importing MuJoCo.
_EXPORTS = {
    "Agent": "agents", "FixedAgent": "agents", "RandomAgent": "agents",
    "Gait": "gaits", "GaitError": "gaits", "load_gaits": "gaits",
    "Arena": "grounds", "Bumps": "grounds", "Ground": "grounds", "GroundError": "grounds",
    "load_arena": "grounds", "load_grounds": "grounds",
    "PuppyModel": "model",
    "EpochResult": "runner", "PuppySim": "runner", "RunConfig": "runner", "rate_limit": "runner",
    "run_epochs": "runner",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"collect.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'collect' has no attribute {name!r}")
