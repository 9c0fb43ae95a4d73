"""The robot on ODE (collect.ode_crosscheck): the same robot as the MuJoCo model, driven by Webots' law."""

import mujoco
import numpy as np
import pytest

from puppy_data.schema import LEGS

from collect.gaits import GAITS_FILE, held_target_times, load_gaits, read_gait_file
from collect.grounds import load_grounds
from collect.model import robot_spec
from collect.ode_crosscheck import STAT_CHANNELS, OdePuppy, gait_motion, load_ode, random_gait_statistics


@pytest.fixture(scope="module")
def ode():
    return load_ode()  # fails with the apt package to install when it is missing


@pytest.fixture(scope="module")
def cardboard():
    return load_grounds()["cardboard"]


def _hold_trunk(sim, ode):
    """Weld the trunk to the world, level, the legs in the air, at rest; returns the weld, which
    lives only as long as the Python object."""
    sim.put_down(0.0, 0.0, 0.0, settle=False)
    for body in sim.bodies.values():
        x, y, z = body.getPosition()
        body.setPosition((x, y, z + 0.5))
    return _weld_trunk(sim, ode)


def _weld_trunk(sim, ode):
    """Weld the trunk to the world where it is; the weld lives as long as the returned object."""
    weld = ode.FixedJoint(sim.world)
    weld.attach(sim.body("trunk"), None)
    weld.setFixed()
    return weld


def test_hip_follows_the_webots_law(ode, cardboard):
    """A free hip driven by a 1 Hz sine, targets held every 20 ms, follows the law stepped here:
    velocity P x (target - angle), capped at the speed limit (ODE's motor reaches it within a step)."""
    sim = OdePuppy(cardboard, ode=ode)
    weld = _hold_trunk(sim, ode)
    n = 1000
    target = 0.8 * np.sin(2 * np.pi * held_target_times(n, sim.dt, sim.target_period_s))
    law, angle = np.empty(n), 0.0
    got = np.empty(n)
    for k in range(n):
        angle += sim.dt * np.clip(sim.hip_p * (target[k] - angle), -sim.hip_max_speed, sim.hip_max_speed)
        law[k] = angle
        sim.step(np.array([target[k], 0.0, 0.0, 0.0]))
        got[k] = sim.joint_angles()[0][0]
    del weld
    assert np.abs(got - law).max() < 0.01
    assert 0.8 * 0.8 < np.ptp(got[500:]) / 2 < 0.8 * 0.9  # Webots' lag: about 0.85 of the swing


def test_hanging_knees_match_the_mujoco_model(ode, cardboard):
    """Legs hanging from a held trunk come to rest at the same knee angles in both engines: the
    same masses, centres of mass and springs."""
    sim = OdePuppy(cardboard, ode=ode)
    weld = _hold_trunk(sim, ode)
    for _ in range(1500):
        sim.step(np.zeros(4))
    del weld
    ode_knees = np.array(sim.joint_angles()[1])

    spec = robot_spec()
    spec.delete(spec.joint("root"))  # the trunk welded to the world
    m = spec.compile()
    d = mujoco.MjData(m)
    knees = [m.jnt_qposadr[m.joint(f"knee_{leg}").id] for leg in LEGS]
    d.qpos[knees] = m.qpos_spring[knees]
    for _ in range(1500):
        mujoco.mj_step(m, d)  # hip targets 0
    mj_knees = d.qpos[knees]
    rest = np.array(sim.knee_rest)
    assert np.all(np.abs(ode_knees - rest) > 0.003)  # gravity bends them off the spring's rest
    np.testing.assert_allclose(ode_knees, mj_knees, atol=2e-4)


def test_bound_walks_forwards_on_ode(ode, cardboard):
    """PuPy's stored bound moves forwards, upright, from every start (a whole-robot check)."""
    gait = read_gait_file(GAITS_FILE.parent / "pupy_gaits.toml")["bound_1Hz"]
    sim = OdePuppy(cardboard, ode=ode)
    motion = gait_motion(sim, gait, n_epochs=3)
    # a body without a joint is part of its parent's, as Webots merges such solids
    assert sim.body("camera_mount") is sim.body("trunk")
    assert len(sim.bodies) == 9  # the trunk, four femurs, four tibias
    assert motion.tumbles_per_100 == 0
    assert motion.forward_m_s > 0.03
    assert abs(motion.turn_deg_s) < 3


def test_a_bumpy_ground_is_the_mujoco_models_height_field_on_which_the_robot_stands(ode):
    """Styrofoam's bumps on ODE are the MuJoCo model's: at grid samples on the bumps a small ball
    resting on MuJoCo's surface touches ODE's exactly; between samples ODE's surface lies within
    2 mm of it. The robot put down there stands."""
    sim = OdePuppy(load_grounds()["styrofoam"], ode=ode)
    m = sim._puppy.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ((x0, y0, size, heights),) = sim._puppy.height_fields
    cell = size / (heights.shape[0] - 1)
    radius = 0.002

    def depth(x, y):
        """How deep a ball of ``radius`` centred on MuJoCo's surface at (x, y) m sinks into ODE's, m."""
        surface = 1.0 - mujoco.mj_ray(m, d, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1,
                                      np.array([-1], dtype=np.int32))
        ball = ode.GeomSphere(None, radius)
        ball.setPosition((x, y, surface))
        contacts = ode.collide(ball, sim.floor)
        return contacts[0].getContactGeomParams()[2] if contacts else None

    rng = np.random.default_rng(0)
    on_samples, between = [], []
    for i, j in rng.integers(100, heights.shape[0] - 100, size=(3000, 2)):
        if heights[j, i] > 0.01:  # on a bump
            on_samples.append(depth(x0 + i * cell, y0 + j * cell))
            between.append(depth(x0 + (i + 0.3) * cell, y0 + (j + 0.6) * cell))
    # (a field turned the wrong way round would put the bumps elsewhere, centimetres off)
    found = [sink for sink in on_samples if sink is not None]
    assert len(found) > 50
    np.testing.assert_allclose(found, radius, atol=1e-9)
    sinks = np.array([sink for sink in between if sink is not None])
    assert len(sinks) > 50 and np.all(np.abs(sinks - radius) < 0.002)
    sim.put_down(2.0, 3.0, 0.5)
    for _ in range(1000):
        sim.step(np.zeros(4))
    assert sim.pose()[3] > 0.95 and np.linalg.norm(sim.body("trunk").getLinearVel()) < 0.01


def test_standing_readings(ode, cardboard):
    """At rest the accelerometer reads gravity along the trunk's up axis and every foot reads a share
    of the weight along its tibia; held in the air the feet read nothing, and held tilted the
    accelerometer reads gravity's reaction in the trunk's axes. (On ODE the robot rocks on
    its knee springs for a few seconds after it is put down; friction holds the feet, so the readings
    along the tilted tibias need not add up to the weight.)"""
    sim = OdePuppy(cardboard, ode=ode)
    sim.put_down(0.0, 0.0, 0.0)
    for _ in range(1500):
        sim.step(np.zeros(4))
    reading = sim.step(np.zeros(4), sense=True)
    acc = np.array([reading[f"acc_{c}"] for c in "xyz"])
    assert np.linalg.norm(acc) == pytest.approx(9.81, abs=0.05)
    weight = 9.81 * sum(body.getMass().mass for body in sim.bodies.values())
    feet = np.array([reading[f"foot_{leg}"] for leg in LEGS])
    assert np.all(feet > 0.05 * weight) and feet.sum() < weight
    weld = _hold_trunk(sim, ode)
    for _ in range(50):
        reading = sim.step(np.zeros(4), sense=True)
    del weld
    assert all(reading[f"foot_{leg}"] == 0.0 for leg in LEGS)
    # held still and tilted, it reads gravity's reaction in the trunk's axes
    sim.put_down(0.0, 0.0, 0.4, roll=0.3, pitch=-0.2, settle=False)
    weld = _weld_trunk(sim, ode)
    for _ in range(50):
        reading = sim.step(np.zeros(4), sense=True)
    del weld
    R = np.array(sim.body("trunk").getRotation()).reshape(3, 3)
    np.testing.assert_allclose([reading[f"acc_{c}"] for c in "xyz"], R.T @ [0.0, 0.0, 9.81], atol=1e-3)


def test_random_gait_statistics_cover_every_channel_in_both_engines(ode):
    grounds = [load_grounds()["foil"]]
    stats = random_gait_statistics(grounds, load_gaits(), n_epochs=2, ode=ode)
    for engine in ("mujoco", "ode"):
        assert set(stats[engine]["std"]) == set(STAT_CHANNELS)
        assert all(stats[engine]["std"][c] > 0 for c in STAT_CHANNELS)
    # the same gait sequence drives both: the hips, which follow the targets, agree on the mean
    assert stats["ode"]["mean"]["hip_fl"] == pytest.approx(stats["mujoco"]["mean"]["hip_fl"], abs=0.02)
