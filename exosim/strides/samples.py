"""Sandwich samples: a stride with the stride before it, its key frames and its label.

For stride n of one leg (from MHE_n to MHE_{n+1}) a :class:`StrideSample` holds

- ``pre``: the previous stride (MHE_{n-1} .. MHE_n) at its recorded length and in raw units:
  the side's on-board thigh angle (deg), the back IMU angle (deg), acceleration (g) and
  angular velocity (deg/s) of the left thigh, right thigh and back IMUs, each in its own
  site frame; ``pre.kinematics()`` is the forecaster's 19 x T input in the order of
  ``shared/reference/sftik.md`` (thigh angle; acc X, Y, Z of left, right, back; gyro X, Y,
  Z of left, right, back);
- ``cur``: the same signals of the ensuing stride (MHE_n .. MHE_{n+1}); its thigh angle is
  the forecast target;
- ``frame_prev`` / ``frame_next``: the last camera frame at or before MHE_{n-1} and MHE_n;
- ``terrain`` (the ensuing stride's label), ``prev_terrain``, ``transition`` (the two
  differ), and ``subject``, ``run``, ``side``.

Both strides include their end samples: the sample of MHE_n closes ``pre`` and opens
``cur`` (so each resamples to 100 points from MHE to MHE).

Labels come from ``label_fn(t_start, t_end, side) -> str`` (exosim spelling LW, SA, SD, RA,
RD); :func:`route_label_fn` is the default: the route's label at the pelvis's x at
mid-stride. A driver that knows better (the gait engine knows which terrain each foot
lands on) supplies its own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from exosim.conventions import SIDES, TERRAIN_LABELS
from exosim.sensors.camera import DepthFrame
from exosim.sensors.imu import ImuSample
from exosim.strides.mhe import MheConfig

import numpy as np

from forecaster.data import StrideRecord, StrideSignals

LabelFn = Callable[[float, float, str], str]
IMU_ORDER = ("left_thigh", "right_thigh", "back")  # the forecaster's Left, Right, Back


@dataclass(frozen=True, eq=False)
class ImuStreams:
    """A recording's three IMUs on one clock (the left thigh IMU's sample times).

    t: (N,) s. thigh_deg / true_thigh_deg: side -> (N,) on-board / true thigh angle, deg,
    + = flexion. back_deg: (N,) on-board pelvis angle, deg, + = forward lean. acc_g,
    gyro_dps: (3, 3, N) [left thigh, right thigh, back][X, Y, Z], g and deg/s, site frames.
    """

    t: np.ndarray
    thigh_deg: Mapping[str, np.ndarray]
    true_thigh_deg: Mapping[str, np.ndarray]
    back_deg: np.ndarray
    acc_g: np.ndarray
    gyro_dps: np.ndarray

    @classmethod
    def from_samples(cls, samples: Sequence[ImuSample]) -> ImuStreams:
        """Group samples by sensor; a sensor on another clock is interpolated linearly."""
        by: dict[str, list[ImuSample]] = {k: [] for k in IMU_ORDER}
        for s in samples:
            if s.sensor in by:
                by[s.sensor].append(s)
        empty = [k for k, v in by.items() if not v]
        if empty:
            raise ValueError(f"no IMU samples from {empty} (have {sorted(k for k in by)})")
        t = np.array([s.t for s in by["left_thigh"]])
        cols = {}
        for k, ss in by.items():
            tk = np.array([s.t for s in ss])
            arrs = {
                "acc": np.array([s.acc_g for s in ss]).T,
                "gyro": np.array([s.gyro_dps for s in ss]).T,
                "angle": np.array([s.angle_deg for s in ss]),
                "true": np.array([s.true_angle_deg for s in ss]),
            }
            if len(tk) != len(t) or not np.allclose(tk, t, atol=1e-9):
                arrs = {n: _interp(t, tk, a) for n, a in arrs.items()}
            cols[k] = arrs
        return cls(
            t=t,
            thigh_deg={s: cols[f"{s}_thigh"]["angle"] for s in SIDES},
            true_thigh_deg={s: cols[f"{s}_thigh"]["true"] for s in SIDES},
            back_deg=cols["back"]["angle"],
            acc_g=np.stack([cols[k]["acc"] for k in IMU_ORDER]),
            gyro_dps=np.stack([cols[k]["gyro"] for k in IMU_ORDER]),
        )

    def __len__(self) -> int:
        return len(self.t)

    def signals(self, side: str, i0: int, i1: int) -> StrideSignals:
        """Samples ``i0..i1`` (both included) of the signals of ``side``'s stride."""
        sl = slice(i0, i1 + 1)
        return StrideSignals(
            thigh_deg=self.thigh_deg[side][sl].copy(),
            back_deg=self.back_deg[sl].copy(),
            acc_g=self.acc_g[:, :, sl].copy(),
            gyro_dps=self.gyro_dps[:, :, sl].copy(),
        )


def _interp(t: np.ndarray, tk: np.ndarray, a: np.ndarray) -> np.ndarray:
    if a.ndim == 1:
        return np.interp(t, tk, a)
    return np.stack([np.interp(t, tk, row) for row in a])


@dataclass(frozen=True, eq=False)
class StrideSample:
    """One sandwich sample (see the module docstring). Times s (MHE_{n-1}, MHE_n, MHE_{n+1})."""

    subject: str
    run: str
    side: str
    terrain: str
    prev_terrain: str
    t_prev: float
    t_start: float
    t_end: float
    pre: StrideSignals
    cur: StrideSignals
    frame_prev: int
    frame_next: int

    @property
    def transition(self) -> bool:
        """The ensuing stride's terrain differs from the previous stride's."""
        return self.terrain != self.prev_terrain

    @property
    def kinematics(self) -> np.ndarray:
        """(19, T) previous-stride channels, raw units, in the forecaster's order."""
        return self.pre.kinematics()

    @property
    def next_thigh_deg(self) -> np.ndarray:
        """(T',) the ensuing stride's thigh angle, deg: the forecast target."""
        return self.cur.thigh_deg

    def record(self, names: Callable[[int], str] | None = None) -> StrideRecord:
        """The CSV row (``forecaster.data.StrideRecord``); ``names`` maps a frame index to
        its image file name (default :func:`frame_name`)."""
        name = names or frame_name
        return StrideRecord(
            name(self.frame_prev), name(self.frame_next), self.terrain, self.pre, self.cur
        )


def frame_name(index: int) -> str:
    """Image file name of camera frame ``index`` of a run: ``"000123.png"``."""
    return f"{int(index):06d}.png"


def key_frame(frame_t: np.ndarray, t: float) -> int | None:
    """Index of the last frame at or before time ``t`` (s), or None if none is."""
    k = int(np.searchsorted(frame_t, t + 1e-9, side="right")) - 1
    return k if k >= 0 else None


def route_label_fn(route, tick_t: np.ndarray, pelvis_x: np.ndarray) -> LabelFn:
    """Default label: ``route.label_at`` of the pelvis's x (m, interpolated over the ticks
    ``tick_t``, s) at the stride's mid-time; the same for both sides."""
    tick_t = np.asarray(tick_t, float)
    pelvis_x = np.asarray(pelvis_x, float)

    def label(t_start: float, t_end: float, side: str) -> str:
        x = float(np.interp(0.5 * (t_start + t_end), tick_t, pelvis_x))
        return str(route.label_at(x))

    return label


def assemble_samples(
    streams: ImuStreams,
    events: Mapping[str, Sequence[int]],
    frame_t: np.ndarray,
    label_fn: LabelFn,
    *,
    subject: str,
    run: str,
    config: MheConfig | None = None,
    max_stride_s: float = 2.5,
) -> list[StrideSample]:
    """Every complete sandwich sample of a recording, per side in time order.

    events: side -> sample indices of its MHEs (ascending). frame_t: (F,) times of the
    camera frames, s. A sample needs three consecutive MHEs whose two strides last between
    ``config.min_stride_s`` and ``max_stride_s``, and a frame at or before MHE_{n-1}.
    """
    c = config or MheConfig()
    t = streams.t
    frame_t = np.asarray(frame_t, float)
    out: list[StrideSample] = []
    for side in SIDES:
        ev = [int(i) for i in events.get(side, ())]
        if any(b <= a for a, b in zip(ev, ev[1:], strict=False)):
            raise ValueError(f"{side} MHE indices must ascend, got {ev}")
        for a, b, e in zip(ev, ev[1:], ev[2:], strict=False):
            durations = (t[b] - t[a], t[e] - t[b])
            if not all(c.min_stride_s - 1e-9 <= d <= max_stride_s for d in durations):
                continue
            fp, fn = key_frame(frame_t, t[a]), key_frame(frame_t, t[b])
            if fp is None or fn is None:
                continue
            labels = (label_fn(t[a], t[b], side), label_fn(t[b], t[e], side))
            for lab in labels:
                if lab not in TERRAIN_LABELS:
                    raise ValueError(f"label_fn gave {lab!r}; expected one of {TERRAIN_LABELS}")
            out.append(
                StrideSample(
                    subject=subject,
                    run=run,
                    side=side,
                    terrain=labels[1],
                    prev_terrain=labels[0],
                    t_prev=float(t[a]),
                    t_start=float(t[b]),
                    t_end=float(t[e]),
                    pre=streams.signals(side, a, b),
                    cur=streams.signals(side, b, e),
                    frame_prev=fp,
                    frame_next=fn,
                )
            )
    return out


class StrideRecorder:
    """Collects what a run needs for its samples, tick by tick, in memory.

    ``add(obs, pelvis_x)`` per control tick (``pelvis_x``: m, world x of the pelvis);
    depth frames are kept as uint16 mm (and RGB if the camera delivers it), or, from a
    deferred camera (:class:`exosim.sensors.camera.PendingFrame`), as pending frames until
    :meth:`resolve` renders the ones asked for (while the camera is open).
    """

    def __init__(self) -> None:
        self.imu: list[ImuSample] = []
        self.frame_t: list[float] = []
        self.depth_mm: list[np.ndarray | None] = []
        self.rgb: list[np.ndarray | None] = []
        self.tick_t: list[float] = []
        self.pelvis_x: list[float] = []
        self._pending: dict[int, object] = {}

    def add(self, obs, pelvis_x: float) -> None:
        self.imu.extend(obs.imu)
        for f in obs.depth:
            self._add_frame(f)
        self.tick_t.append(float(obs.t))
        self.pelvis_x.append(float(pelvis_x))

    def _add_frame(self, f) -> None:
        k = len(self.frame_t)
        self.frame_t.append(float(f.t))
        self.depth_mm.append(None)
        self.rgb.append(None)
        if isinstance(f, DepthFrame):
            self._store(k, f)
        else:  # a pending frame: rendered on resolve
            self._pending[k] = f

    def resolve(self, keys) -> None:
        """Render the pending frames of indices ``keys`` (the others stay unrendered)."""
        for k in sorted(set(keys)):
            f = self._pending.pop(k, None)
            if f is not None:
                self._store(k, f.resolve())

    def _store(self, k: int, f: DepthFrame) -> None:
        self.depth_mm[k] = f.to_mm_uint16()
        self.rgb[k] = None if f.rgb is None else np.asarray(f.rgb, np.uint8)

    def streams(self) -> ImuStreams:
        return ImuStreams.from_samples(self.imu)
