"""Depth camera against analytic pinhole geometry: a level floor, hidden body geoms, a stair edge.

The expected depth of each pixel comes from the D435 field of view (87 x 58 deg over
224 x 224 pixels) and the camera pose written here, not from the camera module: pixel
(v, u) looks along d = ((u + 0.5 - 112) / fx, -(v + 0.5 - 112) / fy, -1) in the camera
frame, fx = 112 / tan(43.5 deg), fy = 112 / tan(29 deg); z-depth of a hit at ray parameter
s is s (the ray's optical-axis component is 1).
"""

from __future__ import annotations

import math

from exosim import conventions
from exosim.config import SensorConfig
from exosim.sensors.camera import (
    DepthCamera,
    DepthFrame,
    PendingFrame,
    configure_camera_intrinsics,
    forward_camera_xyaxes,
)

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

S = 224
FX = (S / 2) / math.tan(math.radians(43.5))
FY = (S / 2) / math.tan(math.radians(29.0))
H = 1.3  # camera height above the floor, m
PITCH = 35.0  # camera pitched down, deg


def rays_world(pitch_deg: float = PITCH) -> np.ndarray:
    """(S, S, 3) world-frame ray of each pixel (optical-axis component 1)."""
    u = (np.arange(S) + 0.5 - S / 2) / FX
    v = -(np.arange(S) + 0.5 - S / 2) / FY
    uu, vv = np.meshgrid(u, v)
    p = math.radians(pitch_deg)
    right = np.array([0.0, -1.0, 0.0])
    up = np.array([math.sin(p), 0.0, math.cos(p)])
    forward = np.array([math.cos(p), 0.0, -math.sin(p)])
    return uu[..., None] * right + vv[..., None] * up + forward


def project(point: np.ndarray, pitch_deg: float = PITCH) -> tuple[float, float]:
    """(row, column) coordinate (pixel centres at k + 0.5) of a world point."""
    p = math.radians(pitch_deg)
    rel = np.asarray(point, float) - np.array([0.0, 0.0, H])
    x = rel @ np.array([0.0, -1.0, 0.0])
    y = rel @ np.array([math.sin(p), 0.0, math.cos(p)])
    depth = rel @ np.array([math.cos(p), 0.0, -math.sin(p)])
    return S / 2 - FY * y / depth, S / 2 + FX * x / depth


def world(extra=None, config: SensorConfig | None = None, pitch_deg: float = PITCH):
    root = mjcf.RootElement()
    root.worldbody.add("geom", name="floor", type="box", size=[30, 30, 0.5], pos=[0, 0, -0.5])
    cam = root.worldbody.add(
        "camera", name="chest", pos=[0, 0, H], xyaxes=forward_camera_xyaxes(pitch_deg)
    )
    configure_camera_intrinsics(cam)
    if extra:
        extra(root)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    camera = DepthCamera("depth", "chest", config or SensorConfig.ideal())
    camera.reset(model, data, np.random.default_rng(0))
    return model, data, camera


def floor_depth() -> np.ndarray:
    r = rays_world()
    with np.errstate(divide="ignore"):
        s = H / -r[..., 2]
    return np.where(s > 0, s, np.inf)


def test_intrinsics_give_the_d435_field_of_view():
    model, _, cam = world()
    focal = model.cam_intrinsic[0][:2]
    sensor = model.cam_sensorsize[0]
    assert math.degrees(2 * math.atan(sensor[0] / 2 / focal[0])) == pytest.approx(87.0, abs=1e-4)
    assert math.degrees(2 * math.atan(sensor[1] / 2 / focal[1])) == pytest.approx(58.0, abs=1e-4)
    k = cam.intrinsics(model)
    assert (k.fx, k.fy, k.cx, k.cy) == pytest.approx((FX, FY, 112, 112), rel=1e-6)


def test_level_floor_matches_the_analytic_plane_in_every_pixel():
    model, data, cam = world()
    depth = cam.render_depth(model, data)  # before clipping
    expected = floor_depth()
    near = expected < 5.0
    assert near.sum() > S * S // 2  # most of the image sees the floor within 5 m
    np.testing.assert_allclose(depth[near], expected[near], atol=0.01)
    # z-depth, not ray length: the ray length at the bottom corners is ~25 % longer
    ray_len = expected * np.linalg.norm(rays_world(), axis=-1)
    assert np.abs(depth[near] - ray_len[near]).max() > 0.2
    (frame,) = cam.poll(model, data, 1 / 15)
    assert frame.depth_m.shape == (S, S) and frame.depth_m.dtype == np.float32
    np.testing.assert_allclose(frame.depth_m, np.minimum(expected, 5.0), atol=0.01)
    assert frame.depth_m.max() == 5.0 and frame.rgb is None


def test_the_persons_and_the_exos_geoms_never_show():
    def body(group):
        def add(root):
            b = root.worldbody.add("body", name="torso", pos=[0.3, 0, 1.0])
            b.add("geom", type="box", size=[0.1, 0.4, 0.4], group=group, contype=0, conaffinity=0)
            b.add("geom", type="sphere", size=[0.15], pos=[0.2, 0, -0.6], group=group)

        return add

    expected = np.minimum(floor_depth(), 5.0)
    for group in (conventions.HUMAN_GEOM_GROUP, conventions.EXO_GEOM_GROUP):
        model, data, cam = world(body(group))
        (frame,) = cam.poll(model, data, 0.1)
        np.testing.assert_allclose(frame.depth_m, expected, atol=0.01)
    # the same geoms in the terrain's group do block the view (the check is not vacuous)
    model, data, cam = world(body(conventions.TERRAIN_GEOM_GROUP))
    (frame,) = cam.poll(model, data, 0.1)
    assert (frame.depth_m < expected - 0.5).mean() > 0.2


def test_sites_are_not_drawn():
    def add(root):
        root.worldbody.add("site", name="marker", pos=[0.6, 0, 0.9], size=[0.3], group=0)

    model, data, cam = world(add)
    np.testing.assert_allclose(
        cam.render_depth(model, data)[floor_depth() < 5],
        floor_depth()[floor_depth() < 5],
        atol=0.01,
    )


def test_a_stair_edge_2_m_ahead_appears_where_the_pinhole_projection_puts_it():
    rise, x0, y_side = 0.17, 2.0, 0.4

    def step(root):  # a box: front face at x = 2 m, top at 0.17 m, side face at y = 0.4 m
        root.worldbody.add(
            "geom", type="box", size=[1.0, 1.0, rise / 2], pos=[x0 + 1.0, y_side - 1.0, rise / 2]
        )

    model, data, cam = world(step)
    depth = cam.render_depth(model, data)
    points = np.array([0.0, 0.0, H]) + rays_world() * depth[..., None]  # back-projected
    on_top = (np.abs(points[..., 2] - rise) < 0.005) & (points[..., 0] > x0 + 0.005)
    # front edge (2, 0, 0.17): the lowest image row that sees the tread, centre column
    row_edge, col_centre = project(np.array([x0, 0.0, rise]))
    col = int(col_centre)
    rows = np.flatnonzero(on_top[:, col])
    assert rows.size > 10
    assert abs((rows.max() + 1) - row_edge) <= 1.5  # tread ends at the edge's row coordinate
    # side edge (3, 0.4, 0.17): image right = -y, so the tread lies right of the edge
    row_side, col_side = project(np.array([x0 + 1.0, y_side, rise]))
    cols = np.flatnonzero(on_top[int(row_side), :])
    assert abs(cols.min() - col_side) <= 1.5
    # and the edge is 2 m ahead: the tread's nearest visible point (one pixel covers ~2.3 cm
    # of tread there)
    assert points[on_top][:, 0].min() == pytest.approx(x0 + 0.012, abs=0.015)


def test_depth_noise_is_proportional_and_seeded():
    def frames(seed):
        model, data, cam = world(config=SensorConfig(depth_noise_frac=0.01))
        cam.reset(model, data, np.random.default_rng(seed))
        return cam.poll(model, data, 1 / 15)[0].depth_m

    a, b, c = frames(1), frames(1), frames(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    expected = floor_depth()
    ok = expected < 4.0
    rel = a[ok] / expected[ok] - 1
    assert rel.std() == pytest.approx(0.01, rel=0.05)
    assert abs(rel.mean()) < 1e-3


def test_15hz_frames_and_optional_rgb():
    def red_box(root):
        root.worldbody.add(
            "geom", type="box", size=[0.2, 0.2, 0.2], pos=[2, 0, 0.2], rgba=[1, 0, 0, 1]
        )

    model, data, cam = world(red_box, config=SensorConfig.ideal(rgb=True))
    cam.check_tick(0.002)
    frames = []
    for i in range(1, 501):
        frames += cam.poll(model, data, i * 0.002)
    assert len(frames) == 15
    assert all(isinstance(f, DepthFrame) for f in frames)
    rgb = frames[0].rgb
    assert rgb.shape == (S, S, 3) and rgb.dtype == np.uint8
    red = (rgb[..., 0] > 2 * rgb[..., 1].astype(int) + 20).mean()  # the box: ~10 % of the image
    assert 0.02 < red < 0.3


def test_to_mm_uint16():
    f = DepthFrame(0.0, np.array([[0.0, 1.25], [2.0004, 5.0]], np.float32))
    mm = f.to_mm_uint16()
    assert mm.dtype == np.uint16
    np.testing.assert_array_equal(mm, [[0, 1250], [2000, 5000]])
    # any frame, any shape: the rounding of the plain expression, in arrays of their own
    rng = np.random.default_rng(3)
    outs = []
    for shape in ((224, 224), (8, 5), (224, 224)):
        d = (rng.random(shape) * 5.0).astype(np.float32)
        d[0, :3] = [0.0005, 0.0015, 2.5005]  # halves round to even
        want = np.round(d.astype(np.float64) * 1000.0).astype(np.uint16)
        got = DepthFrame(0.0, d).to_mm_uint16()
        np.testing.assert_array_equal(got, want)
        outs.append((got, want))
    for got, want in outs:  # earlier results are not overwritten by later calls
        np.testing.assert_array_equal(got, want)


def test_a_deferred_frame_renders_later_exactly_what_the_live_camera_saw():
    def sliding_box(root):
        body = root.worldbody.add("body", name="cart", pos=[2, 0, 0.2])
        body.add("joint", name="slide", type="slide", axis=[0, 1, 0])
        body.add("geom", type="box", size=[0.2, 0.2, 0.2], rgba=[1, 0, 0, 1])

    cfg = SensorConfig(depth_noise_frac=0.01, rgb=True)
    runs = {}
    for deferred in (False, True):
        model, data, _ = world(sliding_box, config=cfg)
        cam = DepthCamera("depth", "chest", cfg, deferred=deferred)
        cam.reset(model, data, np.random.default_rng(4))
        frames = []
        for i in range(1, 121):  # the box slides across the view for 0.6 s
            data.qpos[0] = -1.0 + i * 0.02
            mujoco.mj_kinematics(model, data)
            frames += cam.poll(model, data, i * 0.005)
        if deferred:
            assert all(isinstance(f, PendingFrame) for f in frames)
            pending = frames
            frames = [f.resolve() for f in reversed(pending)][::-1]  # any order, any time
            cam.close()
            with pytest.raises(RuntimeError, match="while its camera is open"):
                pending[0].resolve()
        runs[deferred] = frames
    live, later = runs[False], runs[True]
    assert len(live) == len(later) == 9  # 0.6 s at 15 Hz
    # the box moved between frames: the frames differ from each other, not from their twins
    assert not np.array_equal(live[0].depth_m, live[-1].depth_m)
    for a, b in zip(live, later, strict=True):
        assert a.t == b.t
        np.testing.assert_array_equal(a.depth_m, b.depth_m)
        np.testing.assert_array_equal(a.rgb, b.rgb)


def test_the_renderer_gives_mujoco_renderers_pixels_on_a_shared_gl_context():
    def scene(root):
        root.worldbody.add("geom", type="box", size=[0.3, 0.5, 0.15], pos=[2.0, 0.3, 0.15],
                           rgba=[0.2, 0.8, 0.1, 1])  # fmt: skip
        root.worldbody.add("geom", type="box", size=[0.2, 0.2, 0.6], pos=[3.0, -0.6, 0.6],
                           rgba=[0.9, 0.1, 0.1, 1])  # fmt: skip

    model, data, cam = world(scene, config=SensorConfig.ideal(rgb=True))
    # our renderer's offscreen buffer is image-sized; the model keeps its own (640 x 480,
    # MuJoCo's default), which mujoco.Renderer below draws into
    assert (model.vis.global_.offwidth, model.vis.global_.offheight) == (640, 480)
    ours_depth = cam.render_depth(model, data)
    ours_rgb = cam.render_rgb(model, data)
    # the reference: mujoco.Renderer on the same scene, camera, options and flags
    ref = mujoco.Renderer(model, S, S)
    for f in ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX", "mjRND_HAZE", "mjRND_FOG"):
        ref.scene.flags[getattr(mujoco.mjtRndFlag, f)] = 0
    mv = mujoco.MjvCamera()
    mv.type, mv.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, 0
    cat = mujoco.mjtCatBit.mjCAT_STATIC | mujoco.mjtCatBit.mjCAT_DYNAMIC
    mujoco.mjv_updateScene(model, data, cam.option, None, mv, cat, ref.scene)
    ref.enable_depth_rendering()
    want_depth = ref.render()
    ref.disable_depth_rendering()
    want_rgb = ref.render()
    ref.close()
    np.testing.assert_array_equal(ours_depth, want_depth)
    np.testing.assert_array_equal(ours_rgb, want_rgb)
    # a second camera on another model shares the GL context, and renders its own scene
    # before and after the first one is closed
    model2, data2, cam2 = world(pitch_deg=20.0)
    assert cam2._renderer._gl is cam._renderer._gl
    d2 = cam2.render_depth(model2, data2)
    # both open, frames interleaved: each camera still sees its own scene, of this instant
    for _ in range(2):
        np.testing.assert_array_equal(cam.render_depth(model, data), want_depth)
        np.testing.assert_array_equal(cam2.render_depth(model2, data2), d2)
    cam.close()
    np.testing.assert_array_equal(cam2.render_depth(model2, data2), d2)
    assert not np.array_equal(d2, ours_depth)


def test_a_frames_noise_does_not_depend_on_which_frames_were_rendered():
    cfg = SensorConfig(depth_noise_frac=0.01)
    frames = {}
    for deferred in (False, True):
        model, data, _ = world(config=cfg)
        cam = DepthCamera("depth", "chest", cfg, deferred=deferred)
        cam.reset(model, data, np.random.default_rng(9))
        got = []
        for i in range(1, 101):
            got += cam.poll(model, data, i * 0.01)
        frames[deferred] = got
    live, pending = frames[False], frames[True]
    assert len(live) == len(pending) == 15
    # only the last deferred frame rendered: still the live camera's last frame, bit for bit
    np.testing.assert_array_equal(pending[-1].resolve().depth_m, live[-1].depth_m)
    # and every frame's noise is its own (a static scene: the frames differ by noise only)
    assert not np.array_equal(live[0].depth_m, live[1].depth_m)


def test_geoms_out_of_view_are_left_out_and_every_pixel_stays_the_same():
    # boxes ahead (seen), behind, far beyond the far plane, wide to each side, above the
    # view, and one straddling the image's left edge (partly seen)
    placed = {
        "ahead": [2.0, 0.0, 0.2],
        "behind": [-2.0, 0.0, 0.2],
        "far": [40.0, 0.0, 0.2],
        "left": [1.0, 4.0, 0.2],
        "right": [1.0, -4.0, 0.2],
        "above": [1.0, 0.0, 4.0],
        "edge": [2.0, 2.2, 0.2],
    }

    def scene(root):
        for name, pos in placed.items():
            root.worldbody.add("geom", name=name, type="box", size=[0.2, 0.2, 0.2], pos=pos,
                               rgba=[0.3, 0.6, 0.9, 1])  # fmt: skip

    model, data, cam = world(scene, config=SensorConfig.ideal(rgb=True))
    rgba = model.geom_rgba.copy()
    first = cam.render_depth(model, data)  # the first frame draws every geom
    full_n = cam._renderer.scene.ngeom
    culled = cam.render_depth(model, data)
    culled_rgb = cam.render_rgb(model, data)
    drawn = {
        model.geom(g.objid).name for g in cam._renderer.scene.geoms[: cam._renderer.scene.ngeom]
    }
    assert {"floor", "ahead", "edge"} <= drawn
    assert not drawn & {"behind", "far", "left", "right", "above"}
    assert cam._renderer.scene.ngeom < full_n
    np.testing.assert_array_equal(model.geom_rgba, rgba)  # the model is left as it was
    cam._frustum = None  # the uncull path again, for the reference pixels
    want = cam.render_depth(model, data)
    want_rgb = cam.render_rgb(model, data)
    np.testing.assert_array_equal(culled, want)
    np.testing.assert_array_equal(culled, first)
    np.testing.assert_array_equal(culled_rgb, want_rgb)
    # the straddling box is in the image (its columns at the left edge are nearer than floor)
    r, c = project(np.array(placed["edge"]) + [0.0, -0.2, 0.2])
    assert 0 <= r < S and c < 20
