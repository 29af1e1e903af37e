"""Chest depth camera like an Intel RealSense D435, rendered with MuJoCo's offscreen renderer.

Geometry
--------
One render at the output size S x S (default 224) with the D435's field of view, 87 deg
horizontal x 58 deg vertical, set as MuJoCo camera intrinsics (``sensorsize`` + ``focal``,
see :func:`configure_camera_intrinsics`): the pixels are non-square, exactly what resizing
a 16:9-ish D435 depth frame to 224 x 224 gives (what the paper did), at the cost of one
small render and no resampling. Pinhole model (:class:`Intrinsics`), pixel (row v, column u)
has its centre at (u + 0.5, v + 0.5); a point at camera coordinates (x right, y up, looking
along -z) projects to ``u + 0.5 = cx + fx * x / -z``, ``v + 0.5 = cy - fy * y / -z``.

Depth
-----
``depth_m`` is z-depth (distance along the optical axis, not ray length) in metres, float32,
clipped to [0, max_depth_m] (5 m: beyond it and where nothing is hit it reads 5). The depth
buffer is linearised into metric z-depth as ``mujoco.Renderer`` does (checked against an
analytic plane and against ``mujoco.Renderer`` in the tests). The person's and the exo's
geoms (``hidden_groups``) and every site, tendon and decoration are not drawn. Optional
noise: each pixel times (1 + depth_noise_frac * N(0, 1)), before clipping. Optional RGB at
the same rate.

Cost: the cameras of a process share one GL context per image size (made once); depth
rendering uses MuJoCo's segmentation mode (no lighting or textures) and shadows,
reflections, skybox, haze and fog are off. A MuJoCo
``plane`` geom is drawn as a fine grid and costs a few ms per frame in software GL; build
floors from boxes. See BENCHMARKS / the report for measured costs.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from exosim import conventions
from exosim.config import SensorConfig
from exosim.sensors.base import Sensor, resolve_id

import mujoco
import numpy as np

D435_HFOV_DEG = 87.0
D435_VFOV_DEG = 58.0
MAX_DEPTH_M = 5.0
_FOCAL_M = 1.93e-3  # D435 depth imager focal length; only the ratio sensorsize/focal matters


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels of a width x height image (see the module docstring)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fov(cls, hfov_deg: float, vfov_deg: float, width: int, height: int) -> Intrinsics:
        """Intrinsics whose image edges span hfov x vfov (deg), centred principal point."""
        for label, v in (("hfov_deg", hfov_deg), ("vfov_deg", vfov_deg)):
            if not 0 < v < 180:
                raise ValueError(f"{label} must be in (0, 180) degrees, got {v!r}")
        fx = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
        fy = (height / 2) / math.tan(math.radians(vfov_deg) / 2)
        return cls(fx, fy, width / 2, height / 2, width, height)

    @classmethod
    def from_model(cls, model: mujoco.MjModel, cam_id: int, width: int, height: int) -> Intrinsics:
        """Intrinsics of a compiled MuJoCo camera rendered at width x height.

        Uses ``sensorsize``/``focal`` when the camera has them, else ``fovy`` with square
        pixels. A shifted principal point is not supported (ValueError).
        """
        sensor = model.cam_sensorsize[cam_id]
        if sensor[0] > 0 and sensor[1] > 0:
            fxm, fym, pxm, pym = model.cam_intrinsic[cam_id]
            if pxm != 0 or pym != 0:
                raise ValueError(f"camera {cam_id}: principal point offset ({pxm}, {pym}) != 0")
            fx = width * fxm / sensor[0]
            fy = height * fym / sensor[1]
            return cls(fx, fy, width / 2, height / 2, width, height)
        fy = (height / 2) / math.tan(math.radians(model.cam_fovy[cam_id]) / 2)
        return cls(fy, fy, width / 2, height / 2, width, height)

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame rays through every pixel centre, scaled to z = -1."""
        u = (np.arange(self.width) + 0.5 - self.cx) / self.fx
        v = -(np.arange(self.height) + 0.5 - self.cy) / self.fy
        uu, vv = np.meshgrid(u, v)
        return np.stack([uu, vv, -np.ones_like(uu)], axis=-1)


def configure_camera_intrinsics(
    mjcf_camera,
    hfov_deg: float = D435_HFOV_DEG,
    vfov_deg: float = D435_VFOV_DEG,
    size: int = 224,
) -> None:
    """Give a dm_control mjcf ``<camera>`` a ``size`` x ``size`` image spanning hfov x vfov.

    Sets ``resolution``, ``focal`` and ``sensorsize`` (MuJoCo's physical intrinsics) and
    clears ``fovy``, which intrinsics replace.
    """
    Intrinsics.from_fov(hfov_deg, vfov_deg, size, size)  # validates
    if not (isinstance(size, int) and size > 0):
        raise ValueError(f"image size must be a positive integer, got {size!r}")
    f = _FOCAL_M
    mjcf_camera.fovy = None
    mjcf_camera.resolution = [size, size]
    mjcf_camera.focal = [f, f]
    mjcf_camera.sensorsize = [
        2 * f * math.tan(math.radians(hfov_deg) / 2),
        2 * f * math.tan(math.radians(vfov_deg) / 2),
    ]


def forward_camera_xyaxes(pitch_down_deg: float) -> tuple[float, ...]:
    """MuJoCo ``xyaxes`` of a camera looking along +x pitched down by ``pitch_down_deg``.

    In the frame of the parent (x forward, y left, z up): image right = -y, image up =
    (sin p, 0, cos p), optical axis (cos p, 0, -sin p).
    """
    p = math.radians(pitch_down_deg)
    return (0.0, -1.0, 0.0, math.sin(p), 0.0, math.cos(p))


# One offscreen GL context per image size, kept for the life of the process and shared by
# every camera: a dataset worker builds a new world for every unit, and the renderer's
# set-up there went 0.24 -> 0.10 s with the context reused (cProfile, Mesa's EGL).
# (A forked child makes its own: a GL context does not survive a fork.)
_GL_CONTEXTS: dict[tuple[int, int], object] = {}


def _shared_gl_context(size: int):
    key = (os.getpid(), size)
    ctx = _GL_CONTEXTS.get(key)
    if ctx is None:
        from mujoco.rendering.classic import gl_context

        if gl_context.GLContext is None:  # pragma: no cover (no GL backend at all)
            raise RuntimeError("mujoco has no OpenGL backend (set MUJOCO_GL=egl)")
        ctx = _GL_CONTEXTS[key] = gl_context.GLContext(size, size)
    return ctx


class _OffscreenRenderer:
    """What :class:`mujoco.Renderer` does for this camera (a scene, an offscreen MjrContext,
    depth linearised to metres, images flipped to row 0 = top), on the process's shared GL
    context (:func:`_shared_gl_context`). Only the MjrContext is freed on :meth:`close`.
    The pixels equal ``mujoco.Renderer``'s (tested)."""

    def __init__(self, model: mujoco.MjModel, size: int):
        self.model = model
        self.size = size
        self.scene = mujoco.MjvScene(model=model, maxgeom=10000)
        self._rect = mujoco.MjrRect(0, 0, size, size)
        self._gl = _shared_gl_context(size)
        self._gl.make_current()
        # The offscreen buffer is this camera's own, allocated at the image size: MjrContext
        # sizes it from the model's <visual><global offwidth/offheight> (640 x 480 by
        # default), and each frame clears all of it, so a 224 x 224 frame took 4.1 ms under
        # Mesa's software GL instead of 1.9 ms (same pixels, tested). The model's values are
        # put back for any other renderer of it.
        vis = model.vis.global_
        saved = (vis.offwidth, vis.offheight)
        vis.offwidth, vis.offheight = size, size
        try:
            self._ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        finally:
            vis.offwidth, vis.offheight = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        self._ctx.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._zbuf = np.empty((size, size), np.float32)  # the depth buffer as read back
        self._z64 = np.empty((size, size), np.float64)  # its linearisation

    def render_depth(self) -> np.ndarray:
        """(S, S) float32 z-depth, m, of the scene (drawn flat: segmentation colours)."""
        flags = self.scene.flags
        saved = flags.copy()
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        try:
            buf = self._draw(None, self._zbuf, flip=False)
        finally:
            np.copyto(flags, saved)
        # the [0, 1] depth buffer (far plane at 0) to metric z-depth, in float32 constants
        # and float64 arithmetic, as mujoco.Renderer does. In place, in buffers kept from
        # frame to frame: a 224 x 224 float64 temporary is fresh zeroed pages from the OS at
        # every allocation, and the allocating expressions cost 0.6 ms a frame instead of
        # 0.07 (same floats).
        extent = self.model.stat.extent
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        z = self._z64
        if self.scene.camera[0].orthographic:
            np.multiply(buf, far - near, out=z, dtype=np.float64)
            np.subtract(far, z, out=z)
        else:
            c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
            d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
            np.add(buf, c, out=z, dtype=np.float64)
            np.divide(d, z, out=z)
        return z[::-1].astype(np.float32)  # GL's row 0 is the bottom

    def render_rgb(self) -> np.ndarray:
        """(S, S, 3) uint8 colour image of the scene."""
        return self._draw(np.empty((self.size, self.size, 3), np.uint8), None)

    def _draw(self, rgb, depth, flip: bool = True):
        if self._ctx is None:
            raise RuntimeError("render after close")
        self._gl.make_current()
        # The framebuffer binding is state of the GL context, which every camera of this
        # process shares: bind this context's own offscreen buffer before each frame. (Without
        # it, with two cameras open, each drew into the other's buffer and read back its own
        # previous frame; mujoco.Renderer has a GL context per renderer and need not.)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._ctx)
        mujoco.mjr_render(self._rect, self.scene, self._ctx)
        mujoco.mjr_readPixels(rgb, depth, self._rect, self._ctx)
        out = rgb if rgb is not None else depth
        return np.ascontiguousarray(out[::-1]) if flip else out  # GL's row 0 is the bottom

    def close(self) -> None:
        if self._ctx is not None:
            self._gl.make_current()
            self._ctx.free()
            self._ctx = None


def _make_renderer(model: mujoco.MjModel, size: int) -> _OffscreenRenderer:
    """A size x size offscreen renderer, with a useful message when no GL context can be made."""
    try:
        return _OffscreenRenderer(model, size)
    except Exception as err:  # mujoco.FatalError, GLFW errors without a display, ...
        from mujoco.rendering.classic import gl_context

        backend = getattr(gl_context, "_MUJOCO_GL", "?") or "glfw (default)"
        raise RuntimeError(
            f"cannot create an offscreen OpenGL context (MuJoCo chose backend {backend!r}): "
            "MUJOCO_GL must be set before mujoco is first imported; import exosim before "
            "mujoco (tests: a conftest.py that imports exosim) or set MUJOCO_GL=egl"
        ) from err


@dataclass(frozen=True, eq=False)
class _Frustum:
    """The view frustum of a fixed perspective camera, in its own frame (MuJoCo's: x right,
    y up, looking along -z), to leave out of a frame the geoms it cannot see.

    Why: under Mesa's software GL each geom drawn costs 10-20 us whether or not any of it
    lands in the image (57 terrain boxes on route.yaml: 1.1 ms a frame, 0.5 with the dozen
    in view). A geom is left out only if its bounding sphere (``geom_rbound``, grown by
    ``margin``) lies wholly outside one of the six planes; planes (``rbound`` 0) are always
    drawn. What is left out puts no fragment in the image, and the rest are drawn in the
    same order, so every depth value is the one the full scene gives (tested). It is learnt
    at the first frame after each reset (the camera's field of view, the geoms' radii): a
    model edited after that (``cam_fovy``, geom sizes) needs a reset of the camera."""

    near: float
    far: float
    x_lo: float  # the image's edges at unit distance in front of the camera
    x_hi: float
    y_lo: float
    y_hi: float
    rbound: np.ndarray  # (ngeom,) bounding radius, m; inf = never left out
    margin: float = 0.02

    @classmethod
    def of(cls, gl_cam, model: mujoco.MjModel) -> _Frustum | None:
        """From a scene's camera (``MjvScene.camera[0]`` after ``mjv_updateScene``); None for
        an orthographic one (never culled)."""
        if gl_cam.orthographic:
            return None
        n = float(gl_cam.frustum_near)
        c, w = float(gl_cam.frustum_center), float(gl_cam.frustum_width)
        rb = np.asarray(model.geom_rbound, float).copy()
        rb[rb <= 0] = np.inf  # planes and anything unbounded
        return cls(n, float(gl_cam.frustum_far), (c - w) / n, (c + w) / n,
                   float(gl_cam.frustum_bottom) / n, float(gl_cam.frustum_top) / n, rb)  # fmt: skip

    def outside(self, cam_pos: np.ndarray, cam_mat: np.ndarray, geom_pos: np.ndarray):
        """(ngeom,) bool: geoms wholly outside the frustum of a camera at ``cam_pos`` (3,)
        with orientation ``cam_mat`` (9,) row-major (MuJoCo's cam_xmat)."""
        p = (geom_pos - cam_pos) @ cam_mat.reshape(3, 3)  # camera-frame coordinates
        x, y, depth = p[:, 0], p[:, 1], -p[:, 2]
        r = self.rbound + self.margin
        out = (depth < self.near - r) | (depth > self.far + r)
        for lo, hi, u in ((self.x_lo, self.x_hi, x), (self.y_lo, self.y_hi, y)):
            # signed distances outside the side planes u = lo * depth and u = hi * depth
            out |= (u - hi * depth) / math.sqrt(1 + hi * hi) > r
            out |= (lo * depth - u) / math.sqrt(1 + lo * lo) > r
        return out


@dataclass(frozen=True, eq=False)
class DepthFrame:
    """One camera frame measured at simulation time ``t``, s (see ``exosim.sensors.base``)."""

    t: float
    depth_m: np.ndarray  # (S, S) float32 z-depth, m, in [0, 5]; row 0 = top of the image
    rgb: np.ndarray | None = None  # (S, S, 3) uint8, or None

    def to_mm_uint16(self) -> np.ndarray:
        """Depth in whole millimetres (round half to even) as uint16, like a D435 frame."""
        # One float64 temporary, scaled and rounded in place: the expression with three
        # (224 x 224 each) cost 0.45 ms a frame, this 0.04 (same values).
        z = self.depth_m.astype(np.float64)
        np.multiply(z, 1000.0, out=z)
        np.round(z, out=z)
        return z.astype(np.uint16)


# What mjv_updateScene reads of an MjData for this camera's scene (geoms, bodies, the camera,
# the lights): a snapshot of these renders exactly the frame the live data would have.
_SCENE_FIELDS = ("geom_xpos", "geom_xmat", "xpos", "xmat", "xquat", "cam_xpos", "cam_xmat",
                 "light_xpos", "light_xdir")  # fmt: skip


@dataclass(frozen=True, eq=False)
class PendingFrame:
    """A frame measured at ``t`` but not yet rendered (:class:`DepthCamera` with
    ``deferred=True``): the scene state of that instant and the frame's index since the
    camera's reset (which keys its noise). :meth:`resolve` renders it (while its camera is
    open) into the :class:`DepthFrame` the camera would have delivered then, pixel for
    pixel."""

    t: float
    camera: DepthCamera
    model: mujoco.MjModel
    scene: dict
    index: int

    def resolve(self) -> DepthFrame:
        return self.camera._resolve(self)

    def to_mm_uint16(self) -> np.ndarray:
        return self.resolve().to_mm_uint16()


class DepthCamera(Sensor):
    """A depth (and optional RGB) camera at a MuJoCo camera, sampled at ``config.camera_rate_hz``.

    ``hidden_groups``: geom groups not drawn (the person and the exo). ``near_m``: near clip
    distance; ``reset`` lowers the model's ``vis.map.znear`` to it if needed (MuJoCo's
    default, 1% of the model extent, would cut the floor near the feet on a large terrain)
    and raises ``zfar`` to beyond ``max_depth_m``. The 15 Hz period is no whole number of
    500 Hz ticks: frames land on the first tick at or after each k / 15 s (``jitter_ok``).

    ``deferred``: deliver :class:`PendingFrame` s instead, rendered only when resolved - for
    a consumer that keeps a few frames of many (the dataset export keeps the key frames:
    1 in 8).

    Depth noise: frame ``k`` (counted from the reset) draws its noise from its own
    generator, seeded by one draw from the camera's generator at reset and by ``k``
    (``numpy.random.SeedSequence`` spawn keys). A frame's noise therefore does not depend
    on which other frames were rendered, and a deferred frame that is never rendered costs
    no draws (drawing and dropping 224 x 224 normals was a third of a deferred frame's
    cost in the dataset export).
    """

    jitter_ok = True

    def __init__(
        self,
        name: str,
        camera_name: str,
        config: SensorConfig,
        hidden_groups: tuple[int, ...] = (conventions.HUMAN_GEOM_GROUP, conventions.EXO_GEOM_GROUP),
        *,
        max_depth_m: float = MAX_DEPTH_M,
        near_m: float = 0.1,
        deferred: bool = False,
    ):
        super().__init__(name, config.camera_rate_hz, config.camera_delay_s)
        if not config.camera_size > 0:
            raise ValueError(f"camera_size must be > 0 pixels, got {config.camera_size!r}")
        if not config.depth_noise_frac >= 0:
            raise ValueError(f"depth_noise_frac must be >= 0, got {config.depth_noise_frac!r}")
        for g in hidden_groups:
            if not 0 <= g < mujoco.mjNGROUP:
                raise ValueError(f"geom group must be in [0, {mujoco.mjNGROUP}), got {g!r}")
        self.camera_name = camera_name
        self.config = config
        self.size = int(config.camera_size)
        self.hidden_groups = tuple(hidden_groups)
        self.max_depth_m = float(max_depth_m)
        self.near_m = float(near_m)
        self.deferred = bool(deferred)
        self._scratch: mujoco.MjData | None = None  # where pending frames are restored
        self._scratch_model: mujoco.MjModel | None = None
        self._renderer: _OffscreenRenderer | None = None
        self._renderer_model: mujoco.MjModel | None = None
        self._frustum: _Frustum | None = None
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 1
        for g in self.hidden_groups:
            self.option.geomgroup[g] = 0
        self.option.sitegroup[:] = 0
        self.option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = 0
        self.option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0

    def _reset(self, model, data, rng) -> None:
        self._cam = resolve_id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name, "camera")
        self._noise_entropy = int(rng.integers(0, 2**63))
        self._frame = 0
        extent = float(model.stat.extent)
        if model.vis.map.znear * extent > self.near_m:
            model.vis.map.znear = self.near_m / extent
        if model.vis.map.zfar * extent < 2 * self.max_depth_m:
            model.vis.map.zfar = 2 * self.max_depth_m / extent
        if self._renderer is None or self._renderer_model is not model:
            self.close()
            # No multisampling: a depth sensor does not antialias, MuJoCo's depth readback
            # comes out the same without it, and the resolve step of a 4x multisampled
            # buffer doubled the cost of a frame under Mesa's software GL (8.5 -> 4.0 ms).
            # (With RGB on, colour edges are no longer smoothed.)
            model.vis.quality.offsamples = 0
            self._renderer = _make_renderer(model, self.size)
            self._renderer_model = model
            flags = self._renderer.scene.flags
            for f in (
                "mjRND_SHADOW",
                "mjRND_REFLECTION",
                "mjRND_SKYBOX",
                "mjRND_HAZE",
                "mjRND_FOG",
            ):
                flags[getattr(mujoco.mjtRndFlag, f)] = 0
        self._frustum = None  # learnt from the first frame (znear / zfar may change above)
        self._noise_buf = np.empty((self.size, self.size), np.float32)
        self._mjv_cam = mujoco.MjvCamera()
        self._mjv_cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._mjv_cam.fixedcamid = self._cam

    def intrinsics(self, model: mujoco.MjModel) -> Intrinsics:
        """Pinhole intrinsics of the output image (from the compiled camera)."""
        cam = resolve_id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name, "camera")
        return Intrinsics.from_model(model, cam, self.size, self.size)

    def render_depth(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Ideal z-depth, m, float32 (S, S) of ``data``'s current state, not clipped."""
        r = self._renderer
        cat = mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC
        if self._frustum is None:  # the first frame: learn the camera's frustum, cull nothing
            mujoco.mjv_updateScene(model, data, self.option, None, self._mjv_cam, cat, r.scene)
            self._frustum = _Frustum.of(r.scene.camera[0], model)
        else:
            out = self._frustum.outside(data.cam_xpos[self._cam], data.cam_xmat[self._cam],
                                        data.geom_xpos)  # fmt: skip
            alpha = model.geom_rgba[:, 3]
            saved = alpha[out].copy()
            alpha[out] = 0.0  # mjv_updateScene leaves out geoms of alpha 0
            try:
                mujoco.mjv_updateScene(model, data, self.option, None, self._mjv_cam, cat, r.scene)
            finally:
                alpha[out] = saved
        return r.render_depth()

    def render_rgb(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(S, S, 3) uint8 colour image of the scene last set up by :meth:`render_depth`."""
        return self._renderer.render_rgb()

    def _noise_rng(self, index: int) -> np.random.Generator:
        """The generator of frame ``index``'s depth noise (see the class docstring)."""
        seq = np.random.SeedSequence(self._noise_entropy, spawn_key=(index,))
        return np.random.Generator(np.random.PCG64(seq))

    def _measure(self, model, data, t: float) -> DepthFrame | PendingFrame:
        index = self._frame
        self._frame += 1
        if self.deferred:
            scene = {f: getattr(data, f).copy() for f in _SCENE_FIELDS}
            return PendingFrame(float(t), self, model, scene, index)
        return self._finish(model, data, t, index)

    def _resolve(self, frame: PendingFrame) -> DepthFrame:
        if self._renderer is None or frame.model is not self._renderer_model:
            raise RuntimeError(
                f"the depth frame of t = {frame.t:.3f} s can be rendered only while its camera "
                "is open on the model it was measured in (resolve before World.close())"
            )
        model = self._renderer_model
        if self._scratch is None or self._scratch_model is not model:
            self._scratch, self._scratch_model = mujoco.MjData(model), model
        d = self._scratch
        for f, v in frame.scene.items():
            getattr(d, f)[:] = v
        return self._finish(model, d, frame.t, frame.index)

    def _finish(self, model, data, t: float, index: int) -> DepthFrame:
        depth = self.render_depth(model, data)
        frac = self.config.depth_noise_frac
        if frac > 0:
            noise = self._noise_rng(index).standard_normal(out=self._noise_buf, dtype=np.float32)
            noise *= np.float32(frac)
            noise += np.float32(1.0)
            depth *= noise
        np.clip(depth, 0.0, self.max_depth_m, out=depth)
        depth.setflags(write=False)
        rgb = None
        if self.config.rgb:
            rgb = self.render_rgb(model, data)
            rgb.setflags(write=False)
        return DepthFrame(float(t), depth, rgb)

    def close(self) -> None:
        """Free the renderer's MjrContext (the shared GL context stays for the next one)."""
        if self._renderer is not None:
            self._renderer.close()
        self._renderer = None
        self._renderer_model = None
