"""IMU readings against the analytic kinematics of a driven thigh-like pendulum; angle fusion.

The pendulum: a hinge at the "hip" 1 m above the ground, flexion axis (0, -1, 0) as in
``exosim.conventions`` (+ = knee forward), site 0.2 m below the pivot and 0.05 m anterior
(like an IMU strapped on the front of the mid-thigh), site frame = body frame. It is driven
kinematically: (qpos, qvel, qacc) set to the prescribed motion and ``mj_inverse`` computes
the sensors of exactly that state.

Analytic expectation (derived here, independent of the code): the body is rotated about
world +y by psi = -theta. A point p = (px, 0, pz) fixed in the body has, in the body frame,
acceleration  psi'' (y x p) + psi'^2 y x (y x p) = psi'' (pz, 0, -px) - psi'^2 (px, 0, pz);
the accelerometer adds -gravity = +9.81 z_world = 9.81 (-sin psi, 0, cos psi) in the body
frame. The gyro reads (0, psi', 0). Two site frames are checked: the body frame (x forward,
z up) and the world's IMU site frame (``exosim.humanoid``: x up along the segment, y left,
z posterior), where a body-frame vector (bx, by, bz) reads (bz, by, -bx).
"""

from __future__ import annotations

import math

from exosim.config import SensorConfig
from exosim.sensors.fusion import AngleKalman, FusionConfig
from exosim.sensors.imu import STANDARD_GRAVITY, Imu, add_imu_sensors

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from filterpy.kalman import KalmanFilter

G = 9.81  # the model's gravity, m/s^2
PX, PZ = 0.05, -0.2  # IMU site in the thigh frame, m
A = math.radians(30.0)
W = 2 * math.pi  # 1 Hz


# site orientation in the thigh body (MJCF xyaxes) -> body-to-site map of a vector
FRAMES = {
    "x_fwd_z_up": ("1 0 0 0 1 0", lambda b: b),
    "x_up_z_post": ("0 0 1 0 1 0", lambda b: np.array([b[2], b[1], -b[0]])),
}


def pendulum_xml(with_sensors: bool = True, axis: str = "0 -1 0", frame: str = "x_fwd_z_up") -> str:
    sensors = (
        '<sensor><accelerometer name="imu_acc" site="imu"/><gyro name="imu_gyro" site="imu"/>'
        "</sensor>"
        if with_sensors
        else ""
    )
    return f"""
<mujoco><option timestep="0.002" gravity="0 0 -{G}"/>
  <worldbody><body name="thigh" pos="0 0 1">
    <joint name="hip" type="hinge" axis="{axis}"/>
    <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05" mass="7"/>
    <site name="imu" pos="{PX} 0 {PZ}" xyaxes="{FRAMES[frame][0]}"/>
  </body></worldbody>{sensors}
</mujoco>"""


def sine(t: float) -> tuple[float, float, float]:
    """theta(t) = 30 deg sin(2 pi t): (rad, rad/s, rad/s^2)."""
    return A * math.sin(W * t), A * W * math.cos(W * t), -A * W * W * math.sin(W * t)


def ramped_sine(t: float, ramp_s: float = 2.0) -> tuple[float, float, float]:
    """The same swing, faded in over ``ramp_s`` (starts from rest, like after calibration)."""
    if t < ramp_s:
        k = math.pi / ramp_s
        e, e1, e2 = (
            0.5 * (1 - math.cos(k * t)),
            0.5 * k * math.sin(k * t),
            0.5 * k * k * math.cos(k * t),
        )
    else:
        e, e1, e2 = 1.0, 0.0, 0.0
    s, c = math.sin(W * t), math.cos(W * t)
    return A * e * s, A * (e1 * s + e * W * c), A * (e2 * s + 2 * e1 * W * c - e * W * W * s)


def analytic(
    theta: float, theta_d: float, theta_dd: float, frame: str = "x_fwd_z_up"
) -> tuple[np.ndarray, np.ndarray]:
    """(specific force in g, angular velocity in deg/s), site frame, from the derivation above."""
    psi, pd, pdd = -theta, -theta_d, -theta_dd
    a = pdd * np.array([PZ, 0, -PX]) - pd**2 * np.array([PX, 0, PZ])
    a += G * np.array([-math.sin(psi), 0, math.cos(psi)])
    to_site = FRAMES[frame][1]
    return to_site(a) / STANDARD_GRAVITY, to_site(np.degrees([0.0, pd, 0.0]))


def drive(model, data, motion, seconds, imu, tick=0.002):
    """Set the prescribed state every tick, compute sensors, poll; returns (samples, states)."""
    out = []
    for i in range(1, round(seconds / tick) + 1):
        t = i * tick
        data.time = t
        state = motion(t)
        data.qpos[0], data.qvel[0], data.qacc[0] = state
        mujoco.mj_inverse(model, data)
        out += [(s, state) for s in imu.poll(model, data, t)]
    return out


def standing(model):
    data = mujoco.MjData(model)
    mujoco.mj_inverse(model, data)  # at rest, theta = 0
    return data


@pytest.mark.parametrize("frame", list(FRAMES))
@pytest.mark.parametrize("with_sensors", [True, False], ids=["mujoco_sensors", "computed"])
def test_ideal_readings_match_the_analytic_pendulum(with_sensors, frame):
    model = mujoco.MjModel.from_xml_string(pendulum_xml(with_sensors, frame=frame))
    data = standing(model)
    imu = Imu("left_thigh", "imu", SensorConfig.ideal(), flexion_axis_sign=-1.0)
    imu.reset(model, data, np.random.default_rng(0))
    got = drive(model, data, sine, 2.0, imu)
    assert len(got) == 200
    for s, state in got:
        acc, gyro = analytic(*state, frame=frame)
        np.testing.assert_allclose(s.acc_g, acc, atol=1e-9)
        np.testing.assert_allclose(s.gyro_dps, gyro, atol=1e-9)
        assert s.true_angle_deg == pytest.approx(math.degrees(state[0]), abs=1e-9)
    # the motion is dynamic: the reading departs from gravity alone by r alpha ~ 0.42 g
    dyn = max(np.abs(s.acc_g - analytic(st[0], 0.0, 0.0, frame)[0]).max() for s, st in got)
    assert dyn > 0.3


def test_at_rest_reads_plus_one_g_up_and_zero_rate():
    model = mujoco.MjModel.from_xml_string(pendulum_xml())
    data = standing(model)
    imu = Imu("x", "imu", SensorConfig.ideal())
    imu.reset(model, data, np.random.default_rng(0))
    (s,) = imu.poll(model, data, 0.01)
    np.testing.assert_allclose(s.acc_g, [0, 0, G / STANDARD_GRAVITY], atol=1e-12)
    np.testing.assert_allclose(s.gyro_dps, 0, atol=1e-12)
    assert s.angle_deg == pytest.approx(0, abs=1e-9)


def test_add_imu_sensors_builds_mujoco_sensors_at_the_site():
    root = mjcf.RootElement()
    body = root.worldbody.add("body", name="pelvis", pos=[0, 0, 1])
    body.add("joint", name="j", type="hinge", axis=[0, 1, 0])
    body.add("geom", type="sphere", size=[0.1], mass=1)
    body.add("site", name="imu_back", pos=[-0.1, 0, 0])
    acc_name, gyro_name = add_imu_sensors(root, "imu_back")
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, acc_name)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, gyro_name)
    assert model.sensor_type[a] == mujoco.mjtSensor.mjSENS_ACCELEROMETER
    assert model.sensor_type[g] == mujoco.mjtSensor.mjSENS_GYRO
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "imu_back")
    assert model.sensor_objid[a] == model.sensor_objid[g] == site
    with pytest.raises(KeyError, match="nope"):
        add_imu_sensors(root, "nope")


@pytest.mark.parametrize(
    ("axis", "sign", "label"),
    [("0 -1 0", -1.0, "thigh: + = flexion"), ("0 1 0", 1.0, "back: + = forward lean")],
)
@pytest.mark.parametrize("frame", list(FRAMES))
def test_sign_convention_of_the_angle(axis, sign, label, frame):
    """The joint turns +20 deg about its axis (flexion / forward lean) and holds."""
    model = mujoco.MjModel.from_xml_string(pendulum_xml(axis=axis, frame=frame))
    data = standing(model)
    imu = Imu("x", "imu", SensorConfig.ideal(), flexion_axis_sign=sign)
    imu.reset(model, data, np.random.default_rng(0))
    q = math.radians(20.0)

    def move(t):  # smooth 0 -> 20 deg in 1 s, then hold
        if t >= 1.0:
            return q, 0.0, 0.0
        return q * (t - math.sin(W * t) / W), q * (1 - math.cos(W * t)), q * W * math.sin(W * t)

    s, _ = drive(model, data, move, 3.0, imu)[-1]
    assert s.true_angle_deg == pytest.approx(20.0, abs=1e-9), label
    assert s.angle_deg == pytest.approx(20.0, abs=0.05), label


def test_calibration_zeroes_a_tilted_standing_pose():
    """Standing at 10 deg flexion: calibration makes that pose read 0."""
    model = mujoco.MjModel.from_xml_string(pendulum_xml())
    data = mujoco.MjData(model)
    data.qpos[0] = math.radians(10.0)
    mujoco.mj_inverse(model, data)
    imu = Imu("x", "imu", SensorConfig(), flexion_axis_sign=-1.0)
    imu.reset(model, data, np.random.default_rng(3))
    samples = [imu.poll(model, data, 0.01 * k)[0] for k in range(1, 101)]
    assert samples[-1].true_angle_deg == pytest.approx(0.0, abs=1e-9)
    assert abs(np.mean([s.angle_deg for s in samples])) < 0.2


@pytest.mark.parametrize("frame", list(FRAMES))
def test_default_noise_angle_tracks_truth_within_1_deg_rms_over_60_s(frame):
    """+-30 deg at 1 Hz for 60 s after a 2 s standing calibration (measured ~0.5 deg RMS)."""
    model = mujoco.MjModel.from_xml_string(pendulum_xml(frame=frame))
    rms = []
    for seed in range(3):
        data = standing(model)
        imu = Imu("left_thigh", "imu", SensorConfig(), flexion_axis_sign=-1.0)
        imu.reset(model, data, np.random.default_rng(seed))
        got = drive(model, data, ramped_sine, 60.0, imu)
        assert len(got) == 6000
        err = np.array([s.angle_deg - s.true_angle_deg for s, _ in got])
        truth = np.array([s.true_angle_deg for s, _ in got])
        assert truth.max() == pytest.approx(30.0, abs=0.1)  # sanity: it did swing +-30 deg
        rms.append(math.sqrt(np.mean(err**2)))
    print(f"{frame}: on-board angle RMS error over 60 s, seeds 0-2: {np.round(rms, 3)} deg")
    assert max(rms) < 1.0, rms


def test_angle_kalman_equals_filterpy_with_the_same_matrices():
    dt = 0.01
    cfg = FusionConfig()
    kf = AngleKalman(dt, cfg)
    kf.reset(angle_deg=0.0, bias_dps=0.3)
    ref = KalmanFilter(dim_x=2, dim_z=1, dim_u=1)
    ref.x = np.array([[0.0], [0.3]])
    ref.P = np.diag([cfg.init_angle_sd_deg**2, cfg.init_bias_sd_dps**2])
    ref.F = np.array([[1.0, -dt], [0.0, 1.0]])
    ref.B = np.array([[dt], [0.0]])
    ref.H = np.array([[1.0, 0.0]])
    ref.Q = np.diag([(cfg.gyro_sd_dps * dt) ** 2, cfg.bias_walk_dps_per_sqrt_s**2 * dt])
    rng = np.random.default_rng(0)
    prev = 0.3
    for _ in range(500):
        gyro = 50 * rng.standard_normal()
        tilt = 20 * rng.standard_normal()
        kf.step(gyro, tilt, 1.0)
        ref.predict(u=np.array([[0.5 * (gyro + prev)]]))  # trapezoidal rate
        prev = gyro
        ref.update(np.array([[tilt]]), R=np.array([[kf.measurement_var(gyro)]]))
        assert kf.angle == pytest.approx(ref.x[0, 0], abs=1e-9)
        assert kf.bias == pytest.approx(ref.x[1, 0], abs=1e-9)
    np.testing.assert_allclose([[kf.p00, kf.p01], [kf.p10, kf.p11]], ref.P, atol=1e-12)


def test_impacts_skip_the_accelerometer_update():
    kf = AngleKalman(0.01)
    kf.step(0.0, 45.0, 2.0)  # 2 g: rejected
    assert kf.angle == 0.0
    kf.step(0.0, 45.0, 1.0)
    assert kf.angle > 0.0
