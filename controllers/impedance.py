"""Gait-phase-indexed impedance control of one exo hip joint.

The desired thigh trajectory of the current stride is the forecast made at its start,
``theta_d(phi)`` (100 samples over ``phi = np.linspace(0, 1, 100)``, deg); its rate is
``d theta_d / dt = (d theta_d / d phi) / stride_time``. The torque (N m, + = flexion) is::

    tau = g(t) * [K(phi) (theta_d(phi) - theta) + B(phi) (dtheta_d/dt - dtheta/dt) + tau_ff(phi)]

with angles in rad, rates in rad/s, K in N m/rad, B in N m s/rad, the gains scheduled over
the phase (:class:`PhaseSchedule`) and ``g`` the assistance ramp (in over the first strides,
out on request) times the divergence gain (:func:`divergence_gain`): when the thigh is far
from the reference (low-passed ``|theta_d - theta|`` beyond ``divergence_deg[0]``), the
reference is not what the person is doing (gait phase estimate off at a change of terrain,
or a wrong forecast) and pulling harder would only fight the person, so the assistance
fades out, to zero at ``divergence_deg[1]``. A new forecast replaces the old by a
cross-fade of the two references over ``crossfade_s``. The command passes
:class:`controllers.safety.OutputStage` (fault envelope, saturation at the peak torque, rate
limit, guard).

Example::

    >>> import numpy as np
    >>> from controllers.base import ControllerInput
    >>> from controllers.phase import PhaseEstimate
    >>> impedance_torque(theta=0.1, omega=0.0, theta_ref=0.2, omega_ref=0.5, k=30.0, b=1.0)
    3.5
    >>> ctl = ImpedanceController(
    ...     ImpedanceConfig(ramp_in_strides=0, crossfade_s=0.0, divergence_deg=None))
    >>> ctl.set_forecast(np.full(100, 10.0) + 10 * np.sin(np.linspace(0, 2 * np.pi, 100)), t=0.0)
    True
    >>> for i in range(1, 101):  # 1 s at 100 Hz, thigh held at 0 deg, phase at 0.25
    ...     tau = ctl.step(ControllerInput(i / 100, PhaseEstimate(0.25, 1.0, 1.0), 0.0, 0.0), 0.01)
    >>> round(tau, 2)  # K * 20 deg in rad; the rate term is ~0 at the sine's peak
    10.47
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from controllers.base import (
    AssistanceRamp,
    ControllerInput,
    TorqueLimits,
    require_dt,
    require_finite,
)
from controllers.errors import ControllerConfigError, ControllerInputError
from controllers.safety import FORECAST_SAMPLES, ForecastGuard, ForecastLimits, OutputStage

PHASE_GRID = np.linspace(0.0, 1.0, FORECAST_SAMPLES)  # phase of each forecast sample


def impedance_torque(theta, omega, theta_ref, omega_ref, k, b, tau_ff=0.0):
    """``k (theta_ref - theta) + b (omega_ref - omega) + tau_ff``, N m, + = flexion.

    theta, theta_ref: rad; omega, omega_ref: rad/s; k: N m/rad >= 0; b: N m s/rad >= 0;
    tau_ff: N m. Works on floats or numpy arrays (broadcast). Negative or non-finite gains
    raise :class:`ControllerInputError` quoting them.
    """
    for name, g in (("k", k), ("b", b)):
        ga = np.asarray(g, dtype=float)
        if not np.all(np.isfinite(ga)) or np.any(ga < 0):
            raise ControllerInputError(f"impedance gain {name} must be finite and >= 0, got {g!r}")
    out = k * (theta_ref - theta) + b * (omega_ref - omega) + tau_ff
    return float(out) if np.ndim(out) == 0 else out


def divergence_gain(error_deg: float, full_deg: float, zero_deg: float) -> float:
    """Share of the assistance kept at a thigh tracking error ``|error_deg|`` (deg).

    1 up to ``full_deg``, 0 from ``zero_deg`` on, linear between (0 < full_deg < zero_deg).

    >>> divergence_gain(-20.0, 15.0, 30.0)
    0.6666666666666666
    """
    if not (math.isfinite(full_deg) and 0 < full_deg < zero_deg and math.isfinite(zero_deg)):
        raise ControllerInputError(
            f"divergence gain needs 0 < full_deg < zero_deg, got {full_deg!r}, {zero_deg!r}"
        )
    e = abs(require_finite("error_deg", error_deg))
    return float(min(1.0, max(0.0, (zero_deg - e) / (zero_deg - full_deg))))


@dataclass(frozen=True)
class PhaseSchedule:
    """A periodic function of the gait phase through knots ``(phases[i], values[i])``.

    ``phases`` strictly increasing in [0, 1); ``kind="linear"``: piecewise linear, wrapping
    from the last knot to the first; ``"smooth"``: periodic cubic spline (C2). Units are
    those of the values (N m/rad for K, N m s/rad for B, N m for tau_ff).

    >>> PhaseSchedule((0.0, 0.5), (10.0, 30.0))(np.array([0.25, 0.75]))
    array([20., 20.])
    """

    phases: tuple[float, ...]
    values: tuple[float, ...]
    kind: str = "linear"

    def __post_init__(self) -> None:
        p = np.asarray(self.phases, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if p.ndim != 1 or p.shape != v.shape or p.size < 1:
            raise ControllerConfigError(
                f"PhaseSchedule needs equally long 1-D phases and values, got {self.phases!r} "
                f"and {self.values!r}"
            )
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            raise ControllerConfigError(f"PhaseSchedule knots must be finite, got {self!r}")
        if p[0] < 0 or p[-1] >= 1 or np.any(np.diff(p) <= 0):
            raise ControllerConfigError(
                f"PhaseSchedule phases must increase strictly within [0, 1), got {self.phases!r}"
            )
        if self.kind not in ("linear", "smooth"):
            raise ControllerConfigError(
                f"PhaseSchedule kind must be 'linear' or 'smooth', got {self.kind!r}"
            )
        xs = np.concatenate([p, [p[0] + 1.0]])
        ys = np.concatenate([v, [v[0]]])
        spline = (
            CubicSpline(xs, ys, bc_type="periodic")
            if self.kind == "smooth" and p.size > 1
            else None
        )
        object.__setattr__(self, "_xs", xs)
        object.__setattr__(self, "_ys", ys)
        object.__setattr__(self, "_spline", spline)

    @classmethod
    def constant(cls, value: float) -> PhaseSchedule:
        return cls((0.0,), (float(value),))

    def __call__(self, phase):
        """Value at ``phase`` (float or array; taken modulo 1)."""
        x = np.asarray(phase, dtype=float)
        p0 = self._xs[0]
        x = (x - p0) % 1.0 + p0  # into [p0, p0 + 1)
        y = self._spline(x) if self._spline is not None else np.interp(x, self._xs, self._ys)
        return float(y) if np.ndim(y) == 0 else y

    def minimum(self) -> float:
        """Smallest value over the cycle (a spline may undershoot its knots)."""
        return float(np.min(self(np.linspace(0.0, 1.0, 1001, endpoint=False))))


@dataclass(frozen=True)
class ImpedanceConfig:
    """Settings of :class:`ImpedanceController`; defaults with one-line reasons."""

    # 30 N m/rad: a 10 deg tracking error asks for 5 N m (a quarter of the exo's peak)
    k: PhaseSchedule = field(default_factory=lambda: PhaseSchedule.constant(30.0))
    # 1 N m s/rad: a 60 deg/s rate error asks for ~1 N m
    b: PhaseSchedule = field(default_factory=lambda: PhaseSchedule.constant(1.0))
    tau_ff: PhaseSchedule | None = None  # feed-forward, N m, + = flexion (none by default)
    limits: TorqueLimits = field(default_factory=TorqueLimits)
    crossfade_s: float = 0.10  # hand-over between forecasts (0 = switch at once)
    ramp_in_strides: float = 3.0  # assistance ramps in over the first strides
    ramp_out_s: float = 1.0  # and out after begin_ramp_out
    forecast_limits: ForecastLimits = field(default_factory=ForecastLimits)
    max_consecutive_rejects: int = 3  # then zero torque until a valid forecast comes
    # (full, zero) deg: assistance fades out as the low-passed |theta_d - theta| grows from
    # full to zero (None: off). Tracking error with the gait phase right (within 5 %) on
    # route.yaml: median 3 deg, 90th percentile 12 deg; with the phase off by 20-60 %
    # (oscillator at the stairs -> level -> ramp changes): median 16, p90 33 deg
    divergence_deg: tuple[float, float] | None = (15.0, 30.0)
    divergence_filter_s: float = 0.05  # time constant of the |error| low-pass, s

    def __post_init__(self) -> None:
        for name in ("k", "b"):
            sched = getattr(self, name)
            if not isinstance(sched, PhaseSchedule):
                raise ControllerConfigError(f"{name} must be a PhaseSchedule, got {sched!r}")
            if sched.minimum() < 0:
                raise ControllerConfigError(
                    f"impedance gain {name} must be >= 0 over the whole cycle, got values "
                    f"{sched.values!r} (minimum {sched.minimum():g})"
                )
        if not (math.isfinite(self.crossfade_s) and self.crossfade_s >= 0):
            raise ControllerConfigError(f"crossfade_s must be >= 0, got {self.crossfade_s!r}")
        dv = self.divergence_deg
        if dv is not None and not (
            len(dv) == 2 and all(math.isfinite(v) for v in dv) and 0 < dv[0] < dv[1]
        ):
            raise ControllerConfigError(
                f"divergence_deg must be None or (full, zero) with 0 < full < zero, got {dv!r}"
            )
        f = self.divergence_filter_s
        if not (math.isfinite(f) and f >= 0):
            raise ControllerConfigError(f"divergence_filter_s must be >= 0, got {f!r}")


class _Reference:
    """A forecast as (theta_d, d theta_d / d phi) arrays, rad and rad per stride."""

    def __init__(self, theta: np.ndarray, dtheta: np.ndarray):
        self.theta, self.dtheta = theta, dtheta

    @classmethod
    def from_deg(cls, theta_d_deg: np.ndarray) -> _Reference:
        th = np.radians(theta_d_deg)
        return cls(th, np.gradient(th, PHASE_GRID))

    def mix(self, other: _Reference, w: float) -> _Reference:
        """``(1 - w) self + w other``."""
        return _Reference(
            (1 - w) * self.theta + w * other.theta, (1 - w) * self.dtheta + w * other.dtheta
        )

    def at(self, phase: float) -> tuple[float, float]:
        return (
            float(np.interp(phase, PHASE_GRID, self.theta)),
            float(np.interp(phase, PHASE_GRID, self.dtheta)),
        )


class ImpedanceController:
    """Phase-indexed impedance controller of one leg (see the module docstring).

    ``set_forecast(theta_d_deg, t)``: the forecast for the stride that began at the last
    MHE, effective at ``t`` (the runner applies the forecaster's latency); returns whether
    it was accepted (:class:`~controllers.safety.ForecastGuard`). ``step(obs, dt)``: the
    torque for this tick. Without a valid trajectory, with stale sensors
    (``obs.imu_ok``/``obs.camera_ok`` False) or before the phase estimate is confident
    (confidence 0), the torque ramps to zero within ``limits.fault_ramp_s``.
    """

    def __init__(self, config: ImpedanceConfig | None = None):
        self.config = config or ImpedanceConfig()
        c = self.config
        self.guard = ForecastGuard(c.forecast_limits, c.max_consecutive_rejects)
        self.output = OutputStage(c.limits)
        self.ramp = AssistanceRamp(c.ramp_in_strides, c.ramp_out_s)
        self.reset()

    def reset(self) -> None:
        self.guard.reset()
        self.output.reset()
        self.ramp.reset()
        self._ref: _Reference | None = None
        self._old: _Reference | None = None
        self._fade_t0 = -math.inf
        self._faded_in = False
        self._last_theta = 0.0
        self._last_omega = 0.0
        self._counts: Counter[str] = Counter()
        # a sensor that was never fresh (before the camera's first frame) is no fault episode:
        # counting one there reported a camera fault on every fault-free run, once per leg
        self._was_ok = {"imu_ok": False, "camera_ok": False}
        self.last_reference: tuple[float, float] | None = None  # (theta_d rad, omega_d rad/s)
        self.last_command_nm = 0.0
        self._div_err_deg = 0.0  # low-passed |theta_d - theta|, deg
        self.divergence = 1.0  # last divergence gain

    @property
    def faults_handled(self) -> Counter[str]:
        """Counts of every fault handled: rejected forecasts, sensor episodes, guard clamps."""
        return self.guard.faults_handled + self.output.faults_handled + self._counts

    def begin_ramp_out(self, t: float) -> None:
        """Start ramping the assistance out at time ``t`` (s) over ``config.ramp_out_s``."""
        self.ramp.begin_ramp_out(t)

    def set_forecast(self, theta_d_deg, t: float) -> bool:
        """Offer a (100,) desired thigh trajectory, deg, effective at time ``t`` (s)."""
        t = require_finite("t", t)
        had = self.guard.trajectory
        check = self.guard.offer(theta_d_deg, t)
        if not check.accepted:
            if self.guard.trajectory is None:
                self._ref, self._old = None, None
            return False
        new = _Reference.from_deg(self.guard.trajectory)
        if self._ref is None or self.config.crossfade_s == 0 or had is None:
            self._ref, self._old = new, None
        else:
            self._old = self._current_blend(t)
            self._ref = new
        self._fade_t0 = t
        self.ramp.start()
        return True

    def _current_blend(self, t: float) -> _Reference:
        w = self._fade_weight(t)
        if self._old is None or w >= 1.0:
            return self._ref
        return self._old.mix(self._ref, w)

    def _fade_weight(self, t: float) -> float:
        cf = self.config.crossfade_s
        if cf == 0:
            return 1.0
        x = min(max((t - self._fade_t0) / cf, 0.0), 1.0)
        return x * x * (3 - 2 * x)  # smoothstep: no kink at either end

    def reference(self, phase: float, stride_time_s: float, t: float) -> tuple[float, float]:
        """Desired (theta rad, omega rad/s) at ``phase`` and time ``t``; needs a forecast."""
        if self._ref is None:
            raise ControllerInputError("no valid forecast yet: call set_forecast first")
        ref = self._current_blend(t)
        th, dth = ref.at(phase)
        return th, dth / stride_time_s

    def _sensor_flags(self, obs: ControllerInput) -> bool:
        for name in ("imu_ok", "camera_ok"):
            ok = bool(getattr(obs, name))
            if self._was_ok[name] and not ok:
                self._counts[name.replace("_ok", "_fault_ramped")] += 1
            self._was_ok[name] = ok
        return obs.sensors_ok

    def _divergence(self, theta_d: float, dt: float) -> float:
        """Divergence gain after this tick's tracking error (``config.divergence_deg``)."""
        c = self.config
        if c.divergence_deg is None:
            return 1.0
        err = math.degrees(abs(theta_d - self._last_theta))
        a = 1.0 if c.divergence_filter_s == 0 else dt / (c.divergence_filter_s + dt)
        self._div_err_deg += a * (err - self._div_err_deg)
        g = divergence_gain(self._div_err_deg, *c.divergence_deg)
        if g < 1.0 <= self.divergence:
            self._counts["divergence_limited"] += 1
        self.divergence = g
        return g

    def step(self, obs: ControllerInput, dt: float) -> float:
        """Exo hip torque command, N m, + = flexion, after ``dt`` s ending at ``obs.t``."""
        dt = require_dt(dt)
        t = require_finite("obs.t", obs.t)
        phase = require_finite("obs.phase.phase", obs.phase.phase)
        T = require_finite("obs.phase.stride_time_s", obs.phase.stride_time_s)
        if not 0.0 <= phase < 1.0 or T <= 0:
            raise ControllerInputError(
                f"phase must be in [0, 1) and stride_time_s > 0, got {phase!r}, {T!r}"
            )
        sensors_ok = self._sensor_flags(obs)
        if obs.imu_ok:  # while the IMU is stale its reading is not used (the torque ramps out)
            self._last_theta = require_finite("obs.theta_rad", obs.theta_rad)
            self._last_omega = require_finite("obs.omega_rad_s", obs.omega_rad_s)
        gain = self.ramp.update(phase, t)
        command = 0.0
        if self._ref is not None:
            th_d, om_d = self.reference(phase, T, t)
            self.last_reference = (th_d, om_d)
            c = self.config
            tau_ff = 0.0 if c.tau_ff is None else c.tau_ff(phase)
            command = (
                gain
                * self._divergence(th_d, dt)
                * impedance_torque(
                    self._last_theta, self._last_omega, th_d, om_d, c.k(phase), c.b(phase), tau_ff
                )
            )
        self.last_command_nm = command
        ok = sensors_ok and self._ref is not None and obs.phase.confidence > 0
        return self.output.step(command, ok, dt)
