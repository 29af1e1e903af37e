"""Safety layer of the exo controllers: forecast validation, sensor staleness, torque limits.

Guarantees (tested in ``tests/controllers/test_safety.py``), with
:class:`~controllers.base.TorqueLimits` ``L``:

- |torque| <= ``L.peak_torque_nm`` and |torque change| <= ``L.rate_limit_nm_per_s * dt``
  on every tick (:func:`limit_torque`, then :class:`TorqueGuard` as a last clamp that
  counts any violation);
- once a fault is declared (stale IMU or camera, no valid forecast), the torque envelope
  falls linearly from the peak to zero in ``L.fault_ramp_s`` (default 100 ms), so the
  torque is zero at most ``fault_ramp_s`` after the declaration; a stale sensor is
  declared ``imu_timeout_s`` (30 ms) / ``camera_timeout_s`` (200 ms) after its last
  sample. When all is well again the envelope returns over ``L.recover_s``;
- an invalid forecast (non-finite, outside the physiological thigh range, a jump between
  consecutive samples, an implausible range) is rejected; the previous trajectory holds;
  after ``max_consecutive_rejects`` rejects in a row (or with none valid yet) there is no
  trajectory and the controller ramps to zero torque.

Every component counts what it handled in ``faults_handled`` (a dict of counters).

Example::

    >>> import numpy as np
    >>> guard = ForecastGuard()
    >>> guard.offer(np.full(100, np.nan), t=1.0).reason
    'non-finite values at 100 samples'
    >>> guard.trajectory is None, guard.faults_handled["forecast_rejected"]
    (True, 1)
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from controllers.base import TorqueLimits
from controllers.errors import ControllerConfigError, ControllerInputError

FORECAST_SAMPLES = 100  # one stride, np.linspace(0, 1, 100) of the phase (forecaster format)


# --- forecasts -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ForecastLimits:
    """What a plausible forecast of one stride's thigh angle (deg, + = flexion) looks like."""

    min_deg: float = -40.0  # physiological thigh range (gait.md: -22 .. +70 on all terrains)
    max_deg: float = 90.0
    max_step_deg: float = 8.0  # per 1/99 stride: 8 deg ~ 700 deg/s at a 1.1 s stride
    min_range_deg: float = 5.0  # every stride moves the thigh (stair descent: ~20 deg)
    max_range_deg: float = 110.0

    def __post_init__(self) -> None:
        if not (self.min_deg < self.max_deg and 0 <= self.min_range_deg < self.max_range_deg):
            raise ControllerConfigError(f"inconsistent ForecastLimits: {self!r}")
        if not self.max_step_deg > 0:
            raise ControllerConfigError(f"max_step_deg must be > 0, got {self.max_step_deg!r}")


def as_forecast_array(theta_d_deg) -> np.ndarray:
    """The forecast as a float (100,) array; :class:`ControllerInputError` for a wrong shape."""
    try:
        a = np.asarray(theta_d_deg, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ControllerInputError(f"a forecast must be numeric, got {theta_d_deg!r}") from exc
    if a.shape != (FORECAST_SAMPLES,):
        raise ControllerInputError(
            f"a forecast must have shape ({FORECAST_SAMPLES},) (deg over one stride), got {a.shape}"
        )
    return a


def check_forecast(
    theta_d_deg: np.ndarray, limits: ForecastLimits = ForecastLimits()
) -> str | None:
    """Why the (100,) forecast (deg) is implausible, or None if it passes every check."""
    a = np.asarray(theta_d_deg, dtype=np.float64)
    bad = ~np.isfinite(a)
    if bad.any():
        return f"non-finite values at {int(bad.sum())} samples"
    lo, hi = float(a.min()), float(a.max())
    if lo < limits.min_deg or hi > limits.max_deg:
        return (
            f"outside the thigh range [{limits.min_deg:g}, {limits.max_deg:g}] deg: "
            f"{lo:.1f} .. {hi:.1f}"
        )
    step = float(np.max(np.abs(np.diff(a))))
    if step > limits.max_step_deg:
        return f"jump of {step:.1f} deg between samples (limit {limits.max_step_deg:g})"
    rng = hi - lo
    if not limits.min_range_deg <= rng <= limits.max_range_deg:
        return (
            f"implausible range {rng:.1f} deg (allowed "
            f"{limits.min_range_deg:g} .. {limits.max_range_deg:g})"
        )
    return None


@dataclass(frozen=True)
class ForecastCheck:
    accepted: bool
    reason: str | None = None


class ForecastGuard:
    """Holds the last valid forecast; rejects invalid ones; gives up after N rejects in a row."""

    def __init__(self, limits: ForecastLimits | None = None, max_consecutive_rejects: int = 3):
        if max_consecutive_rejects < 1:
            raise ControllerConfigError(
                f"max_consecutive_rejects must be >= 1, got {max_consecutive_rejects!r}"
            )
        self.limits = limits or ForecastLimits()
        self.max_consecutive_rejects = max_consecutive_rejects
        self.reset()

    def reset(self) -> None:
        self.trajectory: np.ndarray | None = None  # (100,) deg, or None = zero torque
        self.consecutive_rejects = 0
        self.last_reason: str | None = None
        self.faults_handled: Counter[str] = Counter()

    def offer(self, theta_d_deg, t: float) -> ForecastCheck:
        """Validate a new forecast made effective at time ``t`` (s); keep it if plausible."""
        a = as_forecast_array(theta_d_deg)
        reason = check_forecast(a, self.limits)
        if reason is None:
            self.trajectory = a.copy()
            self.consecutive_rejects = 0
            return ForecastCheck(True)
        self.last_reason = f"t={t:.3f} s: {reason}"
        self.consecutive_rejects += 1
        self.faults_handled["forecast_rejected"] += 1
        if self.trajectory is not None and self.consecutive_rejects >= self.max_consecutive_rejects:
            self.trajectory = None
            self.faults_handled["forecast_fallback_zero"] += 1
        return ForecastCheck(False, reason)


# --- sensors -------------------------------------------------------------------------------
@dataclass(frozen=True)
class WatchdogConfig:
    """A sensor is stale when its last sample is older than its timeout (s)."""

    imu_timeout_s: float = 0.030  # 3 missed samples at 100 Hz
    camera_timeout_s: float = 0.200  # 3 missed frames at 15 Hz
    required_imus: tuple[str, ...] = ("left_thigh", "right_thigh", "back")

    def __post_init__(self) -> None:
        for name in ("imu_timeout_s", "camera_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ControllerConfigError(f"WatchdogConfig.{name} must be > 0, got {v!r}")


@dataclass(frozen=True)
class SensorStatus:
    imu_ok: bool
    camera_ok: bool


class SensorWatchdog:
    """Last-sample times of the IMUs and the camera -> which are fresh at time t.

    A sensor never seen counts as stale. ``faults_handled`` counts stale episodes
    (``imu_stale``, ``camera_stale``), each once, when :meth:`status` first sees it.
    """

    def __init__(self, config: WatchdogConfig | None = None):
        self.config = config or WatchdogConfig()
        self.reset()

    def reset(self) -> None:
        self._imu_t: dict[str, float] = {}
        self._camera_t: float | None = None
        self._in_episode = {"imu_stale": False, "camera_stale": False}
        self.faults_handled: Counter[str] = Counter()

    def imu(self, sensor: str, t: float) -> None:
        """An IMU sample of ``sensor`` (``conventions.IMU_SITES`` key) arrived at ``t``."""
        self._imu_t[sensor] = float(t)

    def camera(self, t: float) -> None:
        """A camera frame arrived at ``t``."""
        self._camera_t = float(t)

    def status(self, t: float, imus: tuple[str, ...] | None = None) -> SensorStatus:
        """Freshness at ``t`` of ``imus`` (default ``config.required_imus``) and the camera."""
        c = self.config
        names = c.required_imus if imus is None else imus
        imu_ok = all(
            n in self._imu_t and t - self._imu_t[n] <= c.imu_timeout_s + 1e-9 for n in names
        )
        cam_ok = self._camera_t is not None and t - self._camera_t <= c.camera_timeout_s + 1e-9
        self._episode("imu_stale", seen=bool(self._imu_t), ok=imu_ok)
        self._episode("camera_stale", seen=self._camera_t is not None, ok=cam_ok)
        return SensorStatus(imu_ok, cam_ok)

    def _episode(self, kind: str, seen: bool, ok: bool) -> None:
        if ok:
            self._in_episode[kind] = False
        elif seen and not self._in_episode[kind]:
            self._in_episode[kind] = True
            self.faults_handled[kind] += 1


# --- torque --------------------------------------------------------------------------------
def limit_torque(
    command_nm: float,
    previous_nm: float,
    peak_nm: float,
    rate_nm_per_s: float,
    dt: float,
    envelope_nm: float | None = None,
) -> float:
    """Saturate then rate-limit a torque command (N m, + = flexion).

    ``target = clip(command, +-min(peak, envelope))``; the output moves from ``previous``
    toward it by at most ``rate * dt`` and is finally clipped to the envelope (a shrinking
    envelope may pull it in faster, by at most the envelope's own decrease).
    """
    bound = peak_nm if envelope_nm is None else min(peak_nm, max(envelope_nm, 0.0))
    target = min(max(command_nm, -bound), bound)
    step = rate_nm_per_s * dt
    out = previous_nm + min(max(target - previous_nm, -step), step)
    return min(max(out, -bound), bound)


class FaultRamp:
    """Envelope gain in [0, 1]: falls to 0 in ``down_s`` while not ok, rises in ``up_s``."""

    def __init__(self, down_s: float, up_s: float, start: float = 1.0):
        self.down_s, self.up_s, self.start = down_s, up_s, start
        self.reset()

    def reset(self) -> None:
        self.gain = self.start

    def update(self, ok: bool, dt: float) -> float:
        if ok:
            self.gain = self.gain + dt / self.up_s
            if self.gain > 1.0 - 1e-9:
                self.gain = 1.0
        else:
            self.gain = self.gain - dt / self.down_s
            if self.gain < 1e-9:  # n steps of down_s / n must end at exactly zero
                self.gain = 0.0
        return self.gain


class TorqueGuard:
    """Last line: clamps any torque beyond the peak or the rate limit, and counts it."""

    def __init__(self, limits: TorqueLimits):
        self.limits = limits
        self.reset()

    def reset(self) -> None:
        self.previous = 0.0
        self.faults_handled: Counter[str] = Counter()

    def __call__(self, torque_nm: float, dt: float) -> float:
        lim = self.limits
        tau = float(torque_nm)
        if not math.isfinite(tau):
            self.faults_handled["guard_nonfinite"] += 1
            tau = 0.0
        step = lim.rate_limit_nm_per_s * dt
        tol = 1e-9 * (step + lim.peak_torque_nm)  # float round-off of the limiter upstream
        clamped = tau
        if abs(tau - self.previous) > step + tol:
            clamped = self.previous + math.copysign(step, tau - self.previous)
        if abs(clamped) > lim.peak_torque_nm + tol:
            clamped = math.copysign(lim.peak_torque_nm, clamped)
        if clamped != tau:
            self.faults_handled["guard_clamped"] += 1
        self.previous = clamped
        return clamped


@dataclass
class OutputStage:
    """Command -> safe torque: fault envelope, saturation, rate limit, guard (one per leg).

    ``step(command, ok, dt)``: ``ok`` False (stale sensor, no trajectory) ramps the torque
    to zero within ``limits.fault_ramp_s``. The envelope starts at zero and opens over
    ``limits.recover_s`` on the first ok ticks.
    """

    limits: TorqueLimits = field(default_factory=TorqueLimits)

    def __post_init__(self) -> None:
        self.ramp = FaultRamp(self.limits.fault_ramp_s, self.limits.recover_s, start=0.0)
        self.guard = TorqueGuard(self.limits)
        self.reset()

    def reset(self) -> None:
        self.ramp.reset()
        self.guard.reset()
        self.torque_nm = 0.0

    @property
    def faults_handled(self) -> Counter[str]:
        return self.guard.faults_handled

    def step(self, command_nm: float, ok: bool, dt: float) -> float:
        lim = self.limits
        gain = self.ramp.update(ok, dt)
        env = gain * lim.peak_torque_nm
        cmd = gain * command_nm
        tau = limit_torque(
            cmd, self.torque_nm, lim.peak_torque_nm, lim.rate_limit_nm_per_s, dt, env
        )
        self.torque_nm = self.guard(tau, dt)
        return self.torque_nm
