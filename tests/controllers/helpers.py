"""Drive a controller through a scripted stride sequence (test helper, no physics)."""

from __future__ import annotations

import numpy as np

from controllers.base import ControllerInput
from controllers.phase import PhaseEstimate

DT = 0.01  # 100 Hz control


def sine_forecast(mean_deg: float = 10.0, amp_deg: float = 20.0) -> np.ndarray:
    """theta_d(phi) = mean + amp sin(2 pi phi), deg, on the forecast grid linspace(0, 1, 100)."""
    return mean_deg + amp_deg * np.sin(2 * np.pi * np.linspace(0, 1, 100))


def drive(ctl, duration_s, stride_s=1.0, theta_rad=0.0, omega_rad_s=0.0, flags=None, events=None):
    """Step ``ctl`` at 100 Hz; phase = (t / stride_s) mod 1; returns (t, torque) arrays.

    ``flags(t) -> (imu_ok, camera_ok)``; ``events``: {tick index: callable(ctl, t)} run
    before that tick's step (to inject forecasts or ramp-outs).
    """
    n = int(round(duration_s / DT))
    ts, taus = np.empty(n), np.empty(n)
    events = events or {}
    for i in range(n):
        t = (i + 1) * DT
        if i in events:
            events[i](ctl, t)
        imu_ok, cam_ok = flags(t) if flags else (True, True)
        th = theta_rad(t) if callable(theta_rad) else theta_rad
        om = omega_rad_s(t) if callable(omega_rad_s) else omega_rad_s
        est = PhaseEstimate((t / stride_s) % 1.0, stride_s, 1.0)
        ts[i] = t
        taus[i] = ctl.step(ControllerInput(t, est, th, om, imu_ok, cam_ok), DT)
    return ts, taus
