"""Frozen run configurations shared by the world's parts: exoskeleton and sensors.

Scenario files are parsed (pydantic, ``exosim.scenario``) into these dataclasses; the
builders and sensors read only these. Units are in the field names or the comments.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class ExoConfig:
    """A powered hip exoskeleton: pelvis belt, two thigh links, one flexion motor per side."""

    peak_torque_nm: float = 20.0  # motor torque limit, N m (portable hip exos: 5-30)
    time_constant_s: float = 0.010  # first-order torque response of the motor drive
    viscous_nm_s_per_rad: float = 0.05  # joint viscous friction
    coulomb_nm: float = 0.30  # joint Coulomb friction (MuJoCo frictionloss)
    command_delay_s: float = 0.0  # extra transport delay of the torque command
    belt_mass_kg: float = 1.8  # belt + two actuator housings
    link_mass_kg: float = 0.6  # each thigh link with its cuff
    cuff_timeconst_s: float = 0.02  # soft cuff coupling: MuJoCo solref time constant
    cuff_dampratio: float = 1.0  # soft cuff coupling: MuJoCo solref damping ratio

    @property
    def total_mass_kg(self) -> float:
        return self.belt_mass_kg + 2 * self.link_mass_kg


@dataclass(frozen=True)
class PersonConfig:
    """How the simulated person's muscles (the gait engine's joint servos) give way to a push.

    ``swing_hip_stiffness``: the hip flexion servo's stiffness while the leg swings, as a
    fraction of its stance value (25 N m/rad/kg). 1 (default): as stiff as in stance; the
    walk is the most robust, and a 5 N m exo push moves the swinging thigh less than 0.5 deg.
    0.05 (1.25 N m/rad/kg, damping 0.05 N m s/rad/kg): near the swing-phase hip impedance
    measured in people (van der Kooij et al., 2022, arXiv 2112.05564: 34-66 N m/rad and
    1.9-4.6 N m s/rad at 0.5 m/s); the same push moves the thigh about 1.8 deg, so the exo's
    gains show in how the thigh tracks its forecast, at some cost in robustness on stairs
    (docs/closed_loop.md). The stance hip stays stiff: it holds the trunk.
    """

    swing_hip_stiffness: float = 1.0


@dataclass(frozen=True)
class ImuNoiseConfig:
    """IMU corruption. White noise is the per-sample standard deviation at the sensor rate."""

    acc_white_g: float = 0.004
    gyro_white_dps: float = 0.15
    acc_bias_walk_g_per_sqrt_s: float = 2e-4
    gyro_bias_walk_dps_per_sqrt_s: float = 0.002  # MEMS gyros: ~1e-4..1e-3; kept conservative
    acc_range_g: float = 16.0  # saturation, +- (the paper's full range)
    gyro_range_dps: float = 2000.0  # saturation, +-
    acc_lsb_g: float = 16.0 / 32768  # 16-bit quantisation over the full range
    gyro_lsb_dps: float = 2000.0 / 32768

    @classmethod
    def ideal(cls) -> ImuNoiseConfig:
        """No noise, no bias, no quantisation; saturation still applies (it is physical)."""
        return cls(0.0, 0.0, 0.0, 0.0, 16.0, 2000.0, 0.0, 0.0)


@dataclass(frozen=True)
class SensorConfig:
    """Rates, delays and noise of every sensor of a run."""

    imu_rate_hz: float = 100.0
    imu_delay_s: float = 0.0
    imu_noise: ImuNoiseConfig = field(default_factory=ImuNoiseConfig)
    camera_rate_hz: float = 15.0
    camera_delay_s: float = 0.0
    camera_size: int = 224  # output image side, pixels
    depth_noise_frac: float = 0.005  # depth noise sd as a fraction of the depth (0 = ideal)
    rgb: bool = False  # software RGB rendering is slow: off by default
    calibration_s: float = 2.0  # standing calibration that zeroes the IMU angles

    @classmethod
    def ideal(cls, **overrides) -> SensorConfig:
        base = dict(imu_noise=ImuNoiseConfig.ideal(), depth_noise_frac=0.0)
        base.update(overrides)
        return cls(**base)
