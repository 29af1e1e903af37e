"""Inertial measurement units: MuJoCo accelerometer + gyro at a site, corrupted, fused on board.

Site frame assumption
---------------------
The IMU's axes are its MuJoCo site's axes. The **sagittal rotation axis is the site's y
axis**, pointing to the person's left (world +y) in the standing pose; x and z lie in the
sagittal plane in any orientation (the world's sites, per ``exosim.humanoid``: x up along
the segment, z posterior; the tests also use x forward, z up), since every angle is taken
relative to the standing calibration pose. A right-handed rotation about +y turns the top
of a segment forward, so:

- back (posterior pelvis) IMU: + angle = anterior pelvic tilt / forward lean = rotation
  about +y: ``flexion_axis_sign = +1``;
- thigh IMU: + angle = flexion (knee forward) = rotation about -y (the conventions' hip
  axis (0, -1, 0)): ``flexion_axis_sign = -1``.

:data:`IMU_AXIS_SIGN` holds these for the keys of ``conventions.IMU_SITES``.

Readings
--------
- ``acc_g``: specific force a - g of the site (what an accelerometer measures), in units of
  standard gravity (9.80665 m/s^2), site frame; at rest it reads +1 g along the site's
  upward axis (+x for the world's sites).
- ``gyro_dps``: angular velocity of the site, deg/s, site frame.
- ``angle_deg``: on-board sagittal angle from :class:`~exosim.sensors.fusion.AngleKalman`
  of the corrupted readings, zeroed by the standing calibration, sign as above.
- ``true_angle_deg``: ground truth: the site's sagittal inclination (rotation about its y
  axis of world "up", ``atan2(-up_x, up_z)`` in the site frame) minus that of the calibration
  pose, same sign. For the thigh this is the change of the conventions' thigh angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim.config import SensorConfig
from exosim.sensors.base import Sensor, resolve_id
from exosim.sensors.fusion import AngleKalman, FusionConfig, accel_tilt_deg, wrap_deg
from exosim.sensors.noise import imu_corruptor

import mujoco
import numpy as np

STANDARD_GRAVITY = 9.80665  # m/s^2 per g
IMU_AXIS_SIGN: dict[str, float] = {"back": +1.0, "left_thigh": -1.0, "right_thigh": -1.0}


@dataclass(frozen=True, eq=False)
class ImuSample:
    """One IMU sample measured at simulation time ``t``, s (see ``exosim.sensors.base``)."""

    t: float
    sensor: str
    acc_g: np.ndarray  # (3,) specific force, g, site frame
    gyro_dps: np.ndarray  # (3,) angular velocity, deg/s, site frame
    angle_deg: float  # on-board sagittal angle, deg (+ = flexion / forward lean)
    true_angle_deg: float  # ground-truth sagittal angle from the calibration pose, deg


def imu_sensor_names(site_name: str) -> tuple[str, str]:
    """Names of the MuJoCo (accelerometer, gyro) sensors of an IMU site."""
    return f"{site_name}_acc", f"{site_name}_gyro"


def add_imu_sensors(mjcf_root, site_name: str) -> tuple[str, str]:
    """Add ``<accelerometer>`` and ``<gyro>`` at site ``site_name`` to a dm_control mjcf model.

    Returns their names (:func:`imu_sensor_names`, in ``mjcf_root``'s namespace; after
    attaching to another model they get the same prefix as the site). KeyError if no site.
    """
    site = mjcf_root.find("site", site_name)
    if site is None:
        raise KeyError(f"mjcf model has no site named {site_name!r}")
    acc_name, gyro_name = imu_sensor_names(site_name)
    mjcf_root.sensor.add("accelerometer", name=acc_name, site=site)
    mjcf_root.sensor.add("gyro", name=gyro_name, site=site)
    return acc_name, gyro_name


def site_inclination_deg(site_xmat: np.ndarray) -> float:
    """Rotation about the site's y axis of world "up", deg: ``atan2(-up_x, up_z)``.

    ``site_xmat`` is the site-to-world rotation (9,) or (3, 3); world up in the site frame is
    its third row.
    """
    r = np.asarray(site_xmat).reshape(3, 3)
    return math.degrees(math.atan2(-r[2, 0], r[2, 2]))


class Imu(Sensor):
    """A 6-axis IMU at a site, with on-board sagittal angle fusion.

    ``config`` supplies the rate, delay, noise and calibration length
    (``SensorConfig.imu_*``, ``calibration_s``). ``flexion_axis_sign``: + angle = rotation
    about ``flexion_axis_sign * site y`` (see the module docstring). ``acc_sensor`` and
    ``gyro_sensor`` name MuJoCo sensors at the site (default :func:`imu_sensor_names`);
    if the model has neither, the readings are computed with ``mj_objectVelocity`` /
    ``mj_rnePostConstraint`` + ``mj_objectAcceleration`` (slower, same values).

    ``reset`` runs a standing calibration of ``config.calibration_s`` (``data`` must hold the
    standing pose, forward-computed); :meth:`calibrate` can repeat it later.
    """

    def __init__(
        self,
        name: str,
        site_name: str,
        config: SensorConfig,
        *,
        flexion_axis_sign: float = 1.0,
        fusion: FusionConfig | None = None,
        acc_sensor: str | None = None,
        gyro_sensor: str | None = None,
    ):
        super().__init__(name, config.imu_rate_hz, config.imu_delay_s)
        if flexion_axis_sign not in (1.0, -1.0):
            raise ValueError(f"flexion_axis_sign must be +1 or -1, got {flexion_axis_sign!r}")
        self.site_name = site_name
        self.config = config
        self.sign = float(flexion_axis_sign)
        default_acc, default_gyro = imu_sensor_names(site_name)
        self.acc_sensor = acc_sensor or default_acc
        self.gyro_sensor = gyro_sensor or default_gyro
        self.filter = AngleKalman(self.period_s, fusion)
        fc = self.filter.config.tilt_lowpass_hz
        self._lp_alpha = 1.0 - math.exp(-2.0 * math.pi * fc * self.period_s)
        self._acc_lp = np.array([0.0, 1.0])  # low-passed upright (x, z) force, g; see reset
        self._noise = imu_corruptor(config.imu_noise, self.period_s)
        self._rng: np.random.Generator | None = None
        self._tilt0 = 0.0  # accelerometer tilt of the calibration pose, deg (device side)
        self._true0 = 0.0  # ground-truth inclination of the calibration pose, deg

    # --- reading the physics ------------------------------------------------------------
    def _reset(self, model, data, rng) -> None:
        self._site = resolve_id(model, mujoco.mjtObj.mjOBJ_SITE, self.site_name, "site")
        acc = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, self.acc_sensor)
        gyro = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, self.gyro_sensor)
        if (acc < 0) != (gyro < 0):
            missing = self.acc_sensor if acc < 0 else self.gyro_sensor
            raise KeyError(f"model has no sensor named {missing!r}")
        if acc >= 0:
            for sid, kind in ((acc, mujoco.mjtSensor.mjSENS_ACCELEROMETER),
                              (gyro, mujoco.mjtSensor.mjSENS_GYRO)):  # fmt: skip
                if model.sensor_type[sid] != kind or model.sensor_objid[sid] != self._site:
                    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, sid)
                    raise ValueError(f"sensor {name!r} is not a {kind.name} at {self.site_name!r}")
            self._acc_adr = int(model.sensor_adr[acc])
            self._gyro_adr = int(model.sensor_adr[gyro])
        else:
            self._acc_adr = self._gyro_adr = -1
        self._buf = np.zeros(6)
        self._true = np.zeros(6)
        self._rng = rng
        self._noise.reset()
        self.filter.reset()
        if self.config.calibration_s > 0:
            self.calibrate(model, data, self.config.calibration_s, rng)
        else:
            self._true0 = site_inclination_deg(data.site_xmat[self._site])
            v = self._true_vector(model, data)
            self._acc_lp = np.array([0.0, math.hypot(v[0], v[2])])

    def true_readings(self, model, data) -> tuple[np.ndarray, np.ndarray]:
        """Ideal (specific force, g; angular velocity, deg/s) in the site frame, from data."""
        v = self._true_vector(model, data)
        return v[:3].copy(), v[3:].copy()

    def _true_vector(self, model, data) -> np.ndarray:
        """[specific force (3,) g, angular velocity (3,) deg/s] into a reused buffer."""
        out = self._true
        if self._acc_adr >= 0:
            sd = data.sensordata
            np.multiply(sd[self._acc_adr : self._acc_adr + 3], 1.0 / STANDARD_GRAVITY, out[:3])
            np.multiply(sd[self._gyro_adr : self._gyro_adr + 3], 180.0 / math.pi, out[3:])
            return out
        b = self._buf
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, self._site, b, 1)
        np.multiply(b[:3], 180.0 / math.pi, out[3:])
        mujoco.mj_rnePostConstraint(model, data)
        mujoco.mj_objectAcceleration(model, data, mujoco.mjtObj.mjOBJ_SITE, self._site, b, 1)
        np.multiply(b[3:], 1.0 / STANDARD_GRAVITY, out[:3])
        return out

    def _read_corrupted(self, model, data, rng) -> np.ndarray:
        """Corrupted [acc (3,) g, gyro (3,) deg/s], a new array."""
        return self._noise(self._true_vector(model, data), rng)

    # --- calibration and sampling ------------------------------------------------------
    def calibrate(self, model, data, duration_s: float, rng: np.random.Generator) -> None:
        """Zero the angle on the current (standing, static) pose; physics is not stepped.

        Takes ``round(duration_s * rate)`` (at least 1) corrupted samples of ``data``'s
        current state: their mean accelerometer tilt becomes the device's zero and their
        mean y-gyro the filter's initial bias; the ground-truth zero is the site's current
        inclination. Noise draws (and the bias walk) come from ``rng``.
        """
        self._require_reset_ids()
        n = max(1, round(duration_s / self.period_s))
        total = np.zeros(6)
        for _ in range(n):
            total += self._read_corrupted(model, data, rng)
        mean = total / n
        self._tilt0 = accel_tilt_deg(mean[0], mean[2])
        self._acc_lp = np.array([0.0, math.hypot(mean[0], mean[2])])  # standing: upright
        self.filter.reset(angle_deg=0.0, bias_dps=float(mean[4]))
        self._true0 = site_inclination_deg(data.site_xmat[self._site])

    def _measure(self, model, data, t: float) -> ImuSample:
        v = self._read_corrupted(model, data, self._rng)
        v.setflags(write=False)
        ax, ay, az, gy = float(v[0]), float(v[1]), float(v[2]), float(v[4])
        tilt = self._lowpassed_tilt(ax, az)
        angle = self.filter.step(gy, tilt, math.sqrt(ax * ax + ay * ay + az * az))
        r = data.site_xmat[self._site]  # row-major site-to-world; world up in site = row 2
        true = wrap_deg(math.degrees(math.atan2(-r[6], r[8])) - self._true0)
        return ImuSample(float(t), self.name, v[:3], v[3:], self.sign * angle, self.sign * true)

    def _lowpassed_tilt(self, ax: float, az: float) -> float:
        """Accelerometer tilt (deg, from the zero pose) after the firmware's low-pass, taken in
        the frame of the filter's current angle: there gravity stands still while the segment
        turns, so the low-pass smooths impacts without lagging the tilt (see
        :mod:`exosim.sensors.fusion`)."""
        phi = math.radians(self.filter.angle + self._tilt0)  # estimated absolute tilt
        c, s = math.cos(phi), math.sin(phi)
        w = self._acc_lp  # (x, z) specific force, g, rotated by the estimate to "upright"
        a = self._lp_alpha
        w[0] += a * (ax * c + az * s - w[0])
        w[1] += a * (-ax * s + az * c - w[1])
        return wrap_deg(math.degrees(phi + math.atan2(-w[0], w[1])) - self._tilt0)

    def _require_reset_ids(self) -> None:
        if not hasattr(self, "_site"):
            raise RuntimeError(f"IMU {self.name!r}: calibrate() before reset()")


def world_imus(config: SensorConfig, site_names: dict[str, str] | None = None) -> list[Imu]:
    """The world's three IMUs (back, left thigh, right thigh), named by the keys of
    ``conventions.IMU_SITES``; ``site_names`` overrides the compiled site names (e.g. with
    an attachment prefix ``"walker/"``)."""
    from exosim import conventions

    sites = dict(conventions.IMU_SITES)
    if site_names:
        sites.update(site_names)
    return [
        Imu(key, sites[key], config, flexion_axis_sign=IMU_AXIS_SIGN[key]) for key in IMU_AXIS_SIGN
    ]
