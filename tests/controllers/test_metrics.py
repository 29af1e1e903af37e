"""Metrics against hand-computed values."""

import math

import numpy as np
import pytest

from controllers.errors import ControllerInputError
from controllers.metrics import (
    assist_fraction,
    exo_work_j,
    exo_work_per_stride,
    human_hip_torque_rms_change_pct,
    interaction_force_rms_n,
    peak_torque_nm,
    rms,
    saturation_fraction,
    tracking_rmse_deg,
)


def test_tracking_rmse_by_hand():
    # errors 3, -4, 0, 0 -> sqrt(25 / 4) = 2.5; the NaN sample is left out
    assert tracking_rmse_deg([3, -4, 1, 2, np.nan], [0, 0, 1, 2, 5]) == pytest.approx(2.5)
    with pytest.raises(ControllerInputError, match="shape"):
        tracking_rmse_deg([1, 2], [1, 2, 3])


def test_exo_work_of_constant_torque_on_a_sine():
    # tau = 2 N m, omega = sin(t) over one period: +4 J on [0, pi], -4 J on [pi, 2 pi]
    t = np.linspace(0, 2 * np.pi, 2001)
    pos, neg = exo_work_j(np.full_like(t, 2.0), np.sin(t), t)
    assert pos == pytest.approx(4.0, rel=1e-5) and neg == pytest.approx(-4.0, rel=1e-5)


def test_exo_work_splits_a_sign_change_inside_a_step():
    # P goes 1 -> -1 over 1 s: zero at 0.5 s, +0.25 J then -0.25 J
    pos, neg = exo_work_j([1.0, 1.0], [1.0, -1.0], [0.0, 1.0])
    assert (pos, neg) == (pytest.approx(0.25), pytest.approx(-0.25))


def test_work_per_stride():
    t = np.linspace(0, 2, 2001)
    w = exo_work_per_stride(np.ones_like(t), np.where(t < 1, 1.0, -0.5), t, [0.0, 1.0, 2.0])
    # stride 1: 1 W for 1 s (the 1 ms step at t=1 has P 1 -> -0.5 with a crossing)
    assert w[0, 0] == pytest.approx(1.0, abs=1e-3) and w[0, 1] == pytest.approx(0.0, abs=1e-3)
    assert w[1, 0] == pytest.approx(0.0, abs=1e-3) and w[1, 1] == pytest.approx(-0.5, abs=1e-3)


def test_assist_fraction_by_hand():
    total = np.array([10.0, -10.0, 5.0])
    assert assist_fraction(0.3 * total, total) == pytest.approx(0.3)
    assert assist_fraction(np.zeros(3), total) == 0.0
    assert assist_fraction(-total, total) == pytest.approx(-1.0)
    # (2*10 + 0 + 1*5) / (100 + 100 + 25) = 25 / 225
    assert assist_fraction([2.0, 0.0, 1.0], total) == pytest.approx(1 / 9)


def test_human_torque_change():
    ref = np.array([10.0, -10.0, 10.0, -10.0])
    assert human_hip_torque_rms_change_pct(0.8 * ref, ref) == pytest.approx(-20.0)
    assert human_hip_torque_rms_change_pct(ref[:2], ref) == pytest.approx(0.0)


def test_force_peak_saturation_rms():
    assert rms([3.0, -3.0]) == 3.0
    assert interaction_force_rms_n([[3.0, 4.0, 0.0], [0.0, 0.0, 5.0]]) == pytest.approx(5.0)
    assert interaction_force_rms_n([1.0, -1.0, 1.0]) == 1.0
    assert peak_torque_nm([1.0, -7.5, 3.0]) == 7.5
    assert saturation_fraction([20.0, -20.0, 19.999, 10.0], 20.0) == pytest.approx(0.75)
    with pytest.raises(ControllerInputError, match="-1"):
        saturation_fraction([1.0], -1.0)
    assert math.isclose(rms(np.ones((2, 2))), 1.0)
