"""Every episode of a GaitSelection environment, whoever acts in it, as a canonical run of a dataset."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import gymnasium as gym

from puppy_data.dataset import Dataset
from puppy_data.runfile import RunWriter
from puppy_data.schema import check_name

from collect.collector import sim_run_meta, write_epoch
from collect.envs.puppy import GaitSelection


class RecordRuns(gym.Wrapper):
    """Write each episode of a :class:`~collect.envs.puppy.GaitSelection` environment into a dataset.

    The episode becomes a simulated run like the collector's, with the
    agent's name in its parameters (``parameters["agent"]``), so that
    ``puppy analyze ...`` reads it beside random and eSMC runs. An
    episode's run is written epoch by epoch while it runs and added to the
    dataset when the episode ends: at the next ``reset`` or at ``close``.

    Parameters
    ----------
    env : gymnasium.Env
        A GaitSelection environment (wrapped or not).
    dataset : path-like
        The dataset (created if needed).
    agent : str
        The name the runs record for what chose the gaits (e.g. ``ppo``).
    parameters : dict, optional
        More about the agent, recorded under ``parameters["agent_parameters"]`` (JSON).

    Run ids are ``sim-<ground>-<agent>-s<seed>-ep<k>``, k the first number
    from 0 that no run of the dataset and no episode being recorded into it
    (another wrapper's, another process's) has: taken at ``reset``, before
    the episode runs, so that a second recording with the same seed is a
    run of its own.
    """

    def __init__(self, env: gym.Env, dataset: str | os.PathLike[str], agent: str, *,
                 parameters: dict[str, Any] | None = None):
        super().__init__(env)
        if not isinstance(env.unwrapped, GaitSelection):
            raise TypeError(f"RecordRuns records GaitSelection environments, not {type(env.unwrapped).__name__}")
        check_name("agent", agent)
        self.dataset = Dataset(dataset, create=True)
        self.agent = agent
        self.agent_parameters = dict(parameters or {})
        self._writer: RunWriter | None = None
        self._path: Path | None = None
        self._n_epochs = 0
        self.run_ids: list[str] = []  #: the runs recorded so far, in order

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self._finish()
        observation, info = self.env.reset(seed=seed, options=options)
        base = self.env.unwrapped
        run_id, self._path = self._free_run(f"sim-{base.ground}-{self.agent}-s{base.seed_}-ep")
        meta = sim_run_meta(run_id, base.sim, seed=base.seed_, agent=self.agent, value_function=base.value_function,
                            n_epochs=None, agent_seed=None, gaits_file=base.gaits_file,
                            grounds_file=base.grounds_file,
                            agent_parameters={"agent_parameters": self.agent_parameters, "recorded_from": "gymnasium",
                                              "reset_noise_scale": base.reset_noise_scale})
        self._writer = RunWriter(self._path, meta, truth=True)
        self._n_epochs = 0
        return observation, info

    def _free_run(self, prefix: str) -> tuple[str, Path]:
        """The first run id ``prefix<k>`` free in the dataset, and the file it is recorded to; the file,
        made at once under the dataset's ``.tmp/``, holds the id against other recorders."""
        self.dataset.reload()
        check_name("run id", f"{prefix}0")
        taken = set(self.dataset.run_ids) | set(self.dataset.partials())
        k = 0
        while f"{prefix}{k}" in taken:
            k += 1
        return f"{prefix}{k}", self.dataset.incoming_path(f"{prefix}{k}")

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        if self._writer is not None:
            write_epoch(self._writer, info["result"])
            self._writer.end_epoch()
            self._n_epochs += 1
        return observation, reward, terminated, truncated, info

    def _finish(self) -> None:
        """Close the episode's run file and add it to the dataset (an episode without epochs is dropped)."""
        writer, path = self._writer, self._path
        self._writer = self._path = None
        if writer is None:
            return
        writer.close()
        if self._n_epochs == 0:
            path.unlink(missing_ok=True)
            return
        run_id, _ = self.dataset.ingest(path, move=True)
        self.run_ids.append(run_id)

    def close(self):
        self._finish()
        super().close()


__all__ = ["RecordRuns"]
