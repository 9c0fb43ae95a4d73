"""Gymnasium environments of the simulated Puppy (beyond the paper): choosing gaits, or learning them.

Registered with Gymnasium when ``collect`` is imported, so that ::

    import gymnasium
    import collect
    env = gymnasium.make("puppy_smc/GaitSelection-v0", ground="foil")

(or, without the import, ``gymnasium.make("collect:puppy_smc/GaitSelection-v0", ground="foil")``).
The environments themselves (:mod:`collect.envs.puppy`) load MuJoCo only
when made; this module imports Gymnasium alone.
"""

from __future__ import annotations

GAIT_SELECTION_ID = "puppy_smc/GaitSelection-v0"
LOCOMOTION_ID = "puppy_smc/Locomotion-v0"
#: Episode lengths: the paper's closed-loop run (epochs), and 20 s of 50-Hz steps.
GAIT_SELECTION_EPOCHS = 30_000
LOCOMOTION_STEPS = 1_000


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, entry_point, steps in (
            (GAIT_SELECTION_ID, "collect.envs.puppy:GaitSelection", GAIT_SELECTION_EPOCHS),
            (LOCOMOTION_ID, "collect.envs.puppy:Locomotion", LOCOMOTION_STEPS)):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


__all__ = ["GAIT_SELECTION_EPOCHS", "GAIT_SELECTION_ID", "LOCOMOTION_ID", "LOCOMOTION_STEPS", "register_envs"]
