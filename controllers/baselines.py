"""Baseline exo controllers: transparent (zero torque) and a terrain-blind spline profile.

Both follow the :class:`~controllers.base.Controller` protocol and pass the same output
stage as the impedance controller (fault envelope, saturation, rate limit, guard), so that
comparisons differ only in the command.

The spline profile is the common hip-exo baseline: a torque over the time-normalised gait
cycle, through a few knots of a typical hip-assist pattern, in the phase convention of this
project (0 = MHE; on level ground toe-off is near phase 0.1 and heel strike near 0.49,
``gait.md``): flexion assist around MHE and toe-off, extension assist in early stance.

Example::

    >>> from controllers.base import ControllerInput
    >>> from controllers.phase import PhaseEstimate
    >>> prof = spline_torque_profile(DEFAULT_HIP_ASSIST_KNOTS)
    >>> round(float(max(abs(prof(np.linspace(0, 1, 1001))))), 6)  # normalised to peak 1
    1.0
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from controllers.base import AssistanceRamp, ControllerInput, TorqueLimits, require_dt
from controllers.errors import ControllerConfigError
from controllers.safety import OutputStage

# (phase, normalised torque, + = flexion): flexion assist peaking just after MHE (pre-swing,
# toe-off ~0.1), none in mid-swing, extension assist peaking in early stance (~0.55, just
# after heel strike ~0.49), fading out by mid-stance; back toward flexion in late stance.
DEFAULT_HIP_ASSIST_KNOTS: tuple[tuple[float, float], ...] = (
    (0.00, 0.85),
    (0.06, 1.00),
    (0.16, 0.45),
    (0.28, 0.00),
    (0.42, -0.35),
    (0.55, -0.90),
    (0.66, -0.40),
    (0.78, 0.00),
    (0.90, 0.45),
)


def spline_torque_profile(knots) -> CubicSpline:
    """Periodic cubic spline through ``knots`` ((phase, value), phases in [0, 1)), scaled so
    that its largest |value| over the cycle is 1 (a spline may overshoot its knots)."""
    k = np.asarray(knots, dtype=float)
    if k.ndim != 2 or k.shape[1] != 2 or k.shape[0] < 3:
        raise ControllerConfigError(f"need at least 3 (phase, value) knots, got {knots!r}")
    p, v = k[:, 0], k[:, 1]
    if not np.all(np.isfinite(k)) or p[0] < 0 or p[-1] >= 1 or np.any(np.diff(p) <= 0):
        raise ControllerConfigError(f"knot phases must increase strictly within [0, 1): {knots!r}")
    cs = CubicSpline(np.append(p, p[0] + 1), np.append(v, v[0]), bc_type="periodic")
    peak = float(np.max(np.abs(cs(np.linspace(p[0], p[0] + 1, 2001)))))
    if peak == 0:
        raise ControllerConfigError(f"a torque profile must not be zero everywhere: {knots!r}")
    return CubicSpline(cs.x, cs(cs.x) / peak, bc_type="periodic")


class ZeroTorqueController:
    """Transparent exo: always 0 N m (the reference run for human-torque changes)."""

    def __init__(self):
        self.faults_handled: Counter[str] = Counter()

    def reset(self) -> None:
        self.faults_handled.clear()

    def step(self, obs: ControllerInput, dt: float) -> float:
        require_dt(dt)
        return 0.0


@dataclass(frozen=True)
class SplineTorqueConfig:
    """Spline baseline: ``profile_peak_nm * profile(phase)``, N m, + = flexion."""

    knots: tuple[tuple[float, float], ...] = DEFAULT_HIP_ASSIST_KNOTS
    profile_peak_nm: float = 10.0  # half the exo's 20 N m: typical of hip-assist studies
    limits: TorqueLimits = field(default_factory=TorqueLimits)
    ramp_in_strides: float = 3.0
    ramp_out_s: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.profile_peak_nm) and self.profile_peak_nm >= 0):
            raise ControllerConfigError(
                f"profile_peak_nm must be finite and >= 0, got {self.profile_peak_nm!r}"
            )


class SplineTorqueController:
    """Time-normalised spline torque over the gait cycle; terrain-blind.

    The camera does not matter to it: only ``obs.imu_ok`` (and a confident phase) gate it.
    """

    def __init__(self, config: SplineTorqueConfig | None = None):
        self.config = config or SplineTorqueConfig()
        self.profile = spline_torque_profile(self.config.knots)
        self.output = OutputStage(self.config.limits)
        self.ramp = AssistanceRamp(self.config.ramp_in_strides, self.config.ramp_out_s)
        self.reset()

    def reset(self) -> None:
        self.output.reset()
        self.ramp.reset()
        self.ramp.start()

    @property
    def faults_handled(self) -> Counter[str]:
        return self.output.faults_handled

    def begin_ramp_out(self, t: float) -> None:
        self.ramp.begin_ramp_out(t)

    def command(self, phase: float) -> float:
        """Unlimited command at ``phase``, N m (before ramps and limits)."""
        p0 = self.profile.x[0]
        return self.config.profile_peak_nm * float(self.profile((phase - p0) % 1.0 + p0))

    def step(self, obs: ControllerInput, dt: float) -> float:
        dt = require_dt(dt)
        phase = float(obs.phase.phase)
        gain = self.ramp.update(phase, float(obs.t))
        ok = bool(obs.imu_ok) and obs.phase.confidence > 0
        return self.output.step(gain * self.command(phase), ok, dt)
