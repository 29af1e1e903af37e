"""The MJCF arena of a route: box geoms, a ground plane, lights and optional scenery.

Every tread, level floor and apron is one axis-aligned box from its surface down to below
the ground plane, so stair edges are crisp and the route looks solid from any side. A ramp
is a tilted box (``RAMP_SLAB_M`` thick) whose top face is the ramp surface, on a level
filler box. Every name starts with ``conventions.TERRAIN_GEOM_PREFIX``; every geom is in
``conventions.TERRAIN_GEOM_GROUP``. Only assets and worldbody content are defined: the
world owns ``<option>`` and ``<visual>`` (elliptic cones, timestep, headlight, skybox).
"""

from __future__ import annotations

import math

from exosim.conventions import TERRAIN_GEOM_GROUP, TERRAIN_GEOM_PREFIX
from exosim.terrain.route import RAMP_SLAB_M, Route

from dm_control import mjcf

P = TERRAIN_GEOM_PREFIX
BURY_M = 0.10  # boxes reach this far below the ground plane (no visible seams)
CONTACT = dict(  # feet on a hard floor: stiff, critically damped, rubber-on-concrete friction
    friction=[1.0, 0.005, 0.0001],
    solref=[0.005, 1.0],
    solimp=[0.9, 0.95, 0.001, 0.5, 2.0],
    condim=3,
)
_MATERIALS = {  # name: (checker colour 1, colour 2)
    "floor": ([0.62, 0.62, 0.60], [0.56, 0.56, 0.54]),
    "stair": ([0.70, 0.60, 0.48], [0.64, 0.55, 0.44]),
    "ramp": ([0.55, 0.60, 0.66], [0.50, 0.55, 0.61]),
    "ground": ([0.38, 0.42, 0.36], [0.34, 0.38, 0.32]),
    "wall": ([0.85, 0.84, 0.80], [0.82, 0.81, 0.77]),
}
_PIECE_MATERIAL = {"LW": "floor", "SA": "stair", "SD": "stair", "RA": "ramp", "RD": "ramp"}
WALL_HEIGHT_M = 1.2  # above the highest surface of the piece beside it
WALL_THICKNESS_M = 0.10
RAIL_HEIGHT_M = 0.90  # above the nosing line / ramp surface (building codes: 0.86-0.97)
RAIL_RADIUS_M = 0.02


def _add_materials(root: mjcf.RootElement) -> dict[str, mjcf.Element]:
    mats = {}
    for name, (rgb1, rgb2) in _MATERIALS.items():
        tex = root.asset.add(
            "texture",
            name=f"{P}{name}_tex",
            type="2d",
            builtin="checker",
            rgb1=rgb1,
            rgb2=rgb2,
            width=256,
            height=256,
            mark="edge",
            markrgb=[c * 0.8 for c in rgb2],
        )
        mats[name] = root.asset.add(
            "material",
            name=f"{P}{name}_mat",
            texture=tex,
            texrepeat=[2, 2],  # texuniform: repeats per metre, so 0.25 m squares
            texuniform=True,
            reflectance=0.0,
            specular=0.1,
        )
    return mats


def _box(parent, name, x0, x1, z0, z1, width, material, y=0.0, **kw):
    """An axis-aligned box spanning [x0, x1] x [y - width/2, y + width/2] x [z0, z1]."""
    return parent.add(
        "geom",
        name=name,
        type="box",
        pos=[(x0 + x1) / 2, y, (z0 + z1) / 2],
        size=[(x1 - x0) / 2, width / 2, (z1 - z0) / 2],
        material=material,
        group=TERRAIN_GEOM_GROUP,
        **kw,
    )


def build_arena(route: Route, scenery: bool = False) -> mjcf.RootElement:
    """Build the arena of ``route`` (see the module docstring); scenery = walls + handrails."""
    root = mjcf.RootElement(model="terrain")
    mats = _add_materials(root)
    wb = root.worldbody
    base = route.floor_z - BURY_M
    w = route.width

    for k, p in enumerate(route.pieces):
        mat = mats[_PIECE_MATERIAL[p.label]]
        name = f"{P}{k:03d}_{p.label.lower()}"
        if p.slope == 0.0:
            _box(wb, name, p.x0, p.x1, base, p.z0, w, mat, **CONTACT)
            continue
        theta = math.atan(p.slope)  # + = surface rises along +x
        half_len = math.hypot(p.x1 - p.x0, p.z1 - p.z0) / 2
        nx, nz = -math.sin(theta), math.cos(theta)  # top-face normal
        cx = (p.x0 + p.x1) / 2 - nx * RAMP_SLAB_M / 2
        cz = (p.z0 + p.z1) / 2 - nz * RAMP_SLAB_M / 2
        wb.add(
            "geom",
            name=name,
            type="box",
            pos=[cx, 0.0, cz],
            # rotation about +y by -theta takes the box's +x along the slope
            quat=[math.cos(theta / 2), 0.0, -math.sin(theta / 2), 0.0],
            size=[half_len, w / 2, RAMP_SLAB_M / 2],
            material=mat,
            group=TERRAIN_GEOM_GROUP,
            **CONTACT,
        )
        _box(wb, f"{name}_fill", p.x0, p.x1, base, min(p.z0, p.z1), w, mat, **CONTACT)

    half_x = (route.x_max - route.x_min) / 2 + 30.0
    wb.add(
        "geom",
        name=f"{P}ground",
        type="plane",
        pos=[(route.x_min + route.x_max) / 2, 0.0, route.floor_z],
        size=[half_x, 30.0, 0.5],
        material=mats["ground"],
        group=TERRAIN_GEOM_GROUP,
        **CONTACT,
    )
    cx = (route.x_min + route.x_max) / 2
    wb.add(
        "light",
        name=f"{P}sun",
        type="directional",
        pos=[cx, 0, 20],
        dir=[0.3, 0.2, -1.0],
        diffuse=[0.6, 0.6, 0.6],
        specular=[0.1, 0.1, 0.1],
        castshadow=False,
    )
    wb.add(
        "light",
        name=f"{P}fill",
        type="directional",
        pos=[cx, 0, 20],
        dir=[-0.4, -0.3, -1.0],
        diffuse=[0.3, 0.3, 0.3],
        specular=[0.0, 0.0, 0.0],
        castshadow=False,
    )
    if scenery:
        _add_scenery(root, route, mats, base)
    return root


def _add_scenery(root, route: Route, mats, base: float) -> None:
    """Walls beside every piece and handrails along every flight and ramp (visual only)."""
    wb = root.worldbody
    yw = route.width / 2 + WALL_THICKNESS_M / 2
    for k, p in enumerate(route.pieces):
        top = max(p.z0, p.z1) + WALL_HEIGHT_M
        for side, y in (("l", yw), ("r", -yw)):
            _box(
                wb,
                f"{P}wall_{side}_{k:03d}",
                p.x0,
                p.x1,
                base,
                top,
                WALL_THICKNESS_M,
                mats["wall"],
                y=y,
                **CONTACT,
            )
    yr = route.width / 2 - 0.06
    edges = route.stair_edges
    i = 0
    for j, (x0, x1, _, seg) in enumerate(route.segment_bounds):
        steps = getattr(seg, "steps", None)
        if steps is not None:
            nos = edges[i : i + steps]
            i += steps
            if steps < 2:
                continue
            a, b = nos[0], nos[-1]
        elif seg.label in ("RA", "RD"):
            a = (x0, float(route.height_at(x0 + 1e-9)))
            b = (x1, float(route.height_at(x1 - 1e-9)))
        else:
            continue
        for side, y in (("l", yr), ("r", -yr)):
            wb.add(
                "geom",
                name=f"{P}rail_{side}_{j:03d}",
                type="capsule",
                fromto=[a[0], y, a[1] + RAIL_HEIGHT_M, b[0], y, b[1] + RAIL_HEIGHT_M],
                size=[RAIL_RADIUS_M],
                material=mats["wall"],
                group=TERRAIN_GEOM_GROUP,
                contype=0,
                conaffinity=0,
            )
