"""The hip exoskeleton: mass, coaxial joints, motor signs and lag, soft cuff, transparency.

Expectations: mass sums, geometry (coincident cuff sites when exo and hip angles agree),
the first-order law f(t) = F (1 - exp(-t / tau)), statics (the cuff's moment about the hip
balances the motor torque) and a massless frictionless exo leaving the swing unchanged.
"""

from __future__ import annotations

import math

import exosim  # noqa: F401
import exosim.exo as exo_mod
from exosim import conventions as cv
from exosim.config import ExoConfig
from exosim.errors import ConfigError
from exosim.exo import (
    CommandHold,
    attach_exo,
    cuff_force,
    encoder_pos_sensor,
    encoder_vel_sensor,
    validate_exo_config,
)
from exosim.humanoid import build_humanoid, build_subject_model
from exosim.subjects import get_subject

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

S01 = get_subject("S01")
DT = 0.002


def suspended(exo: ExoConfig | None, gravity: bool = True):
    """S01 with the pelvis welded in the air (no free joint, no floor), 2 ms, implicitfast."""
    root = build_subject_model(S01, exo)
    root.find("joint", cv.ROOT).remove()
    root.option.timestep = DT
    root.option.integrator = "implicitfast"
    if not gravity:
        root.option.gravity = [0, 0, 0]
    physics = mjcf.Physics.from_mjcf_model(root)
    return physics.model.ptr, physics.data.ptr, physics


def thigh_angle_deg(model, data, side: str) -> float:
    hip = data.body(cv.sided(cv.THIGH, side)).xpos
    knee = data.body(cv.sided(cv.SHANK, side)).xpos
    return math.degrees(cv.thigh_angle(hip, knee))


def test_exo_mass_and_parts():
    config = ExoConfig()
    root = build_humanoid(S01)
    attach_exo(root, config)
    model = mjcf.Physics.from_mjcf_model(root).model.ptr
    assert model.body_mass[model.body(cv.EXO_BELT).id] == pytest.approx(config.belt_mass_kg)
    for side in cv.SIDES:
        link = model.body(cv.sided(cv.EXO_LINK, side)).id
        assert model.body_mass[link] == pytest.approx(config.link_mass_kg)
        assert min(model.body_inertia[link]) > 0
    assert model.body_subtreemass[0] == pytest.approx(S01.mass_kg + 3.0)
    for g in range(model.ngeom):
        if model.geom(g).name.startswith("exo_"):
            assert model.geom_group[g] == cv.EXO_GEOM_GROUP
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
    with pytest.raises(ConfigError, match="already wears"):
        attach_exo(root, config)


def test_friction_and_motor_parameters():
    config = ExoConfig(viscous_nm_s_per_rad=0.2, coulomb_nm=0.5, peak_torque_nm=15.0)
    model, _, _ = suspended(config)
    for side in cv.SIDES:
        dof = model.joint(cv.sided(cv.EXO_HIP, side)).dofadr[0]
        assert model.dof_damping[dof] == pytest.approx(0.2)
        assert model.dof_frictionloss[dof] == pytest.approx(0.5)
        act = model.actuator(cv.sided(cv.EXO_MOTOR, side)).id
        np.testing.assert_allclose(model.actuator_ctrlrange[act], [-15, 15])
        np.testing.assert_allclose(model.actuator_forcerange[act], [-15, 15])


@pytest.mark.parametrize("side", cv.SIDES)
def test_exo_joints_are_coaxial_with_the_hip(side):
    model, data, _ = suspended(ExoConfig())
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    hip = model.joint(cv.sided("hip_flex", side)).id
    exo = model.joint(cv.sided(cv.EXO_HIP, side)).id
    np.testing.assert_allclose(data.xanchor[exo], data.xanchor[hip], atol=1e-12)
    np.testing.assert_allclose(data.xaxis[exo], data.xaxis[hip], atol=1e-12)
    cuff, thigh = cv.sided(cv.EXO_CUFF, side), cv.sided(cv.THIGH_CUFF, side)
    np.testing.assert_allclose(data.site(cuff).xpos, data.site(thigh).xpos, atol=1e-12)
    # the same flexion and ab/adduction on both chains keep the cuff sites together
    for flex, add in ((35.0, 0.0), (-20.0, 8.0), (70.0, -12.0)):
        data.qpos[:] = model.qpos0
        data.qpos[model.joint(cv.sided("hip_flex", side)).qposadr[0]] = math.radians(flex)
        data.qpos[model.joint(cv.sided("hip_add", side)).qposadr[0]] = math.radians(add)
        data.qpos[model.joint(cv.sided(cv.EXO_HIP, side)).qposadr[0]] = math.radians(flex)
        data.qpos[model.joint(cv.sided(cv.EXO_ABD, side)).qposadr[0]] = -math.radians(add)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.site(cuff).xpos, data.site(thigh).xpos, atol=1e-9)


@pytest.mark.parametrize("side", cv.SIDES)
@pytest.mark.parametrize("torque", [10.0, -10.0])
def test_positive_torque_flexes_the_hip_and_the_cuff_pushes_that_way(side, torque):
    model, data, _ = suspended(ExoConfig())
    other = "right" if side == "left" else "left"
    motor = model.actuator(cv.sided(cv.EXO_MOTOR, side)).id
    mujoco.mj_forward(model, data)
    start, start_other = thigh_angle_deg(model, data, side), thigh_angle_deg(model, data, other)
    push = []
    for k in range(100):  # 0.2 s
        data.ctrl[motor] = torque
        mujoco.mj_step(model, data)
        if k < 25:  # first 50 ms: the thigh still hangs near vertical
            push.append(cuff_force(model, data, side))
    moved = thigh_angle_deg(model, data, side) - start
    assert np.sign(moved) == np.sign(torque) and abs(moved) > 3.0
    assert abs(thigh_angle_deg(model, data, other) - start_other) < 0.5
    mujoco.mj_forward(model, data)  # sensors of the current state (mj_step's are one step old)
    encoder = data.sensor(encoder_pos_sensor(side)).data[0]
    assert np.sign(encoder) == np.sign(torque)
    assert encoder == pytest.approx(data.qpos[model.joint(cv.sided(cv.EXO_HIP, side)).qposadr[0]])
    velocity = data.sensor(encoder_vel_sensor(side)).data[0]
    assert np.sign(velocity) == np.sign(torque)
    fx = np.mean([f[0] for f in push[5:]])
    assert np.sign(fx) == np.sign(torque) and abs(fx) > 10.0  # N, forward for flexion


@pytest.mark.parametrize("side", cv.SIDES)
def test_cuff_moment_balances_the_motor_statically(side):
    """No gravity, the person's hip muscle holds -tau: the cuff's moment about the hip = tau."""
    tau = 12.0
    model, data, _ = suspended(ExoConfig(coulomb_nm=0.0), gravity=False)
    motor = model.actuator(cv.sided(cv.EXO_MOTOR, side)).id
    muscle = model.actuator(cv.muscle(cv.sided("hip_flex", side))).id
    for _ in range(500):  # 1 s to settle
        data.ctrl[motor], data.ctrl[muscle] = tau, -tau
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    force = cuff_force(model, data, side)
    hip = data.body(cv.sided(cv.THIGH, side)).xpos
    lever = data.site(cv.sided(cv.THIGH_CUFF, side)).xpos - hip
    flexion_axis = data.xaxis[model.joint(cv.sided("hip_flex", side)).id]
    moment = float(np.cross(lever, force) @ flexion_axis)
    assert moment == pytest.approx(tau, rel=0.01)
    assert force[0] > 0  # flexion torque: the cuff pushes the thigh forward


@pytest.mark.parametrize("time_constant", [0.010, 0.030])
def test_motor_torque_is_a_first_order_lag(time_constant):
    peak = 20.0
    model, data, _ = suspended(ExoConfig(time_constant_s=time_constant, peak_torque_nm=peak))
    motor = model.actuator(cv.sided(cv.EXO_MOTOR, "left")).id
    step = 8.0
    t, f = [], []
    for k in range(60):
        data.ctrl[motor] = step
        mujoco.mj_step(model, data)
        t.append((k + 1) * DT)
        f.append(data.actuator_force[motor])
    t, f = np.array(t), np.array(f)
    use = (f > 0) & (f < 0.95 * step)
    slope, _ = np.polyfit(t[use], np.log(1 - f[use] / step), 1)
    assert -1 / slope == pytest.approx(time_constant, rel=0.01)
    residual = np.log(1 - f[use] / step) - np.polyval([slope, _], t[use])
    assert np.abs(residual).max() < 1e-9  # exactly exponential
    lag = t[use][0] + math.log(1 - f[use][0] / step) * time_constant  # dead time before the rise
    assert lag == pytest.approx(DT, abs=1e-9)  # one step: MuJoCo applies act, then integrates it
    assert f[-1] == pytest.approx(step * (1 - math.exp(-(t[-1] - DT) / time_constant)))
    # commands beyond the peak are clipped
    for _ in range(200):
        data.ctrl[motor] = 50.0
        mujoco.mj_step(model, data)
    assert data.actuator_force[motor] == pytest.approx(peak, abs=1e-3)


def _swing(exo: ExoConfig | None, seconds: float = 1.0) -> np.ndarray:
    """Passive swing of the left hip released from 30 deg of flexion: hip angles, deg."""
    model, data, _ = suspended(exo)
    data.qpos[model.joint("hip_flex_l").qposadr[0]] = math.radians(30)
    if exo is not None:
        data.qpos[model.joint(cv.sided(cv.EXO_HIP, "left")).qposadr[0]] = math.radians(30)
    out = []
    for _ in range(int(seconds / DT)):
        data.ctrl[:] = 0.0
        mujoco.mj_step(model, data)
        if exo is not None:
            assert not data.actuator_force[model.actuator("exo_motor_l").id]
        out.append(math.degrees(data.qpos[model.joint("hip_flex_l").qposadr[0]]))
    return np.array(out)


def test_zero_command_is_transparent(monkeypatch):
    bare = _swing(None)
    assert bare.min() < 0  # it swings through vertical within the second
    # an ideal exo (no mass, friction or rotor inertia) changes nothing
    monkeypatch.setattr(exo_mod, "ROTOR_INERTIA_KGM2", 0.0)
    ideal = ExoConfig(viscous_nm_s_per_rad=0.0, coulomb_nm=0.0, belt_mass_kg=1e-3,
                      link_mass_kg=1e-3)  # fmt: skip
    assert np.abs(_swing(ideal) - bare).max() < 0.05
    # the default exo changes the swing only through its mass, inertia and friction: a little
    monkeypatch.undo()
    real = _swing(ExoConfig())
    assert np.abs(real - bare).max() < 2.0
    assert abs(real.min() - bare.min()) < 1.0


def test_bad_exo_config_is_rejected():
    with pytest.raises(ConfigError, match="peak_torque_nm = -5"):
        validate_exo_config(ExoConfig(peak_torque_nm=-5.0))
    with pytest.raises(ConfigError, match="cuff_timeconst_s"):
        attach_exo(build_humanoid(S01), ExoConfig(cuff_timeconst_s=0.0))


def test_command_hold_zero_order_hold_and_delay():
    hold = CommandHold(delay_s=0.005, control_period_s=0.010)
    seen = {}
    for k in range(30):  # physics at 1 ms; the controller's wish changes every step
        t = k * 0.001
        seen[k] = hold(t, float(k))
    # latched at t = 0 (value 0), 10 ms (10), 20 ms (20); each acts 5 ms later
    assert [seen[k] for k in (0, 4, 5, 9)] == [0.0, 0.0, 0.0, 0.0]
    assert [seen[k] for k in (14, 15, 24, 25, 29)] == [0.0, 10.0, 10.0, 20.0, 20.0]
    hold = CommandHold(delay_s=0.0, control_period_s=0.010, initial=-1.0)
    assert hold(0.0, 3.0) == 3.0  # no delay: acts at once
    assert hold(0.009, 4.0) == 3.0  # held between ticks
    assert hold(0.0100000001, 5.0) == 5.0
    hold.reset()
    assert hold(0.002, 7.0) == 7.0  # the first call after a reset latches (tick 0 is due)


def test_command_hold_copies_arrays_and_checks_arguments():
    hold = CommandHold(delay_s=0.0, control_period_s=0.01, initial=np.zeros(2))
    cmd = np.array([1.0, -2.0])
    out = hold(0.0, cmd)
    cmd[:] = 99.0
    np.testing.assert_array_equal(out, [1.0, -2.0])
    np.testing.assert_array_equal(hold(0.005, cmd), [1.0, -2.0])
    with pytest.raises(ConfigError, match="control_period_s"):
        CommandHold(control_period_s=0.0)
    with pytest.raises(ConfigError, match="delay_s"):
        CommandHold(delay_s=-0.001)
