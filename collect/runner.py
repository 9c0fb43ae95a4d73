"""The epoch runner: Puppy walking 2-s epochs of one gait each on one ground or a mixed arena.

Physics runs at the model's time step (2 ms); the 11 sensor channels and the
truth channels are sampled at 50 Hz, 100 samples per epoch. Each epoch's hip
targets follow its gait from phase 0, sent every 20 ms and held in between as
PuPy sends them (the servos' own law is the robot file's actuator), and the
epoch's 1000 physics steps run in one ``mujoco.rollout`` call (C code, GIL
released).

Between epochs the runner watches for tumbles (as the paper: from the
accelerometer's Z signal), puts a tumbled robot upright where it lies, marks
the following epochs discarded, and runs the wall reflex. On a mixed arena
each epoch ends with a GROUND event: the ground under the trunk for most of
its samples. Time is integer nanoseconds from the start of the run.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, NamedTuple

import mujoco
import mujoco.rollout
import numpy as np

from puppy_data.schema import (
    DISCARD_AFTER_TUMBLE,
    EPOCH_DURATION_NS,
    EPOCH_SAMPLES,
    LEGS,
    SAMPLE_PERIOD_NS,
    SENSOR_NAMES,
    TRUTH_NAMES,
    Event,
    EventKind,
)
from puppy_models.features import ACCS
from puppy_models.value import TUMBLE_ACC_Z_MAX_G, TUMBLE_WINDOW_S, tumbled_from_acc_z

from collect.agents import Agent
from collect.checkpoint import decode_rng_state, encode_rng_state
from collect.gaits import Gait, GaitError, held_target_times, load_gaits
from collect.grounds import Arena, ArenaLayout, Ground, load_arena, load_floor
from collect.model import PuppyModel

_STATE = mujoco.mjtState.mjSTATE_FULLPHYSICS


@dataclass(frozen=True)
class RunConfig:
    """How the runner watches and handles the robot. Units in the names.

    tumble_acc_z_max_g
        The epoch counts as tumbled when the mean of ``acc_z`` over the last
        ``tumble_window_s`` of the epoch is below this many g (the model's
        gravity). Upright, the mean is about +1 g (gait accelerations average
        out over a period); on the side about 0, upside down about -1 g.
        0.15 is the Webots supervisor's threshold on the up axis' z component.
        The defaults are those of ``puppy_models.value``, so that the value's
        ``tumbled`` component and the TUMBLE events agree.
    tumble_window_s
        The last part of the epoch the tumble test looks at (the paper's
        features use the last second, too).
    tumble_up_z_max
        Truth cross-check: z component of the trunk's up axis at the epoch's
        last sample below this means tumbled. It never decides; whether it
        agrees is reported by ``PuppySim.tumbled`` and in the TUMBLE event's
        info (``truth_agrees``).
    discard_after_tumble
        How many epochs after a tumble are marked DISCARDED (paper: two).
    settle_s
        When the robot is put down (start of the run, reset after a
        tumble) it is held with hips at 0 for this long, off the record,
        so that the next epoch starts from rest. Run time does not advance.
    reflex_wall_distance_m
        The wall reflex fires when the trunk ends an epoch closer than this
        to a wall (the robot covers at most about 0.4 m per epoch).
    reflex_backup_distance_m
        Facing the nearest wall and closer than this, the reflex backs up
        (``reflex_gait_backup``); otherwise it turns away from the wall
        (``reflex_gait_turn_left`` or ``_right``, whichever turns the heading
        away from it) until the heading points away (see
        ``reflex_away_cos``), then walks away (``reflex_gait_away``).
        Turning away matters: a random agent mostly picks forward gaits and
        would walk straight back.
    reflex_away_cos
        The heading points away from the wall when the cosine of its angle to
        the wall's inward normal exceeds this (0.5: within 60 degrees).
        Walking away at a shallower angle would keep the robot beside the
        wall: a robot walking along it stayed in the reflex for 146 epochs.
    reflex_min_backup_m
        A backup that took the robot less than this far from the wall (the
        backup gait hardly moves on bumpy ground) is followed by a turn away
        instead of another backup, so the robot never sits at a wall backing
        up for ever.
    noise_std
        Optional Gaussian sensor noise: channel name -> standard deviation
        in the channel's unit (rad, N, m/s^2). Empty means no noise.
    """

    tumble_acc_z_max_g: float = TUMBLE_ACC_Z_MAX_G
    tumble_window_s: float = TUMBLE_WINDOW_S
    tumble_up_z_max: float = 0.15
    discard_after_tumble: int = DISCARD_AFTER_TUMBLE
    settle_s: float = 1.0
    reflex_wall_distance_m: float = 0.5
    reflex_backup_distance_m: float = 0.25
    reflex_min_backup_m: float = 0.02
    reflex_away_cos: float = 0.5
    reflex_gait_backup: str = "trot_backwards"
    reflex_gait_turn_left: str = "bound_left"
    reflex_gait_turn_right: str = "bound_right"
    reflex_gait_away: str = "bound_forwards"
    noise_std: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable parameters (for run metadata)."""
        d = asdict(self)
        d["noise_std"] = dict(self.noise_std)
        return d


class EpochResult(NamedTuple):
    """One 2-s epoch as recorded.

    epoch : int
        Index of the epoch in the run, from 0.
    gait : str
        The gait run (after a reflex override).
    t_ns : np.ndarray of int64, shape (100,)
        Sample times, ns from the start of the run (multiples of 20 ms).
    sensors : dict[str, np.ndarray]
        ``puppy_data.schema.SENSOR_NAMES`` -> float64 (100,), in the schema's units.
    truth : dict[str, np.ndarray]
        ``puppy_data.schema.TRUTH_NAMES`` -> float64 (100,).
    events : list[Event]
        EPOCH_START at the first sample, then any of RESET, DISCARDED,
        REFLEX (at the first sample), GROUND, TUMBLE and DECISION (at the last sample).
    checkpoint : dict or None
        The run's state after the epoch, for resuming it.
    """

    epoch: int
    gait: str
    t_ns: np.ndarray
    sensors: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    events: list[Event]
    #: Everything needed to continue the run after this epoch exactly (JSON-serialisable),
    #: set by ``run_epochs``: see :func:`run_epochs` and ``PuppySim.checkpoint``.
    checkpoint: dict[str, Any] | None = None

    def has(self, kind: EventKind) -> bool:
        """Whether the epoch carries an event of this kind."""
        return any(e.kind == kind for e in self.events)

    def motion(self) -> tuple[float, float, float]:
        """How the trunk moved from the first to the last sample, from truth:
        (forward m, left m) in the heading frame of the first sample, and the
        heading change in rad (counter-clockwise positive, within +-pi)."""
        yaw0, yaw1 = (_yaw(*(self.truth[f"quat_{c}"][i] for c in "wxyz")) for i in (0, -1))
        return heading_motion((self.truth["pos_x"][0], self.truth["pos_y"][0], yaw0),
                              (self.truth["pos_x"][-1], self.truth["pos_y"][-1], yaw1))


def heading_motion(start: tuple[float, float, float], end: tuple[float, float, float]) -> tuple[float, float, float]:
    """How a pose (x m, y m, heading rad) moved from ``start`` to ``end``: (forward m, left m) in the
    heading frame of ``start``, and the heading change in rad (counter-clockwise positive, within +-pi)."""
    (x0, y0, yaw0), (x1, y1, yaw1) = start, end
    dx, dy = x1 - x0, y1 - y0
    c, s = math.cos(yaw0), math.sin(yaw0)
    turn = (yaw1 - yaw0 + math.pi) % (2 * math.pi) - math.pi
    return float(c * dx + s * dy), float(-s * dx + c * dy), float(turn)


def _yaw(w: float, x: float, y: float, z: float) -> float:
    """Heading of the trunk's x axis in the world's xy plane, rad."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


class PuppySim:
    """Puppy on one ground or a mixed arena: the physics, epoch by epoch.

    Parameters
    ----------
    ground : str, Ground or ArenaLayout
        A ground or a mixed arena of the catalogs (name), or either itself.
    seed : int
        Run seed: draws the bumpy terrain and the sensor noise.
    gaits : dict[str, Gait], optional
        The repertoire; default ``collect.gaits.load_gaits()``.
    config : RunConfig, optional
    grounds_file : path, optional
        A user's ground catalog merged over the built-in one.
    """

    def __init__(self, ground: str | Ground | ArenaLayout = "foil", *, seed: int = 0,
                 gaits: Mapping[str, Gait] | None = None, config: RunConfig | None = None,
                 grounds_file: str | Path | None = None):
        if isinstance(ground, str):
            ground = load_floor(ground, grounds_file)
        self.seed = seed
        self.config = config or RunConfig()
        self.gaits = dict(gaits) if gaits is not None else load_gaits()
        c = self.config
        for name in (c.reflex_gait_backup, c.reflex_gait_turn_left, c.reflex_gait_turn_right, c.reflex_gait_away):
            if name not in self.gaits:
                raise GaitError(None, f"reflex gait {name!r} is not in the repertoire ({', '.join(self.gaits)})")
        unknown = set(self.config.noise_std) - set(SENSOR_NAMES)
        if unknown:
            raise ValueError(f"noise_std names unknown channels {sorted(unknown)}; sensor channels are {SENSOR_NAMES}")
        self.arena: Arena = load_arena(grounds_file)
        self.puppy = PuppyModel(ground, self.arena, seed)
        self.ground = ground
        m = self.puppy.model
        self.model = m
        self._data = mujoco.MjData(m)
        self._steps_per_sample = int(round(SAMPLE_PERIOD_NS * 1e-9 / m.opt.timestep))
        self._nstep = EPOCH_SAMPLES * self._steps_per_sample
        self._target_t_s = held_target_times(self._nstep, m.opt.timestep, self.puppy.hip_target_period_s)
        self._targets: dict[Gait, np.ndarray] = {}  # every epoch of a gait sends the same targets
        nstate = mujoco.mj_stateSize(m, _STATE)
        self._state = np.empty(nstate)
        self._ctrl = np.zeros((1, self._nstep, m.nu))
        self._out_state = np.empty((1, self._nstep, nstate))
        self._out_sensor = np.empty((1, self._nstep, m.nsensordata))
        self._noise_rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(2)[1])
        si = self.puppy.sensor_index
        self._sensor_cols = {n: si[n] for n in SENSOR_NAMES if n in si}  # the feet come from foot_pressures
        self._truth_cols = {n: si[n] for n in TRUTH_NAMES if n in si}
        #: the hips' and knees' velocities in qvel, FL, FR, HL, HR each (joint_velocities)
        self._joint_dofs = np.array([self.model.jnt_dofadr[self.model.joint(f"{joint}_{leg}").id]
                                     for joint in ("hip", "knee") for leg in LEGS])
        self._sample_rows = slice(0, self._nstep, self._steps_per_sample)
        # Single-threaded (nthread=0): one run per process; parallelism is
        # across runs. Kept for the whole run to avoid setting it up per epoch.
        self._rollout = mujoco.rollout.Rollout(nthread=0)
        self.put_down(0.0, 0.0, 0.0)

    @property
    def layout(self) -> ArenaLayout | None:
        """The mixed arena walked on, or None on one ground."""
        return self.ground if isinstance(self.ground, ArenaLayout) else None

    # -- state -------------------------------------------------------------

    def put_down(self, x: float, y: float, yaw: float, *, roll: float = 0.0, pitch: float = 0.0) -> None:
        """Put the robot down at rest at (x, y) m, heading ``yaw`` rad, and let
        it settle for ``config.settle_s`` (off the record: run time does not advance).

        Upright unless ``roll``/``pitch`` (rad) say otherwise (roll = pi puts
        it on its back, e.g. to test the tumble handling).
        """
        m, d = self.model, self._data
        mujoco.mj_resetData(m, d)
        self._backup_from: float | None = None  # wall distance when the reflex last backed up
        # the imu's velocity at the last sample, which the accelerometer differences; none after the
        # robot is put down at rest, so the first reading is gravity alone (Webots would difference
        # against the velocity before a supervisor's reset, in an epoch that is discarded anyway)
        self._acc_vel: np.ndarray | None = None
        d.qpos[:] = self.puppy.rest_qpos(x, y, yaw, roll, pitch)
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, self._state, _STATE)
        steps = int(round(self.config.settle_s / m.opt.timestep))
        if steps:
            state, _ = self._rollout.rollout(m, d, self._state[None], np.zeros((1, steps, m.nu)))
            self._state[:] = state[0, -1]

    def perturb(self, rng: np.random.Generator, scale: float) -> None:
        """Gymnasium's MuJoCo reset noise (Ant-v5's ``reset_noise_scale``): every joint angle and the trunk's
        x and y (m) moved by uniform(-scale, scale), every velocity by ``scale`` times a standard normal
        (m/s, rad/s). The trunk's height and orientation keep their rest values: moved, a 20-cm robot's
        trunk would start inside the floor or with an unnormalised quaternion."""
        if scale == 0:
            return
        m = self.model
        qpos, qvel = self._state[1:1 + m.nq], self._state[1 + m.nq:1 + m.nq + m.nv]
        qpos[:2] += rng.uniform(-scale, scale, 2)
        qpos[7:] += rng.uniform(-scale, scale, m.nq - 7)  # after the trunk's free joint (position, quaternion)
        qvel += scale * rng.standard_normal(m.nv)

    def trunk_height(self) -> float:
        """The trunk frame's height now, m."""
        return float(self._state[1 + 2])

    def joint_velocities(self) -> np.ndarray:
        """The (8,) hip and knee angular velocities now, rad/s: hips FL, FR, HL, HR, then knees."""
        m = self.model
        return self._state[1 + m.nq:1 + m.nq + m.nv][self._joint_dofs]

    def trunk_orientation(self) -> np.ndarray:
        """The trunk's orientation now, a unit quaternion (w, x, y, z)."""
        return self._state[1 + 3:1 + 7].copy()

    def data_now(self) -> mujoco.MjData:
        """A fresh MjData in the state now, forward-computed (for drawing it; the simulator's own is scratch)."""
        data = mujoco.MjData(self.model)
        mujoco.mj_setState(self.model, data, self._state, _STATE)
        mujoco.mj_forward(self.model, data)
        return data

    def __getstate__(self) -> dict[str, Any]:
        # mujoco's Rollout holds native threads and cannot be pickled; it holds no state of the run either
        state = self.__dict__.copy()
        del state["_rollout"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._rollout = mujoco.rollout.Rollout(nthread=0)

    def checkpoint(self) -> dict[str, Any]:
        """The simulator's state between epochs, JSON-serialisable: restoring it continues bit for bit.

        Epochs start from the physics state alone (``mjSTATE_FULLPHYSICS``, no
        warm start), so that state, the reflex's memory, the accelerometer's
        last velocity and the noise generator are all there is.
        """
        return {"state": self._state.tolist(), "backup_from": self._backup_from,
                "acc_vel": None if self._acc_vel is None else self._acc_vel.tolist(),
                "noise_rng": encode_rng_state(self._noise_rng.bit_generator.state)}

    def restore(self, checkpoint: Mapping[str, Any]) -> None:
        """Continue from a :meth:`checkpoint` of a simulator built with the same ground, seed and config."""
        state = np.asarray(checkpoint["state"], dtype=np.float64)
        if state.shape != self._state.shape:
            raise ValueError(f"checkpoint state has {state.size} values, this model's has {self._state.size}")
        self._state[:] = state
        self._backup_from = checkpoint["backup_from"]
        self._acc_vel = None if checkpoint["acc_vel"] is None else np.asarray(checkpoint["acc_vel"], dtype=np.float64)
        self._noise_rng.bit_generator.state = decode_rng_state(checkpoint["noise_rng"])

    @property
    def state(self) -> np.ndarray:
        """A copy of the full physics state now (``mjSTATE_FULLPHYSICS``)."""
        return self._state.copy()

    def pose(self) -> tuple[float, float, float, float]:
        """Trunk (x, y) in m, heading yaw in rad, and the up axis' z component, now."""
        nq = self.model.nq
        qpos = self._state[1:1 + nq]  # the state starts with time
        w, qx, qy, qz = qpos[3:7]
        yaw = _yaw(w, qx, qy, qz)
        up_z = float(1 - 2 * (qx * qx + qy * qy))
        return float(qpos[0]), float(qpos[1]), yaw, up_z

    # -- physics -----------------------------------------------------------

    def hip_targets(self, gait: str) -> np.ndarray:
        """The (1000, 4) hip targets of one epoch of ``gait`` per physics step, rad, from phase 0:
        the gait sampled every 20 ms and held in between, as PuPy sends them; read-only, made once per gait."""
        if gait not in self.gaits:
            raise GaitError(None, f"unknown gait {gait!r}; the repertoire has {', '.join(self.gaits)}")
        spec = self.gaits[gait]
        if spec not in self._targets:
            targets = spec.targets(self._target_t_s)
            targets.setflags(write=False)
            self._targets[spec] = targets
        return self._targets[spec]

    def step_epoch(self, gait: str) -> tuple[np.ndarray, np.ndarray]:
        """Run one epoch of ``gait``; return the 100 sensor rows (100, nsensordata)
        and the hip targets sent at the sample times (100, 4)."""
        targets = self.hip_targets(gait)
        self._ctrl[0][:, self.puppy.hip_actuators] = targets
        # sensordata[k] is computed from the state before step k, so row 0 is
        # the epoch's first sample (the state it starts from).
        self._rollout.rollout([self.model], [self._data], self._state[None], self._ctrl, skip_checks=True,
                              nstep=self._nstep, state=self._out_state, sensordata=self._out_sensor)
        self._state[:] = self._out_state[0, -1]
        return self._out_sensor[0, self._sample_rows], targets[self._sample_rows]

    def record_epoch(self, epoch: int, gait: str) -> EpochResult:
        """Run one epoch and package it (without tumble/reflex handling: see ``run_epochs``)."""
        rows, targets = self.step_epoch(gait)
        sensors, truth = self._readings(rows, targets)
        t0 = epoch * EPOCH_DURATION_NS
        t_ns = t0 + SAMPLE_PERIOD_NS * np.arange(EPOCH_SAMPLES, dtype=np.int64)
        return EpochResult(epoch, gait, t_ns, sensors, truth, [Event(int(t0), EventKind.EPOCH_START, epoch, gait)])

    def step_sample(self, targets: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Hold the four hip targets (rad; FL, FR, HL, HR) for one 20-ms sample period, from the state
        now; return the sensor and truth readings at its end, each channel an array of shape (1,)."""
        m, d = self.model, self._data
        targets = np.asarray(targets, dtype=np.float64)
        mujoco.mj_setState(m, d, self._state, _STATE)
        d.ctrl[:] = 0.0
        d.ctrl[self.puppy.hip_actuators] = targets
        for _ in range(self._steps_per_sample):
            mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # the sensors of the state reached, as a sample of step_epoch reads its state
        mujoco.mj_getState(m, d, self._state, _STATE)
        return self._readings(d.sensordata[None].copy(), targets[None])

    def _readings(self, rows: np.ndarray, targets: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """The sensor channels (noise added as configured) and the truth channels of sensordata rows
        (n, nsensordata) recorded under hip ``targets`` (n, 4)."""
        sensors = {n: rows[:, c].copy() for n, c in self._sensor_cols.items()}
        sensors.update(self.puppy.foot_pressures(rows))
        # Webots' accelerometer differences the velocity since its previous reading
        acc = self.puppy.accelerometer(rows, self._acc_vel)
        self._acc_vel = rows[-1, self.puppy.velocity_columns].copy()
        sensors.update({n: acc[:, k].copy() for k, n in enumerate(ACCS)})
        sensors = {n: sensors[n] for n in SENSOR_NAMES}
        for n, std in self.config.noise_std.items():
            if std > 0:
                sensors[n] += self._noise_rng.normal(0.0, std, len(rows))
        truth = {n: rows[:, c].copy() for n, c in self._truth_cols.items()}
        for k, leg in enumerate(LEGS):
            truth[f"hip_target_{leg}"] = targets[:, k].copy()
        return sensors, {n: truth[n] for n in TRUTH_NAMES}

    # -- watching ----------------------------------------------------------

    def ground_under(self, result: EpochResult) -> dict[str, Any] | None:
        """On a mixed arena, the ground under the trunk during the epoch (the GROUND event's info):
        ``ground``, under most samples (a tie goes to the one reached first); ``changed``, whether
        another was under some; ``samples``, how many samples each had. None on one ground."""
        if self.layout is None:
            return None
        names = self.layout.grounds_at(result.truth["pos_x"], result.truth["pos_y"])
        order, first, counts = np.unique(names, return_index=True, return_counts=True)
        best = max(range(len(order)), key=lambda k: (counts[k], -first[k]))
        return {"ground": str(order[best]), "changed": len(order) > 1,
                "samples": {str(g): int(n) for g, n in zip(order, counts)}}

    def tumbled(self, result: EpochResult) -> tuple[bool, dict[str, Any]]:
        """The paper's test on the accelerometer's Z signal, with the truth cross-check in the info."""
        window = int(round(self.config.tumble_window_s * 1e9 / SAMPLE_PERIOD_NS))
        acc_z = float(result.sensors["acc_z"][-window:].mean())
        q = [result.truth[f"quat_{c}"][-1] for c in "wxyz"]
        up_z = float(1 - 2 * (q[1] ** 2 + q[2] ** 2))
        tumbled = bool(tumbled_from_acc_z(acc_z, acc_z_max_g=self.config.tumble_acc_z_max_g,
                                          gravity_m_s2=float(np.linalg.norm(self.model.opt.gravity))))
        truth_tumbled = up_z < self.config.tumble_up_z_max
        return tumbled, {"acc_z_mean_m_s2": acc_z, "up_z": up_z, "truth_agrees": tumbled == truth_tumbled}

    def reflex_gait(self) -> tuple[str, dict[str, Any]] | None:
        """The wall reflex's gait for the next epoch, or None when no wall is near."""
        x, y, yaw, _ = self.pose()
        half = self.arena.half_m
        walls = ((half - x, (1.0, 0.0)), (half + x, (-1.0, 0.0)), (half - y, (0.0, 1.0)), (half + y, (0.0, -1.0)))
        distance, (nx, ny) = min(walls)
        c = self.config
        backed_up_from, self._backup_from = self._backup_from, None
        if distance >= c.reflex_wall_distance_m:
            return None
        hx, hy = math.cos(yaw), math.sin(yaw)
        towards = hx * nx + hy * ny  # cosine of the angle between heading and the wall's normal
        facing = towards > 0
        # A backup that did not get the robot away from the wall (a gait that
        # hardly moves on this ground) would be repeated for ever: turn instead.
        stuck = backed_up_from is not None and distance < backed_up_from + c.reflex_min_backup_m
        if towards < -c.reflex_away_cos:
            gait = c.reflex_gait_away
        elif facing and distance < c.reflex_backup_distance_m and not stuck:
            gait = c.reflex_gait_backup
            self._backup_from = distance
        else:
            # the wall's normal left of the heading: turn right, and vice versa
            gait = c.reflex_gait_turn_right if hx * ny - hy * nx > 0 else c.reflex_gait_turn_left
        return gait, {"wall_distance_m": float(distance), "facing_wall": bool(facing), "stuck": bool(stuck)}


class EpochLoop:
    """The runner's handling between epochs, for whoever chooses the gaits: an agent (:func:`run_epochs`)
    or the caller of a Gymnasium environment (``collect.envs``).

    :meth:`run` runs the next epoch with the gait chosen for it: the wall
    reflex overrides the choice near a wall (the epoch gets a REFLEX event;
    the choice is in its info); after a tumble (TUMBLE event at the epoch's
    last sample) the robot is put upright at the same x, y and heading, and
    the next epoch carries a RESET event and it and the one after are
    DISCARDED. :meth:`state` is what a checkpoint needs to continue.
    """

    def __init__(self, sim: PuppySim, *, epoch: int = 0, discard_left: int = 0,
                 pending: list[tuple[EventKind, dict[str, Any]]] | None = None):
        self.sim = sim
        self.epoch = epoch
        self.discard_left = discard_left
        self.pending: list[tuple[EventKind, dict[str, Any]]] = list(pending or [])

    @classmethod
    def resume(cls, sim: PuppySim, loop: Mapping[str, Any]) -> EpochLoop:
        """The loop of a checkpoint's ``loop`` entry (its ``gait`` is the caller's)."""
        return cls(sim, epoch=int(loop["epoch"]), discard_left=int(loop["discard_left"]),
                   pending=[(EventKind(kind), dict(info)) for kind, info in loop["pending"]])

    def state(self, next_gait: str) -> dict[str, Any]:
        """The loop's state before its next epoch, JSON-serialisable, with the gait chosen for it."""
        return {"epoch": self.epoch, "gait": next_gait, "discard_left": self.discard_left,
                "pending": [[kind.value, info] for kind, info in self.pending]}

    def run(self, gait: str) -> EpochResult:
        """Run the next epoch with ``gait`` as chosen (before the reflex); return its result."""
        sim, epoch = self.sim, self.epoch
        reflex = sim.reflex_gait()
        if reflex is not None:
            self.pending.append((EventKind.REFLEX, {**reflex[1], "agent_gait": gait}))
            gait = reflex[0]
        if self.discard_left:
            self.pending.append((EventKind.DISCARDED, {}))
            self.discard_left -= 1
        result = sim.record_epoch(epoch, gait)
        t0, t_last = int(result.t_ns[0]), int(result.t_ns[-1])
        result.events.extend(Event(t0, kind, epoch, "", info) for kind, info in self.pending)
        self.pending = []
        if (under := sim.ground_under(result)) is not None:
            result.events.append(Event(t_last, EventKind.GROUND, epoch, "", under))
        tumbled, info = sim.tumbled(result)
        if tumbled:
            result.events.append(Event(t_last, EventKind.TUMBLE, epoch, "", info))
            x, y, yaw, _ = sim.pose()
            sim.put_down(x, y, yaw)
            self.pending.append((EventKind.RESET, {"x_m": x, "y_m": y, "yaw_rad": yaw}))
            self.discard_left = sim.config.discard_after_tumble
        self.epoch += 1
        return result


def run_epochs(sim: PuppySim, agent: Agent, n_epochs: int, *,
               on_epoch: Callable[[EpochResult], None] | None = None,
               resume: Mapping[str, Any] | None = None) -> Iterator[EpochResult]:
    """Run ``n_epochs`` epochs, yielding each EpochResult as it completes.

    The agent chooses every gait, the :class:`EpochLoop` handles the reflex
    and the tumbles. The agent's ``next_gait`` is called at the end of every
    epoch, before the result is yielded; what its ``decision_info()`` then
    returns (unless None) is logged as a DECISION event at the epoch's last
    sample. ``on_epoch`` (optional) is called with each result, for progress.

    Each result carries a ``checkpoint``: the loop's state (next epoch, its
    gait, pending events, epochs left to discard), the simulator's and the
    agent's (``checkpoint()``). ``resume`` takes such a checkpoint to continue
    a run: the simulator and the agent must have been restored from it
    (``PuppySim.restore``, the agent's ``restore``) first.
    """
    if n_epochs < 0:
        raise ValueError(f"n_epochs must be >= 0, got {n_epochs}")
    if resume is None:
        loop, gait = EpochLoop(sim), agent.first_gait()
    else:
        loop, gait = EpochLoop.resume(sim, resume["loop"]), str(resume["loop"]["gait"])
    while loop.epoch < n_epochs:
        result = loop.run(gait)
        gait = agent.next_gait(result)
        if (info := agent.decision_info()) is not None:
            result.events.append(Event(int(result.t_ns[-1]), EventKind.DECISION, result.epoch, "", info))
        result = result._replace(checkpoint={"loop": loop.state(gait), "sim": sim.checkpoint(),
                                             "agent": agent.checkpoint()})
        if on_epoch is not None:
            on_epoch(result)
        yield result
