"""The walk NLP of :mod:`exosim.gait.stride_opt` solved in receding windows of fixed size.

Same unknowns, cost and constraints as :func:`exosim.gait.stride_opt.smooth_walk` (sagittal
plane, SI units, angles rad), but over ``W = cfg.window_knots`` consecutive knots at a time.
The NLP is built once (casadi SX, IPOPT) with everything that changes between windows as a
parameter (knot spacings, hip offsets, template targets, footstep slot coefficients) or as
a bound: the stance ankle rows and the clearance rows exist at every knot, with infinite
bounds where inactive; the leading ``cfg.window_fixed`` knots (and every knot an earlier
window already accepted) are held at their accepted values by ``lbx = ubx``, so position,
velocity and acceleration run on continuously from window to window. Each window accepts
``cfg.window_advance`` knots; the rest is a look-ahead re-solved by the next window.
"""

from __future__ import annotations

from exosim.gait.stride_opt import (
    NV,
    WalkProblem,
    WalkSolution,
    _knot_function,
    ipopt_options,
    knot_arrays,
)

import numpy as np

SLOTS = 4  # footsteps per leg that one window's thigh template may rescale


class _WindowNLP:
    """The fixed-size window NLP: ``solve(p, x0, lbx, ubx, lbg, ubg)`` -> (x, status)."""

    def __init__(self, prob: WalkProblem, cfg, W: int):
        import casadi as ca

        P = len(prob.sole)
        self.W, self.P = W, P
        nx = NV * W + 2 * 2 * SLOTS
        X = ca.SX.sym("x", nx)
        V = ca.reshape(X[: NV * W], NV, W)
        # parameters: d2 coefficients (3, W-2), sqrt quadrature weights (W), sqrt acc weights
        # (W-2), hip offsets (4, W), per leg: thigh, dev, knee, ankle targets (4 W) and slot
        # coefficients amp (W, S), off (W, S)
        names = [("d2", 3 * (W - 2)), ("wq", W), ("wa", W - 2), ("ho", 4 * W)]
        for k in range(2):
            names += [(f"tg{k}", 4 * W), (f"ca{k}", W * SLOTS), (f"co{k}", W * SLOTS)]
            names += [(f"tw{k}", W)]  # sqrt of the per-knot thigh weight multiplier
        self.layout, o = {}, 0
        for nm, ln in names:
            self.layout[nm] = (o, ln)
            o += ln
        Pp = ca.SX.sym("p", o)
        self.np_ = o

        def par(nm, shape=None):
            a, ln = self.layout[nm]
            v = Pp[a : a + ln]
            return ca.reshape(v, *shape) if shape else v

        d2 = par("d2", (3, W - 2))
        wq, wa = par("wq"), par("wa")
        HO = par("ho", (4, W))
        ank, zs = _knot_function(prob.thigh_len, prob.shank_len, prob.sole)(V, HO)

        def acc(v):  # (W-2,) weighted second differences of the row vector v (1, W)
            v = ca.vec(v)
            return wa * (d2[0, :].T * v[: W - 2] + d2[1, :].T * v[1 : W - 1] + d2[2, :].T * v[2:])

        f = 0
        o = NV * W
        for k in range(2):
            th, kn, be = (ca.vec(V[r, :]) for r in (2 + 3 * k, 3 + 3 * k, 4 + 3 * k))
            tg = par(f"tg{k}", (W, 4))
            a_s, o_s = X[o : o + SLOTS], X[o + SLOTS : o + 2 * SLOTS]
            o += 2 * SLOTS
            target = (
                tg[:, 0]
                + ca.mtimes(par(f"ca{k}", (W, SLOTS)), a_s)
                + ca.mtimes(par(f"co{k}", (W, SLOTS)), o_s)
            )
            f += cfg.w_thigh * ca.sumsqr(par(f"tw{k}") * wq * (th - target))
            f += cfg.w_knee * ca.sumsqr(wq * (kn - tg[:, 2]))
            f += cfg.w_ankle * ca.sumsqr(wq * (be - th + kn - tg[:, 3]))
            f += cfg.w_joint_acc * (ca.sumsqr(acc(th)) + ca.sumsqr(acc(kn)))
            f += cfg.w_pitch_acc * ca.sumsqr(acc(be))
            f += cfg.w_amp * ca.sumsqr(a_s) + cfg.w_off * ca.sumsqr(o_s)
            f += cfg.w_foot_acc * (
                ca.sumsqr(acc(ank[2 * k, :])) + ca.sumsqr(acc(ank[2 * k + 1, :]))
            )
        f += cfg.w_pelvis_acc * (ca.sumsqr(acc(V[0, :])) + ca.sumsqr(acc(V[1, :])))
        # rows: per leg ankle x (W), ankle z (W); then sole z per leg and point (W each)
        G = ca.vertcat(
            *[ca.vec(ank[r, :]) for r in range(4)], *[ca.vec(zs[r, :]) for r in range(2 * P)]
        )
        self.solver = ca.nlpsol(
            "walk_window", "ipopt", {"x": X, "f": f, "g": G, "p": Pp}, ipopt_options(cfg)
        )
        self.nx, self.ng = nx, int(G.shape[0])

    def solve(self, p, x0, lbx, ubx, lbg, ubg):
        r = self.solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        return np.asarray(r["x"]).ravel(), self.solver.stats()["return_status"]


def _d2_coeffs(t: np.ndarray) -> np.ndarray:
    """(3, n-2) non-uniform second-difference coefficients at the interior knots of ``t``."""
    h = np.diff(t)
    c = 2.0 / (h[1:] + h[:-1])
    return np.stack([c / h[:-1], -c * (1 / h[:-1] + 1 / h[1:]), c / h[1:]])


def smooth_walk_windows(prob: WalkProblem, init: WalkSolution, cfg, max_solves: int = 3):
    relax = cfg.relax_heights
    """Solve the walk NLP window by window (see the module docstring); returns the knot
    values as :class:`~exosim.gait.stride_opt.WalkSolution` (``solves``: total NLP solves)."""
    sides = tuple(prob.stance)
    n = len(prob.t)
    W = min(int(cfg.window_knots), n)
    A = max(1, min(int(cfg.window_advance), W - cfg.window_fixed))
    nlp = _WindowNLP(prob, cfg, W)
    P = len(prob.sole)

    # whole-walk knot arrays (NV, n): current values and bounds
    cur, lbv, ubv = knot_arrays(prob, init, sides, n)
    ank_lo = {s: prob.ankle[s].copy() for s in sides}
    for s in sides:
        if prob.ankle_ext is not None:
            e = np.isfinite(prob.ankle_ext[s][:, 0])
            ank_lo[s][e] = prob.ankle_ext[s][e]
    cur = np.clip(cur, lbv, ubv)
    amp = {s: np.array(init.amp[s], float) for s in sides}
    off = {s: np.array(init.off[s], float) for s in sides}
    dev = {s: prob.thigh[s] - (prob.step_w[s] * prob.thigh_mean[s]).sum(1) for s in sides}
    d2 = _d2_coeffs(prob.t)
    h = np.diff(prob.t)

    def ground(xs):
        return np.max([prob.height_at(xs + d) for d in (-0.015, 0.0, 0.015)], axis=0)

    def sole_x(xw, k, sl):
        vv = xw[: NV * W].reshape(W, NV).T
        th, kn, be = vv[2 + 3 * k], vv[3 + 3 * k], vv[4 + 3 * k]
        hx = vv[0] + prob.hip_off[sides[k]][sl, 0]
        ax = hx + prob.thigh_len * np.sin(th) + prob.shank_len * np.sin(th - kn)
        return [ax + lx * np.cos(be) - lz * np.sin(be) for lx, lz in prob.sole]

    done = 0  # knots [0, done) are accepted
    k0, solves, status = 0, 0, "not run"
    while done < n:
        k0 = min(k0, n - W)
        sl = slice(k0, k0 + W)
        hw = h[k0 : k0 + W - 1]
        wq = np.concatenate([[hw[0] / 2], 0.5 * (hw[1:] + hw[:-1]), [hw[-1] / 2]])
        p = np.zeros(nlp.np_)

        def put(nm, v, p=p):
            a, ln = nlp.layout[nm]
            p[a : a + ln] = np.asarray(v, float).T.ravel() if np.ndim(v) > 1 else v

        put("d2", d2[:, k0 : k0 + W - 2])
        put("wq", np.sqrt(wq))
        put("wa", np.sqrt(0.5 * (hw[1:] + hw[:-1])))
        put("ho", np.vstack([prob.hip_off[s][sl].T for s in sides]))
        x0 = np.zeros(nlp.nx)
        lbx, ubx = np.full(nlp.nx, -np.inf), np.full(nlp.nx, np.inf)
        fixed = np.arange(k0, k0 + W) < max(done, k0 + cfg.window_fixed if k0 > 0 else 0)
        lw, uw = lbv[:, sl].copy(), ubv[:, sl].copy()
        lw[:, fixed] = uw[:, fixed] = cur[:, sl][:, fixed]
        x0[: NV * W] = cur[:, sl].T.ravel()
        lbx[: NV * W], ubx[: NV * W] = lw.T.ravel(), uw.T.ravel()
        slot_steps = {}
        o = NV * W
        for k, s in enumerate(sides):
            put(f"tg{k}", np.column_stack([prob.thigh[s][sl], dev[s][sl], prob.knee[s][sl],
                                           prob.ankle_df[s][sl]]))  # fmt: skip
            ids, ws = prob.step_id[s][sl], prob.step_w[s][sl]
            used = np.unique(ids[ws > 0]) if (ws > 0).any() else np.zeros(0, int)
            used = used[:SLOTS]
            slot_steps[s] = used
            CA, CO = np.zeros((W, SLOTS)), np.zeros((W, SLOTS))
            for j, sid in enumerate(used):
                wj = np.where(ids[:, 0] == sid, ws[:, 0], 0) + np.where(
                    ids[:, 1] == sid, ws[:, 1], 0
                )
                CA[:, j], CO[:, j] = wj * dev[s][sl], wj
                x0[o + j], x0[o + SLOTS + j] = amp[s][sid], off[s][sid]
            put(f"tw{k}", np.sqrt(prob.thigh_w[s][sl]) if prob.thigh_w is not None else np.ones(W))
            put(f"ca{k}", CA)
            put(f"co{k}", CO)
            free_a = np.arange(SLOTS) < len(used)
            lbx[o : o + SLOTS] = np.where(free_a & (cfg.w_amp > 0), -np.inf, 0.0)
            ubx[o : o + SLOTS] = np.where(free_a & (cfg.w_amp > 0), np.inf, 0.0)
            lbx[o + SLOTS : o + 2 * SLOTS] = np.where(free_a & (cfg.w_off > 0), -np.inf, 0.0)
            ubx[o + SLOTS : o + 2 * SLOTS] = np.where(free_a & (cfg.w_off > 0), np.inf, 0.0)
            o += 2 * SLOTS
        x0 = np.clip(x0, lbx, ubx)
        # constraint bounds: stance ankle rows, then clearance rows
        lbg, ubg = np.full(nlp.ng, -np.inf), np.full(nlp.ng, np.inf)
        for k, s in enumerate(sides):
            a = ank_lo[s][sl]
            on = np.isfinite(a[:, 0]) & ~fixed
            for c in range(2):
                r = (2 * k + c) * W + np.flatnonzero(on)
                lbg[r] = ubg[r] = a[on, c]
        xw = x0
        seen = {}
        for _ in range(max_solves):
            worst = 0.0
            for k, s in enumerate(sides):
                cw = prob.clear[s][sl]
                act = (cw > 0) & ~fixed
                xs = sole_x(xw, k, sl)
                for q in range(P):
                    r = 4 * W + (k * P + q) * W + np.flatnonzero(act)
                    need = ground(xs[q][act]) + cw[act]
                    if not relax:
                        need = np.maximum(need, seen.get((k, q), np.full(W, -np.inf))[act])
                    if solves and status != "not run":
                        zq = _sole_z(prob, xw, W, k, q, sides, sl)
                        worst = max(worst, float(np.max(need - zq[act], initial=0.0)))
                    lbg[r] = need
                    sq = seen.setdefault((k, q), np.full(W, -np.inf))
                    sq[act] = need
            if solves and worst < 2e-3 and _ > 0:
                break
            xw, status = nlp.solve(p, xw, lbx, ubx, lbg, ubg)
            solves += 1
        # accept
        acc_to = n if k0 + W >= n else k0 + cfg.window_fixed + A if k0 > 0 else A
        cur[:, sl] = xw[: NV * W].reshape(W, NV).T
        o = NV * W
        for s in sides:
            for j, sid in enumerate(slot_steps[s]):
                amp[s][sid], off[s][sid] = xw[o + j], xw[o + SLOTS + j]
            o += 2 * SLOTS
        done = max(done, min(acc_to, n))
        k0 = done - cfg.window_fixed
    th = {s: cur[2 + 3 * k].copy() for k, s in enumerate(sides)}
    kn = {s: cur[3 + 3 * k].copy() for k, s in enumerate(sides)}
    be = {s: cur[4 + 3 * k].copy() for k, s in enumerate(sides)}
    return WalkSolution(cur[0].copy(), cur[1].copy(), th, kn, be, amp, off, solves, status)


def _sole_z(prob, xw, W, k, q, sides, sl):
    vv = xw[: NV * W].reshape(W, NV).T
    th, kn, be = vv[2 + 3 * k], vv[3 + 3 * k], vv[4 + 3 * k]
    hz = vv[1] + prob.hip_off[sides[k]][sl, 1]
    az = hz - prob.thigh_len * np.cos(th) - prob.shank_len * np.cos(th - kn)
    lx, lz = prob.sole[q]
    return az + lx * np.sin(be) + lz * np.cos(be)
