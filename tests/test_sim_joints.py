"""The joints as the lab's Webots model integrates and drives them (collect/data/puppy.xml, collect.model)."""

import mujoco
import numpy as np
import pytest

from collect.model import robot_spec
from collect.runner import PuppySim
from puppy_data.schema import LEGS


def _held_robot(gravity=True):
    """The robot with its trunk welded to the world, its knees at the springs' rest: the model and its data."""
    spec = robot_spec()
    spec.delete(spec.joint("root"))
    if not gravity:
        spec.option.gravity = [0, 0, 0]
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos_spring
    return m, d


def _one_knee(damping):
    """A front tibia alone on its knee hinge (no gravity), with the robot's knee spring and ``damping``."""
    m, d = _held_robot()
    mujoco.mj_forward(m, d)
    j = m.joint("knee_fl").id
    b = m.body("tibia_fl").id
    # the tibia's inertia about the knee axis: its own about the centre of mass plus the parallel axis
    axis, offset = d.xaxis[j], d.xipos[b] - d.xanchor[j]
    inertia = d.ximat[b].reshape(3, 3) @ np.diag(m.body_inertia[b]) @ d.ximat[b].reshape(3, 3).T
    i_axis = float(axis @ inertia @ axis + m.body_mass[b] * (offset @ offset - (offset @ axis) ** 2))
    xml = f"""<mujoco><compiler angle="radian"/><option timestep="{m.opt.timestep}" integrator="{mujoco.mjtIntegrator(m.opt.integrator).name[6:].lower()}" gravity="0 0 0"/>
      <worldbody><body><joint name="knee" axis="0 1 0" stiffness="{m.jnt_stiffness[j]}" damping="{damping}"
        springref="{m.qpos_spring[m.jnt_qposadr[j]]}"/>
        <inertial pos="0 0 0" mass="{m.body_mass[b]}" diaginertia="{i_axis} {i_axis} {i_axis}"/></body></worldbody></mujoco>"""
    return m, j, i_axis, mujoco.MjModel.from_xml_string(xml)


def test_a_free_knee_moves_as_webots_backward_euler_spring():
    # Webots' spring is an ODE joint stop with ERP = hk / (hk + c) and CFM =
    # 1 / (hk + c): spring and damper both taken at the step's end,
    #   I (v1 - v0) / h = -k (q0 + h v1 - rest) - c v1.
    m, j, i_axis, _ = _one_knee(0.0)
    k, h, rest = float(m.jnt_stiffness[j]), float(m.opt.timestep), float(m.qpos_spring[m.jnt_qposadr[j]])
    c = 0.001  # the Webots model's dampingConstant (shared/reference: knee damping 0.001 N m s/rad)

    def reference(q, v, n=40):
        out = []
        for _ in range(n):
            v = (i_axis * v - h * k * (q - rest)) / (i_axis + h * c + h * h * k)
            q += h * v
            out.append(q)
        return np.array(out)

    def mujoco_knee(damping, q, v, n=40):
        *_, one = _one_knee(damping)
        d = mujoco.MjData(one)
        d.qpos[0], d.qvel[0] = q, v
        out = []
        for _ in range(n):
            mujoco.mj_step(one, d)
            out.append(d.qpos[0])
        return np.array(out)

    model_damping = float(m.dof_damping[m.jnt_dofadr[j]])
    assert model_damping == pytest.approx(c + h * k, abs=1e-15)
    for q0, v0 in [(rest + 0.3, 0.0), (rest - 0.2, 5.0), (rest, -8.0)]:
        ref = reference(q0, v0)
        np.testing.assert_allclose(mujoco_knee(model_damping, q0, v0), ref, rtol=0, atol=1e-12)
        assert np.abs(mujoco_knee(c, q0, v0) - ref).max() > 1e-4  # Webots' c alone is another spring


def _drive_hip(targets, *, load_n_m=0.0, gravity=False, armature=None):
    """Hip FL of the held robot driven with one target per physics step (rad), an optional constant
    external torque on it (N m); its angles and velocities per step."""
    m, d = _held_robot(gravity)
    hip = m.joint("hip_fl")
    qadr, dof = int(hip.qposadr[0]), int(hip.dofadr[0])
    if armature is not None:
        m.dof_armature[dof] = armature
    act = m.actuator("hip_fl").id
    angle, velocity = np.empty(len(targets)), np.empty(len(targets))
    for k, u in enumerate(targets):
        d.ctrl[act] = u
        d.qfrc_applied[dof] = load_n_m
        mujoco.mj_step(m, d)
        angle[k], velocity[k] = d.qpos[qadr], d.qvel[dof]
    return m, angle, velocity


def _servo_p_kv(m):
    act = m.actuator("hip_fl").id
    return float(m.actuator_gainprm[act, 0] / -m.actuator_biasprm[act, 2]), float(-m.actuator_biasprm[act, 2])


def _sag(load_n_m):
    """The held hip's angle at rest under a constant ``load_n_m`` with target 0, rad; and the model."""
    m, angle, velocity = _drive_hip(np.zeros(1500), load_n_m=load_n_m)
    assert abs(velocity[-50:]).max() < 1e-6  # at rest
    return angle[-50:].mean(), m


def test_a_loaded_hip_sags_by_the_load_over_kv_p():
    # Our velocity servo, force = kv (P (target - angle) - velocity), holds a
    # static load L at L / (kv P) off its target.
    sag, m = _sag(0.3)
    p, kv = _servo_p_kv(m)
    assert sag == pytest.approx(0.3 / (kv * p), rel=0.02)


@pytest.mark.xfail(strict=True, reason="the servo sags by load / (kv P), 0.03 rad at kv = 1: a stiffer one needs "
                                       "an armature of h kv / 2 (collect/data/puppy.xml, docs/gaits.md)")
def test_a_loaded_hip_holds_its_target_within_5_mrad():
    # ODE's motor holds a static load at its target.
    assert _sag(0.3)[0] < 0.005


def test_a_hip_takes_the_implicit_servos_share_of_the_velocity_error_off_in_a_step():
    # A target 0.02 rad away commands V = P x 0.02 = 0.2 rad/s, which the
    # servo reaches below maxForce. ODE's motor reaches V within the step;
    # the implicit servo takes kv h / (I + kv h) of the error off in each
    # (I the hip's inertia with its armature, at least h kv / 2: at most 2/3
    # off, the armature's third remains).
    m, angle, velocity = _drive_hip(np.full(6, 0.02))
    p, kv = _servo_p_kv(m)
    h = m.opt.timestep
    d = mujoco.MjData(m)
    d.qpos[:] = m.qpos_spring
    mujoco.mj_forward(m, d)
    inertia = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, inertia)
    dof = m.joint("hip_fl").dofadr[0]
    left = 1 - kv * h / (1 / np.linalg.inv(inertia)[dof, dof] + kv * h)  # the leg's knee moves with it
    assert left <= 1 / 3 + 0.02
    command = p * (0.02 - np.r_[0.0, angle[:-1]])  # the law's velocity for each step, from its start angle
    error = (command - velocity) / command
    assert error[0] == pytest.approx(left, abs=0.03)
    assert np.all(np.abs(error[2:]) < 0.15)
    assert angle[-1] == pytest.approx(0.02 * (1 - (1 - p * h) ** 6), rel=0.1)


def test_a_saturated_hip_does_not_overshoot_with_the_derived_armature():
    # A target step of 1 rad asks for far more than maxForce. The
    # saturated actuator's step is explicit; with an inertia of at least
    # h kv / 2 it can pass the commanded velocity by no more than the band in
    # which the servo is not saturated (maxForce / kv), and then follows it.
    # With less it overshoots further and swings about the command.
    targets = np.full(400, 1.0)
    m, angle, velocity = _drive_hip(targets)
    p, kv = _servo_p_kv(m)
    h, force = m.opt.timestep, float(m.actuator_forcerange[m.actuator("hip_fl").id, 1])
    assert m.dof_armature[m.joint("hip_fl").dofadr[0]] == pytest.approx(h * kv / 2)

    def overshoot(angle, velocity):
        return (velocity - p * (1.0 - np.r_[0.0, angle[:-1]])).max()  # rad/s past the law's velocity

    assert overshoot(angle, velocity) <= force / kv
    assert angle[-1] == pytest.approx(1.0, abs=0.01)
    _, angle, velocity = _drive_hip(targets, armature=h * kv / 4)
    assert overshoot(angle, velocity) > 2 * force / kv


def _free_hip_response(amplitude, freq_hz, seconds):
    """Drive hip FL of a robot held in the air (trunk welded) with a sine sent every 20 ms."""
    sim = PuppySim("foil", seed=0)
    dt = sim.model.opt.timestep
    period = round(sim.puppy.hip_target_period_s / dt)
    n = round(seconds / dt)
    target = amplitude * np.sin(2 * np.pi * freq_hz * ((np.arange(n) // period + 1) * period * dt))
    m, angle, _ = _drive_hip(target, gravity=True)
    return sim.puppy, dt, target, angle


def _sine_fit(t, y, freq_hz):
    """Amplitude and lag (s) of the freq_hz component of y."""
    x = np.c_[np.sin(2 * np.pi * freq_hz * t), np.cos(2 * np.pi * freq_hz * t), np.ones_like(t)]
    a, b, _ = np.linalg.lstsq(x, y, rcond=None)[0]
    return np.hypot(a, b), -np.arctan2(b, a) / (2 * np.pi * freq_hz)


def test_a_free_hip_follows_webots_first_order_servo_law():
    # Webots' position servo: velocity = P (target - angle), capped at
    # maxVelocity; the leg in the air has too little inertia for maxForce to
    # bind at 1 Hz. The continuous law executes 1 / sqrt(1 + (2 pi f / P)^2)
    # = 0.85 of a 1 Hz sine and lags it by atan(2 pi f / P) / (2 pi f) =
    # 0.089 s; targets held for 20 ms at the value of the period's end (as
    # PuPy sends them) take 10 ms off that lag.
    puppy, dt, target, angle = _free_hip_response(0.5, 1.0, 4.0)
    law, q = np.empty_like(angle), 0.0
    for k, u in enumerate(target):
        q += dt * np.clip(puppy.hip_controller_p * (u - q), -puppy.hip_max_speed_rad_s, puppy.hip_max_speed_rad_s)
        law[k] = q
    t = np.arange(len(angle)) * dt
    late = t > 2.0  # after the start-up transient
    amp, lag = _sine_fit(t[late], angle[late], 1.0)
    amp_law, lag_law = _sine_fit(t[late], law[late], 1.0)
    assert amp / 0.5 == pytest.approx(amp_law / 0.5, abs=0.01)
    assert lag == pytest.approx(lag_law, abs=0.003)
    assert 0.8 < amp / 0.5 < 0.9 and 0.065 < lag < 0.09
    assert np.abs(angle - law)[late].max() < 0.005


def test_the_velocity_cap_that_is_not_modelled_binds_rarely():
    # The actuator cannot cap the commanded velocity P (target - angle) at
    # maxVelocity (a clip of the state): measure how often the cap would
    # bind in random-gait walking.
    sim = PuppySim("foil", seed=3)
    m, d = sim.model, mujoco.MjData(sim.model)
    qadr = [m.jnt_qposadr[m.joint(f"hip_{leg}").id] for leg in LEGS]
    rng = np.random.default_rng(0)
    commands = []
    for gait in rng.choice(list(sim.gaits), 12):
        mujoco.mj_setState(m, d, sim.state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        targets = sim.hip_targets(str(gait))
        for k in range(0, len(targets)):
            d.ctrl[sim.puppy.hip_actuators] = targets[k]
            mujoco.mj_step(m, d)
            commands.append(sim.puppy.hip_controller_p * (targets[k] - d.qpos[qadr]))
        sim.step_epoch(str(gait))
    share = np.mean(np.abs(np.array(commands)) > sim.puppy.hip_max_speed_rad_s)
    assert share < 0.02
