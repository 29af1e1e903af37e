"""Online balance of the gait engine: contact-force distribution at the actual contacts and
foot placement by the capture point.

Both run at the control rate on the live ``MjData`` (kinematics of the last physics step):

- :func:`touching_spheres` lists the foot contact spheres that touch the terrain now (and
  those of a planned-stance foot within ``gap_m`` of it), with the contact point at the
  sphere's bottom and the surface normal (from the terrain to the sphere's centre);
- :func:`distribute_root_wrench` finds non-negative contact forces inside linearised friction
  cones at those points whose generalized force on the free joint best matches a wanted root
  wrench (the plan's inertia and gravity plus the balance correction); since every force
  pushes at a sphere of the foot's sole, the centre of pressure stays inside each foot's
  sphere polygon. What no admissible force can supply is the residual. The joint torques
  that make the legs transmit those forces are ``-J_joints^T f``;
- :func:`capture_point_error` and :func:`leg_offset` move the swing foot's landing target by
  the capture-point error of the pelvis (Raibert / capture-point stepping) and turn a wanted
  foot displacement relative to the pelvis into joint offsets of that leg (damped least
  squares on the live leg Jacobian, the foot's orientation kept).

Frames and units: world frame of :mod:`exosim.conventions` (x forward, z up), N, m, s. Root
generalized force in MuJoCo's convention: force N (world), then torque N m (pelvis frame).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from exosim.gait.dynamics import N_EDGES, distribute, friction_pyramid

import mujoco
import numpy as np
from numpy.linalg import _umath_linalg


@dataclass(frozen=True, eq=False)
class Contacts:
    """Foot contact points now: ``points`` (P, 3) m world (sphere bottoms), ``normals`` (P, 3)
    unit, from the terrain into the foot; ``side`` (P,) 0 left / 1 right; ``body`` (P,) foot
    body ids."""

    points: np.ndarray
    normals: np.ndarray
    side: np.ndarray
    body: np.ndarray

    def __len__(self) -> int:
        return len(self.side)


def touching_spheres(model, data, adr, route, planned: np.ndarray, gap_m: float) -> Contacts:
    """Spheres of both feet in contact now, plus planned-stance (``planned[k]``) spheres whose
    bottom is within ``gap_m`` of the surface below them (they are about to touch)."""
    r = adr.sphere_radius
    geoms = adr.sphere_geoms
    touching = set()
    for i in range(data.ncon):
        c = data.contact[i]
        touching.add(int(c.geom1))
        touching.add(int(c.geom2))
    pts, nrm, side, body = [], [], [], []
    for k in range(geoms.shape[0]):
        for g in geoms[k]:
            c = data.geom_xpos[g]
            if int(g) not in touching:
                if not planned[k]:
                    continue
                if c[2] - r - float(route.height_at(float(c[0]))) > gap_m:
                    continue
            n = route.normal_at(float(c[0]))
            pts.append(c - r * n)
            nrm.append(n)
            side.append(k)
            body.append(adr.foot_body[k])
    if not pts:
        z = np.zeros((0, 3))
        return Contacts(z, z, np.zeros(0, int), np.zeros(0, int))
    return Contacts(np.array(pts), np.array(nrm), np.array(side), np.array(body))


@dataclass(frozen=True, eq=False)
class Distribution:
    """Result of :func:`distribute_root_wrench`: ``forces`` (P, 3) N world on the feet,
    ``grf`` (2, 3) per foot, ``joint_torque`` (J,) N m the joints need to transmit them
    (``-J_joints^T f``), ``residual`` (6,) root generalized force no contact could supply."""

    forces: np.ndarray
    grf: np.ndarray
    joint_torque: np.ndarray
    residual: np.ndarray


def distribute_root_wrench(
    model,
    data,
    adr,
    contacts: Contacts,
    wanted: np.ndarray,
    foot_weight: np.ndarray,
    row_weight: np.ndarray,
    mu: float,
    force_scale: float,
    reg: float,
    jac_buf: np.ndarray | None = None,
) -> Distribution:
    """Contact forces at ``contacts`` that supply the root generalized force ``wanted`` (6,).

    ``foot_weight`` (2,) in (0, 1]: how readily each foot takes load (its planned share; a
    small weight makes its forces expensive). ``row_weight`` (6,): residual weights (force
    rows 1, torque rows ~2/height). ``force_scale`` N: the force per edge that costs as much
    as 1 N of residual times sqrt(1 / reg).
    """
    nj = len(adr.joint_dof)
    P = len(contacts)
    if P == 0:
        return Distribution(np.zeros((0, 3)), np.zeros((2, 3)), np.zeros(nj), wanted.copy())
    nv = model.nv
    jac = np.zeros((P, 3, nv)) if jac_buf is None or jac_buf.shape[0] < P else jac_buf[:P]
    for p in range(P):
        mujoco.mj_jac(model, data, jac[p], None, contacts.points[p], int(contacts.body[p]))
    rd = adr.root_dof
    E = np.array([friction_pyramid(n, mu) for n in contacts.normals])  # (P, E, 3)
    Jr = jac[:, :, rd : rd + 6]  # (P, 3, 6)
    cols = np.einsum("pkr,pek->rpe", Jr, E).reshape(6, P * N_EDGES)
    w = np.maximum(foot_weight[contacts.side], 1e-3)
    cw = np.repeat(1.0 / w, N_EDGES) / force_scale
    beta, res = distribute(cols, wanted, cw, row_weight, reg)
    f = np.einsum("pe,pek->pk", beta.reshape(P, N_EDGES), E)
    Jj = jac[:, :, adr.joint_dof]  # (P, 3, J)
    tau = -np.einsum("pkj,pk->j", Jj, f)
    grf = np.zeros((2, 3))
    np.add.at(grf, contacts.side, f)
    return Distribution(f, grf, tau, res)


def capture_point_error(e_pos: np.ndarray, e_vel: np.ndarray, omega0: float) -> np.ndarray:
    """Capture-point error, m: ``e_pos + e_vel / omega0`` (actual minus reference, any frame).

    ``omega0 = sqrt(g / z0)`` rad/s of the linear inverted pendulum of height z0. Stepping
    this far beyond the planned foothold brings a pendulum with this error back to rest
    relative to the plan (Pratt et al. 2006).
    """
    return np.asarray(e_pos, float) + np.asarray(e_vel, float) / omega0


def leg_offset(
    model,
    data,
    foot_body: int,
    leg_dofs: np.ndarray,
    delta_world: np.ndarray,
    damping: float = 1e-3,
    jac_buf: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Joint offsets, rad, of the leg's dofs ``leg_dofs`` (hip flex/add/rot, knee, ankle
    flex/inv) that move the foot by ``delta_world`` (3,) m relative to the pelvis and keep
    its orientation: damped least squares on the foot body's live Jacobian (relative to the
    pelvis, since only the leg's own dofs enter). ``jac_buf``: two (3, nv) arrays to reuse
    (a per-tick caller saves the allocations; MuJoCo overwrites them whole)."""
    if jac_buf is None:
        jac_buf = (np.zeros((3, model.nv)), np.zeros((3, model.nv)))
    jp, jr = jac_buf
    mujoco.mj_jacBody(model, data, jp, jr, int(foot_body))
    n = len(leg_dofs)
    A = np.empty((6, n))  # (6, n)
    A[:3] = jp[:, leg_dofs]
    A[3:] = jr[:, leg_dofs]
    b = np.zeros(6)
    b[:3] = delta_world
    return _solve(A.T @ A + damping * _eye(n), A.T @ b)


def _solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` for one square ``a`` and vector ``b``: numpy's own LAPACK
    gufunc without the wrapper's type dispatch (which cost more than the 6 x 6 solve, twice
    per control tick). ``a`` here is damped, so never singular."""
    return _umath_linalg.solve1(a, b, signature="dd->d")


@functools.cache
def _eye(n: int) -> np.ndarray:
    out = np.eye(n)
    out.setflags(write=False)
    return out


def cross3(a, b) -> np.ndarray:
    """``np.cross`` of two 3-vectors (the same products and differences, so the same floats)
    without its dispatch, which cost 100 us per call in a 2 ms control tick."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def clip_norm(x: np.ndarray, limit: float) -> np.ndarray:
    """``x`` scaled down to norm ``limit`` if it is longer (unchanged otherwise)."""
    nrm = math.sqrt(float(x @ x))  # np.linalg.norm's own arithmetic, without its overhead
    return x if nrm <= limit or nrm == 0 else x * (limit / nrm)


def lipm_omega(height_m: float, g: float = 9.81) -> float:
    """Natural frequency sqrt(g / z0), rad/s, of an inverted pendulum of height ``height_m``."""
    if not height_m > 0:
        raise ValueError(f"pendulum height must be > 0 m, got {height_m!r}")
    return math.sqrt(g / height_m)
