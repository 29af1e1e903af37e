"""Smoothing the walk under foothold constraints: one sparse NLP (casadi + IPOPT) over knots.

Sagittal plane of :mod:`exosim.conventions` (x forward, z up), SI units, angles rad. Per knot
the unknowns are the pelvis origin ``(x, z)`` and per leg the world thigh angle ``th``
(+ = knee forward), the knee flexion ``kn`` (+ = flexion) and the sole pitch ``be``
(+ = toes up); the ankle dorsiflexion is ``be - (th - kn)`` (:mod:`exosim.gait.ik`).

The problem (:func:`smooth_walk`):

- cost: the thigh, knee and ankle angles follow their per-terrain templates (squared error,
  rad^2 s), the thigh template of each footstep may be rescaled by a per-footstep amplitude
  and offset (with Gaussian priors), plus squared accelerations of every unknown (smooth
  motion, no rate spikes);
- the stance ankle lies on its planned path (a fixed footstep rolling over heel or ball as
  the planned foot pitch says) at every stance knot, and the stance foot pitch is the
  planned one (equality constraints and fixed bounds);
- every sole point of a swinging foot stays above ``clearance`` over the terrain height
  below it (the heights are re-read at the solution and the problem re-solved until they
  hold);
- the knee stays within ``[knee_floor, KNEE_MAX_RAD]`` (a straight knee makes the leg IK
  singular).

Knots lie every ``knot_dt`` s plus at every planned foot contact and toe off, so the
constraints start and end exactly at the events; accelerations use non-uniform differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KNEE_MAX_RAD = math.radians(140.0)


@dataclass(frozen=True)
class SmoothConfig:
    """Weights (per second of walk) and limits of the NLP; the unit of each weight is given.

    Accelerations are penalised per (rad/s^2)^2 s or (m/s^2)^2 s; template errors per rad^2 s.
    """

    knot_dt_s: float = 0.02  # knot spacing away from events, s
    w_thigh: float = 1.0  # thigh vs its template, per rad^2 s
    w_knee: float = 0.3  # knee vs its template
    w_ankle: float = 0.05  # ankle dorsiflexion vs its template
    w_joint_acc: float = 2e-6  # joint accelerations, per (rad/s^2)^2 s
    w_pitch_acc: float = 1e-6  # swing foot pitch acceleration
    w_pelvis_acc: float = 2e-4  # pelvis x and z accelerations, per (m/s^2)^2 s
    w_foot_acc: float = 2e-5  # ankle accelerations (world x, z; no kink at contact/toe off)
    w_amp: float = 0.0  # per-footstep thigh amplitude (1 + a) prior, per a^2 (0 = no scaling)
    w_off: float = 0.0  # per-footstep thigh offset prior, per rad^2
    w_thigh_mhe: float = 12.0  # extra thigh weight (multiple of w_thigh) about each planned MHE
    mhe_width_s: float = 0.06  # its Gaussian half-width, s
    land_taper_sd: float = 0.5  # swing fraction over which stair-descent clearance ends
    relax_heights: bool = True  # windows: terrain heights re-read at each solve, never kept
    w_thigh_mhe_sd: float = 100.0  # the same on stair descent (< 0: w_thigh_mhe)
    knee_floor_deg: float = 5.0  # while walking; quiet standing uses the standing knee
    max_iter: int = 100
    tol: float = 1e-6
    window_knots: int = 60  # knots per receding window (0: one NLP over the whole walk)
    window_advance: int = 40  # knots accepted per window
    window_fixed: int = 3  # leading knots of a window held at the previous window's values


@dataclass(frozen=True)
class WalkProblem:
    """The data of one walk on the knot grid (n knots), world frame, m and rad.

    ``t`` (n,) s. Per leg (dicts keyed by side): ``hip_off`` (n, 2) hip joint centre minus
    pelvis origin (x, z); ``stance`` (n,) bool; ``ankle`` (n, 2) planned stance ankle (NaN in
    swing); ``pitch`` (n,) planned stance sole pitch; ``thigh``, ``knee``, ``ankle_df`` (n,)
    template targets, rad; ``step_id`` (n, 2) int footstep indices and ``step_w`` (n, 2) their
    weights in the thigh target (swing blends two footsteps' templates); ``thigh_mean`` (n, 2)
    the mean of those templates' thigh (amplitude scaling is about it); ``clear`` (n,) wanted
    sole clearance, m (0 where not constrained). ``knee_floor`` (n,) rad. ``sole`` (P, 2)
    foot-frame (x, z) sole points checked for clearance. ``height_at``: the terrain height,
    m, at x (vectorised). ``n_steps``: number of footstep indices.
    """

    t: np.ndarray
    hip_off: dict
    stance: dict
    ankle: dict
    pitch: dict
    thigh: dict
    knee: dict
    ankle_df: dict
    step_id: dict
    step_w: dict
    thigh_mean: dict
    clear: dict
    knee_floor: np.ndarray
    sole: np.ndarray
    height_at: object
    n_steps: int
    thigh_len: float
    shank_len: float
    ankle_ext: dict | None = None  # (n, 2): swing knots next to contact/toe off held on the
    pitch_ext: dict | None = None  # stance path's tangent (C1 at the events); NaN elsewhere
    thigh_w: dict | None = None  # (n,) per-knot multiplier of the thigh tracking weight


@dataclass(frozen=True)
class WalkSolution:
    """Knot values (n,) of the solution: ``px``, ``pz`` pelvis origin, m; per leg ``th``,
    ``kn``, ``be`` rad; per leg ``amp``/``off`` (n_steps,) the thigh template scaling; and
    ``solves`` (how many NLP solves the clearance loop took), ``status`` of the last one."""

    px: np.ndarray
    pz: np.ndarray
    th: dict
    kn: dict
    be: dict
    amp: dict
    off: dict
    solves: int
    status: str


def knot_grid(t0: float, t1: float, events: np.ndarray, dt: float) -> np.ndarray:
    """Sorted knots, s: every ``dt`` from t0 to t1 plus the ``events`` inside, with no two
    knots closer than ``0.3 dt`` (a uniform knot too close to an event is dropped)."""
    base = np.arange(t0, t1 + 1e-9, dt)
    ev = np.unique(np.asarray(events, float))
    ev = ev[(ev > t0) & (ev < t1)]
    keep = np.ones(len(base), bool)
    if len(ev):
        j = np.searchsorted(ev, base)
        d_lo = np.abs(base - ev[np.clip(j - 1, 0, len(ev) - 1)])
        d_hi = np.abs(base - ev[np.clip(j, 0, len(ev) - 1)])
        keep = np.minimum(d_lo, d_hi) >= 0.3 * dt
        keep[0] = keep[-1] = True
    k = np.unique(np.concatenate([base[keep], ev]))
    # events closer than 0.3 dt to each other: keep the first
    out = [k[0]]
    for v in k[1:]:
        if v - out[-1] >= 0.15 * dt:
            out.append(v)
    return np.array(out)


def _second_diff_matrix(t: np.ndarray):
    """(n-2, n) scipy sparse non-uniform second derivative at the interior knots of ``t``."""
    import scipy.sparse as sp

    h = np.diff(t)
    c = 2.0 / (h[1:] + h[:-1])
    return sp.diags(
        [c / h[:-1], -c * (1 / h[:-1] + 1 / h[1:]), c / h[1:]],
        [0, 1, 2],
        shape=(len(t) - 2, len(t)),
    ).tocsc()


NV = 8  # unknowns per knot: px, pz, then (th, kn, be) per leg


def _knot_function(L1: float, L2: float, sole: np.ndarray):
    """casadi Function (v (8,), hip offsets (4,)) -> (ankles (4,), sole z (2P,)): per leg the
    ankle x, z and the z of every sole point."""
    import casadi as ca

    v = ca.SX.sym("v", NV)
    ho = ca.SX.sym("ho", 4)
    ank, zs = [], []
    for k in range(2):
        th, kn, be = v[2 + 3 * k], v[3 + 3 * k], v[4 + 3 * k]
        ax = v[0] + ho[2 * k] + L1 * ca.sin(th) + L2 * ca.sin(th - kn)
        az = v[1] + ho[2 * k + 1] - L1 * ca.cos(th) - L2 * ca.cos(th - kn)
        ank += [ax, az]
        zs += [az + lx * ca.sin(be) + lz * ca.cos(be) for lx, lz in sole]
    return ca.Function("knot", [v, ho], [ca.vertcat(*ank), ca.vertcat(*zs)])


def ipopt_options(cfg) -> dict:
    """IPOPT settings of the walk NLPs (quiet, adaptive barrier, ``cfg`` iterations and tol)."""
    return {
        "ipopt.print_level": 0,
        "print_time": False,
        "ipopt.max_iter": cfg.max_iter,
        "ipopt.tol": cfg.tol,
        "ipopt.sb": "yes",
        "ipopt.mu_strategy": "adaptive",
    }


def knot_arrays(prob, init, sides, n: int):
    """Initial values and bounds (NV, n) of the per-knot unknowns: pelvis x, z, then per leg
    thigh, knee (floor..max) and sole pitch (fixed in stance and where ``pitch_ext`` says)."""
    x0v = np.zeros((NV, n))
    x0v[0], x0v[1] = init.px, init.pz
    lbv, ubv = np.full((NV, n), -np.inf), np.full((NV, n), np.inf)
    for k, s in enumerate(sides):
        x0v[2 + 3 * k], x0v[3 + 3 * k], x0v[4 + 3 * k] = init.th[s], init.kn[s], init.be[s]
        lbv[3 + 3 * k], ubv[3 + 3 * k] = prob.knee_floor, KNEE_MAX_RAD
        st = prob.stance[s]
        lbv[4 + 3 * k][st] = ubv[4 + 3 * k][st] = prob.pitch[s][st]
        if prob.pitch_ext is not None:
            e = np.isfinite(prob.pitch_ext[s])
            lbv[4 + 3 * k][e] = ubv[4 + 3 * k][e] = prob.pitch_ext[s][e]
    return x0v, lbv, ubv


def smooth_walk(
    prob: WalkProblem,
    init: WalkSolution,
    cfg: SmoothConfig = SmoothConfig(),  # noqa: B008  (frozen)
    max_solves: int = 3,
) -> WalkSolution:
    """Solve the walk's NLP from ``init`` (knot values); see the module docstring. Walks longer
    than ``cfg.window_knots`` knots are solved in receding windows
    (:func:`exosim.gait.stride_window.smooth_walk_windows`)."""
    import casadi as ca

    if 0 < cfg.window_knots < len(prob.t):
        from exosim.gait.stride_window import smooth_walk_windows

        return smooth_walk_windows(prob, init, cfg, max_solves)

    sides = tuple(prob.stance)
    n = len(prob.t)
    h = np.diff(prob.t)
    wq = np.concatenate([[h[0] / 2], 0.5 * (h[1:] + h[:-1]), [h[-1] / 2]])  # trapezoid
    wa = np.sqrt(0.5 * (h[1:] + h[:-1]))  # sqrt weights of interior accelerations
    D2 = ca.DM(_second_diff_matrix(prob.t))
    ns = prob.n_steps
    P = len(prob.sole)

    X = ca.SX.sym("x", NV * n + 4 * ns)  # SX: a scalar graph, cheap to differentiate
    V = ca.reshape(X[: NV * n], NV, n)  # column k: knot k
    HO = ca.DM(np.vstack([prob.hip_off[s].T for s in sides]))  # (4, n)
    ank, zs = _knot_function(prob.thigh_len, prob.shank_len, prob.sole).map(n)(V, HO)

    def row(r):
        return V[r, :].T  # (n, 1)

    lbx = np.full(X.shape[0], -np.inf)
    ubx = np.full(X.shape[0], np.inf)
    x0 = np.zeros(X.shape[0])
    x0v, lbv, ubv = knot_arrays(prob, init, sides, n)
    x0[: NV * n], lbx[: NV * n], ubx[: NV * n] = (a.T.ravel() for a in (x0v, lbv, ubv))
    o = NV * n
    for s in sides:
        x0[o : o + ns], x0[o + ns : o + 2 * ns] = init.amp[s], init.off[s]
        if cfg.w_amp <= 0:
            lbx[o : o + ns] = ubx[o : o + ns] = 0.0
        if cfg.w_off <= 0:
            lbx[o + ns : o + 2 * ns] = ubx[o + ns : o + 2 * ns] = 0.0
        o += 2 * ns
    x0 = np.clip(x0, lbx, ubx)

    import scipy.sparse as sp

    WQ = ca.DM(np.sqrt(wq))
    WA = ca.DM(wa)
    f = 0
    g_eq, g_in, clr_rows = [], [], []
    o = NV * n
    for k, s in enumerate(sides):
        th, kn, be = row(2 + 3 * k), row(3 + 3 * k), row(4 + 3 * k)
        a_s, o_s = X[o : o + ns], X[o + ns : o + 2 * ns]
        o += 2 * ns
        ids, ws = prob.step_id[s], prob.step_w[s]
        # thigh target: template + (a dev + o) of the footsteps blended at the knot, dev the
        # template's excursion about its mean
        dev = prob.thigh[s] - (ws * prob.thigh_mean[s]).sum(1)
        rows = np.concatenate([np.arange(n), np.arange(n)])
        cols = np.concatenate([ids[:, 0], ids[:, 1]])
        Sa = ca.DM(sp.csc_matrix((np.concatenate([ws[:, 0], ws[:, 1]]) * np.tile(dev, 2),
                                  (rows, cols)), shape=(n, ns)))  # fmt: skip
        So = ca.DM(sp.csc_matrix((np.concatenate([ws[:, 0], ws[:, 1]]), (rows, cols)),
                                 shape=(n, ns)))  # fmt: skip
        target = ca.DM(prob.thigh[s]) + ca.mtimes(Sa, a_s) + ca.mtimes(So, o_s)
        tw = 1.0 if prob.thigh_w is None else ca.DM(np.sqrt(prob.thigh_w[s]))
        f += cfg.w_thigh * ca.sumsqr(tw * WQ * (th - target))
        f += cfg.w_knee * ca.sumsqr(WQ * (kn - ca.DM(prob.knee[s])))
        f += cfg.w_ankle * ca.sumsqr(WQ * (be - th + kn - ca.DM(prob.ankle_df[s])))
        for v, w in ((th, cfg.w_joint_acc), (kn, cfg.w_joint_acc), (be, cfg.w_pitch_acc)):
            f += w * ca.sumsqr(WA * ca.mtimes(D2, v))
        f += cfg.w_amp * ca.sumsqr(a_s) + cfg.w_off * ca.sumsqr(o_s)
        ax, az = ank[2 * k, :].T, ank[2 * k + 1, :].T
        f += cfg.w_foot_acc * (
            ca.sumsqr(WA * ca.mtimes(D2, ax)) + ca.sumsqr(WA * ca.mtimes(D2, az))
        )
        A = prob.ankle[s].copy()
        if prob.ankle_ext is not None:
            e = np.isfinite(prob.ankle_ext[s][:, 0])
            A[e] = prob.ankle_ext[s][e]
        st = list(np.flatnonzero(np.isfinite(A[:, 0])))
        g_eq += [ax[st] - ca.DM(A[st, 0]), az[st] - ca.DM(A[st, 1])]
        sw = np.flatnonzero(prob.clear[s] > 0)
        if len(sw):
            for p in range(P):
                g_in.append(zs[k * P + p, list(sw)].T)
                clr_rows.append((s, sw, *prob.sole[p]))
    f += cfg.w_pelvis_acc * (ca.sumsqr(WA * ca.mtimes(D2, row(0)))
                             + ca.sumsqr(WA * ca.mtimes(D2, row(1))))  # fmt: skip
    G = ca.vertcat(*(g_eq + g_in))
    n_eq = sum(int(v.shape[0]) for v in g_eq)
    solver = ca.nlpsol("walk", "ipopt", {"x": X, "f": f, "g": G}, ipopt_options(cfg))

    def sole_xz(xv, s, idx, lx, lz):
        k = sides.index(s)
        vv = xv[: NV * n].reshape(n, NV).T
        th_, kn_, be_ = vv[2 + 3 * k][idx], vv[3 + 3 * k][idx], vv[4 + 3 * k][idx]
        hx_ = vv[0][idx] + prob.hip_off[s][idx, 0]
        hz_ = vv[1][idx] + prob.hip_off[s][idx, 1]
        L1, L2 = prob.thigh_len, prob.shank_len
        ax_ = hx_ + L1 * np.sin(th_) + L2 * np.sin(th_ - kn_)
        az_ = hz_ - L1 * np.cos(th_) - L2 * np.cos(th_ - kn_)
        c_, s_ = np.cos(be_), np.sin(be_)
        return ax_ + lx * c_ - lz * s_, az_ + lx * s_ + lz * c_

    def ground(xs):
        return np.max([prob.height_at(xs + d) for d in (-0.015, 0.0, 0.015)], axis=0)

    xv = x0
    lbg_in = None
    solves, status = 0, "not run"
    for _ in range(max_solves):
        rows = []
        for s, sw, lx, lz in clr_rows:
            x_p, z_p = sole_xz(xv, s, sw, lx, lz)
            rows.append(ground(x_p) + prob.clear[s][sw])
        new_lbg = np.concatenate(rows) if rows else np.zeros(0)
        if lbg_in is not None:
            new_lbg = np.maximum(new_lbg, lbg_in)  # never relax a height once seen
            if np.all(_viol(xv, clr_rows, sole_xz, ground, prob) < 2e-3):
                break
        lbg_in = new_lbg
        lbg = np.concatenate([np.zeros(n_eq), lbg_in])
        ubg = np.concatenate([np.zeros(n_eq), np.full(len(lbg_in), np.inf)])
        r = solver(x0=xv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        xv = np.asarray(r["x"]).ravel()
        status = solver.stats()["return_status"]
        solves += 1
    return _unpack(xv, n, ns, sides, solves, status)


def _viol(xv, clr_rows, sole_xz, ground, prob) -> np.ndarray:
    out = [np.zeros(1)]
    for s, sw, lx, lz in clr_rows:
        x_p, z_p = sole_xz(xv, s, sw, lx, lz)
        out.append(ground(x_p) + prob.clear[s][sw] - z_p)
    return np.concatenate(out)


def _unpack(xv, n, ns, sides, solves, status) -> WalkSolution:
    vv = xv[: NV * n].reshape(n, NV).T
    th, kn, be, amp, off_ = {}, {}, {}, {}, {}
    for k, s in enumerate(sides):
        th[s], kn[s], be[s] = vv[2 + 3 * k].copy(), vv[3 + 3 * k].copy(), vv[4 + 3 * k].copy()
    o = NV * n
    for s in sides:
        amp[s], off_[s] = xv[o : o + ns], xv[o + ns : o + 2 * ns]
        o += 2 * ns
    return WalkSolution(vv[0].copy(), vv[1].copy(), th, kn, be, amp, off_, solves, status)


# --- the reference's glue ------------------------------------------------------------------
@dataclass(frozen=True)
class SmoothedLegs:
    """The NLP's result on the reference grid ``t`` (n,): pelvis ``px``, ``pz`` (m) and per
    leg ``th``, ``kn``, ``be`` (rad), C2 cubic splines through the knot solution ``sol``
    at ``knots`` (s)."""

    px: np.ndarray
    pz: np.ndarray
    th: dict
    kn: dict
    be: dict
    knots: np.ndarray
    sol: WalkSolution


STAIR_CLEARANCE_M = 0.05  # wanted sole clearance over stair nosings in mid swing
LEVEL_CLEARANCE_M = 0.015  # over level ground and ramps


def solve_reference_legs(
    plan, route, t, g, legs, contact, ankle, pitch, hip_off, px, pz, cfg=None
) -> SmoothedLegs:
    """Pelvis (x, z) and sagittal legs of the whole walk from the NLP of :func:`smooth_walk`.

    Inputs on the reference grid ``t`` (s): walk weight ``g``; per side the leg timeline
    ``legs`` (:class:`exosim.gait.reference._Leg`), planned ``contact``, stance ``ankle``
    (n, 2) x-z and ``pitch``; ``hip_off`` (n, 3) hip centre minus pelvis origin; the
    geometric pelvis ``px``, ``pz`` (the initial guess).
    """
    from exosim.gait import reference as rf
    from exosim.gait.footsteps import STAIRS
    from exosim.gait.ik import leg_ik, smoothstep

    from scipy.interpolate import CubicSpline

    cfg = cfg or SmoothConfig()
    geo = plan.geometry
    sides = tuple(legs)
    ev = [v for f in plan.footsteps for v in (f.t_contact, f.t_toe_off) if math.isfinite(v)]
    tk = knot_grid(float(t[0]), float(t[-1]), np.array(ev), cfg.knot_dt_s)
    n = len(tk)
    gk = np.interp(tk, t, g)
    r = geo.contact_inset
    sole = np.array(
        [(x, -geo.ankle_height + r) for x in np.linspace(-geo.heel_back + r, geo.toe_fwd - r, 4)]
    )
    fields = {k: {} for k in ("hip_off", "stance", "ankle", "pitch", "thigh", "knee",
                              "ankle_df", "step_id", "step_w", "thigh_mean", "clear", "ankle_ext",
                              "pitch_ext", "thigh_w")}  # fmt: skip
    init = {k: {} for k in ("th", "kn", "be", "amp", "off")}
    px0, pz0 = np.interp(tk, t, px), np.interp(tk, t, pz)
    n_steps = max(len(legs[s].steps) for s in sides)
    for s in sides:
        leg = legs[s]
        ch = rf._template_channels(leg, tk, gk)
        th_t, kn_t, df_t = (np.radians(ch[c]) for c in ("thigh", "knee", "ankle"))
        st = np.zeros(n, bool)
        a = np.full((n, 2), np.nan)
        b = np.zeros(n)
        ids = np.zeros((n, 2), int)
        ws = np.zeros((n, 2))
        means = np.zeros((n, 2))
        clear = np.zeros(n)
        mean_of = [math.radians(T.coef["thigh"][0]) for T in leg.templates]
        for j, f in enumerate(leg.steps):
            t_on = -1.0 if f.standing else f.t_contact
            m = (tk >= t_on) & (tk <= f.t_toe_off)
            if m.any():
                a[m], b[m] = rf._stance_foot(plan, f, tk[m])
                st[m] = True
                ids[m] = j
                ws[m, 0] = 1.0
                means[m] = mean_of[j]
            if j + 1 < len(leg.steps) and math.isfinite(f.t_toe_off):
                nxt = leg.steps[j + 1]
                m = (tk > f.t_toe_off) & (tk < nxt.t_contact)
                u = (tk[m] - f.t_toe_off) / (nxt.t_contact - f.t_toe_off)
                sm = smoothstep(u)
                ids[m, 0], ids[m, 1] = j, j + 1
                ws[m, 0], ws[m, 1] = 1 - sm, sm
                means[m, 0], means[m, 1] = mean_of[j], mean_of[j + 1]
                stairs = f.label in STAIRS or nxt.label in STAIRS
                c0 = STAIR_CLEARANCE_M if stairs else LEVEL_CLEARANCE_M
                w_land = cfg.land_taper_sd if nxt.label == "SD" else 0.12
                taper = np.clip(np.minimum(u / 0.25, (1 - u) / w_land), 0, 1)
                cl = c0 * taper
                cl[(u < 0.03) | (u > 0.97)] = -1.0
                clear[m] = np.where(cl >= 0, cl + r, 0.0)
        means *= gk[:, None]
        # the swing knots either side of a stance continue the stance path's tangent
        a_ext, b_ext = np.full((n, 2), np.nan), np.full(n, np.nan)
        for f in leg.steps:
            on = np.flatnonzero((tk >= (-1.0 if f.standing else f.t_contact)) & (tk <= f.t_toe_off))
            if not len(on):
                continue
            for kk, side_k in ((on[0] - 1, on[0]), (on[-1] + 1, on[-1])):
                if kk < 0 or kk >= n or st[kk] or f.standing and kk < on[0]:
                    continue
                te = tk[side_k]
                eps = 1e-3 if kk > side_k else -1e-3
                pa, pb = rf._stance_foot(plan, f, np.array([te, te + eps]))
                dt_ = tk[kk] - te
                a_ext[kk] = pa[0] + (pa[1] - pa[0]) / eps * dt_
                b_ext[kk] = pb[0] + (pb[1] - pb[0]) / eps * dt_
                clear[kk] = 0.0
        fields["ankle_ext"][s], fields["pitch_ext"][s] = a_ext, b_ext
        tw = np.ones(n)
        for f in leg.steps:
            w_m = (
                cfg.w_thigh_mhe_sd
                if f.label == "SD" and cfg.w_thigh_mhe_sd >= 0
                else cfg.w_thigh_mhe
            )
            if w_m > 0 and math.isfinite(f.t_mhe):
                tw += w_m * np.exp(-(((tk - f.t_mhe) / cfg.mhe_width_s) ** 2))
        fields["thigh_w"][s] = tw
        ho = np.column_stack(
            [np.interp(tk, t, hip_off[s][:, 0]), np.interp(tk, t, hip_off[s][:, 2])]
        )
        fields["hip_off"][s] = ho
        fields["stance"][s] = st
        fields["ankle"][s] = a
        fields["pitch"][s] = b
        fields["thigh"][s], fields["knee"][s], fields["ankle_df"][s] = th_t, kn_t, df_t
        fields["step_id"][s], fields["step_w"][s] = ids, ws
        fields["thigh_mean"][s] = means
        fields["clear"][s] = clear
        th0, kn0 = th_t.copy(), kn_t.copy()
        d = a[st] - np.column_stack([px0[st], pz0[st]]) - ho[st]
        th0[st], kn0[st] = leg_ik(geo, d[:, 0], d[:, 1])
        be0 = np.where(st, b, df_t + th0 - kn0)
        be0 = np.where(np.isfinite(b_ext), b_ext, be0)
        init["th"][s], init["kn"][s], init["be"][s] = th0, kn0, be0
        init["amp"][s], init["off"][s] = np.zeros(n_steps), np.zeros(n_steps)
    floor = np.radians(rf.STAND_KNEE_DEG + (cfg.knee_floor_deg - rf.STAND_KNEE_DEG) * gk)
    prob = WalkProblem(
        t=tk,
        knee_floor=floor,
        sole=sole,
        height_at=lambda x: np.asarray(route.height_at(np.asarray(x, float)), float),
        n_steps=n_steps,
        thigh_len=geo.thigh,
        shank_len=geo.shank,
        **fields,
    )
    guess = WalkSolution(px0, pz0, init["th"], init["kn"], init["be"], init["amp"],
                         init["off"], 0, "guess")  # fmt: skip
    sol = smooth_walk(prob, guess, cfg)
    spl = lambda v: CubicSpline(tk, v)(t)  # noqa: E731
    return SmoothedLegs(
        px=spl(sol.px),
        pz=spl(sol.pz),
        th={s: spl(sol.th[s]) for s in sides},
        kn={s: spl(sol.kn[s]) for s in sides},
        be={s: spl(sol.be[s]) for s in sides},
        knots=tk,
        sol=sol,
    )


def fill_swings(plan, t, nlp: SmoothedLegs, ankle, pitch, foot_y, hip):
    """Per side (thigh, knee, dorsiflexion) dicts of (n,) rad from the NLP legs; fills
    ``ankle`` (n, 2) x-z with the legs' forward kinematics from ``hip`` (n, 3), ``pitch``
    with the sole pitch and ``foot_y`` of the swings (smooth hand-over between footsteps)."""
    from exosim.gait.ik import leg_fk, smoothstep

    geo = plan.geometry
    TH, KN, DF = {}, {}, {}
    for s in nlp.th:
        th, kn, be = nlp.th[s], nlp.kn[s], nlp.be[s]
        dx, dz = leg_fk(geo, th, kn)
        ankle[s][:] = np.column_stack([hip[s][:, 0] + dx, hip[s][:, 2] + dz])
        pitch[s][:] = be
        TH[s], KN[s], DF[s] = th, kn, be - (th - kn)
        steps = plan.of_side(s)
        for f0, f1 in zip(steps[:-1], steps[1:], strict=True):
            if not math.isfinite(f0.t_toe_off):
                continue
            m = (t > f0.t_toe_off) & (t < f1.t_contact)
            u = (t[m] - f0.t_toe_off) / (f1.t_contact - f0.t_toe_off)
            foot_y[s][m] = f0.y + (f1.y - f0.y) * smoothstep(u)
    return TH, KN, DF
