"""The simulated sensor suite reads what the real one would (paper, Section 3.1)."""

import mujoco
import numpy as np
import pytest

from collect.agents import FixedAgent
from collect.gaits import Gait, load_gaits
from collect.runner import PuppySim, RunConfig, run_epochs
from puppy_data.schema import EPOCH_SAMPLES, LEGS, SAMPLE_PERIOD_NS, SENSOR_NAMES, TRUTH_NAMES

STAND = Gait("stand", 1.0, (0.0,) * 4, (0.0,) * 4, (0.0,) * 4)


def weight_n(model):
    return float(model.body_mass.sum() * -model.opt.gravity[2])


@pytest.fixture(scope="module")
def standing():
    sim = PuppySim("cardboard", seed=0, gaits={**load_gaits(), "stand": STAND})
    return sim, list(run_epochs(sim, FixedAgent("stand"), 2))[-1]


def test_an_epoch_is_100_samples_at_50_hz_with_every_channel(standing):
    _, result = standing
    assert result.t_ns.dtype == np.int64 and len(result.t_ns) == 100
    assert np.all(np.diff(result.t_ns) == SAMPLE_PERIOD_NS) and result.t_ns[0] % SAMPLE_PERIOD_NS == 0
    assert list(result.sensors) == list(SENSOR_NAMES) and list(result.truth) == list(TRUTH_NAMES)
    assert all(v.shape == (100,) and v.dtype == np.float64 for v in [*result.sensors.values(), *result.truth.values()])


def test_standing_still_the_foot_sensors_read_the_weight_along_the_tibias(standing):
    # A Webots force sensor reads the contact force along its axis, here the
    # tibia's. Standing, each foot's support is about vertical, so each reads
    # its share of the weight times the cosine of its tibia's tilt, and the
    # four shares add up to the weight.
    sim, result = standing
    m, d = sim.model, mujoco.MjData(sim.model)
    mujoco.mj_setState(m, d, sim.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(m, d)
    cos_tilt = {leg: d.xmat[m.body(f"tibia_{leg}").id][8] for leg in LEGS}  # z of the tibia's z axis
    assert all(0.3 < c < 0.95 for c in cos_tilt.values())  # the tibias lean: the readings are not the weight
    shares = sum(result.sensors[f"foot_{leg}"][-10:].mean() / cos_tilt[leg] for leg in LEGS)
    assert shares == pytest.approx(weight_n(m), rel=0.05)
    assert sum(result.sensors[f"foot_{leg}"].mean() for leg in LEGS) < 0.9 * weight_n(m)


def test_standing_still_the_accelerometer_reads_plus_g_on_z(standing):
    sim, result = standing
    g = -sim.model.opt.gravity[2]
    assert result.sensors["acc_z"].mean() == pytest.approx(g, rel=0.02)
    # the trunk leans a little (the centre of mass is ahead of the middle)
    assert np.hypot(result.sensors["acc_x"].mean(), result.sensors["acc_y"].mean()) < 0.2 * g


def test_at_rest_the_knees_are_bent(standing):
    _, result = standing
    for leg in LEGS:
        assert 0.7 < result.sensors[f"knee_{leg}"].mean() < 1.4


def test_in_free_fall_the_accelerometer_reads_about_zero():
    sim = PuppySim("foil", seed=0)
    sim.put_down(0.0, 0.0, 0.3)
    state = sim.state
    state[1 + 2] = 50.0  # the trunk 50 m up (the state starts with time)
    sim.restore({**sim.checkpoint(), "state": state.tolist()})
    readings = np.array([[sensors[f"acc_{c}"][0] for c in "xyz"]
                         for sensors, _ in (sim.step_sample(np.zeros(4)) for _ in range(20))])
    g = -sim.model.opt.gravity[2]
    # the first reading after the robot is put down is gravity alone (no earlier velocity)
    assert np.linalg.norm(readings[0]) == pytest.approx(g)
    # then no gravity: only the legs, swinging free on their springs, shake the trunk
    assert np.all(np.linalg.norm(readings[1:], axis=1) < 0.2 * g)
    assert np.linalg.norm(readings[1:].mean(axis=0)) < 0.03 * g


def test_the_accelerometer_reads_each_sample_periods_mean_acceleration():
    """As Webots' does: the velocity change since the previous sample over 20 ms, less gravity, in the
    trunk's axes, which is the mean over the period of MuJoCo's acceleration of each step."""
    sim = PuppySim("cardboard", seed=0)
    sim.record_epoch(0, "bound_left")
    start = sim.state
    recorded = sim.record_epoch(1, "bound_left")
    ours = np.column_stack([recorded.sensors[f"acc_{c}"] for c in "xyz"])[1:]
    m, d = sim.model, mujoco.MjData(sim.model)
    mujoco.mj_setState(m, d, start, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    targets, site, out = sim.hip_targets("bound_left"), m.site("imu").id, np.empty(6)
    per_step = np.empty((len(targets), 3))
    for j, target in enumerate(targets):
        d.ctrl[sim.puppy.hip_actuators] = target
        mujoco.mj_forward(m, d)
        mujoco.mj_rnePostConstraint(m, d)
        mujoco.mj_objectAcceleration(m, d, mujoco.mjtObj.mjOBJ_SITE, site, out, 1)  # site frame, + g up
        per_step[j] = out[3:]
        mujoco.mj_step(m, d)
    means = per_step.reshape(EPOCH_SAMPLES, -1, 3).mean(axis=1)[:-1]  # the periods before samples 1..99
    rms = np.sqrt(((ours - means) ** 2).mean(axis=0))
    assert np.all(rms < 0.1 * ours.std(axis=0)), (rms, ours.std(axis=0))


def test_the_hip_targets_change_every_20_ms_to_the_gaits_value_at_the_periods_end():
    sim = PuppySim("foil", seed=0)
    gait = sim.gaits["walk"]
    targets = sim.hip_targets("walk")
    period = round(sim.puppy.hip_target_period_s / sim.model.opt.timestep)
    assert period == 10  # 20 ms at 2 ms
    held = targets.reshape(-1, period, 4)
    assert np.all(held == held[:, :1])
    ends = (np.arange(len(held)) + 1) * sim.puppy.hip_target_period_s
    np.testing.assert_allclose(held[:, 0], gait.targets(ends), atol=1e-12)


def test_sensor_noise_has_the_asked_for_spread_and_is_seeded():
    def run(seed, noise):
        sim = PuppySim("foil", seed=seed, config=RunConfig(noise_std=noise))
        return list(run_epochs(sim, FixedAgent("walk"), 3))

    clean, noisy, again = run(0, {}), run(0, {"acc_z": 0.5, "knee_fl": 0.01}), run(0, {"acc_z": 0.5, "knee_fl": 0.01})
    diff = np.concatenate([n.sensors["acc_z"] - c.sensors["acc_z"] for n, c in zip(noisy, clean)])
    assert diff.std() == pytest.approx(0.5, rel=0.2)
    assert all(np.array_equal(n.sensors["foot_fl"], c.sensors["foot_fl"]) for n, c in zip(noisy, clean))
    assert all(np.array_equal(a.sensors["acc_z"], n.sensors["acc_z"]) for a, n in zip(again, noisy))


def test_noise_on_an_unknown_channel_is_refused():
    with pytest.raises(ValueError, match="unknown channels"):
        PuppySim("foil", config=RunConfig(noise_std={"acc_w": 1.0}))
