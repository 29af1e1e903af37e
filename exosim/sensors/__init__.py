"""Simulated sensors sampled on the simulation clock (see ``exosim.sensors.base``).

Every sensor is a :class:`Sensor`: ``check_tick(dt)``, ``reset(model, data, rng)`` and
``poll(model, data, t) -> list[sample]``; samples are frozen dataclasses.
"""

from exosim.sensors.base import Sensor, check_period_fits_tick
from exosim.sensors.camera import (
    DepthCamera,
    DepthFrame,
    Intrinsics,
    configure_camera_intrinsics,
    forward_camera_xyaxes,
)
from exosim.sensors.encoders import ExoEncoders, ExoEncoderSample
from exosim.sensors.fusion import AngleKalman, FusionConfig
from exosim.sensors.imu import (
    IMU_AXIS_SIGN,
    Imu,
    ImuSample,
    add_imu_sensors,
    imu_sensor_names,
    world_imus,
)

__all__ = [
    "IMU_AXIS_SIGN",
    "AngleKalman",
    "DepthCamera",
    "DepthFrame",
    "ExoEncoderSample",
    "ExoEncoders",
    "FusionConfig",
    "Imu",
    "ImuSample",
    "Intrinsics",
    "Sensor",
    "add_imu_sensors",
    "check_period_fits_tick",
    "configure_camera_intrinsics",
    "forward_camera_xyaxes",
    "imu_sensor_names",
    "world_imus",
]
