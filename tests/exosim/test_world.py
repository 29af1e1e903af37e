"""The composed world: timing checks, rates, determinism, exo command path, camera in situ."""

from __future__ import annotations

from dataclasses import replace

import exosim  # noqa: F401  (MUJOCO_GL before mujoco)
from exosim import conventions as cv
from exosim.config import ExoConfig, SensorConfig
from exosim.errors import ConfigError
from exosim.scenario import load_scenario, scenario_from_dict
from exosim.scripted import ScriptedDriver
from exosim.world import Timing, World

import mujoco
import numpy as np
import pytest


@pytest.fixture(scope="module")
def stairs():
    return load_scenario("scenarios/stairs.yaml")


def run(world: World, seconds: float, cmd=None):
    obs = []
    for _ in range(round(seconds / world.timing.control_dt_s)):
        obs.append(world.step(cmd))
    return obs


def test_control_period_must_be_whole_multiple_of_physics_step():
    with pytest.raises(ConfigError, match=r"0\.003.*0\.002"):
        Timing(physics_dt_s=0.002, control_dt_s=0.003)
    with pytest.raises(ConfigError, match="positive"):
        Timing(physics_dt_s=0.0)
    assert Timing(0.002, 0.01).substeps == 5


def test_total_mass_is_subject_plus_exo(stairs):
    world = World(stairs)
    expected = stairs.subject.mass_kg + ExoConfig().total_mass_kg
    assert world.model.body_mass.sum() == pytest.approx(expected, rel=0.005)
    world.close()


def test_sensor_rates_on_the_simulation_clock(stairs):
    world = World(stairs, driver=ScriptedDriver())
    world.reset()
    obs = run(world, 2.0)
    imu_t = {name: [s.t for o in obs for s in o.imu if s.sensor == name] for name in cv.IMU_SITES}
    for name, ts in imu_t.items():
        assert len(ts) == 200, name  # 100 Hz over 2 s
        np.testing.assert_allclose(np.diff(ts), 0.01, atol=1e-9)
    frames = [f for o in obs for f in o.depth]
    assert len(frames) == 30  # 15 Hz over 2 s
    assert frames[0].depth_m.shape == (224, 224)
    assert frames[0].depth_m.min() >= 0.0 and frames[0].depth_m.max() <= 5.0
    world.close()


def test_same_seed_same_run_and_other_seed_other_noise(stairs):
    def imu_trace(seed):
        world = World(stairs, driver=ScriptedDriver())
        world.reset(seed=seed)
        obs = run(world, 0.5)
        world.close()
        return np.array([s.acc_g for o in obs for s in o.imu])

    a, b, c = imu_trace(3), imu_trace(3), imu_trace(4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_onboard_thigh_angle_tracks_truth_in_the_world(stairs):
    world = World(stairs, driver=ScriptedDriver())
    world.reset()
    obs = run(world, 4.0)
    s = [x for o in obs for x in o.imu if x.sensor == "left_thigh"]
    err = np.array([x.angle_deg - x.true_angle_deg for x in s])
    swing = np.ptp([x.true_angle_deg for x in s])
    assert swing > 30.0  # the scripted legs really swing
    assert np.sqrt(np.mean(err**2)) < 1.0
    world.close()


def test_exo_command_is_held_delayed_and_saturated(stairs):
    delay = 0.03
    sc = replace(stairs, exo=ExoConfig(command_delay_s=delay, peak_torque_nm=20.0))
    world = World(sc)
    world.reset()
    torques = []
    for _ in range(10):  # 0.1 s of a 50 N m command (beyond the 20 N m peak)
        world.step(np.array([50.0, -50.0]))
        torques.append(world.handles.exo_torque(world.data, "left"))
    torques = np.array(torques)
    assert np.all(torques[:2] == 0.0)  # nothing before the delay (ticks at 10 and 20 ms)
    assert torques[3] > 0.0
    assert torques.max() <= 20.0 + 1e-9
    assert torques[-1] == pytest.approx(20.0, rel=0.01)  # 7 time constants after the delay
    assert world.handles.exo_torque(world.data, "right") == pytest.approx(-20.0, rel=0.01)
    world.close()


def test_exo_commands_are_checked(stairs):
    world = World(stairs)
    world.reset()
    with pytest.raises(ValueError, match="2 finite"):
        world.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="2 finite"):
        world.step(np.zeros(3))
    world.close()
    bare = World(replace(stairs, exo=None))
    bare.reset()
    bare.step(None)
    with pytest.raises(ConfigError, match="no exo"):
        bare.step(np.array([1.0, 0.0]))
    assert bare.step().exo is None
    bare.close()


def test_chest_camera_sees_terrain_only_where_rays_hit_it():
    """In the composed world, the chest camera's depth equals mj_ray onto the terrain alone.

    Rays are cast with every non-terrain group excluded, so any pixel where the person's
    own (swinging) body showed would disagree.
    """
    sc = scenario_from_dict(
        {
            "name": "cam",
            "seed": 1,
            "subject": "S05",
            "terrain": [
                {"level": {"length": 2.0}},
                {"stairs_up": {"steps": 6, "rise": 0.17, "tread": 0.28}},
            ],
            "route": {"width": 8.0},
            "sensors": {"noise": "none"},
        }
    )
    assert sc.sensors == replace(SensorConfig.ideal(), rgb=False)
    world = World(sc, driver=ScriptedDriver())
    world.reset()
    run(world, 0.8)
    m, d = world.model, world.data
    depth = world.camera.render_depth(m, d)
    intr = world.camera.intrinsics(m)
    rays = intr.pixel_rays()[::8, ::8]  # (28, 28, 3), camera frame, z = -1
    cam = world.handles.camera
    rot = d.cam_xmat[cam].reshape(3, 3)
    origin = d.cam_xpos[cam]
    groups = np.zeros(6, dtype=np.uint8)
    groups[cv.TERRAIN_GEOM_GROUP] = 1
    geomid = np.zeros(1, dtype=np.int32)
    n_checked = 0
    for i in range(rays.shape[0]):
        for j in range(rays.shape[1]):
            r_cam = rays[i, j]
            r_world = rot @ r_cam
            dist = mujoco.mj_ray(m, d, origin, r_world, groups, 1, -1, geomid)
            expected = dist if dist >= 0 else np.inf  # distance in units of the ray: z-depth
            got = depth[i * 8, j * 8]
            if expected < 4.5:
                assert got == pytest.approx(expected, abs=0.01), (i, j)
                n_checked += 1
    assert n_checked > 300
    world.close()


def test_demo_command_writes_log_summary_and_plot(tmp_path):
    from exosim.cli import main

    out = tmp_path / "demo"
    assert main(["demo", "level", "--seconds", "1", "--out", str(out), "--json"]) == 0
    for f in ("log.npz", "summary.json", "demo.png"):
        assert (out / f).is_file()
    log = np.load(out / "log.npz")
    assert log["imu/left_thigh/t"].size == 100
    assert log["depth/mm"].dtype == np.uint16


def test_demo_rejects_bad_seconds(capsys):
    from exosim.cli import main

    assert main(["demo", "--seconds", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--seconds" in err[0]


def test_scenery_is_optional_and_seen_by_the_camera():
    base = {"subject": "S01", "terrain": [{"level": {"length": 6.0}}], "sensors": {"noise": "none"}}
    plain = World(scenario_from_dict(base))
    walls = World(scenario_from_dict({**base, "scenery": True}))
    assert walls.model.ngeom > plain.model.ngeom
    depths = []
    for w in (plain, walls):
        w.reset()
        depths.append(w.camera.render_depth(w.model, w.data))
        w.close()
    # walls beside the 2 m wide route stand closer than the floor they hide at the image sides
    sides = np.r_[0:20, 204:224]
    assert depths[1][:, sides].mean() < depths[0][:, sides].mean() - 0.3


def test_atomic_writes_leave_no_temporary_and_the_usual_mode(tmp_path):
    import os

    from exosim.io import atomic_path, write_json

    write_json(tmp_path / "a.json", {"x": 1})
    assert (tmp_path / "a.json").read_text().strip().startswith("{")
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o666 & ~mask
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "b.txt") as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed mid-write")
    assert not (tmp_path / "b.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]
