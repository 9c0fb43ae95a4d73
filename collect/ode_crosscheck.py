"""The robot of ``collect/data/puppy.xml`` on ODE, the engine under the lab's Webots, run with the
settings of the lab's Webots worlds: a cross-check of what our MuJoCo model owes to MuJoCo.

The robot is the compiled MuJoCo model itself, rebuilt body by body in ODE (:class:`OdePuppy`: the
same masses, inertias, collision shapes, joints, knee springs and hip force limit), put down in the
same rest pose. What changes is what Webots did differently from MuJoCo
(``collect/data/webots_world.toml``): ODE's contacts and friction pyramid, ODE's joint motor for the
hips, Webots' spring and damper for the knees, Webots' body damping. A bumpy ground is ODE's height
field over the MuJoCo model's heights of the same seed; a tumble is the Webots supervisor's test.
The table is ``collect.gait_table``'s; ``--sensor-stats`` puts every channel's mean and spread in
random-gait runs beside MuJoCo's, read as the runner records them. ``docs/gaits.md`` ("The same
robot on ODE, the engine under Webots") gives the settings and the results. Run it as::

    python -m collect.ode_crosscheck [--epochs N] [--gaits FILE.toml] [--grounds FILE.toml]
    python -m collect.ode_crosscheck --sensor-stats EPOCHS   # channel statistics, MuJoCo beside ODE

It needs ODE's Python binding, which no wheel provides: Debian's ``python3-pyode``
(``apt-get install python3-pyode``; ODE 0.16), for the Python version of the environment.
"""

from __future__ import annotations

import glob
import importlib.machinery
import importlib.util
import math
import sys
import tomllib
from pathlib import Path
from typing import Any, Iterable, NamedTuple

import mujoco
import numpy as np

from puppy_data.errors import PuppyError
from puppy_data.schema import (DISCARD_AFTER_TUMBLE, EPOCH_DURATION_NS, EPOCH_SAMPLES, LEGS,
                               SENSOR_NAMES, EventKind)

from collect.gait_table import STARTS, GaitMotion, parse_table_args, print_table, table_parser
from collect.gaits import Gait, held_target_times, load_gaits, read_gait_file
from collect.grounds import Ground, load_arena, load_grounds
from collect.agents import RandomAgent
from collect.model import PuppyModel, webots_acceleration
from collect.runner import PuppySim, RunConfig, heading_motion, run_epochs

WEBOTS_WORLD_FILE = Path(__file__).parent / "data" / "webots_world.toml"
#: The channels of :func:`random_gait_statistics`: the 11 sensors and the hip angles.
STAT_CHANNELS = (*SENSOR_NAMES, *(f"hip_{leg}" for leg in LEGS))
FOOT_GEOMS = tuple(f"foot_{leg}" for leg in LEGS)

# ODE 0.16's joint parameter numbers (ode/common.h). PyODE's own ode.ParamFMax and the like are
# older ODE's, from before dParamLoVel and dParamHiVel were inserted: its ParamFMax (3) is
# dParamLoVel here, and a motor given it has no force.
_LO_STOP, _HI_STOP, _VEL, _FMAX, _STOP_ERP, _STOP_CFM = 0, 1, 2, 5, 9, 10
# ODE 0.16's contact flags (ode/contact.h): dContactBounce, and dContactApprox1_1 | dContactApprox1_2
# (friction pyramids scaled by the normal force in both directions; ode/contact.h's dContactApprox1
# also sets the rolling-friction bit, 0x4000, which nothing here uses).
_CONTACT_BOUNCE, _CONTACT_APPROX1 = 0x004, 0x3000


class CrosscheckError(PuppyError, RuntimeError):
    """The ODE cross-check cannot run here (a :class:`RuntimeError` too)."""


def load_ode():
    """Debian's ODE binding (python3-pyode) for this interpreter, imported by its file path so that
    nothing else of the system's packages comes in."""
    tag = sys.implementation.cache_tag  # e.g. cpython-311
    found = sorted(glob.glob(f"/usr/lib/python3/dist-packages/ode.{tag}-*.so"))
    if not found:
        raise CrosscheckError(None, f"ODE's Python binding for this Python ({tag}) is not installed: Debian's "
                                    "python3-pyode (apt-get install python3-pyode) is built for the system "
                                    "Python, which the environment's must match")
    loader = importlib.machinery.ExtensionFileLoader("ode", found[0])
    spec = importlib.util.spec_from_file_location("ode", found[0], loader=loader)
    module = importlib.util.module_from_spec(spec)
    try:
        loader.exec_module(module)
    except ImportError as e:
        raise CrosscheckError(found[0], f"ODE's Python binding does not load: {e}") from None
    return module


def load_webots_world(path: str | Path = WEBOTS_WORLD_FILE) -> dict[str, Any]:
    """The Webots world's physics settings (see ``collect/data/webots_world.toml``)."""
    with open(path, "rb") as f:
        return tomllib.load(f)


class OdePuppy:
    """Puppy on a ground of friction ``ground.friction`` (with its bumps of ``seed``, as the MuJoCo
    model draws them), in ODE with the Webots world's settings.

    Angles are those of the MuJoCo model (rad): a hip from 0, a knee from the straight leg.
    """

    def __init__(self, ground: Ground, world: dict[str, Any] | None = None, ode=None, seed: int = 0):
        self.ode = ode = ode or load_ode()
        self.settings = world = world or load_webots_world()
        self.ground = ground
        puppy = PuppyModel(ground, load_arena(), seed)
        m = puppy.model
        self.dt = float(world["time_step_s"])
        if abs(self.dt - m.opt.timestep) > 1e-12:
            raise CrosscheckError(WEBOTS_WORLD_FILE, f"time_step_s {self.dt} differs from the robot file's "
                                                     f"timestep {m.opt.timestep}")
        self._puppy, self._d = puppy, mujoco.MjData(m)
        d = self._rest_kinematics(0.0, 0.0, 0.0)
        # The ODE objects are made in one fixed order (world, floor, bodies, geoms, joints): ODE's
        # results depend on it.
        self.world = self._make_world(world)
        self.floor = ode.GeomPlane(None, (0.0, 0.0, 1.0), 0.0) if puppy.heights is None else self._height_field(puppy)
        self.contacts = ode.JointGroup()
        frames = self._make_bodies(d)
        self._place(d)
        self._make_geoms(d, frames)
        # the point of the accelerometer and the truth sensors, the imu site, in the trunk body's frame
        site = m.site("imu").id
        if self._root[int(m.site_bodyid[site])] != 1:
            raise CrosscheckError(None, "the imu site is not on the trunk")
        c, R = frames[1]
        self._imu = tuple(R.T @ (d.site_xpos[site] - c))
        # Joints: the trunk's free joint is no joint. PyODE destroys a joint with its Python object:
        # every joint is kept here.
        hinges = self._make_hinges(d)
        self.hips = self._make_hips(hinges)
        self.knees, self.knee_springs, self.knee_rest = self._make_knees(hinges, d)
        self.hip_p = puppy.hip_controller_p
        self.hip_max_speed = puppy.hip_max_speed_rad_s
        self.target_period_s = puppy.hip_target_period_s
        self._trunk = self.bodies[1]
        self._acc_vel = None
        # the tibias, whose bodies' z axes (from the foot towards the knee) the foot sensors read along
        self._tibias = [self.body(f"tibia_{leg}") for leg in LEGS]
        self._gravity = np.array(m.opt.gravity)
        contact = world["contact"]
        self._mode = (_CONTACT_BOUNCE if contact["bounce"] > 0 else 0) | _CONTACT_APPROX1
        self._bounce, self._bounce_vel = float(contact["bounce"]), float(contact["bounce_velocity_m_s"])
        self._max_points = int(contact["max_points"])

    def _make_world(self, settings: dict[str, Any]):
        """ODE's world with the Webots world's gravity, ERP, CFM and damping."""
        w = self.ode.World()
        w.setGravity(tuple(self._puppy.model.opt.gravity))
        w.setERP(settings["erp"])
        w.setCFM(settings["cfm"])
        # Webots turns a share lost per second into ODE's share per step
        w.setLinearDamping(1.0 - (1.0 - settings["linear_damping_per_s"]) ** self.dt)
        w.setAngularDamping(1.0 - (1.0 - settings["angular_damping_per_s"]) ** self.dt)
        return w

    def _make_bodies(self, d) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """One ODE body per MuJoCo body on a joint, with its group's mass and inertia; returns each
        body's frame (:meth:`_group_frames`) in the rest kinematics ``d``.

        A body without a joint (the camera mount) is merged into its parent's, as Webots merges
        solids that no joint separates. Each ODE body sits at its group's centre of mass, in the axes
        of the group's jointed body.
        """
        m = self._puppy.model
        self._body_ids = {m.body(b).name: b for b in range(1, m.nbody)}
        self._root = {}
        for b in range(1, m.nbody):
            self._root[b] = b if b == 1 or m.body_jntnum[b] else self._root[int(m.body_parentid[b])]
        self._groups = {r: [b for b in self._root if self._root[b] == r] for r in sorted(set(self._root.values()))}
        self.bodies: dict[int, Any] = {}  # jointed MuJoCo body id -> ODE body
        frames = self._group_frames(d)
        for r, members in self._groups.items():
            c, R = frames[r]
            inertia = np.zeros((3, 3))
            for b in members:
                Ri, arm = d.ximat[b].reshape(3, 3), d.xipos[b] - c
                inertia += (Ri @ np.diag(m.body_inertia[b]) @ Ri.T
                            + m.body_mass[b] * (arm @ arm * np.eye(3) - np.outer(arm, arm)))
            inertia = R.T @ inertia @ R
            mass = self.ode.Mass()
            mass.setParameters(float(m.body_mass[members].sum()), 0.0, 0.0, 0.0, inertia[0, 0], inertia[1, 1],
                               inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
            body = self.ode.Body(self.world)
            body.setMass(mass)
            self.bodies[r] = body
        return frames

    def _make_geoms(self, d, frames: dict[int, tuple[np.ndarray, np.ndarray]]) -> None:
        """The geoms that touch the floor (boxes and cylinders), fixed to their group's body; the feet's
        named by leg index."""
        m = self._puppy.model
        self.geoms = []  # those that touch the floor
        self._foot_of: dict[Any, int] = {}  # foot geom -> leg index
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b == 0 or m.geom_contype[g] == 0:
                continue
            kind, size = m.geom_type[g], m.geom_size[g]
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                geom = self.ode.GeomBox(None, tuple(2 * size))
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                geom = self.ode.GeomCylinder(None, float(size[0]), float(2 * size[1]))
            else:
                raise CrosscheckError(None, f"geom {m.geom(g).name or g} of type {kind} has no ODE counterpart here")
            c, R = frames[self._root[b]]
            geom.setBody(self.bodies[self._root[b]])
            geom.setOffsetPosition(tuple(R.T @ (d.geom_xpos[g] - c)))
            geom.setOffsetRotation(tuple((R.T @ d.geom_xmat[g].reshape(3, 3)).ravel()))
            self.geoms.append(geom)
            if m.geom(g).name in FOOT_GEOMS:
                self._foot_of[geom] = FOOT_GEOMS.index(m.geom(g).name)

    def _make_hinges(self, d) -> dict[str, tuple[int, Any]]:
        """An ODE hinge per jointed body but the trunk, at MuJoCo's anchor and axis: joint name ->
        (MuJoCo joint id, hinge)."""
        m = self._puppy.model
        hinges = {}
        for b in self._groups:
            if b == 1:
                continue
            parent = self.bodies[self._root[int(m.body_parentid[b])]]
            j = int(m.body_jntadr[b])
            if m.body_jntnum[b] != 1 or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                raise CrosscheckError(None, f"body {m.body(b).name} is not on one hinge")
            hinge = self.ode.HingeJoint(self.world)
            hinge.attach(self.bodies[b], parent)  # the child's angle relative to the parent, as MuJoCo's
            hinge.setAnchor(tuple(d.xanchor[j]))
            hinge.setAxis(tuple(d.xaxis[j]))
            hinges[m.joint(j).name] = (j, hinge)
        return hinges

    def _make_hips(self, hinges: dict[str, tuple[int, Any]]) -> list:
        """The hip hinges (FL FR HL HR), each with its actuator's force limit (N m) as a velocity motor."""
        m, puppy = self._puppy.model, self._puppy
        hips = []
        for leg, act in zip(LEGS, puppy.hip_actuators):
            j, hinge = hinges[f"hip_{leg}"]
            if int(m.actuator_trnid[act, 0]) != j:
                raise CrosscheckError(None, f"actuator hip_{leg} drives another joint")
            force = float(m.actuator_forcerange[act, 1]) if m.actuator_forcelimited[act] else math.inf
            hinge.setParam(_FMAX, force)
            hinge.setParam(_VEL, 0.0)
            hips.append(hinge)
        return hips

    def _make_knees(self, hinges: dict[str, tuple[int, Any]], d) -> tuple[list, list, list[float]]:
        """The passive knee hinges (FL FR HL HR), their springs and their rest angles (rad)."""
        m, puppy = self._puppy.model, self._puppy
        knees, springs, rest_angles = [], [], []
        for leg, c in zip(LEGS, puppy.knee_damping_webots):
            j, hinge = hinges[f"knee_{leg}"]
            hinge.setParam(_FMAX, 0.0)  # passive
            # Webots' spring and damper (WbHingeJoint::applyToOdeSpringAndDampingConstants): a
            # one-axis user motor with both stops at the rest angle, ERP = hk / (hk + c) and
            # CFM = 1 / (hk + c), told the hinge's angle every step.
            k = float(m.jnt_stiffness[j])
            spring = self.ode.AMotor(self.world)
            child = int(m.jnt_bodyid[j])
            spring.attach(self.bodies[child], self.bodies[self._root[int(m.body_parentid[child])]])
            spring.setMode(self.ode.AMotorUser)
            spring.setNumAxes(1)
            spring.setAxis(0, 1, tuple(d.xaxis[j]))
            rest = float(m.qpos_spring[m.jnt_qposadr[j]]) - float(d.qpos[m.jnt_qposadr[j]])  # built at rest: 0
            hk = self.dt * k
            for param, value in ((_LO_STOP, rest), (_HI_STOP, rest), (_STOP_ERP, hk / (hk + c)),
                                 (_STOP_CFM, 1.0 / (hk + c))):
                spring.setParam(param, value)
            knees.append(hinge)
            springs.append(spring)
            rest_angles.append(float(d.qpos[m.jnt_qposadr[j]]))
        return knees, springs, rest_angles

    def _height_field(self, puppy: PuppyModel):
        """The bumpy ground of ``puppy`` as ODE's height field: the same heights, m."""
        ode = self.ode
        ((x0, y0, size, heights),) = puppy.height_fields
        n = heights.shape[0]
        # ODE's height field is centred on its origin with y up, x across and z along its depth. Turned
        # so that its y is the world's z and its z the world's -y, its sample (column i, row j) lies at
        # world (x0 + i cell, y0 + size - j cell): the heights' rows taken north first. ODE reads the
        # array in place, so it is kept.
        self._heights = np.ascontiguousarray(heights[::-1].ravel(), dtype=np.float64)
        data = ode.HeightfieldData()
        # the solid under the lowest sample as deep as the MuJoCo field's base
        data.buildDouble(self._heights, False, size, size, n, n, 1.0, 0.0, float(puppy.model.hfield_size[0, 3]), 0)
        geom = ode.GeomHeightfield(data, True, None)
        geom.setPosition((x0 + size / 2, y0 + size / 2, 0.0))
        geom.setRotation((1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0))
        self._height_data = data
        return geom

    def _rest_kinematics(self, x: float, y: float, yaw: float, roll: float = 0.0, pitch: float = 0.0):
        """MuJoCo's kinematics of the robot file's rest pose (``PuppyModel.rest_qpos``)."""
        m, d = self._puppy.model, self._d
        d.qpos[:] = self._puppy.rest_qpos(x, y, yaw, roll, pitch)
        mujoco.mj_kinematics(m, d)
        return d

    def _group_frames(self, d) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Each ODE body's frame in MuJoCo's kinematics ``d``: its group's centre of mass and the
        axes of its jointed body."""
        m = self._puppy.model
        return {r: ((m.body_mass[members, None] * d.xipos[members]).sum(axis=0) / m.body_mass[members].sum(),
                    d.xmat[r].reshape(3, 3)) for r, members in self._groups.items()}

    def _place(self, d) -> None:
        """Every body where MuJoCo's kinematics ``d`` has it, at rest."""
        for r, (c, R) in self._group_frames(d).items():
            body = self.bodies[r]
            body.setPosition(tuple(c))
            body.setRotation(tuple(R.ravel()))
            body.setLinearVel((0.0, 0.0, 0.0))
            body.setAngularVel((0.0, 0.0, 0.0))
        self._acc_vel = None  # the accelerometer's last velocity, cleared as PuppySim.put_down does

    def put_down(self, x: float, y: float, yaw: float, *, roll: float = 0.0, pitch: float = 0.0,
                 settle: bool = True) -> None:
        """As ``PuppySim.put_down``: at rest in the MuJoCo model's rest pose at (x, y) m, heading
        ``yaw`` rad, tilted by ``roll`` and ``pitch``, the lowest point at the drop clearance, then
        (with ``settle``) held with the hips at 0 for the runner's settling time."""
        self._place(self._rest_kinematics(x, y, yaw, roll, pitch))
        for _ in range(int(round(RunConfig().settle_s / self.dt)) if settle else 0):
            self.step(np.zeros(4))

    def body(self, name: str):
        """The ODE body that holds the robot file's body ``name``."""
        return self.bodies[self._root[self._body_ids[name]]]

    def step(self, targets: np.ndarray, *, sense: bool = False) -> dict[str, float] | None:
        """One physics step with the hips driven towards ``targets`` (rad, FL FR HL HR).

        With ``sense``, the step starts at a sample: the readings there as ``PuppySim`` records them
        (:data:`STAT_CHANNELS`: knees and hips in rad, feet in N, accelerations in m/s^2): the foot
        force along the tibia from the step's contact forces, clipped at 0, and Webots'
        accelerometer, the imu's velocity change since the previous sensed step over the sample
        period, less gravity, in the trunk's axes (gravity alone for the first after a put-down).
        """
        for hinge, target in zip(self.hips, targets):
            v = self.hip_p * (target - hinge.getAngle())
            hinge.setParam(_VEL, max(-self.hip_max_speed, min(self.hip_max_speed, v)))
        for hinge, spring in zip(self.knees, self.knee_springs):
            spring.setAngle(0, hinge.getAngle())
        ode = self.ode
        feet = []
        for geom in self.geoms:
            for contact in ode.collide(geom, self.floor)[:self._max_points]:
                contact.setMode(self._mode)
                contact.setMu(self.ground.friction)
                contact.setBounce(self._bounce)
                contact.setBounceVel(self._bounce_vel)
                joint = ode.ContactJoint(self.world, self.contacts, contact)
                joint.attach(geom.getBody(), None)
                if sense and geom in self._foot_of:
                    joint.setFeedback(True)
                    feet.append((self._foot_of[geom], joint))
        if sense:  # the state the step starts from, as a MuJoCo sample reads it
            hips, knees = self.joint_angles()
            vel = np.array(self._trunk.getRelPointVel(self._imu))
            R = np.array(self._trunk.getRotation()).reshape(3, 3)
            acc = R.T @ webots_acceleration(vel[None], self._acc_vel, self._gravity)[0]
            self._acc_vel = vel
        self.world.step(self.dt)
        reading = None
        if sense:
            force = np.zeros((4, 3))
            for leg, joint in feet:
                force[leg] += joint.getFeedback()[0]  # on the foot
                # before the group destroys the joint: PyODE would clear the feedback of a dead one
                joint.setFeedback(False)
            axes = self.tibia_axes()
            reading = {**{f"knee_{leg}": knees[i] for i, leg in enumerate(LEGS)},
                       **{f"foot_{leg}": max(0.0, float(force[i] @ axes[i])) for i, leg in enumerate(LEGS)},
                       "acc_x": acc[0], "acc_y": acc[1], "acc_z": acc[2],
                       **{f"hip_{leg}": hips[i] for i, leg in enumerate(LEGS)}}
        self.contacts.empty()
        return reading

    def tibia_axes(self) -> list[np.ndarray]:
        """Each tibia's axis in the world, from the foot towards the knee (the foot sensors' axis)."""
        return [np.array(b.getRotation()).reshape(3, 3)[:, 2] for b in self._tibias]

    def pose(self) -> tuple[float, float, float, float]:
        """The imu site's (x, y) in m (where the truth sensors sit), the trunk's heading yaw in rad
        and its up axis' z."""
        R = np.array(self._trunk.getRotation()).reshape(3, 3)
        x, y, _ = self._trunk.getRelPointPos(self._imu)
        return x, y, math.atan2(R[1, 0], R[0, 0]), float(R[2, 2])

    def joint_angles(self) -> tuple[list[float], list[float]]:
        """Hip and knee angles now, rad, legs FL FR HL HR (knees from the straight leg)."""
        return ([h.getAngle() for h in self.hips],
                [k.getAngle() + rest for k, rest in zip(self.knees, self.knee_rest)])


class _Epoch(NamedTuple):
    tumbled: bool  #: the trunk's up axis below the Webots supervisor's limit at a sample
    first: tuple[float, float, float, float]  #: ``OdePuppy.pose()`` at the first sample
    last: tuple[float, float, float, float]  #: and at the last (1.98 s later), as ``EpochResult.motion`` spans
    readings: list[dict[str, float]]  #: with ``sense``, the 100 samples' readings


def _run_epoch(sim: OdePuppy, targets: np.ndarray, *, sense: bool = False) -> _Epoch:
    """One epoch of the per-step ``targets``, sampled every 20 ms at the state each sample period
    starts from, as ``PuppySim`` samples."""
    per_sample = len(targets) // EPOCH_SAMPLES
    up_limit = sim.settings["tumble"]["up_z"]
    poses, readings = [], []
    for k, target in enumerate(targets):
        sample = k % per_sample == 0
        if sample:
            poses.append(sim.pose())
        reading = sim.step(target, sense=sense and sample)
        if reading is not None:
            readings.append(reading)
    return _Epoch(any(up < up_limit for *_, up in poses), poses[0], poses[-1], readings)


def _epoch_targets(sim: OdePuppy, gait: Gait) -> np.ndarray:
    n_steps = int(round(EPOCH_DURATION_NS * 1e-9 / sim.dt))
    return gait.targets(held_target_times(n_steps, sim.dt, sim.target_period_s))


def gait_motion(sim: OdePuppy, gait: Gait, *, n_epochs: int = 8,
                starts: Iterable[tuple[float, float, float, float, float]] = STARTS) -> GaitMotion:
    """``gait`` for ``n_epochs`` epochs from each start, measured as ``collect.gait_table.gait_motion``
    does; a tumble puts the robot down upright where it lay and discards the next epochs."""
    targets = _epoch_targets(sim, gait)
    motion, tumbles, run = [], 0, 0
    for x, y, yaw, roll, pitch in starts:
        sim.put_down(x, y, yaw, roll=roll, pitch=pitch)
        discard = 0
        for epoch in range(n_epochs):
            result = _run_epoch(sim, targets)
            run += 1
            if result.tumbled:
                tumbles += 1
                x, y, yaw, _ = sim.pose()
                sim.put_down(x, y, yaw)
                discard = DISCARD_AFTER_TUMBLE
            elif discard:
                discard -= 1
            elif epoch > 0:
                motion.append(heading_motion(result.first[:3], result.last[:3]))
    return GaitMotion.of(motion, tumbles, run)


def random_gait_statistics(grounds: Iterable[Ground], gaits: dict[str, Gait], *, n_epochs: int,
                           choose: Iterable[str] | None = None, seed: int = 0, ode=None) -> dict[str, dict[str, Any]]:
    """Random-gait runs of ``n_epochs`` on each ground, in MuJoCo (``PuppySim`` with the repertoire
    ``gaits``, which must hold the wall reflex's gaits) and on ODE, the gaits drawn alike (the
    ``RandomAgent`` of ``seed`` over ``choose``, default every gait): each engine's mean and standard
    deviation of every channel of :data:`STAT_CHANNELS` over all samples of all grounds (tumbling
    ones included, as ``analyses.sensor_stats`` counts them; population std), and its tumbles per
    100 epochs, each engine's own test (MuJoCo: the runner's acc_z detector; ODE: the up axis
    below 0.15 at a sample).

    The sequences stay alike only while MuJoCo's wall reflex keeps out of it: ODE's floor has no
    walls, and a few hundred epochs from the middle of the 25-m arena seldom reach one.

    Returns ``{"mujoco": {...}, "ode": {...}}``, each ``{"mean": {channel: value}, "std": {...},
    "tumbles_per_100": float}``, in the channels' units (rad, N, m/s^2).
    """
    ode = ode or load_ode()
    choose = list(choose or gaits)
    samples = {"mujoco": [], "ode": []}
    tumbles = {"mujoco": 0, "ode": 0}
    grounds = list(grounds)
    for ground in grounds:
        sim = PuppySim(ground, seed=seed, gaits=gaits)
        for r in run_epochs(sim, RandomAgent(choose, seed=seed), n_epochs):
            samples["mujoco"].append(np.column_stack([r.sensors[c] if c in r.sensors else r.truth[c]
                                                      for c in STAT_CHANNELS]))
            tumbles["mujoco"] += r.has(EventKind.TUMBLE)
        twin = OdePuppy(ground, ode=ode)
        agent = RandomAgent(choose, seed=seed)
        twin.put_down(0.0, 0.0, 0.0)
        for epoch in range(n_epochs):
            gait = agent.first_gait() if epoch == 0 else agent.next_gait(None)
            result = _run_epoch(twin, _epoch_targets(twin, gaits[gait]), sense=True)
            samples["ode"].append(np.array([[r[c] for c in STAT_CHANNELS] for r in result.readings]))
            if result.tumbled:
                tumbles["ode"] += 1
                x, y, yaw, _ = twin.pose()
                twin.put_down(x, y, yaw)
    out = {}
    for engine, rows in samples.items():
        table = np.concatenate(rows)
        out[engine] = {"mean": dict(zip(STAT_CHANNELS, table.mean(axis=0).tolist())),
                       "std": dict(zip(STAT_CHANNELS, table.std(axis=0).tolist())),
                       "tumbles_per_100": 100.0 * tumbles[engine] / (n_epochs * len(grounds))}
    return out


def format_statistics(stats: dict[str, dict[str, Any]]) -> str:
    """:func:`random_gait_statistics` as a Markdown table, a row per channel."""
    lines = ["| channel | MuJoCo: mean | MuJoCo: std | ODE: mean | ODE: std |", "|---|---|---|---|---|"]
    for c in STAT_CHANNELS:
        lines.append(f"| {c} | " + " | ".join(f"{stats[e][k][c]:.3f}" for e in ("mujoco", "ode")
                                              for k in ("mean", "std")) + " |")
    lines.append(f"| tumbles per 100 epochs | {stats['mujoco']['tumbles_per_100']:.1f} | | "
                 f"{stats['ode']['tumbles_per_100']:.1f} | |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = table_parser("python -m collect.ode_crosscheck", __doc__.split("\n\n")[0])
    parser.add_argument("--sensor-stats", type=int, metavar="EPOCHS",
                        help="instead: every channel's mean and std in random-gait runs of EPOCHS epochs "
                             "per flat ground, in MuJoCo and on ODE")
    args = parse_table_args(parser, argv)
    if args.sensor_stats is not None and args.sensor_stats < 1:
        parser.error("--sensor-stats must be at least 1 epoch")
    if args.sensor_stats is not None and args.out:
        parser.error("--out writes the gait table, not --sensor-stats' statistics")
    try:
        ode = load_ode()
        gaits = read_gait_file(args.gaits) if args.gaits else load_gaits()
        grounds = list(load_grounds(args.grounds).values())
        if args.sensor_stats:
            # flat grounds only, as docs/classification.md measured them before bumps could be built
            grounds = [g for g in grounds if g.bumps is None]
            print(f"Random gaits, {args.sensor_stats} epochs on each flat ground "
                  f"({', '.join(g.name for g in grounds)}), every sample; knees and hips rad, feet N, "
                  "accelerations m/s^2.\n")
            print(format_statistics(random_gait_statistics(grounds, load_gaits(args.gaits), choose=gaits,
                                                           n_epochs=args.sensor_stats, ode=ode)))
            return
        sims = {g.name: OdePuppy(g, ode=ode) for g in grounds}
    except PuppyError as e:
        sys.exit(f"puppy: {e}")
    print_table({name: {g: gait_motion(sim, gait, n_epochs=args.epochs) for g, sim in sims.items()}
                 for name, gait in gaits.items()}, "ODE with the Webots world's settings", args)


if __name__ == "__main__":
    main()
