"""Causal detection of maximum hip extension (MHE, the thigh angle's minimum) of one leg.

The thigh angle (deg, + = flexion) at a fixed rate (100 Hz, the IMU rate) passes a
2nd-order Butterworth low-pass (30 Hz, ``scipy.signal.butter``) run causally sample by
sample (``sosfilt`` with its state initialised by ``sosfilt_zi`` at the first sample). A
candidate minimum is tracked after each new maximum of the filtered angle; it is confirmed
as an MHE when

- the angle has risen ``max(rise_deg, noise_factor * noise)`` above it (``noise``: the sd of the
  angle's white noise, from the running mean square of its second difference, which is
  6 sd^2 for white noise and ~0.07 deg for the gait signal itself at 100 Hz), or ``max_delay_s``
  has passed since it with the angle above it (the confirmation delay is bounded by
  ``max_delay_s``);
- it lies at least ``prominence_deg`` below the highest angle since the previous MHE (a
  stride's swing, not noise);
- it lies at least ``refractory_s`` after the previous MHE (no double detections).

Each event reports the estimated time of the minimum ``t_mhe`` (the filtered minimum's time
minus the filter's low-frequency group delay) and the detection delay
``t_detected - t_mhe``, s (typically 30-60 ms at level-walking cadence).

Example::

    >>> import numpy as np
    >>> det = MheDetector()
    >>> t = np.arange(0, 3.0, 0.01)
    >>> events = [e for e in (det.update(-20 * np.cos(2 * np.pi * tt / 1.1), tt) for tt in t) if e]
    >>> [round(e.t_mhe, 2) for e in events]
    [1.1, 2.2]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from controllers.errors import ControllerConfigError, ControllerInputError


@dataclass(frozen=True)
class MheConfig:
    """Settings of :class:`MheDetector` (angles deg, times s, rates Hz)."""

    sample_rate_hz: float = 100.0  # thigh IMU rate
    cutoff_hz: float = 30.0  # low-pass cut-off (must be below Nyquist)
    rise_deg: float = 1.0  # confirm once the angle is this far above the candidate ...
    noise_factor: float = 3.0  # ... or this many sds of the angle's white noise, if more
    max_delay_s: float = 0.12  # ... or this long after it, whichever comes first
    prominence_deg: float = 8.0  # stair descent swings ~20 deg; noise is < 1 deg
    refractory_s: float = 0.45  # strides are >= 0.8 s; half a stride blocks doubles

    def __post_init__(self) -> None:
        for name in ("sample_rate_hz", "cutoff_hz", "rise_deg", "max_delay_s", "refractory_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ControllerConfigError(f"MheConfig.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.prominence_deg) and self.prominence_deg >= 0):
            raise ControllerConfigError(
                f"MheConfig.prominence_deg must be finite and >= 0, got {self.prominence_deg!r}"
            )
        if self.cutoff_hz >= self.sample_rate_hz / 2:
            raise ControllerConfigError(
                f"MheConfig.cutoff_hz={self.cutoff_hz!r} must be below the Nyquist frequency "
                f"{self.sample_rate_hz / 2:g} Hz"
            )


@dataclass(frozen=True)
class MheEvent:
    """One detected MHE: estimated time of the minimum and when it was confirmed (s)."""

    t_mhe: float  # estimated time of the thigh-angle minimum, s
    t_detected: float  # time of the sample that confirmed it, s
    angle_deg: float  # filtered thigh angle at the minimum, deg

    @property
    def delay_s(self) -> float:
        """Detection delay, s: how long after the minimum it was confirmed."""
        return self.t_detected - self.t_mhe


def butter_lowpass_sos(cutoff_hz: float, sample_rate_hz: float, order: int = 2) -> np.ndarray:
    """Second-order sections of a Butterworth low-pass (``scipy.signal.butter``)."""
    return signal.butter(order, cutoff_hz, btype="low", fs=sample_rate_hz, output="sos")


def lowpass_group_delay_s(sos: np.ndarray, sample_rate_hz: float) -> float:
    """Group delay of ``sos`` near DC, s (what the filtered minimum lags the true one)."""
    b, a = signal.sos2tf(sos)
    _, gd = signal.group_delay((b, a), w=[0.5], fs=sample_rate_hz)  # at 0.5 Hz, in samples
    return float(gd[0]) / sample_rate_hz


class MheDetector:
    """Causal MHE detector of one leg (see the module docstring); ``update`` per sample."""

    def __init__(self, config: MheConfig | None = None):
        self.config = config or MheConfig()
        self.sos = butter_lowpass_sos(self.config.cutoff_hz, self.config.sample_rate_hz)
        self.filter_delay_s = lowpass_group_delay_s(self.sos, self.config.sample_rate_hz)
        self._zi_unit = signal.sosfilt_zi(self.sos)
        self.reset()

    def reset(self) -> None:
        self._zi: np.ndarray | None = None
        self._peak = -math.inf  # highest filtered angle since the last MHE
        self._cand = math.inf  # candidate minimum (after the last new peak)
        self._cand_t = math.nan
        self.last_event: MheEvent | None = None
        self.events = 0
        self.noise_deg = 0.0  # white-noise sd of the raw angle, deg
        self._d2 = 0.0  # running mean square of the second difference
        self._x1 = self._x2 = math.nan

    @property
    def filtered_deg(self) -> float:
        """Latest filtered angle, deg (nan before the first sample)."""
        return self._last_y if self._zi is not None else math.nan

    def update(self, angle_deg: float, t: float) -> MheEvent | None:
        """Feed one thigh-angle sample (deg, + = flexion) at time ``t`` (s); an event or None."""
        x, t = float(angle_deg), float(t)
        if not math.isfinite(x) or not math.isfinite(t):
            raise ControllerInputError(
                f"MheDetector.update needs a finite angle and time, got {angle_deg!r} at {t!r}"
            )
        if self._zi is None:
            self._zi = self._zi_unit * x
        y_arr, self._zi = signal.sosfilt(self.sos, [x], zi=self._zi)
        y = float(y_arr[0])
        self._last_y = y
        c = self.config
        if math.isfinite(self._x2):
            d2 = x - 2 * self._x1 + self._x2
            self._d2 += 0.01 * (d2 * d2 - self._d2)  # ~1 s window
            self.noise_deg = math.sqrt(self._d2 / 6.0)
        self._x1, self._x2 = x, self._x1
        if y >= self._peak:
            self._peak = y
            self._cand = math.inf
            return None
        if y < self._cand:
            self._cand, self._cand_t = y, t
            return None
        rise = y - self._cand
        waited = t - self._cand_t
        need = max(c.rise_deg, c.noise_factor * self.noise_deg)
        if not (rise >= need or (waited >= c.max_delay_s and rise > 0.0)):
            return None
        t_mhe = self._cand_t - self.filter_delay_s
        if self._peak - self._cand < c.prominence_deg:
            return None
        if self.last_event is not None and t_mhe - self.last_event.t_mhe < c.refractory_s:
            return None
        event = MheEvent(t_mhe=t_mhe, t_detected=t, angle_deg=self._cand)
        self.last_event = event
        self.events += 1
        self._peak = y
        self._cand = math.inf
        return event
