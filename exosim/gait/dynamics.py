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

import bisect
import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.humanoid import foot_contact_geom_names, qualified

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.optimize import nnls

MU = 0.8  # friction coefficient used for planning (the model's is 1.0: margin against slip)
N_EDGES = 4  # edges of the linearised friction cone
CONTACT_GAP_M = 0.006  # a planned sphere counts as touching within this gap
REG = 1e-3  # weight of the force-norm regularisation against the residual (dimensionless)
SHARE_RAMP_S = 0.06  # a foot's load share ramps over this after contact / before toe off
SMOOTH_S = 0.015  # sd of the Gaussian smoothing of reference velocities/accelerations, s
FINE_DT_S = 0.0025  # grid the reference is smoothed on, s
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
    if A.shape[1] == 0:
        return np.zeros(0), b.copy()
    M = np.vstack([row_weight[:, None] * A, math.sqrt(reg) * np.diag(col_weight)])
    y = np.concatenate([row_weight * b, np.zeros(A.shape[1])])
    beta, _ = nnls(M, y, maxiter=50 * A.shape[1])
    return beta, b - A @ beta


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
        for i in range(1, len(a)):
            out[i] = np.clip(a[i], out[i - 1] - step, out[i - 1] + step)
        return out

    return 0.5 * (one_pass(x) + one_pass(x[::-1])[::-1])


def load_share(t: float, t_on: float, t_off: float, ramp: float = SHARE_RAMP_S) -> float:
    """Smooth 0..1 weight of a stance foot: rises after contact ``t_on``, falls to toe off."""
    u = min(max((t - t_on) / ramp, 0.0), 1.0)
    v = min(max((t_off - t) / ramp, 0.0), 1.0) if math.isfinite(t_off) else 1.0
    s = lambda x: x * x * (3 - 2 * x)  # noqa: E731
    return max(s(u) * s(v), 0.0)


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


def _contact_jacobians(model, data, adr: Addresses, points, bodies):
    nv = model.nv
    out = np.zeros((len(points), 3, nv))
    jr = np.zeros((3, nv))
    for k, (p, b) in enumerate(zip(points, bodies, strict=True)):
        mujoco.mj_jac(model, data, out[k], jr, p, int(b))
    return out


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
    cones: dict[tuple[float, ...], np.ndarray] = {}  # friction pyramid per surface normal

    def cone(nrm: np.ndarray) -> np.ndarray:
        key = tuple(nrm)
        if key not in cones:
            cones[key] = friction_pyramid(nrm, mu)
        return cones[key]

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
    for i in range(n):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
        mujoco.mj_inverse(m, d)
        qf = d.qfrc_inverse.copy()
        # exo cuffs carry the exo links' generalized force (their motors give none)
        if len(adr.exo_dof):
            Jc = []
            for k in range(len(adr.cuff_sites)):
                a, b = adr.cuff_sites[k]
                ja, jb = np.zeros((3, m.nv)), np.zeros((3, m.nv))
                mujoco.mj_jacSite(m, d, ja, None, int(a))
                mujoco.mj_jacSite(m, d, jb, None, int(b))
                Jc.append(ja - jb)
            Jeq = np.vstack(Jc)  # (3K, nv): force on the link site, minus on the thigh site
            lam = np.linalg.lstsq(Jeq[:, adr.exo_dof].T, qf[adr.exo_dof], rcond=None)[0]
            qf = qf - Jeq.T @ lam
        # stance contacts: spheres of planned-stance feet that touch the surface
        qjoint[i] = qf[adr.joint_dof]
        pts, nrms, bods, share, side_of = [], [], [], [], []
        for k, s in enumerate(cv.SIDES):
            if not S.contact[i, k]:
                continue
            t = float(ts[i])
            j = bisect.bisect_right(t_on[s], t) - 1  # the latest footstep in contact by t
            f = order[s][j] if j >= 0 else None
            w = 1.0 if f is None else load_share(t, -1.0 if f.standing else f.t_contact,
                                                 f.t_toe_off)  # fmt: skip
            shares[i, k] = w
            for j_s in np.flatnonzero(c_xyz[i, k, :, 2] - r - ground_all[i, k] < CONTACT_GAP_M):
                pts.append(pt_all[i, k, j_s])
                nrms.append(nrm_pt[i, k, j_s])
                bods.append(adr.foot_body[k])
                share.append(max(w, 0.02))
                side_of.append(k)
        b = qf[root]
        qroot[i] = b
        if pts:
            J = _contact_jacobians(m, d, adr, pts, bods)  # (P, 3, nv)
            E = [cone(nrm) for nrm in nrms]
            # column c: generalized force of edge e of point p
            cols = np.concatenate([J[p].T @ E[p].T for p in range(len(pts))], axis=1)  # (nv, PE)
            cw = np.repeat(1.0 / np.array(share), N_EDGES) / (9.81 * 70.0 / 8)
            beta, res = distribute(cols[root], b, cw, row_w)
            if residual_only:  # the dynamic filter's passes need only the residual
                resid[i] = res
                continue
            fk = beta.reshape(len(pts), N_EDGES)
            forces = np.einsum("pe,pej->pj", fk, np.array(E))
            for p, k in enumerate(side_of):
                grf[i, k] += forces[p]
                ncon[i, k] += 1
            qj = qf[adr.joint_dof] - (cols[adr.joint_dof] @ beta)
            # balance feedback map: extra root force W supplied by min-norm contact forces
            Jr = np.concatenate([J[p][:, root] for p in range(len(pts))], axis=0)  # (3P, 6)
            Jj = np.concatenate([J[p][:, adr.joint_dof] for p in range(len(pts))], axis=0)
            wts = np.repeat(np.array(share), 3)
            # f = W_s Jr (Jr^T W_s Jr)^-1 W ; tau change = -Jj^T f
            Ms = Jr.T @ (wts[:, None] * Jr) + 1e-6 * np.eye(6)
            gain[i] = -Jj.T @ ((wts[:, None] * Jr) @ np.linalg.inv(Ms))
        else:
            res = b
            qj = qf[adr.joint_dof]
        tau[i], resid[i] = qj, res
    return FeedForward(ts.copy(), tau, grf, resid, qroot, qjoint, ncon, shares, gain)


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
    corr = np.zeros((len(qpos), nj))  # joint change, rad
    for i in range(len(qpos)):
        d.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        for k in range(2):
            dofs = adr.joint_dof[leg[k]]
            mujoco.mj_jacBody(model, d, jp, jr, int(adr.foot_body[k]))
            A = np.vstack([jp[:, dofs], jr[:, dofs]])
            b = np.concatenate([-shift[i], np.zeros(3)])
            corr[i, leg[k]] = np.linalg.solve(A.T @ A + 1e-3 * np.eye(6), A.T @ b)
        qpos[i, r : r + 3] += shift[i]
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
