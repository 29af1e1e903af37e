"""Impedance controller: analytic torques, schedules, limits, hand-over, ramps, errors."""

import math
import time

import numpy as np
import pytest

from controllers.base import Controller, ControllerInput, TorqueLimits
from controllers.errors import ControllerConfigError, ControllerInputError
from controllers.impedance import (
    ImpedanceConfig,
    ImpedanceController,
    PhaseSchedule,
    divergence_gain,
    impedance_torque,
)
from controllers.phase import PhaseEstimate
from tests.controllers.helpers import DT, drive, sine_forecast

FAST = dict(ramp_in_strides=0.0, crossfade_s=0.0)


def test_impedance_torque_by_hand():
    # 30 * (0.2 - 0.1) + 2 * (0.5 - 1.0) + 0.5 = 3 - 1 + 0.5
    assert impedance_torque(0.1, 1.0, 0.2, 0.5, 30.0, 2.0, 0.5) == pytest.approx(2.5)
    out = impedance_torque(np.array([0.0, 0.1]), 0.0, 0.1, 0.0, 10.0, 0.0)
    assert np.allclose(out, [1.0, 0.0])
    with pytest.raises(ControllerInputError, match="-5"):
        impedance_torque(0, 0, 0, 0, -5.0, 1.0)
    with pytest.raises(ControllerInputError, match="nan"):
        impedance_torque(0, 0, 0, 0, 1.0, float("nan"))


def test_divergence_gain_by_hand():
    # 1 up to 15 deg, 0 from 30 deg, linear between: (30 - |e|) / 15
    got = [divergence_gain(e, 15.0, 30.0) for e in (0.0, 15.0, -20.0, 22.5, 30.0, 45.0)]
    assert got == pytest.approx([1.0, 1.0, 2 / 3, 0.5, 0.0, 0.0])
    with pytest.raises(ControllerInputError, match="20"):
        divergence_gain(1.0, 20.0, 10.0)
    with pytest.raises(ControllerInputError, match="nan"):
        divergence_gain(math.nan, 15.0, 30.0)


@pytest.mark.parametrize(
    "err_deg, expect_nm",
    [
        (10.0, 30.0 * math.radians(10.0)),  # within 15 deg: the plain law, 5.24 N m
        (20.0, 30.0 * math.radians(20.0) * 2 / 3),  # (30 - 20) / 15 of 10.47 N m
        (35.0, 0.0),  # beyond 30 deg: transparent (the plain law would ask 18.3 N m)
    ],
)
def test_assistance_fades_out_when_the_thigh_is_far_from_the_reference(err_deg, expect_nm):
    ctl = ImpedanceController(ImpedanceConfig(divergence_deg=(15.0, 30.0), **FAST))
    assert ctl.set_forecast(sine_forecast(10.0, 20.0), t=0.0)
    # the thigh moves like the reference, err_deg below it: only the K term acts

    def theta(t):
        return math.radians(10 + 20 * math.sin(2 * math.pi * t) - err_deg)

    def omega(t):
        return math.radians(20 * 2 * math.pi * math.cos(2 * math.pi * t))

    t, tau = drive(ctl, 3.0, 1.0, theta, omega)
    assert np.max(np.abs(tau[t > 1.0] - expect_nm)) < 0.03  # grid-derivative error only
    assert ctl.faults_handled["divergence_limited"] == (0 if err_deg < 15 else 1)


def test_config_rejects_bad_divergence_band():
    for bad in ((30.0, 15.0), (0.0, 10.0), (5.0, math.inf)):
        with pytest.raises(ControllerConfigError, match="divergence_deg"):
            ImpedanceConfig(divergence_deg=bad)
    with pytest.raises(ControllerConfigError, match="divergence_filter_s"):
        ImpedanceConfig(divergence_filter_s=-0.1)


def test_phase_schedule_linear_wraps_and_smooth_is_periodic():
    s = PhaseSchedule((0.0, 0.5), (10.0, 30.0))
    assert s(0.25) == pytest.approx(20.0) and s(0.75) == pytest.approx(20.0)
    assert s(0.9) == pytest.approx(14.0) and s(1.25) == pytest.approx(20.0)
    sm = PhaseSchedule((0.1, 0.4, 0.7), (5.0, 20.0, 10.0), kind="smooth")
    assert np.allclose(sm(np.array([0.1, 0.4, 0.7])), [5.0, 20.0, 10.0])
    eps = 1e-6
    assert sm(0.0) == pytest.approx(sm(1.0))
    assert (sm(eps) - sm(-eps)) == pytest.approx(sm(1 + eps) - sm(1 - eps), abs=1e-9)
    assert PhaseSchedule.constant(7.0)(np.array([0.0, 0.3, 0.99])).tolist() == [7.0] * 3


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(phases=(0.0, 0.0), values=(1.0, 2.0)), "increase"),
        (dict(phases=(0.0, 1.2), values=(1.0, 2.0)), "1.2"),
        (dict(phases=(0.0,), values=(1.0, 2.0)), "equally long"),
        (dict(phases=(0.0,), values=(1.0,), kind="cubic"), "'cubic'"),
    ],
)
def test_phase_schedule_rejects_bad_knots(kwargs, match):
    with pytest.raises(ControllerConfigError, match=match):
        PhaseSchedule(**kwargs)


def test_config_rejects_negative_gains():
    with pytest.raises(ControllerConfigError, match="-3"):
        ImpedanceConfig(k=PhaseSchedule((0.0, 0.5), (10.0, -3.0)))
    with pytest.raises(ControllerConfigError, match="crossfade_s"):
        ImpedanceConfig(crossfade_s=-1.0)


def test_reference_is_the_forecast_and_its_time_derivative():
    ctl = ImpedanceController(ImpedanceConfig(**FAST))
    assert ctl.set_forecast(sine_forecast(10.0, 20.0), t=0.0)
    T = 1.25
    for phi in (0.0, 0.1, 0.25, 0.6):
        th, om = ctl.reference(phi, T, t=1.0)
        assert math.degrees(th) == pytest.approx(10 + 20 * math.sin(2 * math.pi * phi), abs=0.05)
        om_true = 20 * 2 * math.pi * math.cos(2 * math.pi * phi) / T  # deg/s
        assert math.degrees(om) == pytest.approx(om_true, abs=0.01 * 20 * 2 * math.pi / T)


def test_steady_torque_matches_the_impedance_law():
    k = PhaseSchedule((0.0, 0.5), (20.0, 40.0))
    ctl = ImpedanceController(ImpedanceConfig(k=k, b=PhaseSchedule.constant(0.5), **FAST))
    ctl.set_forecast(sine_forecast(10.0, 20.0), t=0.0)
    # thigh 5 deg below the reference, moving at the reference rate: only the K term acts
    stride = 1.0

    def theta(t):
        return math.radians(10 + 20 * math.sin(2 * math.pi * t / stride) - 5.0)

    def omega(t):
        return math.radians(20 * 2 * math.pi * math.cos(2 * math.pi * t / stride) / stride)

    t, tau = drive(ctl, 3.0, stride, theta, omega)
    m = t > 1.0  # envelope open (recover_s = 0.5 s)
    phi = (t[m] / stride) % 1.0
    expect = k(phi) * math.radians(5.0)
    assert np.max(np.abs(tau[m] - expect)) < 0.03  # grid-derivative error only


def test_saturation_and_rate_limit_are_held():
    lim = TorqueLimits(peak_torque_nm=15.0, rate_limit_nm_per_s=300.0)
    ctl = ImpedanceController(ImpedanceConfig(limits=lim, divergence_deg=None, **FAST))
    ctl.set_forecast(sine_forecast(60.0, 20.0), t=0.0)  # 60 deg above: ~30 N m asked
    t, tau = drive(ctl, 2.0, 1.0, theta_rad=0.0)
    assert np.max(np.abs(tau)) <= 15.0
    assert np.max(np.abs(np.diff(np.concatenate([[0.0], tau])))) <= 300.0 * DT + 1e-9
    assert np.isclose(tau[-50:], 15.0).mean() > 0.5  # it does saturate
    assert ctl.faults_handled["guard_clamped"] == 0


def test_new_forecast_cross_fades_over_the_configured_time():
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=0.0, crossfade_s=0.2))
    ctl.set_forecast(np.full(100, 10.0) + np.linspace(0, 20, 100), t=0.0)
    old = ctl.reference(0.5, 1.0, 1.0)[0]
    ctl.set_forecast(np.full(100, 20.0) + np.linspace(0, 20, 100), t=1.0)  # +10 deg
    at = [math.degrees(ctl.reference(0.5, 1.0, 1.0 + s)[0] - old) for s in (0, 0.1, 0.2, 0.5)]
    assert at == pytest.approx([0.0, 5.0, 10.0, 10.0], abs=1e-9)  # smoothstep: half at half
    # a third forecast during the fade starts from the blend, without a jump
    ctl.set_forecast(np.full(100, 30.0) + np.linspace(0, 20, 100), t=1.1)
    assert math.degrees(ctl.reference(0.5, 1.0, 1.1)[0] - old) == pytest.approx(5.0)


def test_assistance_ramps_in_over_strides_and_out_on_request():
    ctl = ImpedanceController(ImpedanceConfig(ramp_in_strides=3.0, crossfade_s=0.0))
    assert ctl.set_forecast(np.full(100, 10.0) + np.linspace(0, 6, 100), t=0.0)
    events = {599: lambda c, t: c.begin_ramp_out(t)}  # at t = 6.0 s, ramp out over 1 s
    t, tau = drive(ctl, 8.0, 1.0, theta_rad=0.0, events=events)
    # mid-stride reference 13 deg and 6 deg/s (B = 1), thigh at rest at 0
    full = 30.0 * math.radians(13.0) + 1.0 * math.radians(6.0)
    i = np.searchsorted(t, [1.5, 4.5, 6.5, 7.05])
    assert tau[i[0]] == pytest.approx(1.49 / 3 * full, rel=1e-3)  # 1.49 strides since t=0.01
    assert tau[i[1]] == pytest.approx(full, rel=1e-3)
    assert tau[i[2]] == pytest.approx(0.5 * full, rel=1e-3)  # half-way out
    assert np.all(tau[i[3] :] == 0.0)


def test_feed_forward_adds_to_the_impedance_torque():
    ff = PhaseSchedule.constant(2.0)
    ctl = ImpedanceController(ImpedanceConfig(tau_ff=ff, **FAST))
    ctl.set_forecast(np.full(100, 0.0) + np.linspace(0, 10, 100), t=0.0)
    th = lambda t: math.radians(10 * (t % 1.0))  # noqa: E731  on the reference
    om = math.radians(10.0)
    t, tau = drive(ctl, 2.0, 1.0, theta_rad=th, omega_rad_s=om)
    assert np.allclose(tau[(t > 1.0) & ((t % 1.0) > 0.05) & ((t % 1.0) < 0.95)], 2.0, atol=0.05)


def test_no_forecast_means_no_torque():
    t, tau = drive(ImpedanceController(), 1.0, theta_rad=0.3)
    assert np.all(tau == 0.0)


def test_bad_inputs_raise_quoting_the_value():
    ctl = ImpedanceController()
    assert isinstance(ctl, Controller)
    with pytest.raises(ControllerInputError, match=r"\(3,\)"):
        ctl.set_forecast([1.0, 2.0, 3.0], t=0.0)
    obs = ControllerInput(0.01, PhaseEstimate(0.1, 1.0, 1.0), 0.0, 0.0)
    with pytest.raises(ControllerInputError, match="-0.01"):
        ctl.step(obs, -0.01)
    with pytest.raises(ControllerInputError, match="nan"):
        ctl.step(ControllerInput(0.01, PhaseEstimate(0.1, 1.0, 1.0), math.nan, 0.0), 0.01)
    with pytest.raises(ControllerInputError, match="1.5"):
        ctl.step(ControllerInput(0.01, PhaseEstimate(1.5, 1.0, 1.0), 0.0, 0.0), 0.01)


def test_time_comes_only_from_t_and_dt(monkeypatch):
    def no_clock(*_):
        raise AssertionError("the controller read the wall clock")

    for name in ("time", "perf_counter", "monotonic"):
        monkeypatch.setattr(time, name, no_clock)
    runs = []
    for _ in range(2):
        ctl = ImpedanceController()
        ctl.set_forecast(sine_forecast(), t=0.0)
        runs.append(drive(ctl, 2.0, 1.1, theta_rad=lambda t: 0.2 * math.sin(t))[1])
    assert np.array_equal(runs[0], runs[1])
