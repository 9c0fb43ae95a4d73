"""The robot's geometry for ``puppy export foxglove``, read from the MuJoCo model the simulator runs.

:func:`robot_model` turns ``collect/data/puppy.xml`` into a
:class:`puppy_data.foxglove.RobotModel`: a frame per body below the trunk,
turned by its hinge joint's angle channel (``hip_<leg>``, ``knee_<leg>``: the
joints carry the channels' names), and the bodies' boxes and cylinders. A
body without a joint (the camera mount) is drawn in its parent's frame.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from puppy_data.foxglove import RobotLink, RobotModel, RobotShape

from collect.model import ROBOT_FILE

#: The site whose pose the truth channels (pos_*, quat_*) give (collect/data/puppy.xml's framepos/framequat).
TRUTH_SITE = "imu"


def _xyzw(wxyz: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = (float(v) for v in wxyz)
    return x, y, z, w


def _compose(pos_a, quat_a, pos_b, quat_b):
    """Pose b given in frame a, as a pose in a's parent (MuJoCo quaternions, w first)."""
    import mujoco

    rotated = np.zeros(3)
    mujoco.mju_rotVecQuat(rotated, np.asarray(pos_b, float), np.asarray(quat_a, float))
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, np.asarray(quat_a, float), np.asarray(quat_b, float))
    return np.asarray(pos_a, float) + rotated, quat


def robot_model(robot_file: Path = ROBOT_FILE) -> RobotModel:
    """The robot of ``robot_file`` (MJCF) as Foxglove draws it; the root body with a free joint is the trunk."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(robot_file))
    body = lambda i: m.body(i).name  # noqa: E731
    (trunk,) = [i for i in range(1, m.nbody)
                if m.body_jntnum[i] and m.jnt_type[m.body_jntadr[i]] == mujoco.mjtJoint.mjJNT_FREE]
    site = m.site(TRUTH_SITE)
    if m.site_bodyid[site.id] != trunk or not np.allclose(m.site_quat[site.id], (1, 0, 0, 0)):
        raise ValueError(f"{robot_file}: the truth site {TRUTH_SITE!r} must sit on the trunk with its axes")
    # Each body's frame, as (frame drawn in, position and orientation in that frame): jointless bodies
    # are folded into their parent's frame.
    frame_of = {trunk: (body(trunk), np.zeros(3), np.array([1.0, 0, 0, 0]))}
    links = []
    for i in range(trunk + 1, m.nbody):
        parent = int(m.body_parentid[i])
        if parent not in frame_of:
            continue  # not part of the robot (the floor, walls)
        frame, pos, quat = frame_of[parent]
        pos, quat = _compose(pos, quat, m.body_pos[i], m.body_quat[i])
        hinges = [j for j in range(m.body_jntadr[i], m.body_jntadr[i] + m.body_jntnum[i])
                  if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
        if not hinges:
            frame_of[i] = (frame, pos, quat)
            continue
        (j,) = hinges
        # A link turns about its own origin by the channel's angle: a body turned in its parent, a
        # joint off the body's origin or with a reference angle would be drawn wrong, so they are refused.
        if not (np.allclose(quat, (1, 0, 0, 0)) and np.allclose(m.jnt_pos[j], 0)
                and m.qpos0[m.jnt_qposadr[j]] == 0):
            raise ValueError(f"{robot_file}: body {body(i)!r} is turned in its parent or its joint lies off its "
                             "origin or has a reference angle; the export draws only links that turn about their "
                             "origin from their parent's axes")
        links.append(RobotLink(body(i), frame, tuple(pos.tolist()), tuple(m.jnt_axis[j].tolist()),
                               m.joint(j).name))
        frame_of[i] = (body(i), np.zeros(3), np.array([1.0, 0, 0, 0]))
    shapes = []
    kinds = {int(mujoco.mjtGeom.mjGEOM_BOX): "box", int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder"}
    for g in range(m.ngeom):
        b, kind = int(m.geom_bodyid[g]), kinds.get(int(m.geom_type[g]))
        if b not in frame_of or kind is None:
            continue
        frame, pos, quat = frame_of[b]
        pos, quat = _compose(pos, quat, m.geom_pos[g], m.geom_quat[g])
        size = m.geom_size[g]
        # MuJoCo sizes are half-extents (a cylinder: radius, half-height); Foxglove's are full.
        full = 2 * size if kind == "box" else 2 * size[[0, 0, 1]]
        shapes.append(RobotShape(frame, kind, tuple(full.tolist()), tuple(pos.tolist()),
                                 _xyzw(quat), tuple(round(float(c), 3) for c in m.geom_rgba[g])))
    return RobotModel(body(trunk), tuple((-m.site_pos[site.id]).tolist()), tuple(links), tuple(shapes))


__all__ = ["TRUTH_SITE", "robot_model"]
