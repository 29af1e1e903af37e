"""Terrain: hand-computed geometry, validation, agreement with the compiled MuJoCo geoms."""

from __future__ import annotations

import math

from exosim.conventions import TERRAIN_GEOM_GROUP, TERRAIN_GEOM_PREFIX
from exosim.errors import TerrainError
from exosim.terrain import (
    Level,
    RampDown,
    RampUp,
    Route,
    StairsDown,
    StairsUp,
    random_route,
)
from exosim.terrain import random as rnd

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

SEEDS = (0, 1, 2, 3)


def _hand_route() -> Route:
    # 2 m level, 3 steps up (0.17 x 0.30), 3 m ramp down at 10 deg, 4 steps down (0.15 x 0.28)
    return Route(
        [
            Level(2.0),
            StairsUp(3, 0.17, 0.30),
            RampDown(10.0, 3.0),
            Level(1.0),
            StairsDown(4, 0.15, 0.28),
        ]
    )


def test_hand_computed_heights_labels_normals():
    r = _hand_route()
    top = 3 * 0.17
    bottom_of_ramp = top - 3.0 * math.tan(math.radians(10))
    assert r.end_x == pytest.approx(2.0 + 0.9 + 3.0 + 1.0 + 1.12)
    cases = [  # x, height, label
        (-2.9, 0.0, "LW"),  # start apron
        (1.999, 0.0, "LW"),
        (2.0, 0.17, "SA"),  # a riser belongs to the upper tread and to the flight
        (2.15, 0.17, "SA"),
        (2.45, 0.34, "SA"),
        (2.89, top, "SA"),
        (2.9 + 1.5, top - 1.5 * math.tan(math.radians(10)), "RD"),
        (6.4, bottom_of_ramp, "LW"),
        (6.9, bottom_of_ramp, "SD"),  # the first nosing: upper side
        (6.9 + 0.01, bottom_of_ramp - 0.15, "SD"),
        (6.9 + 1.12 - 0.01, bottom_of_ramp - 0.60, "SD"),
        (6.9 + 1.12 + 1.0, bottom_of_ramp - 0.60, "LW"),  # end apron
    ]
    for x, z, lab in cases:
        assert r.height_at(x) == pytest.approx(z, abs=1e-9), x
        assert r.label_at(x) == lab, x
    s = math.sin(math.radians(10))
    np.testing.assert_allclose(r.normal_at(4.0), [s, 0.0, math.cos(math.radians(10))])
    np.testing.assert_allclose(r.normal_at(1.0), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(
        r.stair_edges,
        [[2.0, 0.17], [2.3, 0.34], [2.6, 0.51]]
        + [[6.9 + i * 0.28, bottom_of_ramp - i * 0.15] for i in range(4)],
        atol=1e-12,
    )
    np.testing.assert_allclose(r.ramp_ends, [[2.9, top], [5.9, bottom_of_ramp]], atol=1e-12)
    # off the route there is only the ground plane
    assert r.height_at(r.x_max + 0.5) == pytest.approx(r.floor_z)
    assert r.floor_z < bottom_of_ramp - 0.60
    assert r.start_x_for_subject == -1.0
    assert r.label_at(-1.0) == "LW" and r.height_at(-1.0) == 0.0


def test_queries_are_vectorised():
    r = _hand_route()
    xs = np.linspace(r.x_min - 1, r.x_max + 1, 301)
    assert r.height_at(xs).shape == (301,)
    assert r.normal_at(xs).shape == (301, 3)
    np.testing.assert_allclose(np.linalg.norm(r.normal_at(xs), axis=1), 1.0)
    assert list(r.label_at(xs)) == [r.label_at(float(x)) for x in xs]
    np.testing.assert_array_equal(r.height_at(xs), [r.height_at(float(x)) for x in xs])
    assert isinstance(r.height_at(1.0), float) and isinstance(r.label_at(1.0), str)


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda: StairsUp(8, 0.30, 0.29), ["0.3", "0 < rise <= 0.25 m"]),
        (lambda: StairsUp(8, -0.1, 0.29), ["-0.1", "rise"]),
        (lambda: StairsDown(0, 0.16, 0.29), ["steps 0", "steps <= 60"]),
        (lambda: StairsDown(2.5, 0.16, 0.29), ["2.5", "integer"]),
        (lambda: StairsUp(8, 0.16, 0.10), ["0.1", "0.15 <= tread <= 0.6 m"]),
        (lambda: RampUp(25.0, 5.0), ["25.0", "0 < incline_deg <= 20 deg"]),
        (lambda: RampDown(0.0, 5.0), ["incline_deg"]),
        (lambda: RampDown(8.0, -1.0), ["-1.0", "length"]),
        (lambda: Level(0.0), ["length 0.0", "0 < length"]),
        (lambda: Level(float("nan")), ["nan"]),
        (lambda: Route([]), ["at least one segment"]),
        (lambda: Route([Level(1.0)], width=0.1), ["width 0.1"]),
        (lambda: Route([RampUp(10, 3), StairsDown(3, 0.16, 0.3)]), ["landing"]),
        (lambda: Route([StairsUp(60, 0.25, 0.3)] * 3), ["+-30 m"]),
    ],
)
def test_impossible_values_are_rejected_with_value_and_range(make, words):
    with pytest.raises(TerrainError) as exc:
        make()
    for w in words:
        assert w in str(exc.value)


def _compile(route: Route, scenery: bool = False):
    physics = mjcf.Physics.from_mjcf_model(route.build_mjcf(scenery=scenery))
    return physics.model.ptr, physics.data.ptr


def _ray_heights(model, data, xs, ys, z_top):
    """Height of the first terrain geom hit by a ray cast straight down at each (x, y)."""
    group = np.zeros(6, np.uint8)
    group[TERRAIN_GEOM_GROUP] = 1
    gid = np.zeros(1, np.int32)
    out = np.empty(len(xs))
    names = []
    for i, (x, y) in enumerate(zip(xs, ys, strict=True)):
        d = mujoco.mj_ray(
            model, data, np.array([x, y, z_top]), np.array([0.0, 0.0, -1.0]), group, 1, -1, gid
        )
        out[i] = z_top - d if d >= 0 else np.nan
        names.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(gid[0])))
    return out, names


@pytest.mark.parametrize("seed", SEEDS)
def test_height_matches_mj_ray_on_compiled_geoms(seed):
    rng = np.random.default_rng(100 + seed)
    route = random_route(np.random.default_rng(seed), 14)
    model, data = _compile(route, scenery=seed % 2 == 1)
    mujoco.mj_forward(model, data)
    xs = rng.uniform(route.x_min - 2.0, route.x_max + 2.0, 1000)
    # and right beside every stair edge and ramp end (1 um off: exactly at an edge the ray
    # may graze either box by float rounding, so the edge itself is the only x excluded)
    feats = np.concatenate([route.stair_edges[:, 0], route.ramp_ends[:, 0]])
    xs = np.concatenate([xs, feats - 1e-6, feats + 1e-6, feats - 1e-3, feats + 1e-3])
    ys = rng.uniform(-0.45, 0.45, len(xs)) * route.width
    z_top = route.height_range[1] + 5.0
    z_ray, names = _ray_heights(model, data, xs, ys, z_top)
    err = np.abs(z_ray - route.height_at(xs))
    assert np.nanmax(err) < 1e-3, (xs[np.nanargmax(err)], np.nanmax(err))
    assert not np.isnan(z_ray).any()
    assert all(n.startswith(TERRAIN_GEOM_PREFIX) for n in names)


def _geometry_profile(route: Route, model, data, dx=0.01):
    """Heights sampled by rays every dx along y = 0 across the segments."""
    xs = np.arange(route.x_min + dx / 2, route.x_max, dx)
    z, _ = _ray_heights(model, data, xs, np.zeros_like(xs), route.height_range[1] + 5.0)
    return xs, z


@pytest.mark.parametrize("seed", SEEDS[:2])
def test_labels_and_stair_edges_agree_with_geometry(seed):
    route = random_route(np.random.default_rng(seed), 16)
    model, data = _compile(route)
    mujoco.mj_forward(model, data)
    dx = 0.01
    xs, z = _geometry_profile(route, model, data, dx)
    dz = np.diff(z)
    # stair edges: height jumps of more than 5 cm between neighbouring samples
    jumps = np.flatnonzero(np.abs(dz) > 0.05)
    edges_geo = []
    for j in jumps:  # bisect each jump to 1 um using rays
        a, b = xs[j], xs[j + 1]
        za = z[j]
        for _ in range(16):
            m = (a + b) / 2
            zm, _ = _ray_heights(model, data, [m], [0.0], route.height_range[1] + 5.0)
            a, b = (m, b) if abs(zm[0] - za) < 1e-6 else (a, m)
        up = dz[j] > 0
        edges_geo.append((b if up else a, max(z[j], z[j + 1])))
    edges_geo = np.array(edges_geo)
    assert len(edges_geo) == len(route.stair_edges)
    np.testing.assert_allclose(edges_geo, route.stair_edges, atol=1e-3)

    # geometric labels: ramps where the sampled surface slopes (> 2 deg), flights from the
    # first edge to one tread beyond the last edge of a run of same-direction edges
    slope = np.gradient(z, xs)
    geo = np.full(len(xs), "LW", dtype="<U2")
    smooth = np.ones(len(xs), bool)
    smooth[np.clip(np.concatenate([jumps, jumps + 1]), 0, len(xs) - 1)] = False
    tilt = math.tan(math.radians(2.0))
    geo[smooth & (slope > tilt)] = "RA"
    geo[smooth & (slope < -tilt)] = "RD"
    k = 0
    ex, ez = edges_geo[:, 0], dz[jumps] > 0
    while k < len(ex):
        m = k
        while m + 1 < len(ex) and ez[m + 1] == ez[k] and ex[m + 1] - ex[m] < 0.65:
            m += 1
        tread = ex[k + 1] - ex[k] if m > k else None
        if tread is None:  # a single-step flight: its tread ends where the next piece starts
            continue_x = ex[k] + 0.3
        else:
            continue_x = ex[m] + tread
        geo[(xs >= ex[k]) & (xs < continue_x)] = "SA" if ez[k] else "SD"
        k = m + 1
    labels = route.label_at(xs)
    # ignore samples within 2 cm of a label boundary (sampling + gradient window)
    boundary = np.array([b[0] for b in route.segment_bounds] + [route.end_x])
    near = np.min(np.abs(xs[:, None] - boundary[None, :]), axis=1) < 0.02
    bad = (labels != geo) & ~near
    assert not bad.any(), list(zip(xs[bad][:5], labels[bad][:5], geo[bad][:5], strict=True))


def test_ray_normals_match_normal_at():
    route = Route([Level(2.0), RampUp(12.0, 4.0), Level(1.0), RampDown(7.0, 3.0)])
    model, data = _compile(route)
    mujoco.mj_forward(model, data)
    group = np.zeros(6, np.uint8)
    group[TERRAIN_GEOM_GROUP] = 1
    for x in (1.0, 3.0, 5.5, 6.5, 8.0):
        normal = np.zeros(3)
        mujoco.mj_ray(
            model,
            data,
            np.array([x, 0.3, 10.0]),
            np.array([0.0, 0, -1]),
            group,
            1,
            -1,
            np.zeros(1, np.int32),
            normal,
        )
        np.testing.assert_allclose(normal, route.normal_at(x), atol=1e-9)


def test_arena_names_groups_and_attachment():
    route = random_route(np.random.default_rng(5), 8)
    arena = route.build_mjcf(scenery=True)
    for g in arena.find_all("geom"):
        assert g.name.startswith(TERRAIN_GEOM_PREFIX)
        assert g.group == TERRAIN_GEOM_GROUP
    assert arena.option.timestep is None  # <option> is left to the world
    # a walker-like model attaches and the composed model compiles
    walker = mjcf.RootElement(model="walker")
    walker.worldbody.add("geom", type="sphere", size=[0.1], mass=1.0)
    frame = arena.attach(walker)  # dm_control: the free joint goes on the attachment frame
    frame.pos = [route.start_x_for_subject, 0.0, 1.0]
    frame.add("freejoint")
    physics = mjcf.Physics.from_mjcf_model(arena)
    physics.step()
    assert physics.model.nlight >= 1


def test_random_route_is_reproducible_and_within_building_ranges():
    a = random_route(np.random.default_rng(42), 12)
    b = random_route(np.random.default_rng(42), 12)
    c = random_route(np.random.default_rng(43), 12)
    assert a == b and a != c
    kinds: set[str] = set()
    for seed in range(200):
        r = random_route(np.random.default_rng(seed), 12)
        assert len(r.segments) == 12
        prev = None
        for s in r.segments:
            kinds.add(s.kind)
            if isinstance(s, StairsUp | StairsDown):
                assert 0.15 <= s.rise <= 0.19 and 0.25 <= s.tread <= 0.32
                assert 0.55 <= 2 * s.rise + s.tread <= 0.70
                assert 3 <= s.steps <= 12
            elif isinstance(s, RampUp | RampDown):
                assert 4.0 <= s.incline_deg <= 15.0
            else:
                assert 1.2 <= s.length <= 6.0
            if prev is not None and not isinstance(s, Level):
                assert isinstance(prev, Level)  # a landing between non-level segments
            prev = s
        lo, hi = r.height_range
        assert -rnd.MAX_ABS_HEIGHT_M <= lo and hi <= rnd.MAX_ABS_HEIGHT_M
    assert kinds == {"level", "stairs_up", "stairs_down", "ramp_up", "ramp_down"}
    with pytest.raises(TerrainError, match="segments 0"):
        random_route(np.random.default_rng(0), 0)


@pytest.mark.parametrize("x", [2.45, 4.5])  # on a stair tread, on a 12 deg ramp
def test_a_dropped_foot_rests_on_the_surface_without_sliding(x):
    """A 1 kg foot-sized box settles on the surface (little penetration) and friction
    (mu = 1 > tan 12 deg) holds it still on the ramp."""
    route = Route([Level(2.0), StairsUp(3, 0.17, 0.30), Level(0.6), RampUp(12.0, 3.0)])
    arena = route.build_mjcf()
    arena.option.timestep = 0.002
    foot = mjcf.RootElement(model="foot")
    half = np.array([0.12, 0.05, 0.03])
    foot.worldbody.add("geom", type="box", size=half, mass=1.0)
    frame = arena.attach(foot)
    n = route.normal_at(x)
    ang = math.atan2(n[0], n[2])  # rotation about +y that aligns the box with the surface
    frame.pos = [x, 0.0, route.height_at(x) + half[2] / n[2] + 0.01]
    frame.quat = [math.cos(ang / 2), 0.0, math.sin(ang / 2), 0.0]
    frame.add("freejoint")
    physics = mjcf.Physics.from_mjcf_model(arena)
    while physics.data.time < 0.5:
        physics.step()
    x_settled = float(physics.data.qpos[0])
    while physics.data.time < 1.5:
        physics.step()
    px, _, pz = physics.data.qpos[:3]
    # centre to surface plane, along the normal: half the box height, less a little squash
    assert abs((pz - route.height_at(px)) * n[2] - half[2]) < 2e-3
    assert abs(px - x_settled) < 3e-3  # soft contacts creep ~0.7 mm/s; sliding would be m
