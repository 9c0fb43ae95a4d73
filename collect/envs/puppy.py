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
    held (``frame_skip`` periods). Action: the hip targets in quarter turns;
    observation: the sensor channels and the hip angles (and, with
    ``observation="state"``, the joint velocities and the trunk's
    orientation); reward: Ant-v5's terms, the trunk's speed along its heading
    and a healthy reward less a control cost; a tumble ends the episode.

Both start from Gymnasium's reset noise (``reset_noise_scale``, Ant-v5's
name and meaning), render offscreen (``render_mode="rgb_array"``), validate
their actions, and pickle.

``docs/environments.md`` gives the spaces, rewards, ``info`` and episode
lengths in full. The environments import MuJoCo; ``analyses`` never imports
them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from puppy_data.schema import EPOCH_SAMPLES, LEGS, SAMPLE_PERIOD_NS, SAMPLE_RATE_HZ, SENSOR_NAMES, EventKind
from puppy_models.features import FEATURE_NAMES, epoch_feature_vector
from puppy_models.spaces import gait_selection_observation, gait_selection_spaces
from puppy_models.value import ValueFunction

from collect.collector import run_seeds
from collect.gaits import load_gaits
from collect.grounds import load_floor
from collect.runner import EpochLoop, EpochResult, PuppySim, RunConfig, heading_motion

HIP_TARGET_LIMIT_RAD = math.pi / 2
HIPS = tuple(f"hip_{leg}" for leg in LEGS)


_DISPLAY = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
#: Gymnasium's MuJoCo environments' default reset noise (Ant-v5's ``reset_noise_scale``).
RESET_NOISE_SCALE = 0.1
#: The frames of ``render_mode="rgb_array"``, pixels.
RENDER_WIDTH, RENDER_HEIGHT = 480, 360


class _PuppyEnv(gym.Env):
    """What both environments share: a simulator per episode, seeded as the collector seeds a run, with
    Gymnasium's reset noise, and drawn by the collector's offscreen renderer (:mod:`collect.render`)."""

    # MuJoCo's viewer ("human") needs a display; offscreen frames ("rgb_array") do not
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"] + (["human"] if _DISPLAY else [])}

    def __init__(self, ground: str, *, reset_noise_scale: float = RESET_NOISE_SCALE, render_mode: str | None = None,
                 noise: Mapping[str, float] | None = None, gaits_file: str | None = None,
                 grounds_file: str | None = None):
        self.ground = ground
        self.gait_table = load_gaits(gaits_file)
        self._config = RunConfig(noise_std=dict(noise or {}))
        self.gaits_file, self.grounds_file = gaits_file, grounds_file
        self.sim: PuppySim | None = None
        self.seed_: int | None = None
        load_floor(ground, grounds_file)  # a ground or a mixed arena of the catalogs: refused now, not at reset
        if not (isinstance(reset_noise_scale, (int, float)) and 0 <= reset_noise_scale < math.inf):
            raise ValueError(f"reset_noise_scale must be a number >= 0, got {reset_noise_scale!r}")
        self.reset_noise_scale = float(reset_noise_scale)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got "
                             f"{render_mode!r}" + ("" if _DISPLAY else " ('human' needs a display)"))
        self.render_mode = render_mode
        self._view = None  # (renderer, camera, options), or the passive viewer, made at the first render

    def _new_sim(self, seed: int | None) -> PuppySim:
        """The simulator of collection seed ``seed`` (drawn from the environment's generator if None),
        its start moved by the reset noise, drawn from the same generator."""
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31))
        self.seed_ = seed
        sim_seed, _ = run_seeds(seed, self.ground)
        if self.sim is not None and self._view is not None:
            self.close()  # the renderer is of the old simulator's model
        self.sim = PuppySim(self.ground, seed=sim_seed, config=self._config, gaits=self.gait_table,
                            grounds_file=self.grounds_file)
        self.sim.perturb(self.np_random, self.reset_noise_scale)
        return self.sim

    def _action_error(self, action: Any) -> gym.error.InvalidAction:
        return gym.error.InvalidAction(f"action {action!r} is not in the action space {self.action_space}")

    def render(self):
        """The robot now: an (RENDER_HEIGHT, RENDER_WIDTH, 3) uint8 frame (``rgb_array``), or the
        viewer's window updated (``human``); None without a render mode."""
        if self.render_mode is None or self.sim is None:
            return None
        data = self.sim.data_now()
        if self.render_mode == "human":  # MuJoCo's own viewer, showing a copy of the state now
            import mujoco
            import mujoco.viewer

            if self._view is None:
                self._shown = data
                self._view = mujoco.viewer.launch_passive(self.sim.model, self._shown)
            with self._view.lock():
                mujoco.mj_copyData(self._shown, self.sim.model, data)
            self._view.sync()
            return None
        from collect.render import tracking_renderer

        if self._view is None:
            self._view = tracking_renderer(self.sim.model, width=RENDER_WIDTH, height=RENDER_HEIGHT)
        renderer, camera, options = self._view
        renderer.update_scene(data, camera, options)
        return renderer.render().copy()

    def close(self):
        view, self._view = self._view, None
        if view is not None:
            (view[0] if isinstance(view, tuple) else view).close()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_view"] = None  # a GL context does not pickle; the copy makes its own at its first render
        return state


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
    reset_noise_scale : float, default 0.1
        Gymnasium's reset noise (:meth:`PuppySim.perturb`: joint angles and trunk x, y by up to this,
        rad or m; velocities by this times a standard normal). 0 starts as the collector does, so that
        ``reset(seed=S)`` and a collected run's gaits give that run's samples.
    render_mode : {"rgb_array", "human"}, optional
    noise, gaits_file, grounds_file
        As ``puppy collect sim``'s ``--noise``, ``--gaits`` and ``--grounds``.
    """

    metadata = {**_PuppyEnv.metadata, "render_fps": SAMPLE_RATE_HZ / EPOCH_SAMPLES}  # a frame per 2-s epoch

    def __init__(self, ground: str = "foil", *, observation: str = "features",
                 thresholds: Sequence[float] | None = None,
                 value_function: ValueFunction | Mapping[str, Any] | None = None,
                 reset_noise_scale: float = RESET_NOISE_SCALE, render_mode: str | None = None,
                 noise: Mapping[str, float] | None = None, gaits_file: str | None = None,
                 grounds_file: str | None = None):
        super().__init__(ground, reset_noise_scale=reset_noise_scale, render_mode=render_mode, noise=noise,
                         gaits_file=gaits_file, grounds_file=grounds_file)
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
        if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
            raise self._action_error(action)
        chosen = self.gaits[int(action)]
        result: EpochResult = self.loop.run(chosen)
        terms = self.value_function.components({k: v[None] for k, v in {**result.sensors, **result.truth}.items()})
        info = {"epoch": result.epoch, "chosen": chosen, "gait": result.gait,
                "value_tumbled": float(terms["tumbled"][0]), "irregularity": float(terms["irregularity"][0]),
                "speed": float(terms["speed"][0]), "tumbled": result.has(EventKind.TUMBLE),
                "reset": result.has(EventKind.RESET), "reflex": result.has(EventKind.REFLEX),
                "discarded": result.has(EventKind.DISCARDED), "result": result}
        observation = self._observe(epoch_feature_vector(result.sensors), result.gait)
        if self.render_mode == "human":
            self.render()
        return observation, float(terms["value"][0]), False, False, info


class Locomotion(_PuppyEnv):
    """Drive the four hips of the simulated Puppy at 50 Hz (see the module docstring).

    The reward follows Gymnasium's Ant-v5, with its names: ``forward_reward_weight`` times the trunk's
    speed along its heading (m/s) and ``healthy_reward`` while healthy, less ``ctrl_cost_weight`` times
    the squared action. Healthy is upright (the trunk's up axis above the collector's tumble threshold)
    and, where ``healthy_z_range`` is given, the trunk's height in it (m). A step that ends unhealthy earns
    no forward reward (a tumble's lurch forward would pay), and ends the episode when
    ``terminate_when_unhealthy``. So every healthy step earns at least ``healthy_reward - 4
    ctrl_cost_weight - forward_reward_weight * backward speed`` (0.8 - the backward speed with the
    defaults), and falling never pays.

    Parameters
    ----------
    ground : str
        A ground or a mixed arena of the catalog.
    forward_reward_weight, healthy_reward : float, default 1.0
        Ant-v5's.
    ctrl_cost_weight : float, default 0.05
        Ant-v5 takes 0.5 for torques of its gear-150 motors; here an action is four hip targets, and 0.05
        keeps the cost of a full action (0.2) below the healthy reward.
    terminate_when_unhealthy : bool, default True
    healthy_z_range : (float, float), optional
        The trunk heights (m) that count as healthy; default any (Ant-v5's (0.2, 1.0) is of a larger robot).
    frame_skip : int, default 1
        20-ms sample periods per step, the hip targets held (Ant-v5 counts physics steps; the Puppy's
        sensors and PuPy's controller run at 50 Hz).
    observation : {"sensors", "state"}
        The 11 sensor channels and the 4 hip angles (15 values), or also the 8 joint velocities (hips
        then knees, rad/s) and the trunk's orientation quaternion (w, x, y, z): 27 values.
    reset_noise_scale : float, default 0.1
        Gymnasium's reset noise (:meth:`PuppySim.perturb`).
    render_mode : {"rgb_array", "human"}, optional
    noise, gaits_file, grounds_file
        As ``puppy collect sim``'s ``--noise``, ``--gaits`` and ``--grounds``.
    """

    OBSERVATIONS = ("sensors", "state")

    def __init__(self, ground: str = "foil", *, forward_reward_weight: float = 1.0, ctrl_cost_weight: float = 0.05,
                 healthy_reward: float = 1.0, terminate_when_unhealthy: bool = True,
                 healthy_z_range: tuple[float, float] | None = None, frame_skip: int = 1,
                 observation: str = "sensors", reset_noise_scale: float = RESET_NOISE_SCALE,
                 render_mode: str | None = None, noise: Mapping[str, float] | None = None,
                 gaits_file: str | None = None, grounds_file: str | None = None):
        super().__init__(ground, reset_noise_scale=reset_noise_scale, render_mode=render_mode, noise=noise,
                         gaits_file=gaits_file, grounds_file=grounds_file)
        if observation not in self.OBSERVATIONS:
            raise ValueError(f"observation must be one of {self.OBSERVATIONS}, got {observation!r}")
        if isinstance(frame_skip, bool) or not isinstance(frame_skip, (int, np.integer)) or frame_skip < 1:
            raise ValueError(f"frame_skip must be a whole number of sample periods >= 1, got {frame_skip!r}")
        self.forward_reward_weight, self.ctrl_cost_weight = float(forward_reward_weight), float(ctrl_cost_weight)
        self.healthy_reward, self.terminate_when_unhealthy = float(healthy_reward), bool(terminate_when_unhealthy)
        self.healthy_z_range = None if healthy_z_range is None else tuple(map(float, healthy_z_range))
        self.frame_skip, self.observation = int(frame_skip), observation
        self.dt = self.frame_skip * SAMPLE_PERIOD_NS * 1e-9  #: seconds per step, as Gymnasium's MuJoCo envs say
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.action_space = spaces.Box(-1.0, 1.0, (len(HIPS),), np.float32)
        size = len(SENSOR_NAMES) + len(HIPS) + (2 * len(HIPS) + 4 if observation == "state" else 0)
        self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float64)

    def _observe(self, sensors: Mapping[str, np.ndarray], truth: Mapping[str, np.ndarray]) -> np.ndarray:
        values = [sensors[n][-1] for n in SENSOR_NAMES] + [truth[h][-1] for h in HIPS]
        if self.observation == "state":
            values += [*self.sim.joint_velocities(), *self.sim.trunk_orientation()]
        return np.array(values, dtype=np.float64)

    def is_healthy(self) -> bool:
        """Upright, finite and (with ``healthy_z_range``) at a healthy height, now."""
        state = self.sim.state
        _, _, _, up_z = self.sim.pose()
        healthy = bool(np.isfinite(state).all()) and up_z >= self.sim.config.tumble_up_z_max
        if self.healthy_z_range is not None:
            low, high = self.healthy_z_range
            healthy = healthy and low <= self.sim.trunk_height() <= high
        return healthy

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        sim = self._new_sim(seed)
        sensors, truth = sim.step_sample(np.zeros(len(HIPS)))  # the first reading, standing
        return self._observe(sensors, truth), {"seed": self.seed_}

    def step(self, action):
        if self.sim is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        action = np.asarray(action, dtype=np.float64) if np.ndim(action) == 1 else None
        if action is None or action.shape != (len(HIPS),) or not np.isfinite(action).all():
            raise self._action_error(action)
        sim = self.sim
        x0, y0, yaw0, _ = sim.pose()
        action = np.clip(action, -1.0, 1.0)  # to the space, as Gymnasium's environments do
        targets = action * HIP_TARGET_LIMIT_RAD
        for _ in range(self.frame_skip):
            sensors, truth = sim.step_sample(targets)
        x1, y1, yaw1, up_z = sim.pose()
        forward_m_s = heading_motion((x0, y0, yaw0), (x1, y1, yaw1))[0] / self.dt
        healthy = self.is_healthy()
        terms = {"reward_forward": self.forward_reward_weight * forward_m_s if healthy else 0.0,
                 "reward_survive": self.healthy_reward if healthy else 0.0,
                 "reward_ctrl": -self.ctrl_cost_weight * float(np.square(action).sum())}
        terminated = self.terminate_when_unhealthy and not healthy
        info = {**terms, "x_position": x1, "y_position": y1, "forward_m_s": forward_m_s, "up_z": up_z,
                "healthy": healthy}
        if self.render_mode == "human":
            self.render()
        return self._observe(sensors, truth), sum(terms.values()), terminated, False, info


__all__ = ["BitObservation", "FeatureObservation", "GaitSelection", "Locomotion", "Observation",
           "make_observation"]
