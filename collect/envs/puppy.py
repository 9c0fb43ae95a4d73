"""The Gymnasium environments of the simulated Puppy (registered by :mod:`collect.envs`).

``puppy_smc/GaitSelection-v0`` (:class:`GaitSelection`)
    One step is one 2-s epoch, run exactly as the collector runs it (the same
    :class:`~collect.runner.EpochLoop`), so that ``reset(seed=S)`` and the
    gaits a collected run chose give that run's samples bit for bit. Action:
    a gait's index in the repertoire; observation: the finished epoch's ten
    features (measured, or their 1-bit levels: :class:`FeatureObservation`,
    :class:`BitObservation`) and the gait it ran; reward: the epoch's value v
    (:class:`puppy_models.value.ValueFunction`).
``puppy_smc/Locomotion-v0`` (:class:`Locomotion`)
    One step is one 20-ms sample period (50 Hz) with the four hip targets
    held. Action: the hip targets in quarter turns; observation: the sensor
    channels and the hip angles; reward: the trunk's speed along its heading,
    less a penalty when the step ends tumbled (which ends the episode).

``docs/environments.md`` gives the spaces, rewards, ``info`` and episode
lengths in full. The environments import MuJoCo; ``analyses`` never imports
them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from puppy_data.schema import LEGS, SAMPLE_PERIOD_NS, SENSOR_NAMES, EventKind
from puppy_models.features import FEATURE_NAMES, epoch_feature_vector
from puppy_models.spaces import gait_selection_observation, gait_selection_spaces
from puppy_models.value import ValueFunction

from collect.collector import run_seeds
from collect.gaits import load_gaits
from collect.grounds import GroundError, load_grounds
from collect.runner import EpochLoop, EpochResult, PuppySim, RunConfig

HIP_TARGET_LIMIT_RAD = math.pi / 2
HIPS = tuple(f"hip_{leg}" for leg in LEGS)


class _PuppyEnv(gym.Env):
    """What both environments share: a simulator per episode, seeded as the collector seeds a run."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, ground: str, *, noise: Mapping[str, float] | None = None, gaits_file: str | None = None,
                 grounds_file: str | None = None):
        self.ground = ground
        self.gait_table = load_gaits(gaits_file)
        self._config = RunConfig(noise_std=dict(noise or {}))
        self.gaits_file, self.grounds_file = gaits_file, grounds_file
        self.sim: PuppySim | None = None
        self.seed_: int | None = None
        catalog = load_grounds(grounds_file)
        if ground not in catalog:  # refused now, not at the first reset
            raise GroundError(None, f"unknown ground {ground!r}; the catalog has {', '.join(catalog)}")

    def _new_sim(self, seed: int | None) -> PuppySim:
        """The simulator of collection seed ``seed`` (drawn from the environment's generator if None)."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self.seed_ = seed
        sim_seed, _ = run_seeds(seed, self.ground)
        self.sim = PuppySim(self.ground, seed=sim_seed, config=self._config, gaits=self.gait_table,
                            grounds_file=self.grounds_file)
        return self.sim


class Observation(Protocol):
    """What the gait-selection environment shows of an epoch's features: its space and its encoding."""

    #: The name ``GaitSelection(observation=...)`` takes.
    name: ClassVar[str]

    def space(self, n_gaits: int) -> spaces.Dict:
        """The observation space over a repertoire of ``n_gaits`` gaits."""

    def encode(self, features: np.ndarray) -> np.ndarray:
        """The features as shown, from the ten measured ones (:data:`FEATURE_NAMES` order, their units)."""


class FeatureObservation:
    """The ten features as measured: ``Box(-inf, inf, (10,), float64)`` in their units."""

    name: ClassVar[str] = "features"

    def space(self, n_gaits: int) -> spaces.Dict:
        return gait_selection_spaces(n_gaits, bits=False)[0]

    def encode(self, features: np.ndarray) -> np.ndarray:
        return features


class BitObservation:
    """The eSMC agent's 1-bit features, ``MultiBinary(10)``: 1 above the feature's threshold.

    ``thresholds``: 10 floats, per feature (:data:`FEATURE_NAMES` order) in its unit, e.g.
    ``dataset_quantizer(ds).thresholds_``.
    """

    name: ClassVar[str] = "bits"

    def __init__(self, thresholds: Sequence[float] | None):
        if thresholds is None or len(thresholds) != len(FEATURE_NAMES):
            raise ValueError(f"observation='bits' needs thresholds for the {len(FEATURE_NAMES)} features")
        self.thresholds = np.asarray(thresholds, dtype=np.float64)

    def space(self, n_gaits: int) -> spaces.Dict:
        return gait_selection_spaces(n_gaits, bits=True)[0]

    def encode(self, features: np.ndarray) -> np.ndarray:
        return (features > self.thresholds).astype(np.int8)


def make_observation(observation: str, thresholds: Sequence[float] | None = None) -> Observation:
    """The observation of ``GaitSelection(observation=..., thresholds=...)``; ValueError for another name."""
    if observation == FeatureObservation.name:
        return FeatureObservation()
    if observation == BitObservation.name:
        return BitObservation(thresholds)
    raise ValueError(f"observation must be 'features' or 'bits', got {observation!r}")


class GaitSelection(_PuppyEnv):
    """Choose the gait of each 2-s epoch of the simulated Puppy (see the module docstring).

    Parameters
    ----------
    ground : str
        A ground of the catalog.
    observation : {"features", "bits"}
        The ten features as measured, or their 1-bit levels (then ``thresholds`` is needed).
    thresholds : sequence of 10 floats, optional
        Per feature (:data:`FEATURE_NAMES` order), the level's threshold, in the feature's unit.
    value_function : ValueFunction or mapping, optional
        The reward's; default the paper's. A mapping is its fields (:meth:`ValueFunction.to_dict`,
        e.g. ``{"irregularity_reading": "dissimilarity"}``), as a JSON environment spec holds it.
    noise, gaits_file, grounds_file
        As ``puppy collect sim``'s ``--noise``, ``--gaits`` and ``--grounds``.
    """

    def __init__(self, ground: str = "foil", *, observation: str = "features",
                 thresholds: Sequence[float] | None = None,
                 value_function: ValueFunction | Mapping[str, Any] | None = None,
                 noise: Mapping[str, float] | None = None, gaits_file: str | None = None,
                 grounds_file: str | None = None):
        super().__init__(ground, noise=noise, gaits_file=gaits_file, grounds_file=grounds_file)
        self.observation = make_observation(observation, thresholds)
        self.gaits: tuple[str, ...] = tuple(self.gait_table)
        if isinstance(value_function, Mapping):
            value_function = ValueFunction(**value_function)  # the fields not given: the defaults
        self.value_function = value_function or ValueFunction()
        self.observation_space = self.observation.space(len(self.gaits))
        self.action_space = gait_selection_spaces(len(self.gaits))[1]
        self.loop: EpochLoop | None = None

    def _observe(self, features: np.ndarray, gait: str) -> dict[str, Any]:
        return gait_selection_observation(self.observation.encode(features), self.gaits.index(gait))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        self.loop = EpochLoop(self._new_sim(seed))
        return self._observe(np.zeros(len(FEATURE_NAMES)), self.gaits[0]), {"epoch": -1, "seed": self.seed_}

    def step(self, action):
        if self.loop is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        chosen = self.gaits[int(action)]
        result: EpochResult = self.loop.run(chosen)
        terms = self.value_function.components({k: v[None] for k, v in {**result.sensors, **result.truth}.items()})
        info = {"epoch": result.epoch, "chosen": chosen, "gait": result.gait,
                "value_tumbled": float(terms["tumbled"][0]), "irregularity": float(terms["irregularity"][0]),
                "speed": float(terms["speed"][0]), "tumbled": result.has(EventKind.TUMBLE),
                "reset": result.has(EventKind.RESET), "reflex": result.has(EventKind.REFLEX),
                "discarded": result.has(EventKind.DISCARDED), "result": result}
        observation = self._observe(epoch_feature_vector(result.sensors), result.gait)
        return observation, float(terms["value"][0]), False, False, info


class Locomotion(_PuppyEnv):
    """Drive the four hips of the simulated Puppy at 50 Hz (see the module docstring).

    Parameters
    ----------
    ground : str
        A ground of the catalog.
    tumble_penalty : float, default 1.0
        Subtracted from the reward of the step that tumbles (m/s).
    noise, gaits_file, grounds_file
        As ``puppy collect sim``'s ``--noise``, ``--gaits`` and ``--grounds``.
    """

    def __init__(self, ground: str = "foil", *, tumble_penalty: float = 1.0,
                 noise: Mapping[str, float] | None = None, gaits_file: str | None = None,
                 grounds_file: str | None = None):
        super().__init__(ground, noise=noise, gaits_file=gaits_file, grounds_file=grounds_file)
        self.tumble_penalty = float(tumble_penalty)
        self.action_space = spaces.Box(-1.0, 1.0, (len(HIPS),), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (len(SENSOR_NAMES) + len(HIPS),), np.float64)

    @staticmethod
    def _observe(sensors: Mapping[str, np.ndarray], truth: Mapping[str, np.ndarray]) -> np.ndarray:
        return np.array([sensors[n][-1] for n in SENSOR_NAMES] + [truth[h][-1] for h in HIPS], dtype=np.float64)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        sim = self._new_sim(seed)
        sensors, truth = sim.step_sample(np.zeros(len(HIPS)))  # the first reading, standing
        return self._observe(sensors, truth), {"seed": self.seed_}

    def step(self, action):
        if self.sim is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        sim = self.sim
        x0, y0, yaw0, _ = sim.pose()
        targets = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0) * HIP_TARGET_LIMIT_RAD
        sensors, truth = sim.step_sample(targets)
        x1, y1, _, up_z = sim.pose()
        dt_s = SAMPLE_PERIOD_NS * 1e-9
        forward_m_s = ((x1 - x0) * math.cos(yaw0) + (y1 - y0) * math.sin(yaw0)) / dt_s
        tumbled = up_z < sim.config.tumble_up_z_max
        reward = forward_m_s - (self.tumble_penalty if tumbled else 0.0)
        return self._observe(sensors, truth), reward, tumbled, False, {"forward_m_s": forward_m_s, "up_z": up_z}


__all__ = ["BitObservation", "FeatureObservation", "GaitSelection", "Locomotion", "Observation",
           "make_observation"]
