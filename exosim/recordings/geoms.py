"""MuJoCo geoms as rerun primitives: static shapes, per-frame poses and colours (pure).

Everything here reads the compiled ``MjModel`` (sizes, types, materials) and the poses
MuJoCo computed (``data.geom_xpos`` / ``geom_xmat``, world frame, m), so what a recording
shows is what the physics has. Geoms are grouped by type into :class:`GeomBatch` es, one
rerun entity each, so a frame costs one log call per type, not one per geom.

Type mapping (MuJoCo ``size`` semantics -> rerun archetype):

- box: half sizes ``size[0:3]`` -> ``Boxes3D`` (centred on the geom frame);
- sphere: radius ``size[0]`` -> ``Ellipsoids3D`` with three equal half sizes;
- ellipsoid: semi-axes ``size[0:3]`` -> ``Ellipsoids3D``;
- capsule: radius ``size[0]``, half length ``size[1]`` along the geom's z -> ``Capsules3D``,
  whose cap centres sit at (0, 0, 0) and (0, 0, length) of the instance frame: the instance
  translation is the geom centre minus ``size[1]`` along the geom's z;
- cylinder: radius ``size[0]``, half length ``size[1]`` -> ``Cylinders3D`` (centred);
- plane: half extents ``size[0:2]`` (0 = infinite: ``INFINITE_PLANE_HALF_M``) -> a thin
  ``Boxes3D`` whose top face is the plane.

Meshes, height fields and other types are not drawn (:func:`group_geoms` reports them).
Quaternions are rerun's (x, y, z, w); MuJoCo's are (w, x, y, z).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

INFINITE_PLANE_HALF_M = 50.0  # drawn half extent of a MuJoCo plane of size 0
PLANE_HALF_THICKNESS_M = 0.001  # the plane's box reaches this far below its surface

# MuJoCo geom type -> the rerun archetype that draws it
KINDS: dict[int, str] = {
    int(mujoco.mjtGeom.mjGEOM_BOX): "boxes",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "spheres",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoids",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsules",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinders",
    int(mujoco.mjtGeom.mjGEOM_PLANE): "planes",
}


@dataclass(frozen=True, eq=False)
class GeomBatch:
    """Geoms of one kind (a key of ``KINDS``' values), drawn as one rerun entity.

    ``ids``: geom ids (N,). ``half_sizes`` (N, 3), m: box / ellipsoid / plane half extents
    (spheres: the radius three times). ``radii`` and ``lengths`` (N,), m: capsule and
    cylinder radius and full length between cap centres / faces (zeros for other kinds).
    ``colors`` (N, 4) uint8 RGBA.
    """

    kind: str
    ids: np.ndarray
    half_sizes: np.ndarray
    radii: np.ndarray
    lengths: np.ndarray
    colors: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.size)


def quat_xyzw(xmat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 9) row-major (MuJoCo's ``xmat``) -> unit quaternions (..., 4).

    Rerun's order (x, y, z, w), w >= 0. Shepperd's method, vectorised: each row uses the
    largest of 4w^2, 4x^2, 4y^2, 4z^2 as its pivot, so no component comes from a
    difference of nearly equal numbers.
    """
    m = np.asarray(xmat, dtype=float)
    lead = m.shape[:-1]
    m = m.reshape(-1, 9)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = m.T
    pivots = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22],
        axis=1,
    )
    k = np.argmax(pivots, axis=1)
    s = 2.0 * np.sqrt(np.maximum(pivots[np.arange(len(k)), k], 1e-300))
    a, b, c = m21 - m12, m02 - m20, m10 - m01  # 4 w (x, y, z)
    d, e, f = m01 + m10, m02 + m20, m12 + m21  # 4 (xy, xz, yz)
    cand = np.stack(  # (N, 4 pivots, x y z w)
        [
            np.stack([a / s, b / s, c / s, s / 4], axis=1),
            np.stack([s / 4, d / s, e / s, a / s], axis=1),
            np.stack([d / s, s / 4, f / s, b / s], axis=1),
            np.stack([e / s, f / s, s / 4, c / s], axis=1),
        ],
        axis=1,
    )
    q = cand[np.arange(len(k)), k]
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(*lead, 4)


def geom_colors(model: mujoco.MjModel, ids: np.ndarray) -> np.ndarray:
    """RGBA (N, 4) uint8 of geoms as MuJoCo shades them, flattened to one colour per geom.

    A geom with a material takes the material's ``rgba``, multiplied by the mean colour of
    its RGB texture if it has one (a checker's two colours average); else the geom's
    ``rgba``.
    """
    out = np.empty((len(ids), 4))
    rgb_role = int(mujoco.mjtTextureRole.mjTEXROLE_RGB)
    for k, g in enumerate(np.asarray(ids, dtype=int)):
        mat = int(model.geom_matid[g])
        if mat < 0:
            out[k] = model.geom_rgba[g]
            continue
        rgba = np.array(model.mat_rgba[mat], dtype=float)
        tex = int(model.mat_texid[mat, rgb_role])
        if tex >= 0:
            rgba[:3] *= _texture_mean_rgb(model, tex)
        out[k] = rgba
    return np.round(np.clip(out, 0.0, 1.0) * 255).astype(np.uint8)


def _texture_mean_rgb(model: mujoco.MjModel, tex: int) -> np.ndarray:
    n = int(model.tex_nchannel[tex])
    size = int(model.tex_width[tex]) * int(model.tex_height[tex]) * n
    start = int(model.tex_adr[tex])
    pixels = np.asarray(model.tex_data[start : start + size], dtype=float).reshape(-1, n)
    rgb = pixels[:, :3] if n >= 3 else np.repeat(pixels[:, :1], 3, axis=1)
    return rgb.mean(axis=0) / 255.0


def group_geoms(model: mujoco.MjModel, ids) -> tuple[list[GeomBatch], list[int]]:
    """Split geoms ``ids`` into one :class:`GeomBatch` per kind, in ``KINDS`` order.

    Returns (batches, skipped ids: geoms of a type that is not drawn, e.g. meshes).
    """
    ids = np.asarray(ids, dtype=int)
    types = model.geom_type[ids].astype(int)
    skipped = [int(g) for g, t in zip(ids, types, strict=True) if t not in KINDS]
    batches = []
    for gtype, kind in KINDS.items():
        sel = ids[types == gtype]
        if sel.size == 0:
            continue
        size = np.asarray(model.geom_size[sel], dtype=float)
        n = sel.size
        half = np.zeros((n, 3))
        radii = np.zeros(n)
        lengths = np.zeros(n)
        if kind in ("boxes", "ellipsoids"):
            half = size[:, :3].copy()
        elif kind == "spheres":
            half = np.repeat(size[:, :1], 3, axis=1)
        elif kind in ("capsules", "cylinders"):
            radii, lengths = size[:, 0].copy(), 2.0 * size[:, 1]
        else:  # planes
            xy = np.where(size[:, :2] > 0, size[:, :2], INFINITE_PLANE_HALF_M)
            half = np.column_stack([xy, np.full(n, PLANE_HALF_THICKNESS_M)])
        batches.append(GeomBatch(kind, sel, half, radii, lengths, geom_colors(model, sel)))
    return batches, skipped


def instance_poses(
    batch: GeomBatch, xpos: np.ndarray, xmat: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rerun instance translations (..., N, 3), m, and quaternions (..., N, 4) of ``batch``.

    ``xpos`` (..., N, 3) and ``xmat`` (..., N, 9) are the batch's geoms' world poses
    (``data.geom_xpos[batch.ids]``, ``data.geom_xmat[batch.ids]``), optionally stacked over
    frames. Capsules move to their lower cap centre, planes half a thickness down (see the
    module docstring); every other kind is centred on the geom frame.
    """
    xpos = np.asarray(xpos, dtype=float)
    xmat = np.asarray(xmat, dtype=float)
    z_axis = xmat[..., [2, 5, 8]]  # third column of the row-major matrix: the geom's z
    if batch.kind == "capsules":
        xpos = xpos - z_axis * (batch.lengths / 2)[:, None]
    elif batch.kind == "planes":
        xpos = xpos - z_axis * PLANE_HALF_THICKNESS_M
    return xpos, quat_xyzw(xmat)
