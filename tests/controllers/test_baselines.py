"""Baselines: transparent zero torque and the terrain-blind spline profile."""

import numpy as np
import pytest

from controllers.base import Controller
from controllers.baselines import (
    DEFAULT_HIP_ASSIST_KNOTS,
    SplineTorqueConfig,
    SplineTorqueController,
    ZeroTorqueController,
    spline_torque_profile,
)
from controllers.errors import ControllerConfigError
from tests.controllers.helpers import drive


def test_zero_torque_is_transparent():
    ctl = ZeroTorqueController()
    assert isinstance(ctl, Controller)
    _, tau = drive(ctl, 2.0, theta_rad=0.5, omega_rad_s=3.0, flags=lambda t: (False, False))
    assert np.all(tau == 0.0)


def test_spline_profile_is_periodic_normalised_and_hip_shaped():
    prof = spline_torque_profile(DEFAULT_HIP_ASSIST_KNOTS)
    x = np.linspace(0, 1, 2001)
    y = prof(x)
    assert np.max(np.abs(y)) == pytest.approx(1.0, abs=1e-6)
    assert prof(0.0) == pytest.approx(prof(1.0))
    assert prof(0.0, 1) == pytest.approx(prof(1.0, 1))  # C1 (and C2) across the wrap
    assert prof(0.06) > 0.9  # flexion assist around MHE / toe-off
    assert prof(0.55) < -0.7  # extension assist in early stance (heel strike ~0.49)
    assert abs(prof(0.28)) < 0.05  # quiet mid-swing


def test_spline_controller_follows_profile_after_ramp_in():
    ctl = SplineTorqueController(SplineTorqueConfig(profile_peak_nm=12.0, ramp_in_strides=2.0))
    assert isinstance(ctl, Controller)
    t, tau = drive(ctl, 5.0, stride_s=1.1)
    prof = spline_torque_profile(DEFAULT_HIP_ASSIST_KNOTS)
    m = t > 2.3  # after 2 strides
    expect = 12.0 * prof((t[m] / 1.1) % 1.0)
    assert np.max(np.abs(tau[m] - expect)) < 1e-9  # the profile's slew is below the rate limit
    assert np.max(np.abs(tau)) <= 12.0 + 1e-9
    i = np.searchsorted(t, 1.1)  # one stride of two: half the profile
    assert tau[i] == pytest.approx(0.5 * 12.0 * prof((t[i] / 1.1) % 1.0) * (1.09 / 1.1), rel=1e-6)


def test_spline_rejects_bad_knots_and_peaks():
    with pytest.raises(ControllerConfigError, match="increase"):
        spline_torque_profile(((0.0, 1.0), (0.5, 0.0), (0.4, -1.0)))
    with pytest.raises(ControllerConfigError, match="zero everywhere"):
        spline_torque_profile(((0.0, 0.0), (0.3, 0.0), (0.6, 0.0)))
    with pytest.raises(ControllerConfigError, match="-3"):
        SplineTorqueConfig(profile_peak_nm=-3.0)
