"""Sensor scheduling on the simulation clock, the noise corruptor, and the exo encoders."""

from __future__ import annotations

import math

from exosim.config import ImuNoiseConfig, SensorConfig
from exosim.sensors.base import Sensor, check_period_fits_tick
from exosim.sensors.encoders import ExoEncoders
from exosim.sensors.imu import Imu
from exosim.sensors.noise import VectorCorruptor, imu_corruptor, quantise, saturate

import mujoco
import numpy as np
import pytest

TICK = 0.002  # 500 Hz control loop

PENDULUM = """
<mujoco><option timestep="0.002"/>
  <worldbody><body name="thigh" pos="0 0 1">
    <joint name="exo_hip_l" type="hinge" axis="0 -1 0"/>
    <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.05" mass="7"/>
    <site name="imu" pos="0.05 0 -0.2"/>
  </body></worldbody>
  <sensor><accelerometer name="imu_acc" site="imu"/><gyro name="imu_gyro" site="imu"/></sensor>
</mujoco>
"""


class Clock(Sensor):
    """A sensor whose sample is just its measurement time."""

    def _reset(self, model, data, rng):
        pass

    def _measure(self, model, data, t):
        return t


def _model():
    model = mujoco.MjModel.from_xml_string(PENDULUM)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _run(sensor, model, data, seconds, tick=TICK):
    """Poll like the world loop: the clock accumulates tick by tick (with float rounding)."""
    got = []  # (poll time, sample)
    t = float(data.time)
    for _ in range(round(seconds / tick)):
        t += tick
        data.time = t
        got += [(t, s) for s in sensor.poll(model, data, t)]
    return got


def test_100hz_polled_at_500hz_gives_100_samples_per_second_at_the_right_times():
    model, data = _model()
    s = Clock("c", 100.0)
    s.check_tick(TICK)
    s.reset(model, data, np.random.default_rng(0))
    got = _run(s, model, data, 1.0)
    assert len(got) == 100
    times = np.array([g[1] for g in got])
    np.testing.assert_allclose(times, 0.01 * np.arange(1, 101), atol=1e-9)


def test_imu_at_100hz_gives_100_samples_per_second():
    model, data = _model()
    imu = Imu("left_thigh", "imu", SensorConfig(), flexion_axis_sign=-1.0)
    imu.reset(model, data, np.random.default_rng(0))
    got = _run(imu, model, data, 2.0)
    assert len(got) == 200
    np.testing.assert_allclose([s.t for _, s in got], 0.01 * np.arange(1, 201), atol=1e-9)


def test_delay_shifts_delivery_not_the_measurement_time():
    model, data = _model()
    s = Clock("c", 100.0, delay_s=0.02)
    s.reset(model, data, np.random.default_rng(0))
    got = _run(s, model, data, 1.0)
    # measured at 0.01 k, delivered at 0.01 k + 0.02: the last two are still pending at 1 s
    assert len(got) == 98
    for poll_t, meas_t in got:
        assert poll_t == pytest.approx(meas_t + 0.02, abs=1e-9)


def test_delay_that_is_not_a_whole_number_of_ticks_delivers_at_the_next_tick():
    model, data = _model()
    s = Clock("c", 100.0, delay_s=0.003)
    s.reset(model, data, np.random.default_rng(0))
    for poll_t, meas_t in _run(s, model, data, 0.5):
        assert poll_t == pytest.approx(meas_t + 0.004, abs=1e-9)  # first tick >= t + 3 ms


def test_15hz_at_500hz_lands_on_the_first_tick_at_or_after_each_nominal_time():
    model, data = _model()
    s = Clock("c", 15.0)
    s.jitter_ok = True
    s.check_tick(TICK)
    s.reset(model, data, np.random.default_rng(0))
    times = np.array([m for _, m in _run(s, model, data, 2.0)])
    assert len(times) == 30
    nominal = np.arange(1, 31) / 15.0
    assert np.all(times >= nominal - 1e-9)
    assert np.all(times < nominal + TICK - 1e-9)


def test_rate_none_samples_every_poll():
    model, data = _model()
    s = Clock("c", None)
    assert s.period_s == 0.0
    s.check_tick(TICK)
    s.reset(model, data, np.random.default_rng(0))
    assert len(_run(s, model, data, 0.1)) == 50


def test_period_must_fit_the_tick():
    with pytest.raises(ValueError, match=r"0\.01 s.*0\.003 s"):
        check_period_fits_tick(0.01, 0.003)
    with pytest.raises(ValueError, match="shorter"):
        check_period_fits_tick(0.001, 0.002, jitter_ok=True)
    check_period_fits_tick(0.01, 0.002)
    check_period_fits_tick(1 / 15, 0.002, jitter_ok=True)
    with pytest.raises(ValueError, match="rate"):
        Clock("c", -5.0)
    with pytest.raises(ValueError, match="delay"):
        Clock("c", 100.0, delay_s=-1.0)


def test_poll_before_reset_raises():
    model, data = _model()
    with pytest.raises(RuntimeError, match="reset"):
        Clock("c", 100.0).poll(model, data, 0.0)


# --- noise ----------------------------------------------------------------------------------
def test_saturation_and_quantisation_hand_computed():
    np.testing.assert_array_equal(saturate(np.array([20.0, -17.0, 3.0]), 16.0), [16, -16, 3])
    np.testing.assert_array_equal(quantise(np.array([0.3, -0.3, 0.124]), 0.25), [0.25, -0.25, 0])
    lsb = 16.0 / 32768  # 16-bit over +-16 g
    # 0.0003 g = 0.6144 LSB -> 1 LSB; 1.0 g is a whole number of LSBs
    np.testing.assert_array_equal(quantise(np.array([0.0003, 1.0]), lsb), [lsb, 1.0])
    # a 20 g spike saturates at 16 g (2^15 LSB); 2500 deg/s at 2000 deg/s;
    # 100 deg/s = 1638.4 LSB of 2000/32768 deg/s -> 1638 LSB = 99.9755859375 deg/s
    acc = VectorCorruptor(0.0, 0.0, 16.0, lsb, 0.01)
    gyro = VectorCorruptor(0.0, 0.0, 2000.0, 2000.0 / 32768, 0.01)
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(acc(np.array([20.0, -0.0003, 0.5]), rng), [16.0, -lsb, 0.5])
    np.testing.assert_array_equal(
        gyro(np.array([2500.0, -0.04, 100.0]), rng), [2000.0, -0.06103515625, 99.9755859375]
    )


def test_ideal_noise_config_changes_nothing_but_saturation():
    imu = imu_corruptor(ImuNoiseConfig.ideal(), 0.01)  # [acc g, gyro deg/s]
    rng = np.random.default_rng(0)
    v = np.array([0.123456789, -3.3, 15.9, 1999.9, -0.001, 123.456])
    np.testing.assert_array_equal(imu(v, rng), v)
    np.testing.assert_array_equal(
        imu(np.array([17.0, 0, 0, -2001.0, 5, 0]), rng), [16.0, 0, 0, -2000.0, 5, 0]
    )


def test_default_imu_quantisation_per_channel():
    imu = imu_corruptor(ImuNoiseConfig(), 0.01)
    imu.noisy = False  # look at range + LSB alone
    out = imu(np.array([20.0, 1.0, 0.0003, 2500.0, 100.0, -0.04]), np.random.default_rng(0))
    lsb_g, lsb_dps = 16 / 32768, 2000 / 32768
    np.testing.assert_array_equal(out, [16.0, 1.0, lsb_g, 2000.0, 1638 * lsb_dps, -lsb_dps])


def test_white_noise_and_bias_walk_have_the_configured_statistics():
    rng = np.random.default_rng(1)
    n = 20000
    white = VectorCorruptor(0.15, 0.0, 0.0, 0.0, 0.01)
    x = np.array([white(np.zeros(3), rng) for _ in range(n)])
    assert x.std() == pytest.approx(0.15, rel=0.03)
    assert abs(x.mean()) < 0.01
    walk = VectorCorruptor(0.0, 0.01, 0.0, 0.0, 0.01)  # 0.01 /sqrt(s) at 100 Hz
    b = np.array([walk(np.zeros(3), rng) for _ in range(n)])
    steps = np.diff(b, axis=0)
    assert steps.std() == pytest.approx(0.01 * math.sqrt(0.01), rel=0.03)


def test_same_seed_same_noise():
    def samples(seed):
        model, data = _model()
        imu = Imu("left_thigh", "imu", SensorConfig(), flexion_axis_sign=-1.0)
        imu.reset(model, data, np.random.default_rng(seed))
        return np.array(
            [np.r_[s.acc_g, s.gyro_dps, s.angle_deg] for _, s in _run(imu, model, data, 0.5)]
        )

    a, b, c = samples(7), samples(7), samples(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


# --- encoders -------------------------------------------------------------------------------
def test_exo_encoders_read_the_joint_and_the_cuff_force_every_tick():
    model, data = _model()
    calls = []

    def cuff(m, d, side):
        calls.append(side)
        return np.array([1.0, 2.0, 3.0])

    enc = ExoEncoders("left", cuff, resolution_rad=2 * math.pi / 2**14)
    enc.check_tick(TICK)
    enc.reset(model, data, np.random.default_rng(0))
    data.qpos[0] = 0.1
    data.qvel[0] = -0.5
    (s,) = enc.poll(model, data, 0.002)
    lsb = 2 * math.pi / 2**14
    assert s.angle_rad == pytest.approx(round(0.1 / lsb) * lsb, abs=1e-15)
    assert abs(s.angle_rad - 0.1) <= lsb / 2
    assert s.velocity_rad_s == -0.5
    np.testing.assert_array_equal(s.cuff_force_n, [1, 2, 3])
    assert (s.side, s.t, calls) == ("left", 0.002, ["left"])
    assert len(_run(enc, model, data, 0.1)) == 50


def test_exo_encoders_name_a_missing_joint():
    model, data = _model()
    with pytest.raises(KeyError, match="exo_hip_r"):
        ExoEncoders("right").reset(model, data, np.random.default_rng(0))
    with pytest.raises(ValueError, match="side"):
        ExoEncoders("middle")
