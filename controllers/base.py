"""What every exo controller shares: its input, its torque limits and the ``Controller`` protocol.

Units and signs: thigh angle rad (+ = flexion, knee forward), thigh rate rad/s, exo hip
torque N m about the flexion axis (+ = flexion), time s (simulation time, never the wall
clock).

Example::

    >>> from controllers.base import ControllerInput
    >>> from controllers.baselines import ZeroTorqueController
    >>> from controllers.phase import PhaseEstimate
    >>> obs = ControllerInput(t=0.01, phase=PhaseEstimate(0.2, 1.1, 1.0), theta_rad=0.1,
    ...                       omega_rad_s=0.5)
    >>> ZeroTorqueController().step(obs, 0.01)
    0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from exosim.config import ExoConfig

from controllers.errors import ControllerConfigError, ControllerInputError
from controllers.phase import PhaseEstimate


def require_finite(name: str, value: float) -> float:
    """``float(value)``, or :class:`ControllerInputError` quoting it if it is not finite."""
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ControllerInputError(f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ControllerInputError(f"{name} must be finite, got {value!r}")
    return v


def require_dt(dt: float) -> float:
    """The control period ``dt`` (s) if finite and > 0, else :class:`ControllerInputError`."""
    v = require_finite("dt", dt)
    if v <= 0.0:
        raise ControllerInputError(f"dt must be > 0 s, got {dt!r}")
    return v


@dataclass(frozen=True)
class TorqueLimits:
    """Output limits of one exo joint: |tau| <= peak, |d tau/dt| <= rate.

    ``fault_ramp_s``: a sensor fault ramps the torque envelope from the peak to zero in this
    time (so torque is zero at most ``fault_ramp_s`` after the fault is declared);
    ``recover_s``: the envelope ramps back up over this time when data returns. The rate
    limit must allow the fault ramp: ``rate_limit_nm_per_s >= peak_torque_nm / fault_ramp_s``.
    """

    peak_torque_nm: float = 20.0  # exo motor limit, N m (ExoConfig default)
    rate_limit_nm_per_s: float = 400.0  # a hip exo drive slews ~0.4 N m per ms
    fault_ramp_s: float = 0.100  # torque down to zero within 100 ms of a declared fault
    recover_s: float = 0.500  # gentle return once data is back

    def __post_init__(self) -> None:
        for name in ("peak_torque_nm", "rate_limit_nm_per_s", "fault_ramp_s", "recover_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ControllerConfigError(
                    f"TorqueLimits.{name} must be finite and > 0, got {v!r}"
                )
        need = self.peak_torque_nm / self.fault_ramp_s
        if self.rate_limit_nm_per_s < need:
            raise ControllerConfigError(
                f"TorqueLimits.rate_limit_nm_per_s={self.rate_limit_nm_per_s!r} cannot ramp "
                f"peak_torque_nm={self.peak_torque_nm!r} to zero in fault_ramp_s="
                f"{self.fault_ramp_s!r}; need >= {need:g} N m/s"
            )

    @classmethod
    def from_exo(cls, exo: ExoConfig, **overrides) -> TorqueLimits:
        """Limits with the exo's peak torque (``ExoConfig.peak_torque_nm``)."""
        return cls(peak_torque_nm=exo.peak_torque_nm, **overrides)


@dataclass(frozen=True)
class ControllerInput:
    """One control tick of one leg, built by the runner from the sensors.

    ``theta_rad``: thigh angle from the thigh IMU, rad, + = flexion; ``omega_rad_s``: thigh
    flexion rate, rad/s (for the thigh IMUs the runner passes ``-gyro_y``, converted to
    rad/s); ``imu_ok`` / ``camera_ok``: False while that sensor is stale
    (:class:`controllers.safety.SensorWatchdog`); torque then ramps down.
    """

    t: float  # simulation time, s
    phase: PhaseEstimate
    theta_rad: float
    omega_rad_s: float
    imu_ok: bool = True
    camera_ok: bool = True

    @property
    def sensors_ok(self) -> bool:
        return bool(self.imu_ok and self.camera_ok)


@runtime_checkable
class Controller(Protocol):
    """An exo hip controller of one leg: ``reset()``, then ``step(obs, dt)`` each tick."""

    def reset(self) -> None:
        """Forget all state (start of a run)."""

    def step(self, obs: ControllerInput, dt: float) -> float:
        """Exo hip torque command, N m, + = flexion, for the tick ending at ``obs.t``."""


class AssistanceRamp:
    """Assistance gain in [0, 1]: ramps in over the first strides and out on request.

    Ramp-in: the gain rises linearly with the gait phase travelled since :meth:`start`
    (``ramp_in_strides`` strides to full gain; 0 = full at once). Ramp-out: after
    :meth:`begin_ramp_out` at time ``t0`` the gain falls linearly to 0 over ``ramp_out_s``.
    """

    def __init__(self, ramp_in_strides: float = 3.0, ramp_out_s: float = 1.0):
        if not (math.isfinite(ramp_in_strides) and ramp_in_strides >= 0):
            raise ControllerConfigError(f"ramp_in_strides must be >= 0, got {ramp_in_strides!r}")
        if not (math.isfinite(ramp_out_s) and ramp_out_s > 0):
            raise ControllerConfigError(f"ramp_out_s must be > 0, got {ramp_out_s!r}")
        self.ramp_in_strides, self.ramp_out_s = ramp_in_strides, ramp_out_s
        self.reset()

    def reset(self) -> None:
        self.strides = 0.0  # gait phase travelled since start, strides
        self._phase: float | None = None
        self.started = False
        self.ramp_out_t: float | None = None

    def start(self) -> None:
        self.started = True

    def begin_ramp_out(self, t: float) -> None:
        if self.ramp_out_t is None:
            self.ramp_out_t = require_finite("t", t)

    def update(self, phase: float, t: float) -> float:
        """Gain at time ``t`` (s) and gait phase ``phase`` in [0, 1)."""
        if self._phase is not None and self.started:
            d = (phase - self._phase) % 1.0
            if d < 0.5:  # forward motion only; a backward jitter is not progress
                self.strides += d
        self._phase = phase
        if not self.started:
            return 0.0
        g = 1.0 if self.ramp_in_strides == 0 else min(1.0, self.strides / self.ramp_in_strides)
        if self.ramp_out_t is not None:
            g *= max(0.0, 1.0 - (t - self.ramp_out_t) / self.ramp_out_s)
        return g
