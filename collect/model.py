"""The MuJoCo model of Puppy on one ground or a mixed arena: robot file + floor + arena.

The robot is ``collect/data/puppy.xml``; the floor (a plane or a bumpy
height field for one ground; for a mixed arena, a box or a height field per
tile, each with its ground's friction) and the arena walls are added at load
time with ``MjSpec``, so one robot file serves every ground and arena of the
catalogs. Lengths in m, angles in rad.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from puppy_data.schema import LEGS, SAMPLE_PERIOD_NS, SENSOR_NAMES, TRUTH_NAMES, tile_colours
from puppy_models.features import ACCS

from collect.grounds import Arena, ArenaLayout, Ground, bump_heights

ROBOT_FILE = Path(__file__).parent / "data" / "puppy.xml"

#: Base thickness of the height field below its lowest point, m (MuJoCo
#: needs a solid base for its collision prisms).
_HFIELD_BASE_M = 0.1
#: Thickness of a flat tile of a mixed arena (a box whose top is the floor), m.
_TILE_THICKNESS_M = 0.1

# Component suffixes of multi-dimensional MuJoCo sensors, in MuJoCo's order.
_SUFFIXES = {3: ("x", "y", "z"), 4: ("w", "x", "y", "z")}


def robot_spec(robot_file: Path = ROBOT_FILE) -> mujoco.MjSpec:
    """The robot of ``robot_file`` as an ``MjSpec``, with what it derives from the lab's numbers.

    The file gives the Webots model's constants; two of them take another
    form under MuJoCo's ``implicitfast`` integrator, which takes damping
    implicitly and stiffness explicitly:

    - a knee's damping becomes c + h k (N m s/rad; c the file's Webots
      dampingConstant, k its stiffness, h the time step): Webots' spring is
      an ODE joint stop, a backward-Euler spring, which damps by h k more;
    - a hip's position actuator gets kp = P kv (N m/rad, P the file's
      ``hip_controller_p``), Webots' velocity law V = P (target - angle)
      reached through kv, and its joint the armature h kv / 2 (kg m^2), the
      least inertia at which a saturated actuator's explicit step does not
      overshoot the commanded velocity.
    """
    spec = mujoco.MjSpec.from_file(str(robot_file))
    h, p = spec.option.timestep, float(spec.numeric("hip_controller_p").data[0])
    for leg in LEGS:
        knee = spec.joint(f"knee_{leg}")
        knee.damping[0] += h * knee.stiffness[0]
        hip = spec.actuator(f"hip_{leg}")
        kv = -hip.biasprm[2]
        hip.gainprm[0], hip.biasprm[1] = p * kv, -p * kv
        spec.joint(f"hip_{leg}").armature = h * kv / 2
    return spec


def webots_acceleration(vel: np.ndarray, previous_vel: np.ndarray | None, gravity: np.ndarray) -> np.ndarray:
    """What Webots' accelerometer (WbAccelerometer) reads at n consecutive samples, (n, 3) m/s^2 in the
    world frame: the change of the sensor point's velocity ``vel`` (n, 3; m/s, world frame) since the
    previous sample over the sample period (the period's mean acceleration), less ``gravity`` (3,).

    ``previous_vel`` is the velocity at the sample before the first; None when there is none (the
    robot was just put down, at rest), and the first sample then reads gravity alone. The simulator's
    accelerometer (:meth:`PuppyModel.accelerometer`) and the ODE cross-check read by this rule.
    """
    vel = np.asarray(vel)
    before = np.vstack([vel[:1] if previous_vel is None else np.asarray(previous_vel)[None], vel[:-1]])
    return (vel - before) / (SAMPLE_PERIOD_NS * 1e-9) - gravity


class PuppyModel:
    """A compiled model of Puppy on one ground or a mixed arena, and where to find things in it.

    Attributes
    ----------
    model : mujoco.MjModel
    ground : Ground or ArenaLayout
    arena : Arena
    sensor_index : dict[str, int]
        Channel name (``puppy_data.schema``) -> index into ``MjData.sensordata``.
    hip_actuators : np.ndarray of int, shape (4,)
        Actuator indices of the hips in leg order FL, FR, HL, HR.
    hip_controller_p : float
        Gain of the hip servos' position law, 1/s: commanded velocity = P x (target - angle).
    hip_max_speed_rad_s : float
        The servos' speed limit, rad/s (the cap of the commanded velocity in Webots).
    hip_target_period_s : float
        How often the controller sends new hip targets, s (PuPy: every 20 ms).
    heights : np.ndarray or None
        Ground height field in m (rows y, columns x) of one bumpy ground,
        None for flat ground and for mixed arenas.
    height_fields : list of (x0_m, y0_m, size_m, heights)
        Every height field of the floor: its south-west corner, side and heights.
    """

    def __init__(self, ground: Ground | ArenaLayout, arena: Arena, seed: int = 0):
        self.ground = ground
        self.arena = arena
        spec = robot_spec()
        rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
        self.heights = None
        if isinstance(ground, ArenaLayout):
            self.height_fields = _add_tiles(spec, ground, arena, rng)
        else:
            if ground.bumps is not None:
                self.heights = bump_heights(ground.bumps, arena.size_m, rng)
            _add_ground(spec, ground, arena, self.heights)
            self.height_fields = [] if self.heights is None else [(-arena.half_m, -arena.half_m, arena.size_m,
                                                                   self.heights)]
        self.model = spec.compile()
        # MuJoCo rescales given data to [0, 1], so the heights go in after
        # compiling, as fractions of each field's top (its ground's height_max_m).
        for k, (_, _, _, heights) in enumerate(self.height_fields):
            top = self.model.hfield_size[k, 2]
            adr = self.model.hfield_adr[k]
            self.model.hfield_data[adr:adr + heights.size] = (heights / top).ravel()

        m = self.model
        self.sensor_index: dict[str, int] = {}
        for i in range(m.nsensor):
            name, adr, dim = m.sensor(i).name, int(m.sensor_adr[i]), int(m.sensor_dim[i])
            names = [name] if dim == 1 else [f"{name}_{s}" for s in _SUFFIXES[dim]]
            self.sensor_index.update({n: adr + k for k, n in enumerate(names)})
        # Foot pressure is a 3-D net contact force projected on the tibia's
        # axis (see the robot file), made by foot_pressures().
        self.foot_force_columns: dict[str, tuple[list[int], list[int]]] = {}
        for leg in LEGS:
            force = [self.sensor_index.pop(f"foot_{leg}_{c}") for c in "xyz"]
            axis = [self.sensor_index.pop(f"tibia_axis_{leg}_{c}") for c in "xyz"]
            self.foot_force_columns[f"foot_{leg}"] = (force, axis)
        # the accelerometer's channels are computed (PuppyModel.accelerometer), not a MuJoCo sensor
        needed = [n for n in SENSOR_NAMES + TRUTH_NAMES
                  if not n.startswith("hip_target_") and n not in self.foot_force_columns and n not in ACCS]
        missing = [n for n in needed if n not in self.sensor_index]
        if missing:
            raise ValueError(f"robot file {ROBOT_FILE} lacks sensors for channels {missing}")
        #: sensordata columns of the imu site's velocity (world frame, m/s) and orientation (w, x, y, z)
        self.velocity_columns = [self.sensor_index[f"vel_{c}"] for c in "xyz"]
        self._quat_columns = [self.sensor_index[f"quat_{c}"] for c in "wxyz"]
        self.hip_actuators = np.array([m.actuator(f"hip_{leg}").id for leg in LEGS])
        self.hip_controller_p = float(m.numeric("hip_controller_p").data[0])
        self.hip_max_speed_rad_s = float(m.numeric("hip_max_speed_rad_s").data[0])
        self.hip_target_period_s = float(m.numeric("hip_target_period_s").data[0])
        self._drop_clearance_m = float(m.numeric("drop_clearance_m").data[0])
        knees = [m.joint(f"knee_{leg}").id for leg in LEGS]
        self._knee_qadr = [int(m.jnt_qposadr[j]) for j in knees]
        self._knee_rest = [float(m.qpos_spring[adr]) for adr in self._knee_qadr]
        #: The knees' damping as the Webots model gives it (its dampingConstant, N m s/rad), before
        #: :func:`robot_spec` added h k: what the ODE cross-check builds Webots' spring from.
        self.knee_damping_webots = [float(m.dof_damping[m.jnt_dofadr[j]] - m.opt.timestep * m.jnt_stiffness[j])
                                    for j in knees]
        self._scratch = mujoco.MjData(m)

    def foot_pressures(self, sensordata: np.ndarray) -> dict[str, np.ndarray]:
        """Foot pressure channels (N) from rows of sensordata, shape (n, nsensordata).

        As the Webots model's force sensor reads it: the net contact force
        on the foot projected on the tibia's axis, from the foot towards the
        knee (MuJoCo reports the force the foot exerts, hence the sign),
        clipped at 0 (the sensor's lookup table starts at 0).
        """
        return {name: np.maximum(-np.einsum("ij,ij->i", sensordata[:, force], sensordata[:, axis]), 0.0)
                for name, (force, axis) in self.foot_force_columns.items()}

    def accelerometer(self, sensordata: np.ndarray, previous_vel: np.ndarray | None) -> np.ndarray:
        """Accelerometer channels (n, 3) in m/s^2, acc_x, _y, _z, from rows of sensordata of n consecutive
        samples, shape (n, nsensordata).

        :func:`webots_acceleration` of the imu site's velocity, in the site's axes at each sample.
        ``previous_vel`` is the site's velocity (m/s, world frame) at the sample before the first row,
        or None (see :func:`webots_acceleration`).
        """
        world = webots_acceleration(sensordata[:, self.velocity_columns], previous_vel, self.model.opt.gravity)
        # into the site's axes: rotate by the conjugate of its orientation (w, x, y, z)
        quat = sensordata[:, self._quat_columns]
        u = -quat[:, 1:]
        t = 2.0 * np.cross(u, world)
        return world + quat[:, :1] * t + np.cross(u, t)

    def _depth_below_trunk(self, qpos: np.ndarray) -> float:
        """How far the robot's lowest point lies below the trunk origin in pose ``qpos``, m."""
        m, d = self.model, self._scratch
        d.qpos[:] = qpos
        d.qpos[2] = 0.0
        mujoco.mj_kinematics(m, d)
        lowest = 0.0
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0:
                continue
            up = d.geom_xmat[g].reshape(3, 3)[2]  # world z in the geom's frame
            size = m.geom_size[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                a = np.abs(up)  # the sum written out: BLAS's dot would run the CPU's own kernel
                reach = float(a[0] * size[0] + a[1] * size[1] + a[2] * size[2])
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CYLINDER:
                reach = float(size[0] * np.sqrt(max(0.0, 1 - up[2] ** 2)) + size[1] * abs(up[2]))
            else:
                reach = float(m.geom_rbound[g])  # a bound: exact for spheres
            lowest = min(lowest, float(d.geom_xpos[g, 2]) - reach)
        return -lowest

    def ground_height(self, x: float, y: float, radius: float = 0.2) -> float:
        """Highest point of the ground within ``radius`` m of (x, y), m."""
        highest = 0.0
        for x0, y0, size, heights in self.height_fields:
            n = heights.shape[0]
            cell = size / (n - 1)
            j0, j1 = (np.clip([(x - radius - x0) / cell, (x + radius - x0) / cell + 1], 0, n)).astype(int)
            i0, i1 = (np.clip([(y - radius - y0) / cell, (y + radius - y0) / cell + 1], 0, n)).astype(int)
            patch = heights[i0:i1, j0:j1]
            if patch.size:
                highest = max(highest, float(patch.max()))
        return highest

    def rest_qpos(self, x: float, y: float, yaw: float, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
        """Joint positions of the robot in its rest pose at (x, y) m, just above the ground.

        Hips at 0, knees at their spring rest angle; the trunk turned by
        ``yaw``, ``pitch``, ``roll`` (rad, applied in that order about z, y, x;
        roll = pi is upside down). The trunk is placed so the robot's lowest
        point is the drop clearance above the ground's highest point nearby.
        """
        q = self.model.qpos0.copy()
        quat = np.empty(4)
        mujoco.mju_euler2Quat(quat, np.array([roll, pitch, yaw]), "XYZ")
        q[3:7] = quat
        for adr, rest in zip(self._knee_qadr, self._knee_rest):
            q[adr] = rest
        q[0:3] = x, y, self.ground_height(x, y) + self._depth_below_trunk(q) + self._drop_clearance_m
        return q


# Floor and walls touch the robot (contype 1) but not each other. The
# floor's priority makes its friction the contact's friction.
_FLOOR = dict(contype=0, conaffinity=1, priority=1)


def _add_ground(spec: mujoco.MjSpec, ground: Ground, arena: Arena, heights: np.ndarray | None) -> None:
    """Add one ground over the whole arena, and the arena's walls and light, to the world body of ``spec``."""
    half = arena.half_m
    world = spec.worldbody
    common = dict(_FLOOR, rgba=[0.55, 0.5, 0.45, 1])
    if heights is None:
        world.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.1],
                       friction=[ground.friction, 0.005, 0.0001], **common)
    else:
        n = heights.shape[0]
        # Zeros here, the heights after compiling: MuJoCo rescales given data
        # to [0, 1], and the real maximum may lie below height_max_m.
        spec.add_hfield(name="ground", size=[half, half, ground.bumps.height_max_m, _HFIELD_BASE_M],
                        nrow=n, ncol=n, userdata=np.zeros(n * n).tolist())
        world.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname="ground",
                       friction=[ground.friction, 0.005, 0.0001], **common)
    _add_walls(spec, arena, common)


def _add_tiles(spec: mujoco.MjSpec, layout: ArenaLayout, arena: Arena,
               rng: np.random.Generator) -> list[tuple[float, float, float, np.ndarray]]:
    """Add a mixed arena's tiles, and the walls and light, to ``spec``; return its height fields
    (south-west corner x, y, side, heights; m), drawn from ``rng`` tile by tile, north-west first."""
    world = spec.worldbody
    half, tile = arena.half_m, layout.tile_m
    colour = tile_colours([[g.name for g in row] for row in layout.tiles])
    fields = []
    for r, row in enumerate(layout.tiles):
        for c, ground in enumerate(row):
            x0, y0 = -half + c * tile, half - (r + 1) * tile
            name, friction = f"ground_{r}_{c}", [ground.friction, 0.005, 0.0001]
            common = dict(_FLOOR, name=name, friction=friction, rgba=list(colour[ground.name]))
            if ground.bumps is None:
                world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[tile / 2, tile / 2, _TILE_THICKNESS_M / 2],
                               pos=[x0 + tile / 2, y0 + tile / 2, -_TILE_THICKNESS_M / 2], **common)
                continue
            # Bumps kept whole inside the tile: 3 sigma out a bump is e^-4.5 (1.1%) of its height.
            heights = bump_heights(ground.bumps, tile, rng, margin_m=3 * ground.bumps.radius_max_m)
            n = heights.shape[0]
            spec.add_hfield(name=name, size=[tile / 2, tile / 2, ground.bumps.height_max_m, _HFIELD_BASE_M],
                            nrow=n, ncol=n, userdata=np.zeros(n * n).tolist())
            world.add_geom(type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=name,
                           pos=[x0 + tile / 2, y0 + tile / 2, 0.0], **common)
            fields.append((x0, y0, tile, heights))
    _add_walls(spec, arena, dict(_FLOOR, rgba=[0.55, 0.5, 0.45, 1]))
    return fields


def _add_walls(spec: mujoco.MjSpec, arena: Arena, common: dict) -> None:
    """The four walls of the arena and the light over it."""
    world, half = spec.worldbody, arena.half_m
    t, h = arena.wall_thickness_m / 2, arena.wall_height_m / 2
    for name, pos, size in (
        ("wall_east", [half + t, 0, h], [t, half + 2 * t, h]),
        ("wall_west", [-half - t, 0, h], [t, half + 2 * t, h]),
        ("wall_north", [0, half + t, h], [half, t, h]),
        ("wall_south", [0, -half - t, h], [half, t, h]),
    ):
        world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size,
                       friction=[arena.wall_friction, 0.005, 0.0001], **common)
    world.add_light(pos=[0, 0, 5], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
