"""Inverse dynamics of the reference motion with the contact forces distributed over the feet.

For each reference sample (computed once, before the run, at the control rate) we find the
generalized forces the motion needs (MuJoCo ``mj_inverse`` on a scratch copy of the world's
model with contacts and equality constraints switched off: M qacc + c - passive), then the
forces the stance feet must push on the ground with to supply the six root (pelvis free
joint) components, and finally the joint torques that remain for the person's muscles:

    qfrc_inverse = tau_joints + J_c^T f + J_cuff^T lambda + r_root

- ``f``: a force at the bottom of every contact sphere of a stance foot that touches the
  surface (<= 4 per foot), inside a linearised friction cone (``mu``, ``N_EDGES`` edges;
  the normal force is >= 0, so the centre of pressure stays inside the sphere polygon);
- ``lambda``: the exo cuffs' forces, which carry the exo links' load (their joints are not
  actuated when the exo is transparent);
- ``r_root``: what no admissible contact force can supply, the residual wrench the plan
  needs. It is minimised with a heavy weight (a non-negative least squares per sample).

Frames and units: generalized forces in MuJoCo's convention (root: force N in the world
frame, then torque N m in the pelvis frame; hinges N m, + along the joint axis, i.e. the
signs of :mod:`exosim.conventions`); contact forces N, world frame, acting on the foot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.humanoid import foot_contact_geom_names, qualified

import mujoco
import numpy as np
from numpy.linalg import _umath_linalg
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import nnls

try:  # the solver behind scipy.optimize.nnls (see _nnls); the public one if it moved
    from scipy.optimize._slsqplib import nnls as _NNLS
except ImportError:  # pragma: no cover
    _NNLS = None

MU = 0.8  # friction coefficient used for planning (the model's is 1.0: margin against slip)
N_EDGES = 4  # edges of the linearised friction cone
CONTACT_GAP_M = 0.006  # a planned sphere counts as touching within this gap
REG = 1e-3  # weight of the force-norm regularisation against the residual (dimensionless)
SHARE_RAMP_S = 0.06  # a foot's load share ramps over this after contact / before toe off
SMOOTH_S = 0.015  # sd of the Gaussian smoothing of reference velocities/accelerations, s
FINE_DT_S = 0.0025  # grid the reference is smoothed on, s
FF_BLOCK = 256  # reference samples per block of the feed-forward's batched work
JOINT_RATE_MAX_RAD_S = 10.0  # faster reference joint motion is a defect (human swing knee ~8):
# limited (zero-phase) before the inverse dynamics, so the plan stays one feasible motion


@dataclass(frozen=True)
class Addresses:
    """qpos/dof addresses of everything the reference sets (resolved once from a model)."""

    root_qpos: int
    root_dof: int
    joint_qpos: np.ndarray  # (J,) human hinges in conventions order
    joint_dof: np.ndarray  # (J,)
    exo_qpos: np.ndarray  # (E,) exo_hip_l, exo_abd_l, exo_hip_r, exo_abd_r (empty: no exo)
    exo_dof: np.ndarray
    foot_body: tuple[int, int]  # [left, right]
    sphere_geoms: np.ndarray  # (2, S) geom ids [side, humanoid.FOOT_CONTACTS order]
    sphere_radius: float
    cuff_sites: np.ndarray  # (E//2, 2) site ids [link site, thigh site] per side
    cuff_bodies: np.ndarray  # (E//2, 2) body ids of those sites
    pelvis: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel, handles) -> Addresses:
        names = cv.human_joint_names()
        J = mujoco.mjtObj.mjOBJ_JOINT

        def jid(name: str) -> int:
            i = mujoco.mj_name2id(model, J, qualified(name))
            if i < 0:
                raise KeyError(f"compiled model has no joint {qualified(name)!r}")
            return int(i)

        eq, ed, sites = [], [], []
        if handles.exo_motor:
            for s in cv.SIDES:
                for base in (cv.EXO_HIP, cv.EXO_ABD):
                    j = jid(cv.sided(base, s))
                    eq.append(int(model.jnt_qposadr[j]))
                    ed.append(int(model.jnt_dofadr[j]))
                eq_id = handles.cuff_eq[s]
                obj1, obj2 = int(model.eq_obj1id[eq_id]), int(model.eq_obj2id[eq_id])
                sites.append((obj1, obj2))
        sites_a = np.array(sites, dtype=int).reshape(-1, 2)
        spheres = np.array(
            [
                [
                    mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, qualified(g))
                    for g in foot_contact_geom_names(s)
                ]
                for s in cv.SIDES
            ]
        )
        return cls(
            root_qpos=handles.root_qpos,
            root_dof=handles.root_dof,
            joint_qpos=np.array([handles.joint_qpos[n] for n in names]),
            joint_dof=np.array([handles.joint_dof[n] for n in names]),
            exo_qpos=np.array(eq, dtype=int),
            exo_dof=np.array(ed, dtype=int),
            foot_body=(handles.foot["left"], handles.foot["right"]),
            sphere_geoms=spheres,
            sphere_radius=float(model.geom_size[spheres[0, 0], 0]),
            cuff_sites=sites_a,
            cuff_bodies=np.array(
                [[model.site_bodyid[a], model.site_bodyid[b]] for a, b in sites_a], dtype=int
            ).reshape(-1, 2),  # fmt: skip
            pelvis=handles.pelvis,
        )


# --- pure helpers ------------------------------------------------------------
def friction_pyramid(normal: np.ndarray, mu: float = MU, n_edges: int = N_EDGES) -> np.ndarray:
    """(n_edges, 3) edge directions n + mu t_k of a linearised friction cone about ``normal``.

    Any non-negative combination of the edges is a force inside the cone |f_t| <= mu f_n
    (the pyramid is inscribed in the cone).
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.array([0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(a, n)
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    mu_in = mu * math.cos(math.pi / n_edges)  # inscribed: the edge midpoints on the cone
    ang = 2 * math.pi * np.arange(n_edges) / n_edges
    edges = n + mu_in * (np.cos(ang)[:, None] * t1 + np.sin(ang)[:, None] * t2) / math.cos(
        math.pi / n_edges
    )
    return edges


def euler_quat_to_root_vel(quat_wxyz: np.ndarray, angvel_world: np.ndarray) -> np.ndarray:
    """Free-joint angular velocity (pelvis frame, rad/s) from a world-frame angular velocity."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, float))
    return R.reshape(3, 3).T @ angvel_world


def distribute(
    A: np.ndarray, b: np.ndarray, col_weight: np.ndarray, row_weight: np.ndarray, reg: float = REG
) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative cone coefficients ``beta`` with ``A beta ~= b``; returns (beta, b - A beta).

    Minimises ``|row_weight * (A beta - b)|^2 + reg * |col_weight * beta|^2`` over beta >= 0:
    the residual is heavily penalised, large forces (weighted per column) mildly.
    """
    nr, nc = A.shape
    if nc == 0:
        return np.zeros(0), b.copy()
    # [row_weight A; sqrt(reg) diag(col_weight)] and [row_weight b; 0], written in place
    # (np.vstack / np.diag cost more than the values; the floats are the same)
    M = np.zeros((nr + nc, nc))
    np.multiply(row_weight[:, None], A, out=M[:nr])
    M.reshape(-1)[nr * nc :: nc + 1] = math.sqrt(reg) * col_weight
    y = np.zeros(nr + nc)
    np.multiply(row_weight, b, out=y[:nr])
    beta = _nnls(M, y, 50 * nc)
    return beta, b - A @ beta


def _nnls(M: np.ndarray, y: np.ndarray, maxiter: int) -> np.ndarray:
    """``scipy.optimize.nnls(M, y, maxiter=maxiter)[0]``, calling scipy's solver directly:
    ``M`` and ``y`` are built here (float64, C order), so of the wrapper's work only the
    finiteness check is kept (the wrapper cost a third as much as the solve; it runs for
    every reference sample four times, and every control tick)."""
    if _NNLS is None:
        return nnls(M, y, maxiter=maxiter)[0]
    if not (np.isfinite(M).all() and np.isfinite(y).all()):
        raise ValueError("nnls: the contact system holds infs or NaNs")
    x, _, info = _NNLS(M, y, maxiter)
    if info == 3:
        raise RuntimeError("nnls: maximum number of iterations reached")
    return x


def rate_limit(x: np.ndarray, dt: float, rate: float) -> np.ndarray:
    """``x`` (N, ...) sampled every ``dt`` s with every step limited to ``rate * dt``.

    Zero-phase: the mean of a forward and a backward rate-limited pass, so a motion within
    the limit is returned unchanged and a spike is cut symmetrically about its time (the
    mean of two signals within the limit is within it too).
    """
    x = np.asarray(x, float)
    if not (rate > 0 and dt > 0):
        raise ValueError(f"rate and dt must be > 0, got rate={rate!r}, dt={dt!r}")
    step = rate * dt

    def one_pass(a):
        out = a.copy()
        rows = out.reshape(len(out), -1)  # a view: 1-D signals as one column
        prev = rows[0]
        for row in rows[1:]:  # clip to [prev - step, prev + step], in place (np.clip's
            np.maximum(row, prev - step, out=row)  # Python wrapper costs more per row)
            np.minimum(row, prev + step, out=row)
            prev = row
        return out

    return 0.5 * (one_pass(x) + one_pass(x[::-1])[::-1])


def load_share(t, t_on, t_off, ramp: float = SHARE_RAMP_S):
    """Smooth 0..1 weight of a stance foot: rises after contact ``t_on``, falls to toe off
    ``t_off`` (inf: never), s. Elementwise: floats or arrays that broadcast."""
    t, t_on, t_off = (np.asarray(x, float) for x in (t, t_on, t_off))
    u = np.clip((t - t_on) / ramp, 0.0, 1.0)
    fin = np.isfinite(t_off)
    v = np.where(fin, np.clip((np.where(fin, t_off, 0.0) - t) / ramp, 0.0, 1.0), 1.0)
    w = np.maximum(u * u * (3 - 2 * u) * (v * v * (3 - 2 * v)), 0.0)
    return float(w) if w.ndim == 0 else w


# --- the reference as MuJoCo states ------------------------------------------------
def reference_states(
    adr: Addresses,
    model: mujoco.MjModel,
    ref,
    ts: np.ndarray,
    smooth_s: float = SMOOTH_S,
    rate_max: float = JOINT_RATE_MAX_RAD_S,
):
    """(qpos (N, nq), qvel (N, nv), qacc (N, nv), samples) of the reference at times ``ts``.

    Joint angles are rate-limited at ``rate_max`` rad/s (:func:`rate_limit`, zero-phase;
    motion within the limit is unchanged), joint rates and accelerations are their
    derivatives; velocities and accelerations are Gaussian-smoothed over ``smooth_s``
    seconds (sd): the reference's accelerations have short spikes that no muscle would
    produce and that the joint servos need not anticipate. The exo joints follow
    the thigh (exo_hip = hip_flex, exo_abd = -hip_add: coaxial hinges, opposite abduction
    sign conventions).
    """
    ts = np.asarray(ts, float)
    h = FINE_DT_S
    pad = 4 * smooth_s + h
    fine = np.arange(ts[0] - pad, ts[-1] + pad + h, h)
    F = ref.sample_many(fine)
    sig = smooth_s / h

    def smooth(x):
        return gaussian_filter1d(x, sig, axis=0, mode="nearest") if sig > 0 else x

    def at(x):
        return np.stack([np.interp(ts, fine, x[:, j]) for j in range(x.shape[1])], axis=1)

    S = ref.sample_many(ts)
    q_fine = rate_limit(F.q, h, rate_max)
    qd_fine = np.gradient(q_fine, h, axis=0)
    qd_s = smooth(qd_fine)
    q_ts = at(q_fine)
    qd, qdd = at(qd_s), at(np.gradient(qd_s, h, axis=0))
    pv, pa = at(smooth(F.pelvis_vel)), at(smooth(F.pelvis_acc))
    w = smooth(F.pelvis_angvel)
    alpha = at(np.gradient(w, h, axis=0))
    w = at(w)
    n = len(ts)
    qpos = np.tile(model.qpos0, (n, 1))
    qvel = np.zeros((n, model.nv))
    qacc = np.zeros((n, model.nv))
    r, rd = adr.root_qpos, adr.root_dof
    qpos[:, r : r + 3] = S.pelvis_pos
    qpos[:, r + 3 : r + 7] = S.pelvis_quat
    qvel[:, rd : rd + 3] = pv
    qacc[:, rd : rd + 3] = pa
    for i in range(n):
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, S.pelvis_quat[i])
        Rt = R.reshape(3, 3).T
        qvel[i, rd + 3 : rd + 6] = Rt @ w[i]
        qacc[i, rd + 3 : rd + 6] = Rt @ alpha[i]
    qpos[:, adr.joint_qpos] = q_ts
    qvel[:, adr.joint_dof] = qd
    qacc[:, adr.joint_dof] = qdd
    if len(adr.exo_qpos):
        names = cv.human_joint_names()
        for k, s in enumerate(cv.SIDES):
            jf, ja = names.index(cv.sided("hip_flex", s)), names.index(cv.sided("hip_add", s))
            for src, x, a in ((q_ts, qpos, adr.exo_qpos), (qd, qvel, adr.exo_dof),
                              (qdd, qacc, adr.exo_dof)):  # fmt: skip
                x[:, a[2 * k]] = src[:, jf]
                x[:, a[2 * k + 1]] = -src[:, ja]
    return qpos, qvel, qacc, S


@dataclass(frozen=True, eq=False)
class FeedForward:
    """Inverse dynamics of the reference at times ``t`` (s), (N,) leading dimension.

    ``tau``: (N, J) human joint torques, N m, conventions order and signs. ``grf``: (N, 2, 3)
    planned ground reaction force on each foot [left, right], N, world. ``residual``: (N, 6)
    root generalized force no admissible contact could supply (force N world, torque N m
    pelvis frame). ``qfrc_root``: (N, 6) what the root needed in all. ``qfrc_joints``: (N, J)
    what the human joints needed before any contact force (the exo cuffs' share removed):
    the online distribution adds ``-J_joints^T f`` of the forces it finds. ``n_contacts``:
    (N, 2) spheres per foot that were allowed to push. ``share``: (N, 2) planned load share of
    each foot (0 in swing, ramps in after contact and out before toe off). ``gain``: (N, J, 6)
    joint-torque change per unit extra root generalized force supplied through the planned
    stance contacts (min-norm, no unilateral limits; zero in flight).
    """

    t: np.ndarray
    tau: np.ndarray
    grf: np.ndarray
    residual: np.ndarray
    qfrc_root: np.ndarray
    qfrc_joints: np.ndarray
    n_contacts: np.ndarray
    share: np.ndarray
    gain: np.ndarray


def feedforward(model: mujoco.MjModel, adr: Addresses, ref, route, ts: np.ndarray,
                mu: float = MU, body_height_m: float = 1.75,
                rate_max: float = JOINT_RATE_MAX_RAD_S, states=None,
                residual_only: bool = False) -> FeedForward:  # fmt: skip
    """:class:`FeedForward` of reference ``ref`` over ``route`` at times ``ts`` (s); joint
    rates limited at ``rate_max`` rad/s (:func:`reference_states`), or of ``states``
    (qpos, qvel, qacc, samples) if given (e.g. from :func:`dynamic_filter`).

    ``residual_only``: fill only ``residual`` and ``q_root`` (the rest stays zero) - all that
    :func:`dynamic_filter` reads, for its intermediate passes."""
    m = _scratch_model(model)
    d = mujoco.MjData(m)
    if states is None:
        states = reference_states(adr, m, ref, ts, rate_max=rate_max)
    qpos, qvel, qacc, S = states
    n = len(ts)
    nj = len(adr.joint_dof)
    rd = adr.root_dof
    root = np.arange(rd, rd + 6)
    row_w = np.array([1.0, 1.0, 1.0, 2.0 / body_height_m, 2.0 / body_height_m, 2.0 / body_height_m])
    tau = np.zeros((n, nj))
    grf = np.zeros((n, 2, 3))
    resid = np.zeros((n, 6))
    qroot = np.zeros((n, 6))
    ncon = np.zeros((n, 2), dtype=int)
    qjoint = np.zeros((n, nj))
    shares = np.zeros((n, 2))
    gain = np.zeros((n, nj, 6))
    r = adr.sphere_radius
    plan = ref.plan
    steps = {s: plan.of_side(s) for s in cv.SIDES}
    # per side: the footsteps sorted by contact time, for the latest-contact lookup per tick
    order = {s: sorted(steps[s], key=lambda f: f.t_contact) for s in cv.SIDES}
    t_on = {s: [f.t_contact for f in order[s]] for s in cv.SIDES}
    # Terrain under every foot sphere of every tick in one vectorised lookup per quantity:
    # per-tick calls cost ~0.2 ms each in Python overhead, a third of the whole pass.
    sph = np.asarray(adr.sphere_geoms)  # (2, S)
    c_xyz = np.empty((n,) + sph.shape + (3,))
    for i in range(n):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(m, d)
        c_xyz[i] = d.geom_xpos[sph]
    cx = c_xyz[..., 0].ravel()
    ground_all = route.height_at(cx).reshape(c_xyz.shape[:-1])
    nrm_sph = route.normal_at(cx).reshape(c_xyz.shape)
    pt_all = c_xyz - r * nrm_sph  # the contact point of each sphere on its surface
    nrm_pt = route.normal_at(pt_all[..., 0].ravel()).reshape(c_xyz.shape)
    # one friction pyramid per distinct surface normal (a route has a handful)
    flat = np.ascontiguousarray(nrm_pt.reshape(-1, 3))
    _, first, cone_of = np.unique(flat.view(np.dtype((np.void, 24))).ravel(),
                                  return_index=True, return_inverse=True)  # fmt: skip
    normals = flat[first]  # (byte-wise unique rows: one sort, not np.unique's lexsort)
    cone_table = np.array([friction_pyramid(nrm, mu) for nrm in normals])  # (U, E, 3)
    cone_of = cone_of.reshape(c_xyz.shape[:-1])  # (N, 2, S)
    # The per-sample work keeps Python small (it runs 4 x per simulated second in the set-up):
    # per block of samples, first MuJoCo's calls (inverse dynamics, cuff and contact
    # Jacobians), then the exo cuffs' least squares in one batched LAPACK call, then the
    # contact distribution; buffers are allocated once, the touching spheres found for all
    # samples at once, and only the root rows of the contact map are built where only the
    # residual is wanted. Every float is the one the plain per-sample code gives (tested).
    touching = (c_xyz[..., 2] - r - ground_all < CONTACT_GAP_M) & np.asarray(S.contact, bool)[
        ..., None
    ]  # (N, 2, S): spheres of planned-stance feet that touch the surface
    n_sph = sph.shape[1]
    K = len(adr.cuff_sites)
    exo_dof, jdof = adr.exo_dof, adr.joint_dof
    cuffs = [(int(a), int(b)) for a, b in adr.cuff_sites]
    ja, jb = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    B = min(n, FF_BLOCK)
    QF = np.zeros((B, m.nv))
    JEQ = np.zeros((B, 3 * K, m.nv))  # per cuff: force on the link site, minus on the thigh site
    JC = np.zeros((B, 2 * n_sph, 3, m.nv))  # contact Jacobians of the touching spheres
    feet = [int(b) for b in adr.foot_body]
    rows = slice(rd, rd + 6) if residual_only else slice(None)  # rows of the contact map built
    cw_scale = 9.81 * 70.0 / 8
    shares[:] = _load_shares(ts, order, t_on) * S.contact
    flat_touch = [np.flatnonzero(x) for x in touching.reshape(n, -1)]
    for i0 in range(0, n, B):
        i1 = min(n, i0 + B)
        for i in range(i0, i1):
            b_ = i - i0
            d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
            mujoco.mj_inverse(m, d)
            QF[b_] = d.qfrc_inverse
            for k, (a, b) in enumerate(cuffs):
                mujoco.mj_jacSite(m, d, ja, None, a)
                mujoco.mj_jacSite(m, d, jb, None, b)
                np.subtract(ja, jb, out=JEQ[b_, 3 * k : 3 * k + 3])
            for p, c in enumerate(flat_touch[i]):
                k, j_s = divmod(int(c), n_sph)
                mujoco.mj_jac(m, d, JC[b_, p], None, pt_all[i, k, j_s], feet[k])
        if K:  # exo cuffs carry the exo links' generalized force (their motors give none)
            lam = _lstsq_stack(
                JEQ[: i1 - i0][:, :, exo_dof].transpose(0, 2, 1), QF[: i1 - i0, exo_dof]
            )
        for i in range(i0, i1):
            b_ = i - i0
            qf = QF[b_] - JEQ[b_].T @ lam[b_] if K else QF[b_].copy()
            qjoint[i] = qf[jdof]
            idx = flat_touch[i]
            b = qf[root]
            qroot[i] = b
            P = len(idx)
            if not P:
                tau[i], resid[i] = qf[jdof], b
                continue
            side_of = idx // n_sph
            share = np.maximum(shares[i, side_of], 0.02)
            cone_ix = cone_of[i].reshape(-1)[idx]
            J = JC[b_, :P]  # (P, 3, nv)
            E = cone_table[cone_ix]  # (P, E, 3)
            # column c: generalized force of edge e of point p
            cols = np.matmul(J[:, :, rows].transpose(0, 2, 1), E.transpose(0, 2, 1))
            cols = cols.transpose(1, 0, 2).reshape(cols.shape[1], P * N_EDGES)
            cw = np.repeat(1.0 / share, N_EDGES) / cw_scale
            beta, res = distribute(cols if residual_only else cols[root], b, cw, row_w)
            resid[i] = res
            if residual_only:  # the dynamic filter's passes need only the residual
                continue
            fk = beta.reshape(P, N_EDGES)
            forces = np.einsum("pe,pej->pj", fk, E)
            for p, k in enumerate(side_of.tolist()):
                grf[i, k] += forces[p]
                ncon[i, k] += 1
            tau[i] = qf[jdof] - (cols[jdof] @ beta)
            # balance feedback map: extra root force W supplied by min-norm contact forces
            Jr = np.concatenate([J[p][:, root] for p in range(P)], axis=0)  # (3P, 6)
            Jj = np.concatenate([J[p][:, jdof] for p in range(P)], axis=0)
            wts = np.repeat(share, 3)
            # f = W_s Jr (Jr^T W_s Jr)^-1 W ; tau change = -Jj^T f
            Ms = Jr.T @ (wts[:, None] * Jr) + 1e-6 * np.eye(6)
            gain[i] = -Jj.T @ ((wts[:, None] * Jr) @ np.linalg.inv(Ms))
    return FeedForward(ts.copy(), tau, grf, resid, qroot, qjoint, ncon, shares, gain)


def _load_shares(ts: np.ndarray, order: dict, t_on: dict) -> np.ndarray:
    """(N, 2) :func:`load_share` of each side's latest footstep in contact at each time
    ``ts`` (1 before the first)."""
    out = np.ones((len(ts), 2))
    for k, s in enumerate(cv.SIDES):
        if not order[s]:
            continue
        j = np.searchsorted(np.asarray(t_on[s]), ts, side="right") - 1
        jj = np.maximum(j, 0)
        on = np.array([-1.0 if f.standing else f.t_contact for f in order[s]])[jj]
        off = np.array([f.t_toe_off for f in order[s]])[jj]
        out[:, k] = np.where(j >= 0, load_share(ts, on, off), 1.0)
    return out


def _lstsq_stack(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimum-norm least-squares solutions x[i] of a[i] x = b[i] for a stack (N, M, K), (N, M):
    ``np.linalg.lstsq(a[i], b[i], rcond=None)[0]`` for every i, in one call of numpy's own
    LAPACK gufunc (``np.linalg.lstsq`` takes one matrix at a time, and its Python wrapper
    costs more than the 4 x 6 solve)."""
    m_, k_ = a.shape[-2:]
    rcond = np.finfo(np.float64).eps * max(m_, k_)
    with np.errstate(invalid="raise", over="ignore", divide="ignore", under="ignore"):
        x = _umath_linalg.lstsq(a, b[..., None], rcond, signature="ddd->ddid")[0]
    return x[..., 0]


def _scratch_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` without contacts and equality constraints (for mj_inverse)."""
    import copy

    m = copy.copy(model)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(
        mujoco.mjtDisableBit.mjDSBL_EQUALITY
    )
    return m


# --- dynamic filter: make the planned motion one the feet can carry ------------------------------
FILTER_CUTOFF_RAD_S = 2.0  # pelvis shifts slower than this are suppressed (no drift), rad/s
FILTER_ITERATIONS = 3
FILTER_SHIFT_MAX_M = 0.08  # |total pelvis shift| per axis is softly limited to this, m


def shift_profile(
    accel: np.ndarray, dt: float, cutoff_rad_s: float = FILTER_CUTOFF_RAD_S, pin_s: float = 0.3
):
    """(N,) position shift ``d`` (m) whose second difference follows ``accel`` (N,) m/s^2,
    without drift: minimises ``|D2 d - accel|^2 + w_c^4 |d|^2`` (``w_c`` = ``cutoff_rad_s``),
    i.e. ``d ~ accel / (-w^2)`` for components faster than ``w_c`` and ~0 below it. The
    first and last ``pin_s`` seconds are held at ~0 (quiet standing stays where it is)."""
    from scipy.sparse import diags
    from scipy.sparse.linalg import spsolve

    n = len(accel)
    if n < 3:
        return np.zeros(n)
    D2 = diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n)) / dt**2
    pen = np.full(n, cutoff_rad_s**4)
    k = min(int(round(pin_s / dt)), n // 2)
    if k:
        pen[:k] = pen[n - k :] = 1e6 / dt**4
    A = (D2.T @ D2 + diags(pen)).tocsc()
    b = D2.T @ np.asarray(accel, float)[1:-1]
    return spsolve(A, b)


def dynamic_filter(model, adr: Addresses, states, ff: FeedForward, dt: float, prior=None):
    """States whose pelvis moves by the shift that removes the plan's residual force.

    The residual root force ``r`` (N, world) of ``ff`` is what no contact could supply: the
    motion asks the body to accelerate where the feet cannot push it. Accelerating the pelvis
    by ``-r / m`` less removes that demand; :func:`shift_profile` turns it into a bounded
    shift (m, world), and the legs absorb it with damped least squares on each foot's
    Jacobian (position and orientation kept), so the feet stay on their footholds and swing
    paths (the joint change Gaussian-smoothed over ``SMOOTH_S``). Velocities and
    accelerations follow by central differences. ``prior`` (N, 3): the shift earlier passes
    applied; the total is softly limited to ``FILTER_SHIFT_MAX_M`` (tanh) so that the legs'
    linearised correction stays accurate and the thigh patterns stay the reference's.
    Returns new (qpos, qvel, qacc, samples, this pass's shift (N, 3) m).
    """
    qpos, qvel, qacc, S = (np.array(x, copy=True) if i < 3 else x for i, x in enumerate(states))
    mass = float(model.body_mass.sum())
    shift = np.zeros((len(qpos), 3))
    for ax in range(2):  # horizontal only: a vertical shift meets the straight stance knee
        shift[:, ax] = shift_profile(-ff.residual[:, ax] / mass, dt)
    prior = np.zeros_like(shift) if prior is None else np.asarray(prior, float)
    lim = FILTER_SHIFT_MAX_M
    shift = lim * np.tanh((prior + shift) / lim) - prior
    d = mujoco.MjData(model)
    r, rd = adr.root_qpos, adr.root_dof
    names = cv.human_joint_names()
    leg = [[names.index(cv.sided(j, s)) for j in ("hip_flex", "hip_add", "hip_rot", "knee",
            "ankle_flex", "ankle_inv")] for s in cv.SIDES]  # fmt: skip
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    nj = len(adr.joint_dof)
    n = len(qpos)
    corr = np.zeros((n, nj))  # joint change, rad
    # per sample and leg: A = the foot's [position; orientation] Jacobian over the leg's
    # joints; the damped least-squares systems are solved in one batched LAPACK call
    AtA = np.zeros((n, 2, 6, 6))
    Atb = np.zeros((n, 2, 6))
    A = np.zeros((6, 6))
    b = np.zeros(6)
    dofs = [adr.joint_dof[leg[k]] for k in range(2)]
    eye = 1e-3 * np.eye(6)
    for i in range(n):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        np.negative(shift[i], out=b[:3])
        for k in range(2):
            mujoco.mj_jacBody(model, d, jp, jr, int(adr.foot_body[k]))
            A[:3], A[3:] = jp[:, dofs[k]], jr[:, dofs[k]]
            AtA[i, k] = A.T @ A + eye
            Atb[i, k] = A.T @ b
    sol = np.linalg.solve(AtA, Atb[..., None])[..., 0]
    for k in range(2):
        corr[:, leg[k]] = sol[:, k]
    qpos[:, r : r + 3] += shift
    corr = gaussian_filter1d(corr, SMOOTH_S / dt, axis=0, mode="nearest")
    qpos[:, adr.joint_qpos] += corr
    for x, y in ((shift, (rd, rd + 3)), (corr, None)):
        v = np.gradient(x, dt, axis=0)
        a = np.gradient(v, dt, axis=0)
        if y is None:
            qvel[:, adr.joint_dof] += v
            qacc[:, adr.joint_dof] += a
        else:
            qvel[:, y[0] : y[1]] += v
            qacc[:, y[0] : y[1]] += a
    if len(adr.exo_qpos):
        for k, s in enumerate(cv.SIDES):
            jf, ja = names.index(cv.sided("hip_flex", s)), names.index(cv.sided("hip_add", s))
            for src, x, a in ((qpos[:, adr.joint_qpos], qpos, adr.exo_qpos),
                              (qvel[:, adr.joint_dof], qvel, adr.exo_dof),
                              (qacc[:, adr.joint_dof], qacc, adr.exo_dof)):  # fmt: skip
                x[:, a[2 * k]] = src[:, jf]
                x[:, a[2 * k + 1]] = -src[:, ja]
    return qpos, qvel, qacc, S, shift
