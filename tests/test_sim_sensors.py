"""The simulated sensor suite reads what the real one would (paper, Section 3.1)."""

import mujoco
import numpy as np
import pytest

from collect.agents import FixedAgent
from collect.gaits import Gait, load_gaits
from collect.runner import PuppySim, RunConfig, rate_limit, run_epochs
from puppy_data.schema import LEGS, SAMPLE_PERIOD_NS, SENSOR_NAMES, TRUTH_NAMES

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


def test_standing_still_the_feet_carry_the_robots_weight(standing):
    sim, result = standing
    feet = sum(result.sensors[f"foot_{leg}"] for leg in LEGS)
    assert feet.mean() == pytest.approx(weight_n(sim.model), rel=0.05)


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
    m, d = sim.model, mujoco.MjData(sim.model)
    d.qpos[:] = sim.puppy.rest_qpos(0.0, 0.0, 0.3)
    d.qpos[2] = 5.0
    for _ in range(50):
        mujoco.mj_step(m, d)
    acc = [d.sensordata[sim.puppy.sensor_index[f"acc_{c}"]] for c in "xyz"]
    assert np.linalg.norm(acc) < 0.1


def test_the_hip_targets_never_outrun_the_servos():
    sim = PuppySim("foil", seed=0)
    targets = np.vstack([sim.hip_targets(g) for g in sim.gaits])  # each from rest
    limit = sim.puppy.hip_max_speed_rad_s * sim.model.opt.timestep
    assert np.abs(np.diff(targets, axis=0)[:999]).max() <= limit + 1e-12
    assert np.abs(targets[0]).max() <= limit + 1e-12  # the first step moves off the rest targets (0)


def test_the_fast_rate_limiter_matches_the_step_by_step_one():
    rng = np.random.default_rng(0)
    t = np.arange(1000) * 0.002
    targets = 0.6 * np.sin(2 * np.pi * (t[:, None] - rng.uniform(size=4))) + rng.uniform(-0.5, 0.5, 4)
    start = rng.uniform(-1, 1, 4)
    slow = np.empty_like(targets)
    prev = start
    for k in range(len(t)):
        prev = slow[k] = prev + np.clip(targets[k] - prev, -0.013, 0.013)
    np.testing.assert_allclose(rate_limit(targets, start, 0.013), slow, atol=1e-12)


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
