"""Gait-phase estimators of one leg: time-based, adaptive oscillator, thigh phase portrait.

Phase convention (``/work/shared/reference/gait.md``): a stride of a leg runs from one
maximum hip extension (MHE, the thigh angle's minimum) to the next; phase 0 = MHE,
phase -> 1 at the next MHE. Every estimator has one interface::

    est.reset()
    est.update(sample: ThighSample, t: float, mhe_event=None) -> PhaseEstimate

``sample`` is the leg's thigh IMU at time ``t`` (s): ``angle_deg`` (+ = flexion) and the
sagittal flexion rate ``rate_dps`` (deg/s, + = flexing). The runner builds it from
``exosim.sensors.imu.ImuSample``: ``ThighSample(s.t, s.angle_deg, -s.gyro_dps[1])``: the
thigh IMU's flexion axis is its site's -y axis (``IMU_AXIS_SIGN``), so the flexion rate is
``-gyro_y``. ``mhe_event``: None (default) lets the estimator's own causal
:class:`exosim.strides.mhe.OnlineMheDetector` (the world side's stride segmentation) find
the MHEs; True / False feed the caller's events (True = an MHE at ``t``; a number = an MHE
found by the caller's detector at that earlier time, s). Use one way for a whole run.

Estimators
----------
- :class:`TimeBasedPhase`: time since the last MHE over the mean of the recent stride times.
- :class:`AdaptiveOscillatorPhase`: a pool of adaptive-frequency oscillators (Righetti et al.
  2006; Ronsse et al. 2011) learns the thigh angle's harmonics; its phase, offset learned at
  the MHEs, is the gait phase. Adapts to cadence changes within each stride.
- :class:`PhasePortraitPhase`: the polar angle of the normalised (angle, rate) point
  (Quintero et al. 2018 style), normalised online per stride, offset learned at the MHEs.
- :class:`ForecastAlignedPhase` (the closed loop's default): time since the MHE over the
  stride time that best maps the thigh angle measured since the MHE onto the stride's
  forecast (the controller's reference, handed over with ``set_reference``); time-based
  until the forecast is in. Where stride times change (terrain transitions, the first and
  last steps of a flight) the forecast's shape shows how far the stride has come.
  route.yaml, S08 seed 3, SFTIK: phase RMSE 11.2 % (oscillator) -> 7.1 %.

Example::

    >>> import numpy as np
    >>> est = TimeBasedPhase()
    >>> for t in np.arange(0.0, 5.0, 0.01):
    ...     e = est.update(ThighSample(t, -20 * np.cos(2 * np.pi * t / 1.1), 0.0), t)
    >>> round(e.stride_time_s, 2), round(float(e.phase), 2)
    (1.1, 0.53)
"""

from __future__ import annotations

import bisect
import functools
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

from exosim.strides.mhe import MheConfig, MheEvent, OnlineMheDetector

import numpy as np

from controllers.errors import ControllerConfigError, ControllerInputError

PHASE_MAX = math.nextafter(1.0, 0.0)  # phases live in [0, 1)
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ThighSample:
    """One thigh IMU reading: time s, angle deg (+ = flexion), flexion rate deg/s."""

    t: float
    angle_deg: float
    rate_dps: float

    @classmethod
    def from_imu(cls, sample) -> ThighSample:
        """From an ``exosim.sensors.imu.ImuSample`` of a thigh IMU: rate = sign * gyro_y.

        ``sign = IMU_AXIS_SIGN[sample.sensor]`` (-1 for the thigh IMUs: flexion is about the
        site's -y axis), so the rate is the flexion rate, deg/s.
        """
        from exosim.sensors.imu import IMU_AXIS_SIGN

        if sample.sensor not in IMU_AXIS_SIGN:
            raise ControllerInputError(
                f"unknown IMU {sample.sensor!r}; known: {sorted(IMU_AXIS_SIGN)}"
            )
        rate = IMU_AXIS_SIGN[sample.sensor] * float(sample.gyro_dps[1])
        return cls(float(sample.t), float(sample.angle_deg), rate)


@dataclass(frozen=True)
class PhaseEstimate:
    """Gait phase in [0, 1) (0 = MHE), the stride time in use (s) and a confidence in [0, 1].

    ``event``: the MHE confirmed at this update, if any (None otherwise).
    """

    phase: float
    stride_time_s: float
    confidence: float
    event: MheEvent | None = None


# --- pure math ---------------------------------------------------------------------------------
def time_based_phase(t_since_mhe_s: float, stride_time_s: float) -> float:
    """``t_since / stride_time`` clipped to [0, 1): the time-based gait phase."""
    if not (math.isfinite(stride_time_s) and stride_time_s > 0):
        raise ControllerInputError(f"stride_time_s must be finite and > 0, got {stride_time_s!r}")
    if not math.isfinite(t_since_mhe_s):
        raise ControllerInputError(f"t_since_mhe_s must be finite, got {t_since_mhe_s!r}")
    return min(max(t_since_mhe_s / stride_time_s, 0.0), PHASE_MAX)


def phase_portrait_angle(
    theta: float, omega: float, centre: tuple[float, float], scale: tuple[float, float]
) -> float:
    """Phase in [0, 1) of the point (theta, omega) of a thigh phase portrait.

    ``atan2((omega - omega_c) / omega_s, -(theta - theta_c) / theta_s) / (2 pi)`` wrapped to
    [0, 1), with ``centre = (theta_c, omega_c)`` and ``scale = (theta_s, omega_s) > 0`` in
    the units of theta and omega. For ``theta = c - A cos(2 pi p)``,
    ``omega = (2 pi A / T) sin(2 pi p)`` it returns ``p`` exactly with centre ``(c, 0)``,
    scale ``(A, 2 pi A / T)``: 0 at the minimum (MHE), 0.25 at the fastest flexion.
    """
    ts, ws = scale
    if not (ts > 0 and ws > 0):
        raise ControllerInputError(f"scale must be two positive numbers, got {scale!r}")
    x = -(theta - centre[0]) / ts
    y = (omega - centre[1]) / ws
    return (math.atan2(y, x) / TWO_PI) % 1.0


def wrap_phase_error(est, true) -> np.ndarray:
    """``est - true`` wrapped to [-0.5, 0.5) (phases in strides)."""
    d = np.asarray(est, dtype=float) - np.asarray(true, dtype=float)
    return (d + 0.5) % 1.0 - 0.5


def phase_rmse_pct(est, true) -> float:
    """RMS phase error in % of the stride, wrap-around aware (0.99 vs 0.01 is 2 %)."""
    e = wrap_phase_error(est, true)
    if e.size == 0:
        raise ControllerInputError("phase_rmse_pct needs at least one sample")
    return float(100.0 * np.sqrt(np.mean(e * e)))


def circular_blend(old: float, new: float, weight: float) -> float:
    """Move phase ``old`` toward ``new`` (both in strides) by ``weight`` along the short way."""
    d = (new - old + 0.5) % 1.0 - 0.5
    return (old + weight * d) % 1.0


# --- shared parts ------------------------------------------------------------------------------
class PhaseEstimator(Protocol):
    def reset(self) -> None: ...

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None = None
    ) -> PhaseEstimate: ...


@dataclass(frozen=True)
class StrideConfig:
    """How MHE events become a stride time (s)."""

    n_strides: int = 3  # mean of the last n stride times
    initial_stride_s: float = 1.1  # before the first stride is measured (level walking)
    min_stride_s: float = 0.5  # stride times outside [min, max] are ignored (missed MHE ...)
    max_stride_s: float = 3.0
    # the first strides measured of a walk from standing (gait initiation: the first MHE is
    # the standing stance's) run ~20 % short of the steady stride: not used for the mean
    skip_first_strides: int = 1
    # an online detector confirms the first trough of a double trough (ramp descent: a
    # trough, a rise of < 1 deg, a deeper trough ~0.15 s later); a sample this far below
    # the confirmed MHE's angle within ``revise_frac`` of a stride after it moves the MHE
    revise_margin_deg: float = 1.0
    revise_frac: float = 0.25
    mhe: MheConfig = field(default_factory=MheConfig)

    def __post_init__(self) -> None:
        if self.n_strides < 1:
            raise ControllerConfigError(f"n_strides must be >= 1, got {self.n_strides!r}")
        if self.skip_first_strides < 0:
            raise ControllerConfigError(
                f"skip_first_strides must be >= 0, got {self.skip_first_strides!r}"
            )
        if not (0 < self.min_stride_s <= self.initial_stride_s <= self.max_stride_s):
            raise ControllerConfigError(
                "need 0 < min_stride_s <= initial_stride_s <= max_stride_s, got "
                f"{self.min_stride_s!r}, {self.initial_stride_s!r}, {self.max_stride_s!r}"
            )


class StrideTimer:
    """MHE events (own detector or fed) -> last MHE time and the mean recent stride time."""

    def __init__(self, config: StrideConfig | None = None):
        self.config = config or StrideConfig()
        self.detector = OnlineMheDetector(self.config.mhe)
        self.reset()

    def reset(self) -> None:
        self.detector.reset()
        self.last_mhe_t: float | None = None
        self.strides: deque[float] = deque(maxlen=self.config.n_strides)
        self.n_measured = 0  # stride times measured, skipped ones included
        self.n_mhe = 0  # MHE events seen
        self._trough: float | None = None  # lowest angle since the last MHE (revision window)
        self._appended = False  # whether the last MHE's stride time went into ``strides``
        self._moved = False  # whether the last MHE was moved to a deeper minimum
        self._window_end = -math.inf  # end of the last MHE's revision window, s

    @property
    def stride_time_s(self) -> float:
        return float(np.mean(self.strides)) if self.strides else self.config.initial_stride_s

    @property
    def cv(self) -> float:
        """Coefficient of variation of the recent stride times (0 with fewer than 2)."""
        if len(self.strides) < 2:
            return 0.0
        return float(np.std(self.strides) / np.mean(self.strides))

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None
    ) -> MheEvent | None:
        if not (math.isfinite(t) and math.isfinite(sample.angle_deg)):
            raise ControllerInputError(
                "phase update needs a finite time and angle, got "
                f"t={t!r}, angle={sample.angle_deg!r}"
            )
        if mhe_event is None:
            event = self.detector.step(t, sample.angle_deg)
        elif mhe_event is False:
            event = None
        else:  # True: an MHE now; a number: an MHE detected elsewhere at that time (s)
            t_mhe = float(t) if mhe_event is True else float(mhe_event)
            event = MheEvent(index=-1, t=t_mhe, angle_deg=sample.angle_deg, t_confirmed=float(t))
        if event is not None:
            self.n_mhe += 1
            self._appended = False
            if self.last_mhe_t is not None:
                dt = event.t - self.last_mhe_t
                if self.config.min_stride_s <= dt <= self.config.max_stride_s:
                    self.n_measured += 1
                    if self.n_measured > self.config.skip_first_strides:
                        self.strides.append(dt)
                        self._appended = True
            self.last_mhe_t = event.t
            self._trough = min(float(sample.angle_deg), float(event.angle_deg))
            self._moved = False
            self._window_end = event.t + self.config.revise_frac * self.stride_time_s
        elif self._trough is not None:
            self._revise(float(t), float(sample.angle_deg))
        return event

    def move_last(self, t_mhe: float) -> None:
        """The last MHE was at ``t_mhe`` (s) after all (a detector's revision): move it there,
        and the last stride time with it."""
        t_mhe = float(t_mhe)
        if self.last_mhe_t is None or not math.isfinite(t_mhe):
            return
        self._shift_last(t_mhe)
        self._window_end = -math.inf  # no further revision of this one here
        self._trough = None

    def _shift_last(self, t_mhe: float) -> None:
        """Move the last MHE to ``t_mhe``, and the stride time that ends at it."""
        if self._appended:
            self.strides[-1] += t_mhe - self.last_mhe_t
        self.last_mhe_t, self._moved = t_mhe, True

    def _revise(self, t: float, angle: float) -> None:
        """Move the last MHE to a deeper minimum found shortly after it (see StrideConfig)."""
        if t > self._window_end:
            self._trough = None
            return
        if angle < self._trough - (0.0 if self._moved else self.config.revise_margin_deg):
            self._shift_last(t)
            self._trough = angle


def warmup_estimate(timer: StrideTimer, t: float, event: MheEvent | None) -> PhaseEstimate:
    """The time-based phase of ``timer`` (confidence 0.5): what a learning estimator returns
    while it warms up (its offset, frequency, normalisation are not learned yet)."""
    T = timer.stride_time_s
    return PhaseEstimate(time_based_phase(t - timer.last_mhe_t, T), T, 0.5, event)


# --- (a) time-based ----------------------------------------------------------------------------
class TimeBasedPhase:
    """Phase = (t - last MHE) / mean of the last ``n_strides`` stride times, clipped below 1.

    Confidence: 0 before a stride time is known; then ``1 - 5 * CV`` of the recent stride
    times, halved once the phase has run past 1 (the next MHE is late).
    """

    def __init__(self, config: StrideConfig | None = None):
        self.timer = StrideTimer(config)

    def reset(self) -> None:
        self.timer.reset()

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None = None
    ) -> PhaseEstimate:
        event = self.timer.update(sample, t, mhe_event)
        T = self.timer.stride_time_s
        if self.timer.last_mhe_t is None:
            return PhaseEstimate(0.0, T, 0.0, event)
        since = t - self.timer.last_mhe_t
        conf = 0.0 if not self.timer.strides else max(0.0, 1.0 - 5.0 * self.timer.cv)
        if since >= T:
            conf *= 0.5
        return PhaseEstimate(time_based_phase(since, T), T, conf, event)


# --- (b) adaptive oscillator -------------------------------------------------------------------
@dataclass(frozen=True)
class OscillatorConfig:
    """Adaptive-frequency oscillator pool (Ronsse et al. 2011, normalised coupling).

    ``theta_hat = a0 + sum_i a_i sin(phi_i)``, ``F = theta - theta_hat`` (deg);
    ``phi_i' = i w + nu_phi F / S cos(phi_i)``, ``w' = nu_omega F / S cos(phi_1)``,
    ``a0' = eta F``, ``a_i' = eta F sin(phi_i)``, ``S = max(sum |a_i|, min_amplitude)``.
    """

    n_harmonics: int = 3
    nu_phi: float = 12.0  # phase coupling, 1/s
    nu_omega: float = 8.0  # frequency coupling, rad/s^2 per unit error
    eta: float = 2.0  # amplitude learning rate, 1/s
    min_amplitude_deg: float = 5.0
    substep_s: float = 0.0025  # Euler sub-step (the input arrives at 100 Hz)
    offset_weight: float = 1.0  # how fast the MHE offset follows each new MHE (1: re-anchored)
    # until this many MHEs are seen, the time-based phase is returned (the oscillator's
    # frequency and offset take a few strides to settle: ~10-20 % RMSE on a short walk)
    warmup_mhe: int = 3
    omega_bounds_hz: tuple[float, float] = (0.3, 1.6)  # stride frequency limits
    # once strides are measured between MHEs, the frequency stays within this factor of
    # theirs: an oscillator left free locks onto a slow sub-harmonic after a change of
    # terrain (measured: 18-25 % phase RMSE on route.yaml, stuck at the 0.3 Hz bound)
    omega_band: float = 1.3
    stride: StrideConfig = StrideConfig()

    def __post_init__(self) -> None:
        if self.n_harmonics < 1:
            raise ControllerConfigError(f"n_harmonics must be >= 1, got {self.n_harmonics!r}")
        for name in ("nu_phi", "nu_omega", "eta", "min_amplitude_deg", "substep_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ControllerConfigError(f"OscillatorConfig.{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.omega_band) and self.omega_band >= 1.0):
            raise ControllerConfigError(f"omega_band must be >= 1, got {self.omega_band!r}")
        if not 0 < self.offset_weight <= 1:
            raise ControllerConfigError(
                f"offset_weight must be in (0, 1], got {self.offset_weight!r}"
            )


class AdaptiveOscillatorPhase:
    """Adaptive oscillator gait phase; offset learned at MHEs so that phase 0 = MHE.

    Confidence: 0 until the first MHE offset; then ``1 - residual`` where residual is the
    recent RMS of ``F / S``, clipped to [0, 1].
    """

    def __init__(self, config: OscillatorConfig | None = None):
        self.config = config or OscillatorConfig()
        self.timer = StrideTimer(self.config.stride)
        self.reset()

    def reset(self) -> None:
        c = self.config
        self.timer.reset()
        self.omega = TWO_PI / c.stride.initial_stride_s
        self.phis = [0.0] * c.n_harmonics
        self.amps = [0.0] * c.n_harmonics
        self.a0: float | None = None
        self.offset: float | None = None
        self.t_prev: float | None = None
        self._res2 = 1.0

    def _integrate(self, theta: float, dt: float) -> None:
        c = self.config
        n = max(1, math.ceil(dt / c.substep_s - 1e-9))
        h = dt / n
        lo, hi = (TWO_PI * f for f in c.omega_bounds_hz)
        if self.timer.strides:  # within a band about the MHE-measured stride frequency
            w = TWO_PI / self.timer.stride_time_s
            lo, hi = max(lo, w / c.omega_band), min(hi, w * c.omega_band)
        for _ in range(n):
            est = self.a0 + sum(a * math.sin(p) for a, p in zip(self.amps, self.phis, strict=True))
            f = theta - est
            s = max(sum(abs(a) for a in self.amps), c.min_amplitude_deg)
            fn = f / s
            cos1 = math.cos(self.phis[0])
            for i in range(c.n_harmonics):
                p = self.phis[i]
                self.phis[i] = (
                    p + h * ((i + 1) * self.omega + c.nu_phi * fn * math.cos(p))
                ) % TWO_PI
                self.amps[i] += h * c.eta * f * math.sin(p)
            self.a0 += h * c.eta * f
            self.omega = min(max(self.omega + h * c.nu_omega * fn * cos1, lo), hi)
            self._res2 += h * 0.5 * (fn * fn - self._res2)  # ~2 s average

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None = None
    ) -> PhaseEstimate:
        prev_mhe = self.timer.last_mhe_t
        event = self.timer.update(sample, t, mhe_event)
        revised = event is None and self.timer.last_mhe_t != prev_mhe  # moved to a deeper min
        theta = float(sample.angle_deg)
        if self.t_prev is None:
            self.a0 = theta
        else:
            dt = t - self.t_prev
            if dt < 0 or not math.isfinite(dt):
                raise ControllerInputError(f"time went backwards: {self.t_prev!r} -> {t!r}")
            if dt > 0:
                self._integrate(theta, dt)
        self.t_prev = t
        raw = self.phis[0] / TWO_PI
        T = TWO_PI / self.omega
        if event is not None or (revised and self.offset is not None):
            at_mhe = (raw - (t - self.timer.last_mhe_t) / T) % 1.0
            w = 1.0 if self.offset is None else self.config.offset_weight
            self.offset = at_mhe if self.offset is None else circular_blend(self.offset, at_mhe, w)
        if self.offset is None:
            return PhaseEstimate(0.0, T, 0.0, event)
        if self.timer.n_mhe < self.config.warmup_mhe:
            return warmup_estimate(self.timer, t, event)
        conf = min(1.0, max(0.0, 1.0 - math.sqrt(self._res2)))
        return PhaseEstimate(min((raw - self.offset) % 1.0, PHASE_MAX), T, conf, event)


# --- (c) phase portrait ------------------------------------------------------------------------
@dataclass(frozen=True)
class PortraitConfig:
    """Thigh phase portrait: per-stride min/max normalisation, offset learned at MHEs.

    ``linearise``: besides the constant offset, learn a periodic correction table
    (``table_bins`` bins over the portrait angle) from each finished stride, mapping the
    portrait angle to time-normalised phase; a real thigh cycle is far from a sinusoid, so
    its portrait angle runs unevenly in time (~5-10 % RMSE without the table).
    """

    norm_weight: float = 0.5  # each finished stride's (centre, scale) blends in with this weight
    offset_weight: float = 0.3  # and its MHE offset / correction table with this one
    min_scale_deg: float = 2.0  # floor of the angle scale, deg
    min_scale_dps: float = 20.0  # floor of the rate scale, deg/s
    linearise: bool = True
    table_bins: int = 40
    warmup_mhe: int = 3  # the time-based phase until this many MHEs (one finished stride)
    stride: StrideConfig = StrideConfig()

    def __post_init__(self) -> None:
        for name in ("norm_weight", "offset_weight"):
            v = getattr(self, name)
            if not 0 < v <= 1:
                raise ControllerConfigError(f"PortraitConfig.{name} must be in (0, 1], got {v!r}")
        if self.table_bins < 4:
            raise ControllerConfigError(f"table_bins must be >= 4, got {self.table_bins!r}")


def portrait_correction_table(raw: np.ndarray, phase: np.ndarray, bins: int) -> np.ndarray | None:
    """Per-bin circular mean of ``phase - raw`` (strides) over ``bins`` bins of ``raw`` in [0, 1).

    Empty bins are filled by periodic linear interpolation of the unit vectors; None if
    fewer than a quarter of the bins have samples. Returns unit complex numbers (bins,).
    """
    z = np.exp(2j * np.pi * (np.asarray(phase) - np.asarray(raw)))
    idx = np.minimum((np.asarray(raw) * bins).astype(int), bins - 1)
    acc = np.bincount(idx, weights=z.real, minlength=bins) + 1j * np.bincount(
        idx, weights=z.imag, minlength=bins
    )
    full = np.abs(acc) > 1e-9
    if full.sum() < bins / 4:
        return None
    centres = np.flatnonzero(full)
    xs = np.concatenate([centres - bins, centres, centres + bins])
    vals = np.tile(acc[full] / np.abs(acc[full]), 3)
    out = np.interp(np.arange(bins), xs, vals.real) + 1j * np.interp(np.arange(bins), xs, vals.imag)
    return out / np.abs(out)


class PhasePortraitPhase:
    """Polar angle of the normalised (thigh angle, thigh rate) point, 0 = MHE.

    Normalisation: the centre and half-range of angle and rate over the last finished
    stride (blended over strides); before the first stride, over all samples so far. The
    offset is the portrait phase at each MHE (corrected for the detection delay); with
    ``linearise`` a correction table learned from the finished strides replaces it.
    Confidence: 0 before the first MHE; then the normalised radius clipped to [0, 1] (the
    portrait's angle is ill-defined near its centre).
    """

    def __init__(self, config: PortraitConfig | None = None):
        self.config = config or PortraitConfig()
        self.timer = StrideTimer(self.config.stride)
        self.reset()

    def reset(self) -> None:
        self.timer.reset()
        self.norm: tuple[float, float, float, float] | None = None  # (theta_c, omega_c, ts, ws)
        self._box = [math.inf, -math.inf, math.inf, -math.inf]  # min/max of theta, omega
        self.offset: float | None = None
        self.table: np.ndarray | None = None  # (bins,) unit complex corrections
        self._buf: list[tuple[float, float, float]] = []  # (t, theta, omega) since last MHE

    def _commit_stride(self) -> None:
        c = self.config
        tmin, tmax, wmin, wmax = self._box
        new = (
            0.5 * (tmin + tmax),
            0.5 * (wmin + wmax),
            max(0.5 * (tmax - tmin), c.min_scale_deg),
            max(0.5 * (wmax - wmin), c.min_scale_dps),
        )
        if self.norm is None:
            self.norm = new
        else:
            w = c.norm_weight
            self.norm = tuple(o + w * (n - o) for o, n in zip(self.norm, new, strict=True))
        self._box = [math.inf, -math.inf, math.inf, -math.inf]

    def _learn_table(self, t0: float, t1: float) -> None:
        """Fit the correction table on the buffered stride [t0, t1] (MHE to MHE)."""
        tc, wc, ts, ws = self.norm
        stride = [(t, th, om) for t, th, om in self._buf if t0 <= t < t1]
        self._buf = [b for b in self._buf if b[0] >= t1]
        if len(stride) < 10:
            return
        arr = np.array(stride)
        raw = (np.arctan2((arr[:, 2] - wc) / ws, -(arr[:, 1] - tc) / ts) / TWO_PI) % 1.0
        new = portrait_correction_table(raw, (arr[:, 0] - t0) / (t1 - t0), self.config.table_bins)
        if new is None:
            return
        if self.table is None:
            self.table = new
        else:
            mix = self.table + self.config.offset_weight * (new - self.table)
            self.table = mix / np.maximum(np.abs(mix), 1e-12)

    def _corrected(self, raw: float) -> float:
        bins = self.config.table_bins
        x = raw * bins - 0.5  # bin centres at (i + 0.5) / bins
        i0 = math.floor(x)
        f = x - i0
        z = (1 - f) * self.table[i0 % bins] + f * self.table[(i0 + 1) % bins]
        return (raw + math.atan2(z.imag, z.real) / TWO_PI) % 1.0

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None = None
    ) -> PhaseEstimate:
        if not math.isfinite(sample.rate_dps):
            raise ControllerInputError(f"rate_dps must be finite, got {sample.rate_dps!r}")
        prev_mhe = self.timer.last_mhe_t
        event = self.timer.update(sample, t, mhe_event)
        th, om = float(sample.angle_deg), float(sample.rate_dps)
        b = self._box
        b[0], b[1], b[2], b[3] = min(b[0], th), max(b[1], th), min(b[2], om), max(b[3], om)
        c = self.config
        if c.linearise:
            self._buf.append((t, th, om))
        if event is not None and prev_mhe is not None:
            self._commit_stride()
            if c.linearise and self.timer.strides:
                self._learn_table(prev_mhe, event.t)
        elif event is not None:
            self._buf = [x for x in self._buf if x[0] >= event.t]
        if self.norm is not None:
            tc, wc, ts, ws = self.norm
        else:
            tc, wc = 0.5 * (b[0] + b[1]), 0.5 * (b[2] + b[3])
            ts = max(0.5 * (b[1] - b[0]), c.min_scale_deg)
            ws = max(0.5 * (b[3] - b[2]), c.min_scale_dps)
        raw = phase_portrait_angle(th, om, (tc, wc), (ts, ws))
        T = self.timer.stride_time_s
        if event is not None:
            at_mhe = (raw - (t - event.t) / T) % 1.0
            w = 1.0 if self.offset is None else c.offset_weight
            self.offset = at_mhe if self.offset is None else circular_blend(self.offset, at_mhe, w)
        if self.offset is None:
            return PhaseEstimate(0.0, T, 0.0, event)
        if self.timer.n_mhe < c.warmup_mhe:
            return warmup_estimate(self.timer, t, event)
        phase = self._corrected(raw) if self.table is not None else (raw - self.offset) % 1.0
        radius = math.hypot((th - tc) / ts, (om - wc) / ws)
        return PhaseEstimate(min(phase, PHASE_MAX), T, min(1.0, radius), event)


# --- (d) aligned to the stride's forecast ------------------------------------------------------
@dataclass(frozen=True)
class AlignConfig:
    """Forecast-aligned phase: the stride time that best maps the thigh angle measured since
    the MHE onto the stride's forecast.

    Cost of a candidate stride time T over the samples (t_i, theta_i) since the MHE t_m:
    ``mean(r^2) - n / (n + bias_samples) * mean(r)^2 + prior_weight * log(T / T_prior)^2``
    with ``r_i = forecast((t_i - t_m) / T) - theta_i`` (deg): the forecast's shape matters,
    a constant offset between forecast and measurement little (it is fitted away, shrunk
    toward 0 while few samples are in); the prior is the time-based stride time.
    """

    # a deeper trough within 35 % of a stride after the confirmed MHE moves the MHE there
    # once it is 0.25 deg deeper (StrideConfig: 1 deg, 25 %): the MHE is the stance's
    # lowest angle, and on ramp and stair descent the first of two troughs 0.15-0.2 s apart
    # is confirmed first (route.yaml S08 seed 3, closed loop: phase RMSE with the oracle
    # 7.2 -> 6.4 %, with SFTIK 7.1 -> 7.1 %)
    stride: StrideConfig = field(
        default_factory=lambda: StrideConfig(revise_margin_deg=0.25, revise_frac=0.35)
    )
    t_min_s: float = 0.6  # candidate stride times, log-spaced (then refined by a parabola)
    t_max_s: float = 2.4
    n_grid: int = 81
    prior_weight: float = 60.0  # deg^2 per unit of log(T / T_prior)^2
    bias_samples: float = 10.0
    min_samples: int = 3  # fewer samples since the MHE: time-based

    def __post_init__(self) -> None:
        if not (0 < self.t_min_s < self.t_max_s and self.n_grid >= 3):
            raise ControllerConfigError(f"inconsistent AlignConfig stride grid: {self!r}")
        if not (self.prior_weight >= 0 and self.bias_samples >= 0 and self.min_samples >= 1):
            raise ControllerConfigError(f"AlignConfig weights must be >= 0: {self!r}")


@functools.cache
def _log_grid(t_min_s: float, t_max_s: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(log T, T) of :func:`align_stride_time`'s candidate stride times, read-only
    (computed once: the phase asks every sample)."""
    logT = np.linspace(math.log(t_min_s), math.log(t_max_s), n)
    T = np.exp(logT)
    logT.setflags(write=False)
    T.setflags(write=False)
    return logT, T


def align_stride_time(
    t_since_s: np.ndarray,
    theta_deg: np.ndarray,
    forecast_deg: np.ndarray,
    prior_s: float,
    config: AlignConfig | None = None,
) -> tuple[float, float]:
    """(stride time s, residual RMS deg) that best maps ``theta_deg`` measured at
    ``t_since_s`` after the MHE onto ``forecast_deg`` ((100,) over one stride, deg): the
    minimum of :class:`AlignConfig`'s cost over a log grid, refined by a parabola.

    >>> f = -20 * np.cos(2 * np.pi * np.arange(100) / 100)
    >>> ts = np.arange(0, 0.6, 0.01)
    >>> y = -20 * np.cos(2 * np.pi * ts / 1.3) + 3  # 1.3 s strides, 3 deg above the forecast
    >>> T, rms = align_stride_time(ts, y, f, 1.0, AlignConfig(prior_weight=0, bias_samples=0))
    >>> round(T, 2), rms < 0.5
    (1.3, True)
    """
    c = config or AlignConfig()
    ts = np.asarray(t_since_s, float)
    y = np.asarray(theta_deg, float)
    f = np.asarray(forecast_deg, float)
    grid_u = np.arange(len(f) + 1) / len(f)
    shape = np.append(f, f[0])  # the stride closes on the next one's start
    logT, T_grid = _log_grid(c.t_min_s, c.t_max_s, c.n_grid)
    u = np.clip(ts[None, :] / T_grid[:, None], 0.0, 1.0)
    r = np.interp(u, grid_u, shape) - y[None, :]  # (G, n)
    n = len(ts)
    mean = r.mean(axis=1)
    cost = (r * r).mean(axis=1) - n / (n + c.bias_samples) * mean * mean
    cost = cost + c.prior_weight * (logT - math.log(prior_s)) ** 2
    k = int(np.argmin(cost))
    x = logT[k]
    if 0 < k < c.n_grid - 1:  # parabola through the minimum and its neighbours
        den = cost[k - 1] - 2 * cost[k] + cost[k + 1]
        if den > 0:
            x += 0.5 * (cost[k - 1] - cost[k + 1]) / den * (logT[1] - logT[0])
    resid = r[k] - n / (n + c.bias_samples) * mean[k]
    return math.exp(x), float(np.sqrt(np.mean(resid * resid)))


class ForecastAlignedPhase:
    """Phase = time since the MHE over the stride time that aligns the measured thigh angle
    with the stride's forecast (:func:`align_stride_time`); time-based until the stride's
    forecast is known (``set_reference``) and while too few samples are in.

    The forecast is the controller's reference for the stride that starts at the MHE: the
    runner hands it over with :meth:`set_reference` when it takes effect. Where stride times
    change (terrain transitions, the first and last steps of a flight) the time-based phase
    runs early or late by the change; the forecast's shape shows the stride's progress.
    Confidence: ``1 - rms / 10 deg`` of the fit (the time-based confidence without forecast).
    """

    def __init__(self, config: AlignConfig | None = None):
        self.config = config or AlignConfig()
        self.timer = StrideTimer(self.config.stride)
        self.reset()

    def reset(self) -> None:
        self.timer.reset()
        self._t: list[float] = []
        self._y: list[float] = []
        self._forecast: np.ndarray | None = None
        self._forecast_mhe: float | None = None

    def set_reference(self, forecast_deg, t_mhe: float | None = None) -> bool:
        """The forecast (deg, (100,), the IMU's frame) of the stride that starts at the MHE
        ``t_mhe`` (s; None: the current stride). Ignored (returns False) when
        :func:`controllers.safety.check_forecast` rejects it or it belongs to another
        stride than the current one."""
        from controllers.safety import check_forecast  # safety -> base -> phase: import here

        f = np.asarray(forecast_deg, float)
        last = self.timer.last_mhe_t
        if f.shape != (100,) or check_forecast(f) is not None or last is None:
            return False  # what the controller's guard would reject is no reference either
        if t_mhe is not None and abs(float(t_mhe) - last) > 0.25 * self.timer.stride_time_s:
            return False  # a late forecast of an earlier stride
        self._forecast, self._forecast_mhe = f.copy(), last
        return True

    def update(
        self, sample: ThighSample, t: float, mhe_event: bool | float | None = None
    ) -> PhaseEstimate:
        event = self.timer.update(sample, t, mhe_event)
        T = self.timer.stride_time_s
        last = self.timer.last_mhe_t
        self._t.append(float(t))
        self._y.append(float(sample.angle_deg))
        horizon = float(t) - self.config.t_max_s - 0.5
        if self._t[0] < horizon:
            k = bisect.bisect_left(self._t, horizon)
            del self._t[:k], self._y[:k]
        if last is None:
            return PhaseEstimate(0.0, T, 0.0, event)
        if event is not None and self._forecast_mhe is not None and self._forecast_mhe != last:
            self._forecast = None  # a new stride: its forecast comes later
        since = float(t) - last
        conf = 0.0 if not self.timer.strides else max(0.0, 1.0 - 5.0 * self.timer.cv)
        if self._forecast is not None:
            k = bisect.bisect_left(self._t, last - 1e-9)
            ts = np.asarray(self._t[k:]) - last
            if len(ts) >= self.config.min_samples:
                T, rms = align_stride_time(ts, self._y[k:], self._forecast, T, self.config)
                conf = max(0.0, 1.0 - rms / 10.0)
        return PhaseEstimate(time_based_phase(since, T), T, conf, event)


ESTIMATORS = {
    "time": TimeBasedPhase,
    "oscillator": AdaptiveOscillatorPhase,
    "portrait": PhasePortraitPhase,
    "aligned": ForecastAlignedPhase,
}
DEFAULT_ESTIMATOR = "aligned"
