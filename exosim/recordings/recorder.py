"""``RerunRecorder``: a run's world, sensors and signals as a rerun recording (``.rrd``).

What is logged (entity paths in :mod:`exosim.recordings`), all on the ``sim_time``
timeline (simulation seconds from ``Observation.t`` and ``data.time``; the wall clock and
rerun's own ``log_time`` / ``log_tick`` timelines are off):

- the terrain once, static: every compiled geom named ``terrain_*`` with the size, pose
  and colour the compiled model has (:mod:`exosim.recordings.geoms`);
- the body at ``body_hz``: every person (group ``HUMAN_GEOM_GROUP``) and exo
  (``EXO_GEOM_GROUP``) geom, one entity per owner and geom kind; shapes and colours static,
  poses (``data.geom_xpos`` / ``geom_xmat``) per frame;
- the exo torque at ``body_hz`` as arrows at each exo hip joint along its axis, length
  ``torque_arrow_m_per_nm`` x torque (right-hand rule: + = flexion), green for flexion,
  orange for extension; and per control tick torque, angle and cuff force as scalars;
- the chest depth camera: its pose (Transform3D) and depth (DepthImage in whole millimetres,
  uint16, meter = 1000: the D435's format and ``DepthFrame.to_mm_uint16``, half the bytes
  of float32 metres) at every ``depth_every``-th frame, under a static Pinhole with the
  compiled camera's intrinsics, so the frustum and the depth cloud show in 3-D;
- every IMU sample: acc (g), gyro (deg/s), on-board and true sagittal angle (deg);
- whatever the loop passes: ``log_scalars`` (thigh angle actual / forecast / desired, gait
  phase, torques ...), ``log_event`` (TextLog) and ``log_stride`` (one point per stride).

Scalars and poses are buffered and sent as columns (``rr.send_columns``) every
``flush_every_s`` simulated seconds: one call per entity per flush, not one per sample.
The file is written to a temporary name beside ``path`` and renamed at :meth:`close`, so a
recording at ``path`` is always complete.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exosim import conventions as cv
from exosim.errors import ConfigError
from exosim.humanoid import qualified
from exosim.recordings import (
    BODY,
    CAMERA,
    DEPTH,
    EVENTS,
    EXO,
    EXO_ARROWS,
    IMU,
    PINHOLE,
    STRIDE,
    TERRAIN,
    TIMELINE,
    has_display,
)
from exosim.recordings.geoms import GeomBatch, group_geoms, instance_poses
from exosim.sensors.camera import DepthFrame, Intrinsics
from exosim.world import Observation, World

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "exosim"
FLEXION_RGB = (46, 160, 67)
EXTENSION_RGB = (230, 120, 40)
XYZ = ("x", "y", "z")
_PATH_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./")


def _check_path(path: str) -> str:
    if not path or not set(path) <= _PATH_OK or path.startswith("/") or "//" in path:
        raise ValueError(f"entity path must be like 'thigh/left/actual_deg', got {path!r}")
    return path


class _Series:
    """Buffered samples of one scalar entity: times (s) and rows of ``width`` values."""

    def __init__(self, width: int):
        self.width = width
        self.t: list[float] = []
        self.v: list[np.ndarray] = []


class RerunRecorder:
    """Record a :class:`~exosim.world.World` run to ``path`` (an ``.rrd``) and/or a live viewer.

    Create it after ``world.reset()``; call :meth:`log_tick` with every observation (the
    reset's too); :meth:`close` at the end (or use it as a context manager).
    ``body_hz``: rate of the body poses and torque arrows, Hz (sampled on control ticks: at
    most the control rate). ``depth_every``: log every n-th depth frame. ``spawn``: also
    stream to a rerun viewer (needs a display: ConfigError otherwise).
    """

    def __init__(
        self,
        world: World,
        path: str | os.PathLike | None = None,
        *,
        spawn: bool = False,
        body_hz: float = 50.0,
        depth_every: int = 1,
        flush_every_s: float = 2.0,
        torque_arrow_m_per_nm: float = 0.01,
        name: str | None = None,
    ):
        if path is None and not spawn:
            raise ValueError("RerunRecorder needs a path, spawn=True, or both")
        if not (isinstance(body_hz, int | float) and math.isfinite(body_hz) and body_hz > 0):
            raise ConfigError(f"body_hz must be a positive number of Hz, got {body_hz!r}")
        if not (isinstance(depth_every, int) and depth_every >= 1):
            raise ConfigError(f"depth_every must be an integer >= 1, got {depth_every!r}")
        if not (math.isfinite(flush_every_s) and flush_every_s > 0):
            raise ConfigError(f"flush_every_s must be positive, got {flush_every_s!r}")
        if spawn and not has_display():
            raise ConfigError("--spawn needs a display ($DISPLAY / $WAYLAND_DISPLAY unset)")
        self.world = world
        self.path = None if path is None else Path(path)
        self.body_period_s = 1.0 / body_hz
        self.depth_every = depth_every
        self.flush_every_s = float(flush_every_s)
        self.arrow_scale = float(torque_arrow_m_per_nm)
        self._tmp: Path | None = None
        self._closed = False
        self._series: dict[str, _Series] = {}
        self._styled: set[str] = set()
        self._frames: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
        self._n_depth = 0
        self._next_body_t = -math.inf
        self._last_flush_t = float(world.data.time)

        rec = rr.RecordingStream(APPLICATION_ID)
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        blueprint = default_blueprint()
        sinks: list[Any] = []
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
            sinks.append(rr.FileSink(str(self._tmp)))
        if spawn:
            rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        rec.set_sinks(*sinks, default_blueprint=blueprint)
        self.rec = rec
        sc = world.scenario
        rec.send_recording_name(name or f"{sc.name} {sc.subject.id} seed {sc.seed}")
        self._setup_static()

    # --- static content --------------------------------------------------------------------
    def _setup_static(self) -> None:
        m, h = self.world.model, self.world.handles
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        terrain = [g for g in range(m.ngeom) if names[g].startswith(cv.TERRAIN_GEOM_PREFIX)]
        d = mujoco.MjData(m)  # a scratch copy: the world's data stays untouched
        mujoco.mj_kinematics(m, d)
        batches, self.skipped_geoms = group_geoms(m, terrain)
        for b in batches:
            xpos, quat = instance_poses(b, d.geom_xpos[b.ids], d.geom_xmat[b.ids])
            self.rec.log(f"{TERRAIN}/{b.kind}", _shape(b, xpos, quat), static=True)

        self._body: list[tuple[str, GeomBatch, np.ndarray]] = []
        ids: list[np.ndarray] = []
        n = 0
        for owner, group in (("human", cv.HUMAN_GEOM_GROUP), ("exo", cv.EXO_GEOM_GROUP)):
            sel = [g for g in np.flatnonzero(m.geom_group == group) if g not in terrain]
            batches, skipped = group_geoms(m, sel)
            self.skipped_geoms += skipped
            for b in batches:
                self._body.append((f"{BODY}/{owner}/{b.kind}", b, np.arange(n, n + len(b))))
                ids.append(b.ids)
                n += len(b)
                self.rec.log(self._body[-1][0], _shape(b), static=True)
        self._body_ids = np.concatenate(ids) if ids else np.zeros(0, dtype=int)

        self._exo_joints = []
        if self.world.exo_config is not None:
            J = mujoco.mjtObj.mjOBJ_JOINT
            for s in cv.SIDES:
                j = mujoco.mj_name2id(m, J, qualified(cv.sided(cv.EXO_HIP, s)))
                self._exo_joints.append((int(j), h.exo_motor[s]))
            self.rec.log(EXO_ARROWS, rr.Arrows3D.from_fields(labels=list(cv.SIDES)), static=True)

        cam = h.camera
        w, hgt = (int(v) for v in m.cam_resolution[cam])
        k = Intrinsics.from_model(m, cam, w, hgt)
        self.rec.log(
            PINHOLE,
            rr.Pinhole(
                focal_length=[k.fx, k.fy],
                principal_point=[k.cx, k.cy],
                width=w,
                height=hgt,
                camera_xyz=rr.ViewCoordinates.RUB,  # MuJoCo cameras look along -z, y up
                image_plane_distance=0.3,
            ),
            static=True,
        )
        for s in cv.IMU_SITES:
            self._style(f"{IMU}/{s}/acc_g", XYZ)
            self._style(f"{IMU}/{s}/gyro_dps", XYZ)
        for key in ("torque_nm", "angle_deg", "command_nm"):
            self._style(f"{EXO}/{key}", cv.SIDES)
        for s in cv.SIDES:
            self._style(f"{EXO}/cuff_force_n/{s}", XYZ)

    def _style(self, path: str, names, points: bool = False) -> None:
        if path in self._styled:
            return
        self._styled.add(path)
        style = rr.SeriesPoints(names=list(names)) if points else rr.SeriesLines(names=list(names))
        self.rec.log(path, style, static=True)

    # --- per tick ------------------------------------------------------------------------
    def log_tick(self, obs: Observation, extras: Mapping[str, Any] | None = None) -> None:
        """Log one control period's observation, ``extras`` (scalars at ``obs.t``) and, when
        due, the body."""
        for s in obs.imu:
            base = f"{IMU}/{s.sensor}"
            self._add(f"{base}/acc_g", s.t, s.acc_g)
            self._add(f"{base}/gyro_dps", s.t, s.gyro_dps)
            self._add(f"{base}/angle_deg/onboard", s.t, s.angle_deg)
            self._add(f"{base}/angle_deg/true", s.t, s.true_angle_deg)
        for f in obs.depth:
            if self._n_depth % self.depth_every == 0:
                self._log_depth(f.t, f)
            self._n_depth += 1
        if obs.exo is not None:
            e = obs.exo
            self._add(f"{EXO}/torque_nm", e.t, e.torque_nm)
            self._add(f"{EXO}/angle_deg", e.t, np.degrees(e.angle_rad))
            for i, s in enumerate(cv.SIDES):
                self._add(f"{EXO}/cuff_force_n/{s}", e.t, e.cuff_force_n[i])
        if extras:
            self.log_scalars(obs.t, extras)
        if obs.t >= self._next_body_t - 1e-9:
            self.log_body(obs.t)
            nxt = self._next_body_t + self.body_period_s
            self._next_body_t = nxt if nxt > obs.t else obs.t + self.body_period_s
        if obs.t - self._last_flush_t >= self.flush_every_s:
            self.flush()

    def log_body(self, t: float | None = None) -> None:
        """Buffer the body poses and exo torque arrows of ``world.data`` now, at ``t`` (s;
        default ``data.time``)."""
        d = self.world.data
        t = float(d.time) if t is None else float(t)
        arrows = np.zeros((len(self._exo_joints), 7))  # origin (3), vector (3), torque
        for i, (j, act) in enumerate(self._exo_joints):
            tau = float(d.actuator_force[act])
            arrows[i] = (*d.xanchor[j], *(d.xaxis[j] * tau * self.arrow_scale), tau)
        self._frames.append(
            (t, d.geom_xpos[self._body_ids].copy(), d.geom_xmat[self._body_ids].copy(), arrows)
        )

    def log_scalars(self, t: float, values: Mapping[str, Any]) -> None:
        """Buffer scalars at simulation time ``t`` (s): ``{"thigh/left/actual_deg": 12.3}``.

        A value is a number or a 1-D sequence (several series on one entity); its length
        must stay the same for a path. Units belong in the path's name (``_deg``, ``_nm``).
        """
        for path, v in values.items():
            self._add(_check_path(path), t, v)

    def log_series(self, path: str, t, values) -> None:
        """Buffer a whole series at once: times ``t`` (N,) s and ``values`` (N,) or (N, W)."""
        t = np.asarray(t, float).reshape(-1)
        v = np.asarray(values, float).reshape(len(t), -1)
        p = _check_path(path)
        if not len(t):
            return
        self._add(p, float(t[0]), v[0])  # creates the series, or checks its width
        s = self._series[p]
        s.t.extend(t[1:].tolist())
        s.v.extend(v[1:])

    def series_names(self, path: str, names) -> None:
        """Name the series of a multi-value scalar entity (legend), once, before or after."""
        self._style(_check_path(path), names)

    def log_event(self, t: float, name: str, text: str, level: str = "INFO") -> None:
        """A text event at ``t`` (s) on ``events/<name>`` (e.g. "transition", "fault")."""
        self.rec.set_time(TIMELINE, duration=float(t))
        self.rec.log(f"{EVENTS}/{_check_path(name)}", rr.TextLog(text, level=level))

    def log_stride(self, t: float, scores: Mapping[str, float], *, side: str | None = None):
        """Per-stride scores at the stride's end ``t`` (s): one point per score on
        ``stride/<side>/<score>`` and one line on ``events/stride``."""
        base = f"{STRIDE}/{side}" if side else STRIDE
        for k, v in scores.items():
            path = _check_path(f"{base}/{k}")
            self._style(path, [k], points=True)
            self._add(path, t, v)
        body = ", ".join(f"{k}={float(v):.3g}" for k, v in scores.items())
        self.log_event(t, "stride", f"{side + ' ' if side else ''}stride: {body}")

    # --- buffering and output ---------------------------------------------------------------
    def _add(self, path: str, t: float, value) -> None:
        v = np.atleast_1d(np.asarray(value, dtype=float))
        if v.ndim != 1:
            raise ValueError(f"scalar value for {path!r} must be a number or 1-D, got {value!r}")
        s = self._series.get(path)
        if s is None:
            s = self._series[path] = _Series(v.size)
        elif v.size != s.width:
            raise ValueError(f"{path!r} carries {s.width} values per sample, got {v.size}")
        s.t.append(float(t))
        s.v.append(v)

    def _log_depth(self, t: float, frame: DepthFrame) -> None:
        d, cam = self.world.data, self.world.handles.camera
        self.rec.set_time(TIMELINE, duration=float(t))
        self.rec.log(
            CAMERA,
            rr.Transform3D(translation=d.cam_xpos[cam], mat3x3=d.cam_xmat[cam].reshape(3, 3)),
        )
        self.rec.log(DEPTH, rr.DepthImage(frame.to_mm_uint16(), meter=1000.0))

    def flush(self) -> None:
        """Send every buffered sample and body frame to the sinks."""
        for path, s in self._series.items():
            if not s.t:
                continue
            self.rec.send_columns(
                path,
                indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(s.t))],
                columns=rr.Scalars.columns(scalars=np.stack(s.v)),
            )
            s.t, s.v = [], []
        if self._frames:
            self._send_frames()
        self._last_flush_t = float(self.world.data.time)

    def _send_frames(self) -> None:
        t = np.array([f[0] for f in self._frames])
        xpos = np.stack([f[1] for f in self._frames])  # (F, M, 3)
        xmat = np.stack([f[2] for f in self._frames])  # (F, M, 9)
        n_frames = t.size
        index = [rr.TimeColumn(TIMELINE, duration=t)]
        for path, b, cols in self._body:
            p, q = instance_poses(b, xpos[:, cols], xmat[:, cols])
            p, q = p.reshape(-1, 3), q.reshape(-1, 4)
            if b.kind == "capsules":
                c = rr.Capsules3D.columns(translations=p, quaternions=q)
            elif b.kind == "cylinders":
                c = rr.Cylinders3D.columns(centers=p, quaternions=q)
            elif b.kind in ("spheres", "ellipsoids"):
                c = rr.Ellipsoids3D.columns(centers=p, quaternions=q)
            else:
                c = rr.Boxes3D.columns(centers=p, quaternions=q)
            self.rec.send_columns(path, indexes=index, columns=c.partition([len(b)] * n_frames))
        if self._exo_joints:
            a = np.stack([f[3] for f in self._frames])  # (F, 2, 7)
            rgb = np.where(a[..., 6:7] >= 0, FLEXION_RGB, EXTENSION_RGB).astype(np.uint8)
            k = a.shape[1]
            c = rr.Arrows3D.columns(
                origins=a[..., :3].reshape(-1, 3),
                vectors=a[..., 3:6].reshape(-1, 3),
                colors=rgb.reshape(-1, 3),
            )
            self.rec.send_columns(EXO_ARROWS, indexes=index, columns=c.partition([k] * n_frames))
        self._frames = []

    def close(self) -> Path | None:
        """Flush, close the sinks and move the file into place; returns its path. Idempotent."""
        if self._closed:
            return self.path
        self._closed = True
        self.flush()
        try:
            self.rec.flush(timeout_sec=30.0)
        except RuntimeError as exc:  # a live viewer that went away; the file sink still closes
            warnings.warn(f"rerun: {exc}", RuntimeWarning, stacklevel=2)
        self.rec.disconnect()
        if self._tmp is not None and self.path is not None:
            os.replace(self._tmp, self.path)
        return self.path

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()  # also after an error: the file holds the run up to it


def _shape(b: GeomBatch, xpos=None, quat=None):
    """The archetype of a geom batch: shapes and colours, plus poses when given (static)."""
    solid = rr.components.FillMode.Solid
    pose = {} if xpos is None else {"quaternions": quat}
    if b.kind == "capsules":
        if xpos is not None:
            pose["translations"] = xpos
        return rr.Capsules3D(
            lengths=b.lengths, radii=b.radii, colors=b.colors, fill_mode=solid, **pose
        )
    if xpos is not None:
        pose["centers"] = xpos
    if b.kind == "cylinders":
        return rr.Cylinders3D(
            lengths=b.lengths, radii=b.radii, colors=b.colors, fill_mode=solid, **pose
        )
    if b.kind in ("spheres", "ellipsoids"):
        return rr.Ellipsoids3D(half_sizes=b.half_sizes, colors=b.colors, fill_mode=solid, **pose)
    return rr.Boxes3D(half_sizes=b.half_sizes, colors=b.colors, fill_mode=solid, **pose)


def default_blueprint() -> rrb.Blueprint:
    """The viewer layout: the 3-D world and the depth image left, signals right."""
    imu_tabs = [
        rrb.TimeSeriesView(origin=f"{IMU}/{s}/angle_deg", name=f"{s} angle") for s in cv.IMU_SITES
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="world"),
                rrb.Spatial2DView(origin=PINHOLE, name="chest depth"),
                row_shares=[3, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="thigh", name="thigh angle (deg)"),
                rrb.TimeSeriesView(origin=f"{EXO}/torque_nm", name="exo torque (N m)"),
                rrb.Tabs(
                    *imu_tabs,
                    rrb.TimeSeriesView(origin="gait", name="gait phase"),
                    rrb.TimeSeriesView(origin=STRIDE, name="stride scores"),
                ),
                rrb.TextLogView(origin=EVENTS, name="events"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )
