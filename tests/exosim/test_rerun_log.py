"""Rerun recordings: geom -> primitive geometry, a recording read back with rerun's own reader,
``exosim demo --rerun`` and ``exosim view``."""

from __future__ import annotations

import argparse
import math

import exosim  # noqa: F401  (MUJOCO_GL before mujoco)
from exosim import conventions as cv
from exosim.cli import main
from exosim.errors import ConfigError
from exosim.recordings import (
    BODY,
    DEPTH,
    EXO_ARROWS,
    NullRecorder,
    RecordingError,
    recorder_from_args,
)
from exosim.recordings.geoms import group_geoms, instance_poses, quat_xyzw
from exosim.scenario import load_scenario
from exosim.scripted import ScriptedDriver
from exosim.world import World

import mujoco
import numpy as np
import pytest

SECONDS = 1.5


# --- geometry (pure) ----------------------------------------------------------------------
def _rotate(q_xyzw, v):
    """Rotate v by unit quaternion q = (x, y, z, w): v + 2 w (u x v) + 2 u x (u x v)."""
    u, w = np.asarray(q_xyzw[:3]), q_xyzw[3]
    return v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v))


def test_quaternions_are_xyzw_with_nonnegative_w():
    s = math.sqrt(0.5)
    rx90 = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # +90 deg about x
    np.testing.assert_allclose(quat_xyzw(np.eye(3).ravel()), [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(quat_xyzw(rx90.ravel()), [s, 0, 0, s], atol=1e-12)
    rz180 = np.diag([-1.0, -1.0, 1.0])  # 180 deg about z: (0, 0, +-1, 0), w = 0
    q = quat_xyzw(np.stack([rz180.ravel()] * 2))
    assert q.shape == (2, 4)
    np.testing.assert_allclose(np.abs(q[0]), [0, 0, 1, 0], atol=1e-12)


TOY = """
<mujoco>
  <asset>
    <texture name="chk" type="2d" builtin="checker" rgb1="1 1 1" rgb2="0 0 0"
             width="64" height="64"/>
    <material name="m" texture="chk" rgba="1 0.5 0.5 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1"/>
    <geom name="tilted" type="box" size="0.5 0.2 0.1" pos="1 2 3" euler="0 30 0"
          material="m"/>
    <body pos="0 0 1">
      <geom name="cap" type="capsule" fromto="0.1 0.2 0.3  0.4 -0.2 0.9" size="0.05"
            rgba="0 1 0 1"/>
      <geom name="ball" type="sphere" size="0.07" pos="0 0 0.5"/>
      <geom name="can" type="cylinder" size="0.03 0.2" pos="0.5 0 0"/>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def toy():
    model = mujoco.MjModel.from_xml_string(TOY)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    batches, skipped = group_geoms(model, range(model.ngeom))
    return model, data, {b.kind: b for b in batches}, skipped


def test_capsule_caps_land_on_the_fromto_end_points(toy):
    model, data, batches, _ = toy
    b = batches["capsules"]
    a, z = np.array([0.1, 0.2, 1.3]), np.array([0.4, -0.2, 1.9])  # fromto, world (body z=1)
    assert b.radii[0] == pytest.approx(0.05)
    assert b.lengths[0] == pytest.approx(np.linalg.norm(z - a))
    p, q = instance_poses(b, data.geom_xpos[b.ids], data.geom_xmat[b.ids])
    # rerun's capsule runs from (0,0,0) to (0,0,length) in its instance frame
    ends = {
        tuple(np.round(p[0], 9)),
        tuple(np.round(p[0] + _rotate(q[0], [0, 0, b.lengths[0]]), 9)),
    }
    assert ends == {tuple(np.round(a, 9)), tuple(np.round(z, 9))}
    np.testing.assert_array_equal(b.colors[0], [0, 255, 0, 255])


def test_box_sphere_cylinder_plane_shapes_and_colours(toy):
    model, data, batches, skipped = toy
    assert skipped == []
    box = batches["boxes"]
    np.testing.assert_allclose(box.half_sizes[0], [0.5, 0.2, 0.1])
    p, q = instance_poses(box, data.geom_xpos[box.ids], data.geom_xmat[box.ids])
    np.testing.assert_allclose(p[0], [1, 2, 3])
    s = math.sin(math.radians(15))
    np.testing.assert_allclose(q[0], [0, s, 0, math.cos(math.radians(15))], atol=1e-9)
    # material rgba (1, .5, .5) x the checker's mean colour (half white, half black) = 0.5
    np.testing.assert_array_equal(box.colors[0], [128, 64, 64, 255])
    np.testing.assert_allclose(batches["spheres"].half_sizes[0], [0.07] * 3)
    can = batches["cylinders"]
    assert (can.radii[0], can.lengths[0]) == pytest.approx((0.03, 0.4))
    p, _ = instance_poses(can, data.geom_xpos[can.ids], data.geom_xmat[can.ids])
    np.testing.assert_allclose(p[0], [0.5, 0, 1])  # centred
    plane = batches["planes"]
    assert plane.half_sizes[0][0] == plane.half_sizes[0][1] > 10  # infinite: drawn large
    p, _ = instance_poses(plane, data.geom_xpos[plane.ids], data.geom_xmat[plane.ids])
    assert p[0][2] + plane.half_sizes[0][2] == pytest.approx(0.0)  # top face on the plane


# --- a recording read back with rerun's own reader ------------------------------------------
@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from exosim.recordings.recorder import RerunRecorder

    path = tmp_path_factory.mktemp("rrd") / "sub" / "run.rrd"
    world = World(load_scenario("route"), driver=ScriptedDriver())
    obs = world.reset()
    rec = RerunRecorder(world, path, body_hz=30.0)
    rec.log_tick(obs)
    for _ in range(round(SECONDS / world.timing.control_dt_s)):
        t = obs.t
        obs = world.step(np.array([3.0 * math.cos(5 * t), -3.0 * math.cos(5 * t)]))
        thigh = {s: math.degrees(world.handles.thigh_angle(world.data, s)) for s in cv.SIDES}
        rec.log_tick(
            obs,
            extras={
                "thigh/left/actual_deg": thigh["left"],
                "thigh/left/forecast_deg": thigh["left"] + 1.0,
                "gait/left/phase": (obs.t % 1.0),
            },
        )
    rec.log_event(0.5, "transition", "LW -> SA")
    rec.log_stride(1.0, {"rmse_deg": 2.5, "peak_error_deg": 4.0}, side="left")
    assert not path.exists()  # written under a temporary name until close
    assert rec.close() == path
    rec.close()  # idempotent
    leftovers = [p.name for p in path.parent.iterdir()]
    world.close()
    return path, world, leftovers


def _chunks(path):
    from rerun.chunk import RrdReader

    return list(RrdReader(path).stream())


def test_recording_holds_every_entity_at_its_rate(recording):
    from exosim.recordings.readback import read_recording

    path, world, leftovers = recording
    assert leftovers == ["run.rrd"]  # renamed into place, no temporary left
    e = read_recording(path)
    span = SECONDS
    # terrain: static, once
    assert e["world/terrain/boxes"].static_rows == 1 and e["world/terrain/boxes"].rows == 0
    assert "world/terrain/planes" in e
    # body: every kind the person and the exo have, >= 30 Hz over the whole run
    kinds = {"human": {"capsules", "spheres", "boxes"}, "exo": {"capsules", "boxes", "cylinders"}}
    for owner, ks in kinds.items():
        for k in ks:
            b = e[f"{BODY}/{owner}/{k}"]
            assert b.static_rows == 1
            assert b.rows >= 30 * span and b.rate_hz >= 29.5, (owner, k, b.rows, b.rate_hz)
            assert b.times_s[0] == pytest.approx(0.0) and b.times_s[-1] >= span - 0.04
    assert e[EXO_ARROWS].rows == e[f"{BODY}/human/capsules"].rows
    # depth at the camera's 15 Hz, with its pose; IMUs at 100 Hz
    assert abs(e[DEPTH].rows - 15 * span) <= 1 and e["world/camera"].rows == e[DEPTH].rows
    assert e["world/camera/image"].static_rows == 1  # the pinhole
    for s in cv.IMU_SITES:
        for sig in ("acc_g", "gyro_dps", "angle_deg/onboard", "angle_deg/true"):
            assert e[f"imu/{s}/{sig}"].rows == round(100 * span), (s, sig)
    for sig in ("torque_nm", "angle_deg", "cuff_force_n/left", "cuff_force_n/right"):
        assert e[f"exo/{sig}"].rows == round(100 * span) + 1  # the reset's state too
    for sig in ("thigh/left/actual_deg", "thigh/left/forecast_deg", "gait/left/phase"):
        assert e[sig].rows == round(100 * span)
    assert e["events/transition"].rows == 1 and e["events/stride"].rows == 1
    assert e["stride/left/rmse_deg"].times_s.tolist() == [1.0]
    assert e["stride/left/peak_error_deg"].rows == 1


def test_recording_is_on_the_simulation_timeline_only(recording):
    path, _, _ = recording
    timelines = {tl for ch in _chunks(path) for tl in ch.timeline_names}
    assert timelines == {"sim_time"}


def test_recorded_shapes_are_the_compiled_models(recording):
    path, world, _ = recording
    m = world.model
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
    terrain_boxes = [
        g
        for g in range(m.ngeom)
        if names[g].startswith(cv.TERRAIN_GEOM_PREFIX)
        and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
    ]
    n_capsules = int(
        np.sum(
            (m.geom_group == cv.HUMAN_GEOM_GROUP) & (m.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE)
        )
    )
    for ch in _chunks(path):
        rb = ch.to_record_batch()
        if ch.entity_path == "/world/terrain/boxes":
            half = np.array(rb.column("Boxes3D:half_sizes").to_pylist()[0])
            np.testing.assert_allclose(
                np.sort(half, axis=0), np.sort(m.geom_size[terrain_boxes], axis=0), rtol=1e-6
            )
        if ch.entity_path == "/world/body/human/capsules" and not ch.is_static:
            counts = {len(r) for r in rb.column("Capsules3D:translations").to_pylist()}
            assert counts == {n_capsules}
        if ch.entity_path == "/world/exo/torque" and not ch.is_static:
            vec = rb.column("Arrows3D:vectors").to_pylist()
            assert {len(r) for r in vec} == {2}  # left and right hip


def test_scalar_paths_and_widths_are_checked(tmp_path):
    from exosim.recordings.recorder import RerunRecorder

    world = World(load_scenario("level"))
    world.reset()
    rec = RerunRecorder(world, tmp_path / "x.rrd")
    with pytest.raises(ValueError, match="entity path"):
        rec.log_scalars(0.0, {"/bad path": 1.0})
    rec.log_scalars(0.0, {"a/b": [1.0, 2.0]})
    with pytest.raises(ValueError, match="2 values"):
        rec.log_scalars(0.01, {"a/b": 1.0})
    with pytest.raises(ConfigError, match="body_hz"):
        RerunRecorder(world, tmp_path / "y.rrd", body_hz=0)
    rec.close()
    world.close()


def test_no_flags_no_recorder_and_spawn_needs_a_display(monkeypatch):
    args = argparse.Namespace(rerun=None, spawn=False)
    rec = recorder_from_args(None, args)
    assert isinstance(rec, NullRecorder) and rec.close() is None
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    world = World(load_scenario("level"))
    world.reset()
    with pytest.raises(ConfigError, match="display"):
        recorder_from_args(world, argparse.Namespace(rerun=None, spawn=True))
    world.close()


# --- commands ---------------------------------------------------------------------------------
def test_demo_rerun_and_view(tmp_path, monkeypatch, capsys):
    from exosim.recordings.readback import read_recording

    rrd = tmp_path / "demo.rrd"
    argv = ["demo", "level", "--seconds", "1", "--out", str(tmp_path / "d"), "--json"]
    assert main([*argv, "--rerun", str(rrd)]) == 0
    e = read_recording(rrd)
    for path in ("thigh/left/actual_deg", "thigh/right/onboard_deg", "exo/command_nm"):
        assert e[path].rows == 100, path
    capsys.readouterr()

    assert main(["view", str(rrd), "--list"]) == 0
    listing = capsys.readouterr().out
    assert DEPTH in listing and f"{BODY}/human/capsules" in listing

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    assert main(["view", str(rrd)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "display" in err

    assert main(["view", str(tmp_path / "missing.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err
    (tmp_path / "junk.rrd").write_bytes(b"not a recording")
    with pytest.raises(RecordingError):
        read_recording(tmp_path / "junk.rrd")


def _temporal(chunks, entity: str, column: str) -> dict[int, list]:
    out = {}
    for ch in chunks:
        if ch.entity_path == entity and not ch.is_static:
            rb = ch.to_record_batch()
            ts = rb.column("sim_time").cast("int64").to_pylist()
            out.update(zip(ts, rb.column(column).to_pylist(), strict=True))
    return out


def test_depth_cloud_lands_on_the_terrain(recording):
    """Unproject the recorded depth with the recorded pinhole and camera pose the way rerun
    does (RUB camera, pixel v down): the points lie on the route's surface."""
    path, world, _ = recording
    route = world.scenario.route
    chunks = _chunks(path)
    pin = next(c for c in chunks if c.entity_path == "/world/camera/image").to_record_batch()
    k = np.array(pin.column("Pinhole:image_from_camera").to_pylist()[0][0]).reshape(3, 3).T
    fx, fy, cx, cy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
    trans = _temporal(chunks, "/world/camera", "Transform3D:translation")
    mats = _temporal(chunks, "/world/camera", "Transform3D:mat3x3")
    depth = _temporal(chunks, "/" + DEPTH, "DepthImage:buffer")
    errors = []
    for t in sorted(depth):
        origin = np.array(trans[t][0])
        rot = np.array(mats[t][0]).reshape(3, 3).T  # stored column-major
        size = round(math.sqrt(len(depth[t][0]) // 2))
        mm = np.frombuffer(bytes(depth[t][0]), dtype=np.uint16).reshape(size, size)
        for v in range(4, size, 24):
            for u in range(4, size, 24):
                d = mm[v, u] / 1000.0
                if not 0 < d < 4.9:
                    continue
                cam = np.array([(u + 0.5 - cx) / fx * d, -(v + 0.5 - cy) / fy * d, -d])
                x, y, z = origin + rot @ cam
                if abs(y) < route.width / 2 - 0.05 and route.x_min < x < route.x_max:
                    errors.append(z - float(route.height_at(x)))
    errors = np.abs(errors)
    assert errors.size > 100
    assert np.median(errors) < 0.02  # m; stair risers (not in height_at) make the tail


def test_quaternions_match_mujocos_own_conversion():
    rng = np.random.default_rng(0)
    quats = rng.normal(size=(200, 4))  # (w, x, y, z), MuJoCo's order
    quats[:3] = [[0, 1, 1, 0], [0, 1, -1, 0], [1e-9, 0, 0, 1]]  # 180 deg turns, near-180
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    mats = np.empty((len(quats), 9))
    for q, m in zip(quats, mats, strict=True):
        mujoco.mju_quat2Mat(m, q)
    got = quat_xyzw(mats)
    expected = quats[:, [1, 2, 3, 0]]
    sign = np.sign(np.sum(got * expected, axis=1, keepdims=True))  # q and -q: one rotation
    np.testing.assert_allclose(got, sign * expected, atol=1e-9)
    assert np.all(got[:, 3] >= 0)


# --- what a real walk and closed-loop run put in their recordings ---------------------------
@pytest.fixture(scope="module")
def loop_recording(tmp_path_factory):
    from exosim.faults import Fault
    from exosim.loop import LoopConfig, run_closed_loop
    from exosim.recordings.recorder import RerunRecorder
    from exosim.scenario import level_walk

    path = tmp_path_factory.mktemp("rrd") / "loop.rrd"
    sc = level_walk("S01", seed=2, length=5.0, duration_s=6.0)
    faults = (Fault("imu_dropout", 3.0, 0.2, "left_thigh"),)
    record = lambda w: RerunRecorder(w, path, body_hz=30.0)  # noqa: E731
    run = run_closed_loop(
        sc, LoopConfig(forecaster="oracle"), seed=2, faults=faults, recorder_factory=record
    )
    return path, run


def test_closed_loop_recording_holds_truth_events_forecasts_torques_and_stride_scores(
    loop_recording,
):
    from exosim.recordings.readback import read_recording

    path, run = loop_recording
    e = read_recording(path)
    n_ticks = len(run.ticks["t"])
    for side in cv.SIDES:
        g = run.truth[side]
        for sig in ("actual_deg", "desired_deg", "forecast_deg"):
            assert f"thigh/{side}/{sig}" in e, sig
        for sig in ("gait/{}/phase", "gait/{}/phase_true", "torque/{}/human_hip_nm",
                    "torque/{}/exo_nm"):  # fmt: skip
            assert e[sig.format(side)].rows == n_ticks, sig
        # one point per true stride, at the stride's end MHE
        strides = e[f"stride/{side}/duration_s"].times_s
        assert len(strides) == len(g.mhe) - 1 >= 2
        np.testing.assert_allclose(strides, g.mhe[1:], atol=1e-9)
        # tracking wherever the controller had a forecast: all but the stride before the
        # first forecast (a forecast needs a whole stride of IMU data, MHE to MHE, before it)
        tracked = e[f"stride/{side}/tracking_rmse_deg"].times_s
        assert len(tracked) >= len(g.mhe) - 2 >= 2
        assert np.isin(np.round(tracked, 6), np.round(g.mhe[1:], 6)).all()
        assert e[f"stride/{side}/forecast_rmse_deg"].rows >= 1  # oracle forecasts arrived
    n_mhe = sum(len(run.truth[s].mhe) for s in cv.SIDES)
    n_hs = sum(len(run.truth[s].heel_strike) for s in cv.SIDES)
    assert e["events/mhe"].rows == n_mhe and e["events/heel_strike"].rows == n_hs
    assert e["events/fault"].times_s.tolist() == [3.0]
    # the forecast is on every tick of every stride that had one (where the true phase is)
    from exosim.scoring import stride_table

    covered = {s: set() for s in cv.SIDES}
    known = np.isfinite(run.ticks["phase_true"])
    for row in stride_table(run):
        if row["forecast"] is not None:
            ticks = range(n_ticks)[row["ticks"]]
            covered[row["side"]] |= {i for i in ticks if known[i, row["k"]]}
    for side in cv.SIDES:
        assert e[f"thigh/{side}/forecast_deg"].rows == len(covered[side]) > 0.3 * n_ticks


def test_walk_recording_holds_truth_events_and_stride_scores(tmp_path):
    from exosim.gait.engine import run_walk
    from exosim.gait.truth import derive
    from exosim.recordings.readback import read_recording
    from exosim.recordings.recorder import RerunRecorder
    from exosim.scenario import level_walk

    path = tmp_path / "walk.rrd"
    sc = level_walk("S02", seed=1, length=4.0, duration_s=5.0)
    run = run_walk(sc, seed=1, recorder_factory=lambda w: RerunRecorder(w, path, body_hz=30.0))
    e = read_recording(path)
    legs = derive(run.truth.arrays(), run.engine.reference)
    for side in cv.SIDES:
        assert e[f"stride/{side}/peak_flexion_deg"].rows == len(legs[side].mhe) - 1 >= 2
        assert e[f"torque/{side}/human_hip_nm"].rows == len(run.truth.arrays()["truth/t"])
    assert e["events/toe_off"].rows == sum(len(legs[s].toe_off) for s in cv.SIDES)
