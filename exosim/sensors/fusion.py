"""On-board sagittal angle of an IMU: a two-state Kalman filter of its own gyro and accelerometer.

The filter runs "on the device": it sees only the corrupted gyro and accelerometer samples
and is tuned to the IMU's datasheet (:class:`FusionConfig`), not to the simulator's noise
settings, so turning the simulated noise off does not change the firmware.

Model (angles in degrees, rates in deg/s, ``dt`` the IMU sample period in s)::

    state x = [phi, b]              phi: rotation about the site's y axis from the zero pose
                                    b:   gyro bias about that axis
    predict: phi += dt * (w - b);  b += random walk
             w = (gyro_y[k] + gyro_y[k-1]) / 2   (trapezoidal rule: no half-sample lead)
             F = [[1, -dt], [0, 1]],  Q = diag((gyro_sd * dt)^2, bias_walk^2 * dt)
    update:  z = tilt about y of the low-passed accelerometer (from the zero pose),  H = [1, 0]
             R = tilt_sd^2 * (1 + (gyro_y / gate_rate)^2)
             skipped when | |a| - 1 g | > reject_dev_g (impacts, free fall)

The accelerometer only tells the tilt when it measures gravity alone. While the segment
rotates, centripetal acceleration biases it (a site off the rotation axis always sees
omega^2 r toward the axis), so ``R`` grows with the rotation rate; tangential acceleration
(r alpha) peaks where the rate is zero, at the turning points of a swing, where its errors
alternate in sign and average out under the long time constant that ``tilt_sd`` sets.
The tilt is taken from the accelerometer after a first-order low-pass (``tilt_lowpass_hz``,
as IMU firmware does for its gravity reference), applied in the frame of the filter's current
angle (each sample rotated by the estimate, so that gravity stands still there while the
segment turns and the low-pass adds no lag to the tilt; the device's ``Imu`` does this):
heel strikes and push-off put 5-40 Hz accelerations of several g on a thigh, and atan2 of
the raw samples does not average them out (it is not linear): on a 65 s building route it
biased the tilt by -20 to -30 deg and the angle by up to -22 deg. The impact gate below
still looks at the raw sample.
Gating on ``|a|`` as well was tried and rejected: with a site off the axis ``|a|`` differs
between the two turning points, so the weights stop being symmetric and the angle biases
(by 1-2 deg on the +-30 deg, 1 Hz pendulum); only gross deviations are rejected.

The same filter as ``filterpy.kalman.KalmanFilter`` with these matrices (tests check that),
written out in scalars because it runs 300 times per simulated second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class FusionConfig:
    """Datasheet-level tuning of the on-board angle filter."""

    gyro_sd_dps: float = 0.15  # gyro white noise per sample, deg/s
    bias_walk_dps_per_sqrt_s: float = 0.01  # gyro bias random walk
    tilt_sd_deg: float = 10.0  # accelerometer tilt sd, deg: sets the ~10 s time constant
    gate_rate_dps: float = 50.0  # rotation rate at which R doubles, deg/s
    reject_dev_g: float = 0.5  # skip the update when | |a| - 1 g | exceeds this, g
    tilt_lowpass_hz: float = 3.0  # first-order low-pass of the accelerometer before its tilt
    init_angle_sd_deg: float = 0.5  # after a standing calibration
    init_bias_sd_dps: float = 0.05  # after a standing calibration

    def __post_init__(self):
        for k, v in self.__dict__.items():
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"FusionConfig.{k} must be > 0, got {v!r}")


def accel_tilt_deg(ax: float, az: float) -> float:
    """Rotation about the sensor's y axis, deg, that tilts its z axis away from "up".

    For a sensor at rest rotated by ``phi`` about its own y axis from an upright pose
    (z up), the specific force reads (-sin phi, ., cos phi) g, so ``phi = atan2(-ax, az)``.
    Right-handed about y: + tips the sensor's z axis toward where its x axis pointed (for a
    site with x forward, y left, z up: + = z leans forward).
    """
    return math.degrees(math.atan2(-ax, az))


def wrap_deg(angle: float) -> float:
    """Wrap an angle, deg, into [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


class AngleKalman:
    """Two-state (angle, gyro bias) Kalman filter, degrees; see the module docstring."""

    def __init__(self, dt_s: float, config: FusionConfig | None = None):
        if not dt_s > 0:
            raise ValueError(f"filter period must be > 0 s, got {dt_s!r}")
        self.dt = float(dt_s)
        self.config = config or FusionConfig()
        c = self.config
        self.q_angle = (c.gyro_sd_dps * self.dt) ** 2
        self.q_bias = c.bias_walk_dps_per_sqrt_s**2 * self.dt
        self.reset()

    def reset(self, angle_deg: float = 0.0, bias_dps: float = 0.0) -> None:
        """Start from ``angle_deg`` and gyro bias ``bias_dps`` with the config's initial sds."""
        c = self.config
        self.angle = float(angle_deg)
        self.bias = float(bias_dps)
        self.p00 = c.init_angle_sd_deg**2
        self.p01 = 0.0
        self.p10 = 0.0
        self.p11 = c.init_bias_sd_dps**2
        self.prev_gyro = self.bias  # reset in a static pose: the gyro read just its bias

    def measurement_var(self, gyro_dps: float) -> float:
        """R, deg^2, of the accelerometer tilt while rotating at ``gyro_dps`` about y."""
        c = self.config
        g = gyro_dps / c.gate_rate_dps
        return c.tilt_sd_deg**2 * (1.0 + g * g)

    def predict(self, gyro_dps: float) -> None:
        """Propagate with the measured rate about the sensor's y axis, deg/s."""
        dt = self.dt
        rate = 0.5 * (gyro_dps + self.prev_gyro)
        self.prev_gyro = gyro_dps
        self.angle += dt * (rate - self.bias)
        # P = F P F^T + Q with F = [[1, -dt], [0, 1]]
        p00, p01, p10, p11 = self.p00, self.p01, self.p10, self.p11
        self.p00 = p00 - dt * (p01 + p10) + dt * dt * p11 + self.q_angle
        self.p01 = p01 - dt * p11
        self.p10 = p10 - dt * p11
        self.p11 = p11 + self.q_bias

    def update(self, tilt_deg: float, r: float) -> None:
        """Correct with an accelerometer tilt, deg, of variance ``r``, deg^2."""
        y = wrap_deg(tilt_deg - self.angle)
        s = self.p00 + r
        k0 = self.p00 / s
        k1 = self.p10 / s
        self.angle += k0 * y
        self.bias += k1 * y
        p00, p01 = self.p00, self.p01
        self.p00 -= k0 * p00
        self.p01 -= k0 * p01
        self.p10 -= k1 * p00
        self.p11 -= k1 * p01

    def step(self, gyro_dps: float, tilt_deg: float, acc_norm_g: float) -> float:
        """One IMU sample: predict with the gyro, update with the tilt; returns the angle, deg.

        ``gyro_dps``: rate about the sensor's y axis; ``tilt_deg``: accelerometer tilt from
        the zero pose; ``acc_norm_g``: magnitude of the accelerometer sample, g.
        """
        self.predict(gyro_dps)
        if abs(acc_norm_g - 1.0) <= self.config.reject_dev_g:
            self.update(tilt_deg, self.measurement_var(gyro_dps))
        return self.angle
