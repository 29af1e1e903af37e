"""Safety: every fault kind handled without a crash, limits held, torque down in time."""

import math

import numpy as np
import pytest

from controllers.base import TorqueLimits
from controllers.baselines import SplineTorqueController
from controllers.errors import ControllerConfigError
from controllers.impedance import ImpedanceConfig, ImpedanceController
from controllers.safety import (
    ForecastGuard,
    SensorWatchdog,
    TorqueGuard,
    check_forecast,
    limit_torque,
)
from tests.controllers.helpers import DT, drive, sine_forecast
from tests.controllers.synthetic_gait import hip_cycle

LIM = TorqueLimits()  # 20 N m, 400 N m/s, fault ramp 100 ms


def reference_stride():
    return hip_cycle()(np.linspace(0, 1, 100))


def assert_limits(tau, lim=LIM):
    assert np.max(np.abs(tau)) <= lim.peak_torque_nm
    steps = np.abs(np.diff(np.concatenate([[0.0], tau])))
    assert np.max(steps) <= lim.rate_limit_nm_per_s * DT * (1 + 1e-9)


# --- forecasts -----------------------------------------------------------------------------
def test_check_forecast_reasons():
    good = reference_stride()
    assert check_forecast(good) is None
    nan = good.copy()
    nan[[3, 50]] = [np.nan, np.inf]
    assert check_forecast(nan) == "non-finite values at 2 samples"
    assert "thigh range" in check_forecast(good - 40.0)
    jump = good.copy()
    jump[60:] += 15.0
    assert "jump of" in check_forecast(jump)
    assert "implausible range" in check_forecast(np.full(100, 5.0) + np.linspace(0, 2, 100))


def test_guard_keeps_the_previous_then_falls_back_to_none():
    g = ForecastGuard(max_consecutive_rejects=3)
    good = reference_stride()
    assert g.offer(good, 0.0).accepted
    for k in range(2):
        assert not g.offer(np.full(100, np.nan), 1.0 + k).accepted
        assert np.array_equal(g.trajectory, good)
    g.offer(np.full(100, np.nan), 3.0)
    assert g.trajectory is None
    assert g.faults_handled == {"forecast_rejected": 3, "forecast_fallback_zero": 1}
    assert g.offer(good + 1.0, 4.0).accepted and g.consecutive_rejects == 0


def test_forecast_nan_holds_then_ramps_to_zero_within_fault_ramp():
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.0, max_consecutive_rejects=2))
    good = sine_forecast(10.0, 20.0)
    bad = np.full(100, np.nan)
    events = {0: lambda c, t: c.set_forecast(good, t)}
    events[150] = lambda c, t: c.set_forecast(bad, t)  # first reject: previous trajectory holds
    events[250] = lambda c, t: c.set_forecast(bad, t)  # second: zero torque, ramped
    events[400] = lambda c, t: c.set_forecast(good, t)  # back
    t, tau = drive(ctl, 5.0, 1.0, theta_rad=0.0, events=events)
    ref_ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.0))
    _, tau_ref = drive(ref_ctl, 5.0, 1.0, theta_rad=0.0, events={0: events[0]})
    assert np.array_equal(tau[:250], tau_ref[:250])  # the first reject changed nothing
    t_fault = t[250]
    assert np.all(tau[(t >= t_fault + LIM.fault_ramp_s) & (t < 4.0)] == 0.0)
    assert np.max(np.abs(tau[t > t_fault + 2.0])) > 1.0  # assistance is back
    assert_limits(tau)
    assert ctl.faults_handled["forecast_rejected"] == 2
    assert ctl.faults_handled["forecast_fallback_zero"] == 1


def run_with_dropout(ctl, kind, start_s=2.0, duration_s=0.3):
    """100 Hz IMU / 15 Hz camera into a watchdog; one sensor silent for ``duration_s``.

    Returns (t, torque, watchdog, ok, last) with ok[i] = both sensors fresh at tick i and
    ``last`` the time of the dropped sensor's last sample before the dropout.
    """
    wd = SensorWatchdog()
    cam_next = [0.0]
    ok, fed = [], []

    def flags(t):
        silent = start_s <= t < start_s + duration_s
        if not (kind == "imu" and silent):
            for s in wd.config.required_imus:
                wd.imu(s, t)
            if kind == "imu" and t < start_s:
                fed.append(t)
        if t + 1e-9 >= cam_next[0]:
            cam_next[0] += 1 / 15
            if not (kind == "camera" and silent):
                wd.camera(t)
                if kind == "camera" and t < start_s:
                    fed.append(t)
        st = wd.status(t)
        ok.append(st.imu_ok and st.camera_ok)
        return st.imu_ok, st.camera_ok

    t, tau = drive(ctl, 4.0, 1.0, theta_rad=0.0, flags=flags)
    return t, tau, wd, np.array(ok), fed[-1]


@pytest.mark.parametrize("kind, timeout", [("imu", 0.03), ("camera", 0.2)])
def test_sensor_dropout_ramps_torque_down_in_time_and_back(kind, timeout):
    # the thigh held 30-50 deg off the reference: the divergence fade is off for this test
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.0, divergence_deg=None))
    ctl.set_forecast(sine_forecast(40, 10), 0.0)  # ~17-20 N m asked for the thigh at 0
    t, tau, wd, ok, last_data = run_with_dropout(ctl, kind, start_s=2.0, duration_s=0.5)
    declared = t[np.argmax(~ok & (t > 1.0))]
    assert declared <= last_data + timeout + DT + 1e-9  # stale after the stated timeout
    assert np.max(np.abs(tau[(t >= 1.5) & (t < 1.95)])) > 10.0  # assisting before
    # once declared, |torque| stays under an envelope falling to zero in fault_ramp_s
    env = LIM.peak_torque_nm * np.clip(1 - (t - declared + DT) / LIM.fault_ramp_s, 0, 1)
    m = (t >= declared) & (t < 2.5)
    assert np.all(np.abs(tau[m]) <= env[m] + 1e-9)
    assert np.all(tau[(t >= declared + LIM.fault_ramp_s - DT) & (t < 2.5)] == 0.0)
    assert np.max(np.abs(tau[t > 3.5])) > 10.0  # back up when data returns
    assert_limits(tau)
    assert wd.faults_handled[f"{kind}_stale"] == 1
    assert ctl.faults_handled[f"{kind}_fault_ramped"] == 1
    assert ctl.faults_handled["guard_clamped"] == 0


def test_a_sensor_not_yet_fresh_at_the_start_is_no_fault_episode():
    # the camera's first frame comes 0.1 s in (a run's first ticks precede it): the torque
    # waits for it, but that is the start, not a fault; a later blackout still counts once
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.0, divergence_deg=None))
    ctl.set_forecast(sine_forecast(40, 10), 0.0)

    def flags(t):
        return True, 0.1 <= t < 2.0 or t >= 2.5

    t, tau = drive(ctl, 4.0, 1.0, theta_rad=0.0, flags=flags)
    assert np.all(tau[t < 0.1] == 0.0)  # nothing before the camera is fresh
    assert np.max(np.abs(tau[(t > 0.5) & (t < 2.0)])) > 10.0
    assert ctl.faults_handled["camera_fault_ramped"] == 1  # the blackout at 2.0 s only
    assert ctl.faults_handled["imu_fault_ramped"] == 0


def test_spline_controller_ramps_down_on_imu_dropout_but_ignores_the_camera():
    t, tau, _, _, _ = run_with_dropout(SplineTorqueController(), "imu", 2.0, 0.5)
    assert np.all(tau[(t >= 2.0 + 0.03 + LIM.fault_ramp_s + DT) & (t < 2.5)] == 0.0)
    assert_limits(tau)
    t2, tau2, _, _, _ = run_with_dropout(SplineTorqueController(), "camera", 2.0, 0.5)
    _, tau_ref = drive(SplineTorqueController(), 4.0, 1.0)
    assert np.array_equal(tau2, tau_ref)


def test_watchdog_never_seen_is_stale_and_counts_episodes_once():
    wd = SensorWatchdog()
    assert not wd.status(0.0).imu_ok and wd.faults_handled["imu_stale"] == 0
    for s in wd.config.required_imus:
        wd.imu(s, 0.0)
    assert wd.status(0.03).imu_ok and not wd.status(0.05).imu_ok
    wd.status(0.06)
    assert wd.faults_handled["imu_stale"] == 1


# --- torque limits ---------------------------------------------------------------------------
def test_limit_torque_by_hand():
    assert limit_torque(50.0, 0.0, 20.0, 400.0, 0.01) == 4.0  # rate: 4 N m per 10 ms
    assert limit_torque(50.0, 18.0, 20.0, 400.0, 0.01) == 20.0  # peak
    assert limit_torque(-50.0, 0.0, 20.0, 400.0, 0.01) == -4.0
    assert limit_torque(10.0, 10.0, 20.0, 400.0, 0.01, envelope_nm=7.0) == 7.0  # envelope
    assert limit_torque(3.0, 2.0, 20.0, 400.0, 0.01) == 3.0


def test_torque_guard_clamps_and_counts():
    g = TorqueGuard(LIM)
    assert g(3.0, 0.01) == 3.0
    assert g(50.0, 0.01) == 7.0  # +4 N m per tick at 400 N m/s
    assert g(float("nan"), 0.01) == 3.0  # non-finite -> 0, rate-limited toward it
    assert g.faults_handled == {"guard_clamped": 2, "guard_nonfinite": 1}
    g.previous = 19.0
    assert g(25.0, 1.0) == 20.0


def test_limits_must_allow_the_fault_ramp():
    with pytest.raises(ControllerConfigError, match="need >= 200"):
        TorqueLimits(peak_torque_nm=20.0, rate_limit_nm_per_s=100.0, fault_ramp_s=0.1)
    with pytest.raises(ControllerConfigError, match="-1"):
        TorqueLimits(peak_torque_nm=-1.0)


def test_limits_hold_under_random_abuse():
    rng = np.random.default_rng(7)
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.5, crossfade_s=0.05))
    events = {}
    for i in rng.choice(800, size=40, replace=False):
        kind = rng.integers(3)
        traj = [
            sine_forecast(rng.uniform(-10, 60), rng.uniform(5, 30)),
            np.full(100, np.nan),
            sine_forecast(10, 20) + 30 * (np.arange(100) > 50),
        ][kind]
        events[int(i)] = lambda c, t, traj=traj: c.set_forecast(traj, t)
    theta = lambda t: math.radians(40 * math.sin(7 * t) * math.cos(1.3 * t))  # noqa: E731
    flags = lambda t: (bool((t * 7) % 3 > 0.4), bool((t * 3) % 5 > 0.5))  # noqa: E731
    t, tau = drive(
        ctl,
        8.0,
        0.9,
        theta_rad=theta,
        omega_rad_s=lambda t: 5 * math.cos(7 * t),
        flags=flags,
        events=events,
    )
    assert_limits(tau)
    assert ctl.faults_handled["guard_clamped"] == 0
