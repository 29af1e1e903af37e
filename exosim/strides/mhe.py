"""Maximum hip extension (MHE): online (causal) and offline detection, and scoring.

A stride of one leg runs from one MHE of that leg (the thigh angle's minimum) to the next
(``shared/reference/gait.md``). Both detectors read the IMU's on-board thigh angle, deg,
+ = flexion, sampled at ``MheConfig.rate_hz``, low-pass filtered as the paper does: a
2nd-order Butterworth at 30 Hz.

Online (:class:`OnlineMheDetector`, one per leg): the filter runs causally (``sosfilt``
with its state carried from sample to sample, started at steady state on the first
sample). The detector keeps the highest filtered value since the last MHE (the swing's
peak flexion) and the lowest value after that peak (the candidate MHE). The candidate is
confirmed at the first sample where all hold:

- prominence: peak - candidate >= ``min_prominence_deg`` (no MHE inside a flat stretch);
- refractory: the candidate lies at least ``refractory_frac`` x the recent stride time
  (median of the last three) after the previous MHE, and at least ``min_stride_s``
  (against double detections in a noisy trough);
- rise: the filtered angle has risen ``hysteresis_deg`` above the candidate, or it has
  risen ``rise_deg`` (and is still rising) and no lower sample came for ``confirm_s``;
- extension: the candidate is at most ``max_angle_deg`` (the thigh from vertical; an MHE
  is at most ~+10 deg even in stair descent, ``shared/reference/gait.md``). Without it a
  wiggle in a large swing (the first step from standing reaches ~45 deg of flexion and
  dips ~1 deg on the way down; a stair-descent swing dips 1-2 deg at +18..+23 just before
  the foot lands) passes prominence and rise and is taken for an MHE;
- depth: the candidate lies in the lower ``max_height_frac`` of the range from the recent
  low (the lowest filtered angle of the last ``depth_window_s``, which holds the previous
  stride's trough) to the peak: a wiggle just after the swing's peak flexion (late swing)
  is no MHE even when its prominence over the peak reaches ``min_prominence_deg``. 0.6
  keeps a stair-descent MHE (+6..+10 deg) after a level stride (MHE -16, peak +30) with a
  margin. The low is not the last MHE's angle: a detector that once took a late-swing dip
  (+18..+23 deg at heel strike) for an MHE then measured every later dip against it and
  stayed locked on them, stride after stride (the true MHEs fell inside the refractory
  time). On route.yaml S01..S10 that lock cost a quarter of the reference's level-walking
  MHEs (`exosim scenario reference`: LW misses 63 -> 15).

A candidate that could not be confirmed (refractory) is dropped once the angle has risen
``min_prominence_deg`` above it: the search for the next peak starts again there.

Revision (``MheConfig.revise``, off by default): the simulated thigh's stance troughs are
often double, and the first dip is confirmed before the deeper one comes:

- on ramps and level ground, a first dip at the other foot's heel strike, a bump of
  0.3-1 deg, and the minimum at toe off 0.1-0.15 s later;
- after the last step of a stair descent, a dip at +3..+7 deg as the foot lands, then the
  stance's minimum about 0.45 s later.

So after each event a window stays open until the angle has risen ``revise_rise_deg``
above it (the swing has begun) or ``revise_max_s`` has passed. A minimum in that window at
least ``revise_margin_deg`` below the event, confirmed by the same rise rule, replaces the
event: :meth:`OnlineMheDetector.step` returns it with ``revises=True``, it takes the last
place in ``events``, and the last stride time moves with it. ``n_revised`` counts the
replacements. The replaced event was an early false alarm that a consumer has already seen;
the closed loop (:class:`exosim.loop.ExoAssist`) forecasts again from the revised one.

On the physics walks of route.yaml S01..S10 (saved logs, online on the IMU):

| | recall | precision, final events | precision, every issued event |
|---|---|---|---|
| without | 0.935 | 0.925 | 0.925 |
| with | 0.965 (0.907-1.000 per subject) | 0.955 | 0.924 |

The maximum delay is 50 ms in both. It stays off because of the closed loop (route.yaml,
seed 3; docs/closed_loop.md). It helps the oracle (S08 tracking 3.74 -> 3.15 deg) and
last-stride (7.13 -> 6.58), and, with the loop's forecast step repair, SFTIK on S08, S09
and S02 (3.91 -> 3.45, 4.17 -> 3.86, 3.61 -> 3.37), but S05's stair descent goes 4.23 ->
6.25 deg.

Confirmation delay (reported per event as ``MheEvent.delay_s``, from the candidate
sample to the confirming sample): near its minimum a thigh angle is a parabola of curvature
k (deg/s^2); it rises ``rise_deg`` after ``sqrt(2 rise_deg / k)``, so the delay is at most
:func:`confirmation_bound_s` = ``max(confirm_s, sqrt(2 rise_deg / k))`` plus one sample
(noiseless). Human thigh curves have k ~ 170 (a shallow stair descent) to ~700 (level
walking) deg/s^2: 20-35 ms with the defaults; the filter adds its group delay (~5 ms at
30 Hz / 100 Hz) and noise moves the minimum by a sample or two.

Offline (:func:`segment_offline`): zero-phase filtering (``sosfiltfilt``) of the whole
recording, then ``scipy.signal.find_peaks`` on ``-angle`` with the same prominence and a
minimum distance of ``min_stride_s``.

Scoring (:func:`score_events`): one-to-one matching of detected and true event times
within a tolerance; recall, precision and the signed delays (detected - true).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, find_peaks, sosfilt_zi, sosfiltfilt


@dataclass(frozen=True)
class MheConfig:
    """Filter and detection settings. Angles deg, times s, rates Hz."""

    rate_hz: float = 100.0  # the IMUs' rate (the paper's 100 Hz)
    cutoff_hz: float = 30.0  # the paper's low-pass
    order: int = 2  # the paper's 2nd-order Butterworth
    min_prominence_deg: float = 8.0  # below the smallest stride range (SD, ~18-24 deg)
    # A minimum is confirmed at once by a rise of hysteresis_deg, or after confirm_s by a
    # rise of rise_deg. The simulated thigh's stance troughs are often flat or double (a
    # first dip 0.3-1 deg above the minimum, 0.1-0.15 s before it); a quick confirm takes the
    # first dip. On the physics walks of route.yaml (chosen on S01..S05, checked on S06..S10)
    # a timed rise of 0.1 deg found 0.91 / 0.86 of the true MHEs at a precision of 0.87,
    # 0.2 deg 0.92 / 0.87 at 0.88. Waiting longer finds more (40 ms: 0.95 / 0.89) but puts
    # the confirmation of a smooth human minimum under 0.2 deg of noise 62-69 ms late.
    hysteresis_deg: float = 1.0  # a rise this large confirms a minimum at once
    rise_deg: float = 0.2  # the least rise for a timed confirm (IMU angle noise ~0.02-0.1 deg)
    confirm_s: float = 0.02  # a minimum that held this long (and rose rise_deg) is confirmed
    min_stride_s: float = 0.5  # no two MHEs of one leg closer than this (cadence < 120/min)
    refractory_frac: float = 0.6  # nor closer than this fraction of the recent stride time
    # no MHE above this thigh angle (flexed), deg: above every stance minimum (gait.md: at
    # most +10 in stair descent; the physics walks of route.yaml: at most +10.6) and below the
    # late-swing dips at heel strike (+18..+23). 25 took those dips on stair descent: on
    # route.yaml S01, S03, S07 recall 0.884 -> 0.947 and precision 0.870 -> 0.934 at 15
    max_angle_deg: float = 15.0
    max_height_frac: float = 0.6  # no MHE above this fraction from the recent low to the peak
    depth_window_s: float = 2.0  # the recent low: the lowest filtered angle this long back
    # Revision (off by default; see the module doc): an event is replaced by a deeper minimum
    # that comes before the angle has risen revise_rise_deg above it (no swing yet), at most
    # revise_max_s after it and at least revise_margin_deg below it. route.yaml S01..S10,
    # saved physics walks: recall 0.935 -> 0.965, final precision 0.925 -> 0.955 (a rise of 8
    # gave 0.951, 16 the same as 12; margins 0.2-0.5 within 0.002; the window 0.8 s the same)
    revise: bool = False
    revise_rise_deg: float = 12.0
    revise_margin_deg: float = 0.5
    revise_max_s: float = 0.6

    def __post_init__(self) -> None:
        for name in ("rate_hz", "cutoff_hz", "min_prominence_deg", "confirm_s", "min_stride_s",
                     "depth_window_s", "revise_rise_deg", "revise_max_s"):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"MheConfig.{name} must be a positive number, got {v!r}")
        if not self.cutoff_hz < self.rate_hz / 2:
            raise ValueError(
                f"MheConfig.cutoff_hz {self.cutoff_hz} must be below the Nyquist frequency "
                f"{self.rate_hz / 2} of rate_hz {self.rate_hz}"
            )
        if not (isinstance(self.order, int) and self.order >= 1):
            raise ValueError(f"MheConfig.order must be an integer >= 1, got {self.order!r}")
        if not 0 <= self.rise_deg <= self.hysteresis_deg:
            raise ValueError(
                f"MheConfig needs 0 <= rise_deg <= hysteresis_deg, got {self.rise_deg!r} and "
                f"{self.hysteresis_deg!r}"
            )
        if not (math.isfinite(self.revise_margin_deg) and self.revise_margin_deg >= 0):
            raise ValueError(
                f"MheConfig.revise_margin_deg must be >= 0, got {self.revise_margin_deg!r}"
            )
        if not 0 < self.max_height_frac <= 1:
            raise ValueError(
                f"MheConfig.max_height_frac must be in (0, 1], got {self.max_height_frac!r}"
            )
        if not 0 <= self.refractory_frac < 1:
            raise ValueError(
                f"MheConfig.refractory_frac must be in [0, 1), got {self.refractory_frac!r}"
            )

    def sos(self) -> np.ndarray:
        """Second-order sections of the low-pass (``scipy.signal.butter``, digital)."""
        return butter(self.order, self.cutoff_hz, btype="low", fs=self.rate_hz, output="sos")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz


@dataclass(frozen=True)
class MheEvent:
    """One detected MHE: the filtered minimum at sample ``index`` (time ``t``, s), confirmed
    at the sample of time ``t_confirmed``. ``angle_deg``: the filtered angle there, deg."""

    index: int
    t: float
    angle_deg: float
    t_confirmed: float
    revises: bool = False  # replaces the detector's previous event (a deeper minimum after it)

    @property
    def delay_s(self) -> float:
        """Confirmation delay, s: from the minimum to the sample that confirmed it."""
        return self.t_confirmed - self.t


class StreamingSos:
    """``scipy.signal.sosfilt`` one sample at a time: direct form II transposed, the same
    products and sums in the same order as scipy's loop (so the same floats; a test checks).

    Written here because ``sosfilt`` costs about 100 us per call whatever the length: at one
    call per IMU sample per leg that was a tenth of the closed loop's time.
    """

    def __init__(self, sos: np.ndarray):
        sos = np.asarray(sos, float)
        if sos.ndim != 2 or sos.shape[1] != 6 or not np.all(sos[:, 3] == 1.0):
            raise ValueError(f"sos must be (n_sections, 6) with a0 = 1, got {sos!r}")
        self._c = [tuple(float(v) for v in row) for row in sos]
        self._z = [[0.0, 0.0] for _ in self._c]

    def set_state(self, zi: np.ndarray) -> None:
        """The filter state, (n_sections, 2) as ``sosfilt``'s ``zi``."""
        self._z = [[float(a), float(b)] for a, b in np.asarray(zi, float).reshape(-1, 2)]

    @property
    def state(self) -> np.ndarray:
        return np.array(self._z)

    def step(self, x: float) -> float:
        """Filter one sample."""
        for (b0, b1, b2, _, a1, a2), z in zip(self._c, self._z, strict=True):
            y = b0 * x + z[0]
            z[0] = b1 * x - a1 * y + z[1]
            z[1] = b2 * x - a2 * y
            x = y
        return x


@dataclass
class OnlineMheDetector:
    """Causal MHE detector of one leg; feed it every sample with :meth:`step`.

    >>> det = OnlineMheDetector()
    >>> ts = np.arange(0, 5, 0.01)
    >>> events = [e for t in ts if (e := det.step(t, 20 * np.cos(2 * np.pi * t)))]
    >>> [round(e.t, 2) for e in events], round(max(e.delay_s for e in events), 3)
    ([0.51, 1.51, 2.51, 3.51, 4.51], 0.02)
    """

    config: MheConfig = field(default_factory=MheConfig)

    def __post_init__(self) -> None:
        self._sos = self.config.sos()
        self._zi0 = sosfilt_zi(self._sos)  # steady state for a unit step
        self._filter = StreamingSos(self._sos)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and every event."""
        self._primed = False  # the filter state set from the first sample
        self._n = 0  # samples seen
        self._last: MheEvent | None = None
        self._strides: list[float] = []  # recent stride times, s
        self._peak = -math.inf  # highest filtered value since the last MHE
        self._cand: tuple[int, float, float] | None = None  # (index, t, value) after the peak
        self._prev_y = math.nan
        n = max(2, int(round(self.config.depth_window_s * self.config.rate_hz)))
        self._recent: deque[float] = deque(maxlen=n)  # the filtered values of depth_window_s
        self.filtered_deg = math.nan  # the latest filtered angle, deg
        self.events: list[MheEvent] = []
        self._rev: list | None = None  # while a revision window is open: [event, lowest since]
        self.n_revised = 0  # events replaced by a deeper minimum

    @property
    def refractory_s(self) -> float:
        """The shortest admissible time from the last MHE to the next, s."""
        recent = float(np.median(self._strides[-3:])) if self._strides else 0.0
        return max(self.config.min_stride_s, self.config.refractory_frac * recent)

    def step(self, t: float, angle_deg: float) -> MheEvent | None:
        """Take one sample (time ``t``, s; thigh angle, deg); return the MHE it confirms."""
        x = float(angle_deg)
        if not self._primed:
            self._filter.set_state(self._zi0 * x)
            self._primed = True
        y = self._filter.step(x)
        i = self._n
        self._n += 1
        self.filtered_deg = y
        self._recent.append(y)
        event = None
        if self._rev is not None:
            event = self._revision(i, float(t), y)
            if event is not None:
                self._prev_y = y
                return event
        if y > self._peak:
            self._peak, self._cand = y, None
        elif self._cand is None or y < self._cand[2]:
            self._cand = (i, float(t), y)
        elif self._confirms(t, y):
            ci, ct, cy = self._cand
            event = MheEvent(index=ci, t=ct, angle_deg=cy, t_confirmed=float(t))
            if self._last is not None:
                self._strides.append(ct - self._last.t)
                del self._strides[:-3]
            self._last = event
            self.events.append(event)
            self._peak, self._cand = y, None  # the next stride's peak search starts here
            if self.config.revise:
                self._rev = [event, None]
        elif y - self._cand[2] >= self.config.min_prominence_deg:
            self._peak, self._cand = y, None  # a whole swing since a rejected minimum: restart
        self._prev_y = y
        return event

    def _revision(self, i: int, t: float, y: float) -> MheEvent | None:
        """The revised event this sample confirms, if any (the window closes on a rise of
        ``revise_rise_deg`` or after ``revise_max_s``)."""
        c = self.config
        ev, low = self._rev
        if y - ev.angle_deg >= c.revise_rise_deg or t - ev.t > c.revise_max_s:
            self._rev = None
            return None
        if low is None or y < low[2]:
            self._rev[1] = (i, t, y)
            return None
        li, lt, ly = low
        if ly > ev.angle_deg - c.revise_margin_deg or not self._risen(t, y, lt, ly):
            return None
        new = MheEvent(index=li, t=lt, angle_deg=ly, t_confirmed=t, revises=True)
        if self._strides and len(self.events) >= 2:
            self._strides[-1] += lt - ev.t
        self.events[-1] = new
        self._last = new
        self.n_revised += 1
        self._rev = [new, None]
        self._peak, self._cand = y, None
        return new

    def _confirms(self, t: float, y: float) -> bool:
        c = self.config
        _, ct, cy = self._cand
        if self._peak - cy < c.min_prominence_deg or cy > c.max_angle_deg:
            return False
        if self._last is not None and ct - self._last.t < self.refractory_s:
            return False
        low = min(self._recent)  # O(window): after the cheap checks, called on rising samples
        if cy - low > c.max_height_frac * (self._peak - low):
            return False
        return self._risen(t, y, ct, cy)

    def _risen(self, t: float, y: float, ct: float, cy: float) -> bool:
        """The rise rule: the angle ``y`` at ``t`` has risen ``hysteresis_deg`` above the
        minimum ``cy`` at ``ct``, or ``rise_deg`` (still rising) after ``confirm_s``."""
        c = self.config
        rise = y - cy
        held = t - ct >= c.confirm_s - 1e-9
        return rise >= c.hysteresis_deg or (held and rise >= c.rise_deg and y > self._prev_y)


def confirmation_bound_s(curvature_deg_s2: float, config: MheConfig | None = None) -> float:
    """Upper bound of the confirmation delay, s, for a minimum of curvature
    ``curvature_deg_s2`` (deg/s^2, > 0) without noise, one sample period included."""
    c = config or MheConfig()
    if not (math.isfinite(curvature_deg_s2) and curvature_deg_s2 > 0):
        raise ValueError(f"curvature must be a positive deg/s^2, got {curvature_deg_s2!r}")
    rise = min(c.rise_deg, c.hysteresis_deg)
    return max(c.confirm_s, math.sqrt(2 * rise / curvature_deg_s2)) + c.dt_s


def detect_online(
    t: np.ndarray, angle_deg: np.ndarray, config: MheConfig | None = None
) -> list[MheEvent]:
    """Run one :class:`OnlineMheDetector` over a recording, sample by sample (causal)."""
    det = OnlineMheDetector(config or MheConfig())
    for ti, ai in zip(np.asarray(t, float), np.asarray(angle_deg, float), strict=True):
        det.step(ti, ai)
    return list(det.events)


def lowpass_zero_phase(angle_deg: np.ndarray, config: MheConfig | None = None) -> np.ndarray:
    """The paper's low-pass, run forward and backward (zero phase), deg."""
    c = config or MheConfig()
    x = np.asarray(angle_deg, dtype=float)
    if x.size < 16:  # sosfiltfilt's default padding needs a few samples
        return x.copy()
    return sosfiltfilt(c.sos(), x)


def find_minima(
    y: np.ndarray, rate_hz: float, min_prominence: float, min_distance_s: float
) -> np.ndarray:
    """Indices of the minima of ``y`` with at least ``min_prominence`` (units of y),
    at least ``min_distance_s`` apart (``scipy.signal.find_peaks`` on ``-y``)."""
    y = np.asarray(y, dtype=float)
    distance = max(1, int(round(min_distance_s * rate_hz)))
    idx, _ = find_peaks(-y, prominence=min_prominence, distance=distance)
    return idx


def segment_offline(angle_deg: np.ndarray, config: MheConfig | None = None) -> np.ndarray:
    """Sample indices of every MHE of a whole recording of one leg's thigh angle, deg."""
    c = config or MheConfig()
    y = lowpass_zero_phase(angle_deg, c)
    return find_minima(y, c.rate_hz, c.min_prominence_deg, c.min_stride_s)


def true_mhe_times(
    t: np.ndarray, true_angle_deg: np.ndarray, config: MheConfig | None = None
) -> np.ndarray:
    """Ground-truth MHE times, s: minima of the noiseless thigh angle, refined to between
    samples by a parabola through the minimum and its two neighbours."""
    c = config or MheConfig()
    t = np.asarray(t, dtype=float)
    y = np.asarray(true_angle_deg, dtype=float)
    idx = find_minima(y, c.rate_hz, c.min_prominence_deg, c.min_stride_s)
    out = t[idx].copy()
    for k, i in enumerate(idx):
        if 0 < i < len(y) - 1:
            y0, y1, y2 = y[i - 1], y[i], y[i + 1]
            den = y0 - 2 * y1 + y2
            if den > 0:
                frac = float(np.clip(0.5 * (y0 - y2) / den, -0.5, 0.5))
                out[k] = t[i] + frac * (t[i + 1] - t[i - 1]) / 2
    return out


@dataclass(frozen=True, eq=False)
class EventScore:
    """Detected vs true events. ``delays_s``: detected - true of each matched pair, s,
    in the order of the true events; ``missed`` / ``spurious``: unmatched times, s."""

    n_true: int
    n_detected: int
    n_matched: int
    delays_s: np.ndarray
    missed: np.ndarray
    spurious: np.ndarray

    @property
    def recall(self) -> float:
        return self.n_matched / self.n_true if self.n_true else 1.0

    @property
    def precision(self) -> float:
        return self.n_matched / self.n_detected if self.n_detected else 1.0

    def summary(self) -> dict[str, float]:
        d = self.delays_s
        return {
            "recall": self.recall,
            "precision": self.precision,
            "n_true": self.n_true,
            "n_detected": self.n_detected,
            "delay_mean_s": float(d.mean()) if d.size else math.nan,
            "delay_max_s": float(d.max()) if d.size else math.nan,
            "delay_min_s": float(d.min()) if d.size else math.nan,
        }


def score_confirmations(
    confirmed: np.ndarray | list[float], truth: np.ndarray | list[float], max_delay_s: float
) -> EventScore:
    """Online detections (their confirmation times, s) against true event times: a pair
    only if the detection comes at most ``max_delay_s`` AFTER the event, never before it
    (a detector that confirms a minimum before it happened has found another one).
    ``delays_s``: confirmed - true, in [0, max_delay_s].

    >>> s = score_confirmations([1.03, 1.95, 3.2], [1.0, 2.0, 3.0], 0.06)
    >>> s.n_matched, s.recall, [round(float(x), 2) for x in s.delays_s]
    (1, 0.3333333333333333, [0.03])
    """
    half = 0.5 * max_delay_s
    s = score_events(np.asarray(confirmed, float) - half, truth, half)
    return EventScore(
        n_true=s.n_true,
        n_detected=s.n_detected,
        n_matched=s.n_matched,
        delays_s=s.delays_s + half,
        missed=s.missed,
        spurious=s.spurious + half,
    )


def score_events(
    detected: np.ndarray | list[float], truth: np.ndarray | list[float], tol_s: float
) -> EventScore:
    """Match detected to true event times (s) one-to-one, closest pairs first, a pair only
    if ``|detected - true| <= tol_s``; recall, precision and delays of the matches."""
    if not (math.isfinite(tol_s) and tol_s > 0):
        raise ValueError(f"tol_s must be a positive number of seconds, got {tol_s!r}")
    d = np.sort(np.asarray(detected, dtype=float).ravel())
    g = np.sort(np.asarray(truth, dtype=float).ravel())
    pairs = [
        (abs(d[j] - g[i]), i, j)
        for i in range(len(g))
        for j in range(np.searchsorted(d, g[i] - tol_s), np.searchsorted(d, g[i] + tol_s, "right"))
    ]
    used_d, match = set(), {}
    for _, i, j in sorted(pairs):
        if i not in match and j not in used_d:
            match[i] = j
            used_d.add(j)
    order = sorted(match)
    delays = np.array([d[match[i]] - g[i] for i in order])
    return EventScore(
        n_true=len(g),
        n_detected=len(d),
        n_matched=len(match),
        delays_s=delays,
        missed=np.array([g[i] for i in range(len(g)) if i not in match]),
        spurious=np.array([d[j] for j in range(len(d)) if j not in used_d]),
    )
