"""Reference kinematics of the whole walk: every human joint and the pelvis, as smooth curves.

Built once from a :class:`~exosim.gait.footsteps.FootstepPlan` and the per-terrain
templates, then sampled cheaply at control rate (:meth:`ReferenceTrajectory.sample`).

How the motion is made (world frame of :mod:`exosim.conventions`; x forward, z up)
----------------------------------------------------------------------------------
1. Phase per leg: piecewise linear in time through the planned events, 0 at MHE, the
   template's contact phase at foot contact and its toe-off phase at toe off.
2. Stance feet are fixed to their footsteps: a heel rocker after contact on level ground and
   ramps (forefoot rocker on stair descent), flat, then a toe rocker up to toe off; the
   pivot point never moves. On level ground and ramp descent the push-off is led by the
   thigh (:func:`_thigh_led_push`): it starts to flex before the toe leaves, as people's
   does, and the knee and heel rise follow from the toe staying put.
3. Pelvis (mid-point of the hip joint centres, as in :mod:`exosim.humanoid`): forward
   position through knots at each foot contact placed between the feet as the templates'
   leg angles put it, smoothed; height so that the stance knee follows the template knee
   (both stance legs blended through double support), i.e. the body rises one riser per
   step on stairs and bobs twice per stride; tilt, list and yaw from the templates.
4. Swing feet: the path the template's thigh and knee would give from the hip, warped by a
   quintic Hermite so that it leaves and lands exactly on the footsteps (position and
   velocity; on stair descent the velocity is matched within the swing's ends only,
   ``LOCAL_RATE``), then lifted where needed to clear the terrain below it (stair nosings
   by ``STAIR_CLEARANCE_M``).
5. Closed-form 2-link leg IK (sagittal plane) from hip to ankle gives thigh and knee, the
   foot pitch gives the ankle. So the template thigh pattern is kept where the geometry
   allows and IK corrects only what the footholds demand.
All channels are sampled on a 200 Hz grid and joined by cubic splines; ``sample`` evaluates
the piecewise polynomials directly (a few microseconds).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.gait.com import BodyPose, G, body_com, lateral_lipm
from exosim.gait.footsteps import STAIRS, Footstep, FootstepPlan, LegGeometry, plan_footsteps
from exosim.gait.ik import (  # noqa: F401  (re-exported: the reference's geometry helpers)
    foot_point,
    hermite5,
    hermite5_basis,
    leg_fk,
    leg_ik,
    leg_reach,
    rotate_xz,
    smoothstep,
    sole_points,
)
from exosim.gait.templates import Template, subject_template, template_for
from exosim.subjects import Subject

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

GRID_DT_S = 0.005
LEAD_FRACTION = 0.44  # at contact the leading ankle is at most this part of the step ahead
STAIR_CLEARANCE_M = 0.05  # planned sole clearance over stair nosings (>= 3 cm asked)
# stair ascent swings: the foot's forward progress leads the swing's time by this at
# mid-swing (not on descent: with LOCAL_RATE, a lead of 0.25 put the foot ahead early and
# the clearance lift then flexed the thigh; route.yaml S01's reference SD peak flexion was
# 46 deg with it, 37 without)
STAIR_LEAD = {"SA": 0.15}
# Tread-to-tread swings whose end-rate mismatch (the foot's velocity against the stance
# foot's at toe off and contact) is made up over the first and last RATE_WINDOW of the swing
# instead of over the whole of it (:func:`_end_rate_blend`). Over the whole swing, the
# stair-descent contact's rate dived the mid swing into the tread, and the clearance lift
# then took the thigh up to 45 deg (the template's peak is 30).
LOCAL_RATE = frozenset({"SD"})
RATE_WINDOW = 0.3
LEVEL_CLEARANCE_M = 0.02  # planned sole clearance over level ground and ramps
STAND_KNEE_DEG = 2.0
# Gaussian smoothing of the pelvis's forward path through its contact knots, s: the knots
# jump where the templates' leg angles change with the terrain, and at 0.04 s the pelvis
# surged to 1.6 m/s and braked at 0.5 g into a flight; 0.15 s halves those peaks (and the
# residual force's p95 on route.yaml) while the hip stays within the legs' reach.
PELVIS_X_SMOOTH_S = 0.15
CONTACT_TOL_M = 0.002  # a planned sole sphere this close to its surface counts as touching
COM_ABOVE_PELVIS = 0.03  # whole-body CoM above the pelvis origin, fraction of height
JOINT_NAMES = tuple(cv.human_joint_names())
_J = {n: i for i, n in enumerate(JOINT_NAMES)}

# Foot pitch relative to the surface at contact and at toe off, rad (+ = toes up), and the
# durations of the contact rocker and of the push-off, fractions of the stride.
_LAND = {"LW": 0.17, "RA": 0.10, "RD": 0.15, "SA": 0.0, "SD": -0.45}
_TOE_OFF = {"LW": -0.95, "RA": -0.85, "RD": -0.80, "SA": -0.60, "SD": -0.50}
_LAND_DUR = {"LW": 0.08, "RA": 0.08, "RD": 0.08, "SA": 0.0, "SD": 0.10}
_PUSH_DUR = {"LW": 0.26, "RA": 0.26, "RD": 0.25, "SA": 0.22, "SD": 0.20}
# The pelvis's rise into mid stance on ramps, as a fraction of the rise the stance leg's
# reach allows above the line between the two contacts' heights (1, the default: all of it).
# With all of it, the rise and the slope's change of height over a step leave the pelvis
# flat for half of each step and moving at 0.6-0.7 m/s for the other half: flat from contact
# to mid stance and then falling into the next contact going down, rising and then flat
# going up. While the pelvis falls or holds, the stance knee flexes as fast as the body's
# progression extends the thigh, which holds flat for 0.2-0.3 s or dips twice: no trough a
# causal detector can confirm in time (on route.yaml, S01..S10, 109 ramp-descent and 47
# ramp-ascent MHEs of the reference missed; 26 and 14 with these values).
_MID_STANCE_RISE = {"RD": 0.25, "RA": 0.0}
# Terrains whose push-off the thigh leads (:func:`_thigh_led_push`), and how far: the share
# of the template's thigh change since heel off that the thigh takes by toe off. Route.yaml
# S01..S10: reference MHE recall 0.855 -> 0.890 (misses LW 18 -> 8, RD 26 -> 1); physics
# online recall mean 0.863 -> 0.883 (RD misses 16 -> 3). A share of 0.5 gave 0.871 in
# physics, 1.0 put LW peak flexion up to 35.6 deg. On ramp ascent it made the trough worse
# (reference RA misses 14 -> 84 at 0.5): RA and the stairs keep the toe rocker's profile.
THIGH_LED_PUSH = frozenset({"LW", "RD"})
PUSH_LEAD = 0.35


@dataclass(frozen=True)
class ReferenceState:
    """Reference at time ``t`` (s), or at N times (leading dimension N) from ``sample_many``.

    ``q``, ``qd``, ``qdd``: human joints in ``JOINT_NAMES`` order (conventions order), rad,
    rad/s, rad/s^2. ``pelvis_pos``/``pelvis_vel``/``pelvis_acc``: the pelvis origin (mid-point
    of the hip centres), m, world. ``pelvis_quat``: wxyz, world from pelvis (yaw-pitch-roll,
    pitch + = anterior tilt). ``pelvis_angvel``: world frame, rad/s. ``phase``: [left, right]
    in [0, 1), 0 = MHE. ``label``: stride terrain per leg. ``contact``: [left, right] planned
    foot contact. ``ankle_pos``: (2, 3) planned ankle joint centres, m. ``thigh_deg``: thigh
    angle per leg, deg, + = flexion. ``com``/``com_vel``/``com_acc``: whole-body centre of
    mass of the planar segment model (:func:`exosim.gait.com.body_com`), m, m/s, m/s^2.
    ``zmp``: (x, y) zero-moment point of that CoM on the support plane, m. ``foot_pitch``:
    [left, right] sole pitch, rad, + = toes up.
    """

    t: float | np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    pelvis_pos: np.ndarray
    pelvis_vel: np.ndarray
    pelvis_acc: np.ndarray
    pelvis_quat: np.ndarray
    pelvis_angvel: np.ndarray
    phase: np.ndarray
    label: np.ndarray
    contact: np.ndarray
    ankle_pos: np.ndarray
    thigh_deg: np.ndarray
    com: np.ndarray | None = None
    com_vel: np.ndarray | None = None
    com_acc: np.ndarray | None = None
    zmp: np.ndarray | None = None
    foot_pitch: np.ndarray | None = None

    def q_dict(self) -> dict[str, float]:
        return {n: self.q[..., i] for i, n in enumerate(JOINT_NAMES)}


# --- per-leg timelines -------------------------------------------------------------------------
@dataclass(frozen=True)
class _Leg:
    side: str
    steps: tuple[Footstep, ...]
    templates: tuple[Template, ...]
    phase_t: np.ndarray  # knots of the unwrapped phase
    phase_v: np.ndarray


def _leg_timeline(plan: FootstepPlan, side: str, subject: Subject, rng) -> _Leg:
    steps = tuple(plan.of_side(side))
    amp = subject.style.amplitude_scale
    var = subject.style.variability
    geo = plan.geometry
    temps = []
    for f in steps:
        jit = float(np.clip(rng.standard_normal(), -2.5, 2.5)) * var
        if f.standing:
            temps.append(template_for("LW"))
            continue
        inc = math.degrees(abs(f.pitch))
        a = amp
        if f.label in ("LW", "RA", "RD") and f.index >= 3:
            # longer steps need larger leg excursions: scale by planned / template step
            step = abs(f.x - plan.footsteps[f.index - 1].x)
            a *= float(np.clip(step / template_step(geo, template_for(f.label, inc)), 0.92, 1.1))
        temps.append(subject_template(f.label, inc, a, jit))
    tk, vk = [], []
    k = 0.0
    for f, T in zip(steps, temps, strict=True):
        if f.standing:
            t_to = f.t_toe_off
            tk += [0.0, t_to - 0.3, t_to]
            vk += [0.0, 0.0, T.phase_to]
            k = 0.0
            continue
        tk.append(f.t_contact)
        vk.append(k + T.phase_hs)
        if math.isfinite(f.t_mhe):
            tk += [f.t_mhe, f.t_toe_off]
            vk += [k + 1.0, k + 1.0 + T.phase_to]
            k += 1.0
        else:  # final stance: run on to MHE at the nominal rate, then hold
            tk.append(f.t_contact + 0.5)
            vk.append(k + 1.0)
    tk.append(plan.t_end + 10.0)
    vk.append(vk[-1])
    return _Leg(side, steps, tuple(temps), np.array(tk), np.array(vk))


def template_step(geo: LegGeometry, T: Template) -> float:
    """Ankle-to-ankle step length, m, that template ``T`` implies at foot contact."""
    th = np.radians([T.eval("thigh", T.phase_hs), T.eval("thigh", (T.phase_hs - 0.5) % 1)])
    kn = np.radians([T.eval("knee", T.phase_hs), T.eval("knee", (T.phase_hs - 0.5) % 1)])
    dx, _ = leg_fk(geo, th, kn)
    return float(dx[0] - dx[1]) + 0.03  # + the trailing ankle's advance over the toe


def _walk_weight(plan: FootstepPlan, t: np.ndarray) -> np.ndarray:
    """0 in quiet standing, 1 while walking; smooth ramps at initiation and termination."""
    fs = plan.footsteps
    first_to = fs[0].t_toe_off
    first_hs = fs[2].t_contact
    last_hs, final_hs = fs[-2].t_contact, fs[-1].t_contact
    up = smoothstep((t - (first_to - 0.35)) / (first_hs - first_to + 0.35))
    down = 1.0 - smoothstep((t - last_hs) / (final_hs + 0.4 - last_hs))
    return up * down


def _template_channels(leg: _Leg, t: np.ndarray, g: np.ndarray) -> dict[str, np.ndarray]:
    """Template channel values (deg) of one leg at times t, scaled by the walk weight g."""
    out = {c: np.zeros_like(t) for c in template_for("LW").coef}
    phi_u = np.interp(t, leg.phase_t, leg.phase_v)
    for j, (f, T) in enumerate(zip(leg.steps, leg.templates, strict=True)):
        t0 = f.t_contact if not f.standing else -1.0
        m = (t >= t0) & (t < f.t_toe_off)
        if m.any():
            vals = T.eval_all(phi_u[m] % 1.0)
            for c in out:
                out[c][m] = vals[c]
        if j + 1 < len(leg.steps) and math.isfinite(f.t_toe_off):
            nxt, Tn = leg.steps[j + 1], leg.templates[j + 1]
            m = (t >= f.t_toe_off) & (t < nxt.t_contact)
            if m.any():
                u = (t[m] - f.t_toe_off) / (nxt.t_contact - f.t_toe_off)
                a = T.eval_all(T.phase_to + u * (T.phase_hs - T.phase_to))
                b = Tn.eval_all(Tn.phase_to + u * (Tn.phase_hs - Tn.phase_to))
                s = smoothstep(u)
                for c in out:
                    out[c][m] = (1 - s) * a[c] + s * b[c]
    for c in out:
        out[c] *= g
    out["knee"] += (1 - g) * STAND_KNEE_DEG
    return out


def _stance_foot(plan: FootstepPlan, f: Footstep, t: np.ndarray):
    """Ankle (N, 2) x-z and pitch (N,) of footstep ``f`` at stance times ``t``.

    Contact rocker about the heel (forefoot on stair descent), flat, push-off about the toe
    contact (the ball where the toe overhangs a nosing). The pivot point never moves.
    """
    geo = plan.geometry
    ps, lab = f.pitch, f.label
    stance = (f.t_toe_off - f.t_contact) if math.isfinite(f.t_toe_off) else 1.0
    stride = stance / 0.62
    front, _ = _push_pivot(plan, f)
    heel = -geo.heel_back + geo.contact_inset
    beta = np.full_like(t, ps)
    pivot = np.zeros_like(t)
    if not f.standing:
        dl = _LAND_DUR[lab] * stride
        land = _LAND[lab]
        if dl > 0 and land != 0:
            m = t < f.t_contact + dl
            beta[m] = ps + land * (1 - smoothstep((t[m] - f.t_contact) / dl))
            pivot[m] = heel if land > 0 else front
    if math.isfinite(f.t_toe_off):
        dp = _push_duration(f)
        m = t > f.t_toe_off - dp
        # heel rise accelerating up to toe off (zero rate and acceleration at heel off)
        tau = np.clip((t[m] - (f.t_toe_off - dp)) / dp, 0, 1)
        beta[m] = ps + _TOE_OFF[lab] * tau**3 * (2.5 - 1.5 * tau)
        pivot[m] = front
    # The pivot is the centre of a contact sphere (radius ``contact_inset``, its bottom on
    # the surface when the foot is flat), so the sphere touches the same spot throughout.
    r = geo.contact_inset
    pxw, pzw = rotate_xz(ps, pivot, r)
    ax, az = rotate_xz(beta, pivot, -geo.ankle_height + r)
    ankle = np.stack([f.x + pxw - ax, f.z + pzw - az], axis=1)
    return ankle, beta


def _push_duration(f: Footstep) -> float:
    """Heel off to toe off of footstep ``f`` (finite toe off), s."""
    stance = f.t_toe_off - f.t_contact
    return min(_PUSH_DUR.get(f.label, 0.2) * stance / 0.62, 0.6 * stance)


def _push_pivot(plan: FootstepPlan, f: Footstep) -> tuple[float, np.ndarray]:
    """(foot-frame x of the push-off pivot sphere's centre, its world x-z (2,)) of ``f``."""
    geo = plan.geometry
    x_ball = f.x + geo.ball_fwd
    x_toe = f.x + geo.toe_fwd - geo.contact_inset
    toe_over = any(x_ball < e[0] < x_toe + 0.01 for e in plan.stair_edges)
    front = geo.ball_fwd if toe_over else geo.toe_fwd - geo.contact_inset
    pxw, pzw = rotate_xz(f.pitch, front, geo.contact_inset)
    return front, np.array([f.x + pxw, f.z + pzw])


def _thigh_led(f: Footstep) -> bool:
    """Whether footstep ``f``'s push-off is thigh-led (:data:`THIGH_LED_PUSH`)."""
    return f.label in THIGH_LED_PUSH and not f.standing and math.isfinite(f.t_toe_off)


def _thigh_led_push(plan: FootstepPlan, f: Footstep, leg: _Leg, times: np.ndarray, hip_of,
                    g_of):  # fmt: skip
    """Push-off of footstep ``f`` led by the thigh: (ankle (N, 2), pitch (N,), thigh (N,),
    knee (N,)) at ``times`` within its push (heel off to toe off), rad.

    With the hip placed and the toe pivot fixed, the leg has one free angle in push-off;
    the toe rocker of :func:`_stance_foot` spends it on a set heel-rise profile, and the
    thigh then stays flat for the last 0.1-0.2 s of stance, its minimum at toe off. People
    flex the thigh from the MHE on, before the toe leaves (gait.md: peak extension near
    50 % of the cycle, toe off at 60 %). Here the thigh's change since heel off follows the
    template's, handed over from the rocker's by a smoothstep over the push; the knee and
    the heel rise are what keeps the toe pivot on its spot (ankle on the circle of the
    shank about the knee and of the foot about the pivot).
    """
    geo = plan.geometry
    dp = _push_duration(f)
    t_ho = f.t_toe_off - dp
    tt = np.append(np.asarray(times, float), t_ho)
    a0, _ = _stance_foot(plan, f, tt)
    H = hip_of(tt)
    th_ik, _ = leg_ik(geo, a0[:, 0] - H[:, 0], a0[:, 1] - H[:, 1])
    tpl = np.radians(_template_channels(leg, tt, g_of(tt))["thigh"])
    w = PUSH_LEAD * smoothstep(np.clip((tt - t_ho) / dp, 0.0, 1.0))
    th = th_ik + w * ((tpl - tpl[-1]) - (th_ik - th_ik[-1]))
    th, H, a0 = th[:-1], H[:-1], a0[:-1]
    K = H + geo.thigh * np.stack([np.sin(th), -np.cos(th)], 1)
    front, C = _push_pivot(plan, f)
    p_loc = np.array([front, geo.contact_inset - geo.ankle_height])
    Lf, L2 = float(np.hypot(*p_loc)), geo.shank
    D = C - K
    d = np.clip(np.hypot(D[:, 0], D[:, 1]), abs(L2 - Lf) + 1e-6, L2 + Lf - 1e-6)
    u = D / d[:, None]
    a = (L2**2 - Lf**2 + d**2) / (2 * d)
    hh = np.sqrt(np.maximum(L2**2 - a**2, 0.0))
    perp = np.stack([-u[:, 1], u[:, 0]], 1)
    roots = [K + a[:, None] * u + sg * hh[:, None] * perp for sg in (1.0, -1.0)]
    near = np.linalg.norm(roots[0] - a0, axis=1) <= np.linalg.norm(roots[1] - a0, axis=1)
    A = np.where(near[:, None], roots[0], roots[1])
    V = C - A
    beta = np.arctan2(V[:, 1], V[:, 0]) - math.atan2(p_loc[1], p_loc[0])
    sh = np.arctan2(A[:, 0] - K[:, 0], K[:, 1] - A[:, 1])
    return A, beta, th, th - sh


def _euler_matrix(yaw, pitch, roll):
    """(N, 3, 3) world-from-pelvis rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy, cp, sp, cr, sr = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch),
                              np.cos(roll), np.sin(roll))  # fmt: skip
    R = np.empty(np.shape(yaw) + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def euler_to_quat(yaw, pitch, roll) -> np.ndarray:
    """wxyz quaternion(s) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack(
        [cy * cp * cr + sy * sp * sr, cy * cp * sr - sy * sp * cr,
         cy * sp * cr + sy * cp * sr, sy * cp * cr - cy * sp * sr], axis=-1,
    )  # fmt: skip


def _stance_weights(plan: FootstepPlan, t: np.ndarray) -> dict[str, np.ndarray]:
    """How much each stance leg carries the pelvis height: 1 in single support, smooth
    hand-over through double support, 0 in swing."""
    fs = plan.footsteps
    w = {s: np.zeros_like(t) for s in cv.SIDES}
    for i, f in enumerate(fs):
        t_on = f.t_contact
        t_off = f.t_toe_off if math.isfinite(f.t_toe_off) else t[-1] + 1.0
        m = (t >= t_on) & (t <= t_off)
        up = np.ones(m.sum())
        if not f.standing and i >= 1 and math.isfinite(fs[i - 1].t_toe_off):
            up = smoothstep((t[m] - t_on) / max(fs[i - 1].t_toe_off - t_on, 1e-3))
        down = np.ones(m.sum())
        if math.isfinite(f.t_toe_off) and i + 1 < len(fs):
            t_other = max(fs[i + 1].t_contact, t_on)
            down = 1 - smoothstep((t[m] - t_other) / max(t_off - t_other, 1e-3))
        w[f.side][m] = np.maximum(w[f.side][m], up * down)
    return w


def _lift_envelope(u: np.ndarray, deficit: np.ndarray, width: float = 0.2,
                   land: float = 0.08) -> np.ndarray:  # fmt: skip
    """Smooth non-negative lift >= deficit (away from the ends), 0 with zero slope at u=0, 1;
    it fades out over the last ``land`` of the swing."""
    lift = np.zeros_like(u)
    pos = deficit > 0
    if pos.any():
        # every sample against every lifting sample at once (N x M, M <= N ~ 100 samples of
        # a swing); smoothstep clips k to [0, 1], so a point adds 0 beyond its width
        k = 1 - np.abs(u[:, None] - u[pos][None, :]) / width
        lift = np.maximum(lift, (deficit[pos][None, :] * smoothstep(k)).max(axis=1))
    lift = gaussian_filter1d(lift, 2.0, mode="nearest") if len(u) > 5 else lift
    window = smoothstep(u / 0.12) * smoothstep((1 - u) / land)
    return lift * window


def _end_rate_blend(u, dv0, dv1, T, tau):
    """(N, ...) correction over a swing of duration ``T`` (s) at ``u`` in [0, 1]: adds the
    rate ``dv0`` at u = 0 and ``dv1`` at u = 1 (per s), with zero value and acceleration
    at both ends and nothing between the first and the last ``tau`` of the swing (the
    quintic Hermite rate bases, compressed into those windows)."""
    u = np.asarray(u)[:, None]
    h1 = hermite5_basis(np.clip(u / tau, 0, 1))[1]
    h4 = hermite5_basis(np.clip((u - (1 - tau)) / tau, 0, 1))[4]
    return tau * T * (h1 * dv0 + h4 * dv1)


def _one_sided(v, h):
    """Value, derivative and second derivative at the two ends from samples
    ``[a, a+h, a+2h, b, b-h, b-2h]`` (rows), as (2, ...) arrays."""
    P = v[[0, 3]]
    V = np.stack([(-3 * v[0] + 4 * v[1] - v[2]) / (2 * h), (3 * v[3] - 4 * v[4] + v[5]) / (2 * h)])
    A = np.stack([(v[0] - 2 * v[1] + v[2]) / h**2, (v[3] - 2 * v[4] + v[5]) / h**2])
    return P, V, A


def _geometric_legs(plan, route, t, g, legs, rad, contact, ankle, pitch, foot_y, hip):
    """Legs of the geometric reference: stance by IK, swing from the templates warped onto
    the footholds and lifted over the terrain. Fills ``ankle``, ``pitch`` and ``foot_y`` of
    the swings in place; returns per side thigh, knee, ankle dorsiflexion (n,), rad."""
    geo = plan.geometry
    n = len(t)
    # Stance legs by IK; swing legs as template + a joint-space quintic correction that
    # meets the stance joint states (angle, rate, acceleration) at toe off and contact.
    spl_hip = {s: CubicSpline(t, hip[s][:, [0, 2]]) for s in cv.SIDES}
    TH = {s: np.zeros(n) for s in cv.SIDES}
    KN = {s: np.zeros(n) for s in cv.SIDES}
    DF = {s: np.zeros(n) for s in cv.SIDES}
    h = 0.004
    g_of = lambda x: np.interp(x, t, g)  # noqa: E731  (the walk weight at any time)
    for s in cv.SIDES:
        c = contact[s]
        d = ankle[s][c] - hip[s][c][:, [0, 2]]
        TH[s][c], KN[s][c] = leg_ik(geo, d[:, 0], d[:, 1])
        DF[s][c] = pitch[s][c] - (TH[s][c] - KN[s][c])
        leg = legs[s]

        def foot_state(f, times, hip_of=spl_hip[s], leg=leg):
            """Stance ankle (N, 2) and pitch (N,) of ``f``, thigh-led in its push."""
            a, b = _stance_foot(plan, f, times)
            if _thigh_led(f):
                m = times > f.t_toe_off - _push_duration(f)
                if m.any():
                    a[m], b[m], _, _ = _thigh_led_push(plan, f, leg, times[m], hip_of, g_of)
            return a, b

        for f in leg.steps:
            if _thigh_led(f):
                m = c & (t > f.t_toe_off - _push_duration(f)) & (t <= f.t_toe_off)
                if m.any():
                    A, B, th, kn = _thigh_led_push(plan, f, leg, t[m], spl_hip[s], g_of)
                    ankle[s][m], pitch[s][m] = A, B
                    TH[s][m], KN[s][m], DF[s][m] = th, kn, B - (th - kn)

        for j in range(len(leg.steps) - 1):
            f0, f1 = leg.steps[j], leg.steps[j + 1]
            if not math.isfinite(f0.t_toe_off):
                continue
            t_a, t_b = f0.t_toe_off, f1.t_contact
            T = t_b - t_a
            m = (t > t_a) & (t < t_b)
            u = (t[m] - t_a) / T
            th_t, kn_t = rad[s]["thigh"][m], rad[s]["knee"][m]
            a_t = hip[s][m][:, [0, 2]] + np.stack(leg_fk(geo, th_t, kn_t), 1)
            b_t = rad[s]["ankle"][m] + th_t - kn_t
            # template foot path and pitch at the ends, from inside the swing
            tt = np.array([t_a, t_a + h, t_a + 2 * h, t_b, t_b - h, t_b - 2 * h])
            chs = _template_channels(leg, tt, np.interp(tt, t, g))
            th, kn, an = (np.radians(chs[k]) for k in ("thigh", "knee", "ankle"))
            ae = np.column_stack([spl_hip[s](tt) + np.stack(leg_fk(geo, th, kn), 1), an + th - kn])
            P, V, A = _one_sided(ae, h)
            # stance foot states at the ends, from inside the stances
            sa = np.array([t_a, t_a - h, t_a - 2 * h, t_b, t_b + h, t_b + 2 * h])
            fa = np.vstack([np.column_stack(foot_state(f0, sa[:3])),
                            np.column_stack(_stance_foot(plan, f1, sa[3:]))])  # fmt: skip
            S, SV, SA = _one_sided(fa, -h)
            D, DV, DA = S - P, SV - V, SA - A
            if f0.label in LOCAL_RATE and f1.label == f0.label:
                z3 = np.zeros(3)
                corr = hermite5(u, D[0], z3, z3, D[1], z3, z3, T)
                corr += _end_rate_blend(u, DV[0], DV[1], T, RATE_WINDOW)
            else:
                corr = hermite5(u, D[0], DV[0], 0 * DA[0], D[1], DV[1], 0 * DA[1], T)
            a_sw = a_t + corr[:, :2]
            b_sw = b_t + corr[:, 2]
            if f1.label in STAIR_LEAD and f0.label == f1.label:  # tread to tread, the foot
                # reaches over its tread first, then is placed onto it: a landing that lags a
                # little still lands on the tread (not on the longer steps onto a flight)
                lead = STAIR_LEAD[f1.label] * np.sin(np.pi * u) ** 2
                a_sw[:, 0] = np.interp(u + lead, u, a_sw[:, 0])
            qs = np.zeros((len(u), 3))
            dd = a_sw - hip[s][m][:, [0, 2]]
            qs[:, 0], qs[:, 1] = leg_ik(geo, dd[:, 0], dd[:, 1])
            qs[:, 2] = b_sw - (qs[:, 0] - qs[:, 1])
            stairs = f0.label in STAIRS or f1.label in STAIRS
            clear = STAIR_CLEARANCE_M if stairs else LEVEL_CLEARANCE_M
            # the margin tapers to 0 at contact; on level ground and ramps over the last 30 %
            # of the swing, as the heel comes down to strike (humans: about 0.2-0.4 m/s at
            # contact); a shorter taper makes it hover, then drop at 2 m/s in the last 20 ms
            # On stair descent these short tapers bring the sole down at 4-8 m/s in the last
            # 40 ms before contact (route.yaml S01/S07, random.yaml S01 s1, S05 s5; humans land
            # at well under 1). Tapers of 0.3 / 0.2 there (1-3.6 m/s) let 3 of the 7 known
            # random.yaml falls walk through, but made 6 others fall (S01 s5, S05 s6, S07 s2,
            # s5, s7, s8 in the first 40 of the 60 routes; 2026-12-22). Kept as they are.
            land = 0.12 if stairs else 0.30
            lift_land = 0.08 if stairs else 0.2  # the lifts fade out a little later
            margin = clear * np.clip(np.minimum(u / 0.25, (1 - u) / land), 0, 1)
            pts = sole_points(geo)

            def deficits(a_sw, b_sw, pts=pts, margin=margin):
                xzs, xs = [], []
                for p in pts:
                    xz = foot_point(a_sw, b_sw, p)
                    xzs.append(xz)
                    # the ground under the point and up to 2 cm either side (tracking
                    # error), but not beyond the sole's ends: the heel need not clear a
                    # nosing that lies behind it, nor the toe one ahead of it
                    xs.append([xz[:, 0] + o for o in (-0.02, 0.0, 0.02)
                               if -geo.heel_back <= p[0] + o <= geo.toe_fwd])  # fmt: skip
                # one terrain query for all points and offsets (height_at is elementwise)
                flat = route.height_at(np.concatenate([x for row in xs for x in row]))
                out = np.zeros((len(pts), len(a_sw)))
                j, n = 0, len(a_sw)
                for i, (xz, row) in enumerate(zip(xzs, xs, strict=True)):
                    ground = flat[j : j + n * len(row)].reshape(len(row), n).max(axis=0)
                    j += n * len(row)
                    out[i] = ground + margin - xz[:, 1]
                return out

            # a toe that digs in is first cured by pitching the foot up (ankle dorsiflexion),
            # what remains by lifting the foot (hip and knee flexion)
            dfc = deficits(a_sw, b_sw)
            toe_def = np.maximum(dfc[-1] - np.maximum(dfc[0], 0), 0)
            if toe_def.max() > 1e-4:
                b_sw = b_sw + _lift_envelope(u, toe_def / (geo.toe_fwd + geo.heel_back) * 1.1,
                                             land=lift_land)  # fmt: skip
            for _ in range(3):
                deficit = deficits(a_sw, b_sw).max(axis=0)
                if deficit.max() < 1e-4:
                    break
                a_sw[:, 1] += _lift_envelope(u, deficit + 0.002, land=lift_land)
            dd = a_sw - hip[s][m][:, [0, 2]]
            qs[:, 0], qs[:, 1] = leg_ik(geo, dd[:, 0], dd[:, 1])
            qs[:, 2] = b_sw - (qs[:, 0] - qs[:, 1])
            TH[s][m], KN[s][m], DF[s][m] = qs[:, 0], qs[:, 1], qs[:, 2]
            # the ankle the joints reach (IK clamps a target a few mm beyond the straight leg)
            a_sw = hip[s][m][:, [0, 2]] + np.stack(leg_fk(geo, qs[:, 0], qs[:, 1]), 1)
            ankle[s][m], pitch[s][m] = a_sw, b_sw
            foot_y[s][m] = f0.y + (f1.y - f0.y) * smoothstep(u)

    return TH, KN, DF


def build_reference(
    plan: FootstepPlan,
    route,
    subject: Subject,
    rng: np.random.Generator,
    method: str = "geometric",
    smooth_config=None,
) -> ReferenceTrajectory:
    """Reference kinematics for ``plan`` on ``route`` (the route's ``height_at`` is used to
    clear the terrain under the swing foot). ``rng`` draws stride-to-stride amplitude
    variation. Same inputs and rng state -> same reference.

    ``method``: "geometric" (pelvis through knots, stance IK, swing template warped onto the
    footholds) or "nlp" (pelvis and legs of the whole walk smoothed in one NLP under the
    foothold and clearance constraints, :mod:`exosim.gait.stride_opt`, configured by
    ``smooth_config``, a :class:`~exosim.gait.stride_opt.SmoothConfig`)."""
    if method not in ("geometric", "nlp"):
        raise ValueError(f"method must be 'geometric' or 'nlp', got {method!r}")
    geo = plan.geometry
    t = np.arange(0.0, plan.t_end + 1e-9, GRID_DT_S)
    n = len(t)
    g = _walk_weight(plan, t)
    legs = {s: _leg_timeline(plan, s, subject, rng) for s in cv.SIDES}
    ch = {s: _template_channels(legs[s], t, g) for s in cv.SIDES}
    rad = {s: {c: np.radians(v) for c, v in ch[s].items()} for s in cv.SIDES}

    # Stance feet.
    ankle = {s: np.full((n, 2), np.nan) for s in cv.SIDES}
    pitch = {s: np.full(n, np.nan) for s in cv.SIDES}
    foot_y = {s: np.full(n, np.nan) for s in cv.SIDES}
    contact = {s: np.zeros(n, bool) for s in cv.SIDES}
    for f in plan.footsteps:
        m = (t >= f.t_contact) & (t <= f.t_toe_off)
        ankle[f.side][m], pitch[f.side][m] = _stance_foot(plan, f, t[m])
        foot_y[f.side][m] = f.y
        contact[f.side][m] = True
    w = _stance_weights(plan, t)

    # Pelvis orientation from the templates (both legs' curves combined).
    tilt = 0.5 * (rad["left"]["pelvis_tilt"] + rad["right"]["pelvis_tilt"])
    roll = 0.5 * (rad["left"]["pelvis_list"] - rad["right"]["pelvis_list"])
    yaw = 0.5 * (rad["right"]["pelvis_yaw"] - rad["left"]["pelvis_yaw"])
    trunk = 0.5 * (rad["left"]["trunk"] + rad["right"]["trunk"])
    Rm = _euler_matrix(yaw, tilt, roll)
    hip_off = {s: Rm[:, :, 1] * (cv.side_sign(s) * geo.hip_width / 2) for s in cv.SIDES}

    # Pelvis forward position: knots at each contact, between the two feet.
    fs = plan.footsteps
    kt, kx = [0.0, fs[0].t_toe_off - 0.35], [fs[0].x, fs[0].x]
    d_reach = leg_reach(geo, math.radians(3.0))
    for i in range(2, len(fs) - 1):
        f, trail = fs[i], fs[i - 1]
        # the lead ankle lands ahead of the hip as far as the template's leg angles put it
        T = legs[f.side].templates[legs[f.side].steps.index(f)]
        th_l = math.radians(T.eval("thigh", T.phase_hs))
        dxl, _ = leg_fk(geo, th_l, math.radians(T.eval("knee", T.phase_hs)))
        a_l = _stance_foot(plan, f, np.array([f.t_contact]))[0][0]
        a_t = trail.x - geo.ankle_height * math.sin(trail.pitch)
        lead = min(dxl, LEAD_FRACTION * (a_l[0] - a_t)) if a_l[0] - a_t > 0.4 else dxl
        xp = float(a_l[0] - np.clip(lead, 0.05, 0.9 * d_reach))
        kt.append(f.t_contact)
        kx.append(xp)
    x_fin = 0.5 * (fs[-1].x + fs[-2].x)
    kt += [fs[-1].t_contact + 0.4, plan.t_end]
    kx += [x_fin, x_fin]
    px_knots = PchipInterpolator(kt, kx)(t)
    px = gaussian_filter1d(px_knots, PELVIS_X_SMOOTH_S / GRID_DT_S, mode="nearest")
    # quiet standing stays quiet: lightly smoothed up to the gait initiation, handed over
    # to the smoother path in the half second after it
    px_start = gaussian_filter1d(px_knots, 0.04 / GRID_DT_S, mode="nearest")
    w_start = smoothstep((t - kt[1]) / 0.5)
    px = px_start + w_start * (px - px_start)

    # Pelvis height through knots: low at each foot contact (as high as both legs reach with
    # the knee flexed >= 4 deg), high in mid single support (the stance knee at its template
    # value); softly capped so every stance leg reaches its foot (knee >= ~2 deg).
    d_hs = leg_reach(geo, math.radians(4.0))
    z_stand = fs[0].z + geo.standing_hip_height
    zt, zv = [0.0, fs[0].t_toe_off - 0.35], [z_stand, z_stand]
    mids = []  # (index in zv, stance label) of the mid-stance knots
    pel_x = PchipInterpolator(t, px)
    for i in range(2, len(fs) - 1):
        f, trail = fs[i], fs[i - 1]
        tc = f.t_contact
        a_l = _stance_foot(plan, f, np.array([tc]))[0][0]
        a_t = _stance_foot(plan, trail, np.array([min(tc, trail.t_toe_off)]))[0][0]
        hx = float(pel_x(tc))
        z_hs = min(a[1] + math.sqrt(max(d_hs**2 - (hx - a[0]) ** 2, 0.04)) for a in (a_l, a_t))
        zt.append(tc)
        zv.append(z_hs - 0.005)
        nxt = fs[i + 1].t_contact
        t_mid = 0.5 * (min(trail.t_toe_off, nxt) + nxt)
        a_m = _stance_foot(plan, f, np.array([t_mid]))[0][0]
        jm = min(int(round(t_mid / GRID_DT_S)), n - 1)
        d_t = leg_reach(geo, max(rad[f.side]["knee"][jm], math.radians(4.0)))
        zt.append(t_mid)
        zv.append(a_m[1] + math.sqrt(max(d_t**2 - (float(pel_x(t_mid)) - a_m[0]) ** 2, 0.04)))
        mids.append((len(zv) - 1, f.label))
    for j, lab in mids:  # between the contact knots either side
        b = _MID_STANCE_RISE.get(lab, 1.0)
        if b != 1.0 and j + 1 < len(zv):
            u = (zt[j] - zt[j - 1]) / (zt[j + 1] - zt[j - 1])
            zl = zv[j - 1] + u * (zv[j + 1] - zv[j - 1])
            zv[j] = zl + b * (zv[j] - zl)
    z_end = fs[-1].z + geo.standing_hip_height
    zt += [fs[-1].t_contact + 0.4, plan.t_end]
    zv += [z_end, z_end]
    zt, zv = np.array(zt), np.array(zv)
    keep = np.concatenate([[True], np.diff(zt) > 0.02])
    pz = PchipInterpolator(zt[keep], zv[keep])(t)
    d_max = leg_reach(geo, math.radians(2.0))
    cap = np.full(n, 5.0)
    for s in cv.SIDES:
        c = contact[s]
        dx = px[c] + hip_off[s][c, 0] - ankle[s][c, 0]
        zc = ankle[s][c, 1] + np.sqrt(np.maximum(d_max**2 - dx**2, 0.04)) - hip_off[s][c, 2]
        cap[c] = np.minimum(cap[c], zc)
    sig = 0.02 / GRID_DT_S
    cap = gaussian_filter1d(
        minimum_filter1d(cap, int(6 * sig) + 1, mode="nearest"), sig, mode="nearest"
    )
    pz = gaussian_filter1d(pz, 0.01 / GRID_DT_S, mode="nearest")
    k = 0.003
    pz = -k * np.logaddexp(-pz / k, -cap / k)  # smooth minimum
    nlp = None
    if method == "nlp":
        from exosim.gait.stride_opt import solve_reference_legs

        nlp = solve_reference_legs(
            plan, route, t, g, legs, contact, ankle, pitch, hip_off, px, pz, smooth_config
        )
        px, pz = nlp.px, nlp.pz
    # Lateral: a linear inverted pendulum whose ZMP follows the stance foot (handed over
    # through double support), about the support under it.
    wsum = np.maximum(w["left"] + w["right"], 1e-9)
    y_zmp = sum(w[s] * np.where(contact[s], foot_y[s], 0.0) for s in cv.SIDES) / wsum
    ground_z = sum(w[s] * np.where(contact[s], ankle[s][:, 1], 0.0) for s in cv.SIDES) / wsum
    ground_z = ground_z - geo.ankle_height
    com_h = pz + COM_ABOVE_PELVIS * subject.height_m - ground_z
    py = lateral_lipm(GRID_DT_S, y_zmp, com_h)
    pel = np.stack([px, py, pz], axis=1)
    hip = {s: pel + hip_off[s] for s in cv.SIDES}

    if method == "nlp":
        from exosim.gait.stride_opt import fill_swings

        TH, KN, DF = fill_swings(plan, t, nlp, ankle, pitch, foot_y, hip)
    else:
        TH, KN, DF = _geometric_legs(plan, route, t, g, legs, rad, contact, ankle, pitch,
                                     foot_y, hip)  # fmt: skip

    # Leg IK and the joint vector.
    q = np.zeros((n, len(JOINT_NAMES)))
    thigh_out = {}
    for s in cv.SIDES:
        sg = cv.side_sign(s)
        th, kn = TH[s], KN[s]
        thigh_out[s] = th
        gam = np.arctan2(sg * (hip[s][:, 1] - foot_y[s]), hip[s][:, 2] - ankle[s][:, 1])
        q[:, _J[cv.sided("hip_flex", s)]] = th + tilt
        q[:, _J[cv.sided("knee", s)]] = kn
        q[:, _J[cv.sided("ankle_flex", s)]] = DF[s]
        q[:, _J[cv.sided("hip_add", s)]] = gam + sg * roll
        q[:, _J[cv.sided("ankle_inv", s)]] = -gam  # eversion by the leg's inclination: sole flat
        q[:, _J[cv.sided("hip_rot", s)]] = sg * yaw
        q[:, _J[cv.sided("shoulder_flex", s)]] = rad[s]["shoulder"]
        q[:, _J[cv.sided("shoulder_abd", s)]] = math.radians(6.0)
        q[:, _J[cv.sided("elbow", s)]] = rad[s]["elbow"] + (1 - g) * math.radians(5.0)
    q[:, _J["lumbar_flex"]] = trunk - tilt
    q[:, _J["lumbar_bend"]] = 0.8 * roll
    q[:, _J["lumbar_rot"]] = -0.7 * yaw
    ankle3 = {s: np.column_stack([ankle[s][:, 0], foot_y[s], ankle[s][:, 1]]) for s in cv.SIDES}
    knee3 = {
        s: np.column_stack(
            [
                hip[s][:, 0] + geo.thigh * np.sin(TH[s]),
                0.5 * (hip[s][:, 1] + foot_y[s]),
                hip[s][:, 2] - geo.thigh * np.cos(TH[s]),
            ]
        )
        for s in cv.SIDES
    }
    pose = BodyPose(
        pelvis=pel,
        trunk=trunk,
        hip=hip,
        knee=knee3,
        ankle=ankle3,
        foot_pitch=pitch,
        shoulder={s: rad[s]["shoulder"] for s in cv.SIDES},
        elbow={s: q[:, _J[cv.sided("elbow", s)]] for s in cv.SIDES},
    )
    return ReferenceTrajectory(
        plan=plan,
        t=t,
        q=q,
        pelvis=pel,
        euler=np.stack([yaw, tilt, roll], axis=1),
        ankle=np.stack([ankle3[s] for s in cv.SIDES], 1),
        thigh=np.stack([thigh_out[s] for s in cv.SIDES], 1),
        legs=legs,
        com=body_com(subject, geo, pose),
        foot_pitch=np.stack([pitch[s] for s in cv.SIDES], 1),
        ground_z=ground_z[:, None],
    )


def _cross2(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _zmp(com, acc, ground_z):
    """(x, y) ZMP, m, of a point mass at ``com`` accelerating by ``acc`` over z = ground_z."""
    k = (com[..., 2] - ground_z) / (G + acc[..., 2])
    return com[..., :2] - k[..., None] * acc[..., :2]


class ReferenceTrajectory:
    """Time-indexed reference of one walk; build with :func:`build_reference` or
    :func:`reference_for_route`. Times are simulation seconds from the start of the walk."""

    def __init__(self, plan, t, q, pelvis, euler, ankle, thigh, legs, com, foot_pitch, ground_z):
        self.plan = plan
        self.t0, self.dt = float(t[0]), float(t[1] - t[0])
        self.t_end = float(t[-1])
        self._n = len(t)
        self._nq = q.shape[1]
        data = np.column_stack(
            [q, pelvis, euler, ankle.reshape(len(t), 6), thigh, com, foot_pitch, ground_z]
        )
        c = CubicSpline(t, data).c  # (4, n-1, m)
        self._c = np.ascontiguousarray(np.transpose(c, (1, 0, 2)))  # (n-1, 4, m)
        self._phase = {s: (legs[s].phase_t, legs[s].phase_v) for s in cv.SIDES}
        self._contact = {}
        self._mhe = {}
        self._mhe_label = {}
        for s in cv.SIDES:
            st = legs[s].steps
            on = np.array([f.t_contact for f in st])
            off = np.array([f.t_toe_off for f in st])
            self._contact[s] = (on, off)
            mh = [(f.t_mhe, st[j + 1].label if j + 1 < len(st) else f.label)
                  for j, f in enumerate(st) if math.isfinite(f.t_mhe)]  # fmt: skip
            self._mhe[s] = np.array([m for m, _ in mh])
            first = next((f.label for f in st if not f.standing), "LW")
            self._mhe_label[s] = [first] + [lab for _, lab in mh]
        self._mhe_list = {s: list(self._mhe[s]) for s in cv.SIDES}
        self._contact_list = {s: (list(a), list(b)) for s, (a, b) in self._contact.items()}

    @property
    def events(self):
        return self.plan.events

    def mhe_times(self, side: str) -> np.ndarray:
        """Planned maximum-hip-extension times of leg ``side``, s."""
        return self._mhe[side]

    def _eval(self, ts: np.ndarray):
        idx = np.clip(((ts - self.t0) / self.dt).astype(int), 0, self._n - 2)
        s = (ts - (self.t0 + idx * self.dt))[:, None]
        c = self._c[idx]  # (N, 4, m)
        v = ((c[:, 0] * s + c[:, 1]) * s + c[:, 2]) * s + c[:, 3]
        d1 = (3 * c[:, 0] * s + 2 * c[:, 1]) * s + c[:, 2]
        d2 = 6 * c[:, 0] * s + 2 * c[:, 1]
        return v, d1, d2

    def sample_many(self, ts) -> ReferenceState:
        """The reference at times ``ts`` (s, shape (N,)); every field gets a leading N."""
        ts = np.clip(np.asarray(ts, dtype=float).reshape(-1), self.t0, self.t_end)
        v, d1, d2 = self._eval(ts)
        nq = self._nq
        e, ed = v[:, nq + 3 : nq + 6], d1[:, nq + 3 : nq + 6]
        yaw, pit = e[:, 0], e[:, 1]
        w = (
            ed[:, [0]] * np.array([0.0, 0.0, 1.0])
            + ed[:, [1]] * np.stack([-np.sin(yaw), np.cos(yaw), 0 * yaw], 1)
            + ed[:, [2]]
            * np.stack([np.cos(yaw) * np.cos(pit), np.sin(yaw) * np.cos(pit), -np.sin(pit)], 1)
        )
        phase, label, contact = [], [], []
        for s in cv.SIDES:
            pt, pv = self._phase[s]
            phase.append(np.interp(ts, pt, pv) % 1.0)
            k = np.searchsorted(self._mhe[s], ts, side="right")
            label.append(np.array(self._mhe_label[s])[k])
            on, off = self._contact[s]
            j = np.searchsorted(on, ts, side="right") - 1
            contact.append((j >= 0) & (ts <= off[np.maximum(j, 0)]))
        return ReferenceState(
            t=ts,
            q=v[:, :nq],
            qd=d1[:, :nq],
            qdd=d2[:, :nq],
            pelvis_pos=v[:, nq : nq + 3],
            pelvis_vel=d1[:, nq : nq + 3],
            pelvis_acc=d2[:, nq : nq + 3],
            pelvis_quat=euler_to_quat(e[:, 0], e[:, 1], e[:, 2]),
            pelvis_angvel=w,
            phase=np.stack(phase, 1),
            label=np.stack(label, 1),
            contact=np.stack(contact, 1),
            ankle_pos=v[:, nq + 6 : nq + 12].reshape(-1, 2, 3),
            thigh_deg=np.degrees(v[:, nq + 12 : nq + 14]),
            com=v[:, nq + 14 : nq + 17],
            com_vel=d1[:, nq + 14 : nq + 17],
            com_acc=d2[:, nq + 14 : nq + 17],
            zmp=_zmp(v[:, nq + 14 : nq + 17], d2[:, nq + 14 : nq + 17], v[:, nq + 19]),
            foot_pitch=v[:, nq + 17 : nq + 19],
        )

    def sample(self, t: float) -> ReferenceState:
        """The reference at time ``t`` (s): fields without the leading dimension."""
        t = min(max(float(t), self.t0), self.t_end)
        i = min(int((t - self.t0) / self.dt), self._n - 2)
        x = t - (self.t0 + i * self.dt)
        c = self._c[i]  # (4, m)
        v = ((c[0] * x + c[1]) * x + c[2]) * x + c[3]
        d1 = (3 * c[0] * x + 2 * c[1]) * x + c[2]
        d2 = 6 * c[0] * x + 2 * c[1]
        nq = self._nq
        yaw, pit, rol = v[nq + 3], v[nq + 4], v[nq + 5]
        dy, dp, dr = d1[nq + 3], d1[nq + 4], d1[nq + 5]
        cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pit), math.sin(pit)
        w = np.array([-dp * sy + dr * cy * cp, dp * cy + dr * sy * cp, dy - dr * sp])
        phase, label, contact = np.empty(2), [], np.empty(2, bool)
        for k, s in enumerate(cv.SIDES):
            pt, pv = self._phase[s]
            phase[k] = np.interp(t, pt, pv) % 1.0
            label.append(self._mhe_label[s][bisect.bisect_right(self._mhe_list[s], t)])
            on, off = self._contact_list[s]
            j = bisect.bisect_right(on, t) - 1
            contact[k] = j >= 0 and t <= off[max(j, 0)]
        return ReferenceState(
            t=t,
            q=v[:nq],
            qd=d1[:nq],
            qdd=d2[:nq],
            pelvis_pos=v[nq : nq + 3],
            pelvis_vel=d1[nq : nq + 3],
            pelvis_acc=d2[nq : nq + 3],
            pelvis_quat=euler_to_quat(yaw, pit, rol),
            pelvis_angvel=w,
            phase=phase,
            label=np.array(label),
            contact=contact,
            ankle_pos=v[nq + 6 : nq + 12].reshape(2, 3),
            thigh_deg=np.degrees(v[nq + 12 : nq + 14]),
            com=v[nq + 14 : nq + 17],
            com_vel=d1[nq + 14 : nq + 17],
            com_acc=d2[nq + 14 : nq + 17],
            zmp=_zmp(v[nq + 14 : nq + 17], d2[nq + 14 : nq + 17], v[nq + 19]),
            foot_pitch=v[nq + 17 : nq + 19],
        )

    def contact_points(self, t: float) -> np.ndarray:
        """(K, 3) world points, m, where the planned stance feet touch the ground at ``t``:
        the bottoms of the humanoid's sole contact spheres (heel at +-0.25, toe at +-0.35 of
        the foot width, as :mod:`exosim.humanoid`) that lie within ``CONTACT_TOL_M`` of the
        footstep's surface plane (so only the heel pair during the heel rocker and only the
        front pair once the heel has risen), none that hangs over a stair nosing. K is 0, 2,
        4, 6 or 8."""
        st = self.sample(t)
        geo = self.plan.geometry
        r = geo.contact_inset
        pts = []
        for k, s in enumerate(cv.SIDES):
            if not st.contact[k]:
                continue
            on = [f for f in self.plan.of_side(s) if f.t_contact <= t <= f.t_toe_off]
            beta = st.foot_pitch[k]
            a = st.ankle_pos[k]
            hx, tx = -geo.heel_back + r, geo.toe_fwd - r
            # a heel or toe hanging over a nosing of its own tread touches nothing
            edges = [xe for xe, ze in self.plan.stair_edges if on and abs(ze - on[-1].z) < 1e-3]
            for lx, fy in ((hx, 0.25), (tx, 0.35)):
                dx, dz = rotate_xz(beta, lx, -geo.ankle_height + r)
                px = a[0] + dx
                if on:  # height of the sphere's bottom above the footstep's surface plane
                    f = on[-1]
                    if a[2] + dz - r - (f.z + math.tan(f.pitch) * (px - f.x)) > CONTACT_TOL_M:
                        continue
                if any((on[-1].x - xe) * (px - xe) < 0 for xe in edges):
                    continue
                for sg in (1.0, -1.0):
                    pts.append([px, a[1] + sg * fy * geo.foot_width, a[2] + dz - r])
        return np.array(pts, float).reshape(-1, 3)

    def support_polygon(self, t: float) -> np.ndarray:
        """(V, 2) convex hull (x, y), m, counter-clockwise, of :meth:`contact_points`."""
        p = self.contact_points(t)[:, :2]
        if len(p) < 3:
            return p
        p = p[np.lexsort((p[:, 1], p[:, 0]))]

        def half(pts):
            h: list = []
            for q in pts:
                while len(h) >= 2 and _cross2(h[-1] - h[-2], q - h[-2]) <= 0:
                    h.pop()
                h.append(q)
            return h

        lower, upper = half(p), half(p[::-1])
        return np.array(lower[:-1] + upper[:-1])

    def thigh_deg(self, side: str, ts) -> np.ndarray:
        """Reference thigh angle of leg ``side`` at times ``ts``, deg (+ = flexion)."""
        v, _, _ = self._eval(np.clip(np.asarray(ts, float).reshape(-1), self.t0, self.t_end))
        return np.degrees(v[:, self._nq + 12 + cv.SIDES.index(side)])

    def intended_thigh_next_stride(self, side: str, t: float) -> np.ndarray:
        """The oracle forecast: thigh angle (deg) of the leg's next stride, (100,).

        The stride from the first planned MHE at or after ``t`` to the MHE after it, sampled
        at 100 points uniform in time (phase 0, 0.01, ..., 0.99). Near the end of the walk,
        where no whole stride is left, the last stretch up to the end is sampled instead.
        """
        m = self._mhe[side]
        k = int(np.searchsorted(m, t, side="left"))
        if k + 1 < len(m):
            a, b = m[k], m[k + 1]
        else:
            a, b = (m[-1] if len(m) else self.t0), self.t_end
            a = min(a, b - 0.5)
        return self.thigh_deg(side, a + (b - a) * np.arange(100) / 100.0)

    def strides(self, side: str) -> list[tuple[float, float, str]]:
        """(t_start, t_end, label) of every complete MHE-to-MHE stride of leg ``side``."""
        m = self._mhe[side]
        labs = self._mhe_label[side]
        return [(float(m[i]), float(m[i + 1]), labs[i + 1]) for i in range(len(m) - 1)]


def reference_for_route(
    route, subject: Subject, seed: int = 0, method: str = "geometric", smooth_config=None
) -> ReferenceTrajectory:
    """Plan and build the reference of ``subject`` walking ``route`` from one seed
    (``method`` and ``smooth_config`` as :func:`build_reference`)."""
    rng = np.random.default_rng(seed)
    plan = plan_footsteps(route, subject, rng)
    return build_reference(plan, route, subject, rng, method, smooth_config)


def thigh_cycles(ref: ReferenceTrajectory) -> dict[str, np.ndarray]:
    """Per terrain label: (K, 100) reference thigh cycles (deg) of every stride of both legs
    whose stride label is that terrain and which is no transition stride."""
    out: dict[str, list[np.ndarray]] = {}
    for s in cv.SIDES:
        strides = ref.strides(s)
        for i, (a, b, lab) in enumerate(strides):
            prev_lab = strides[i - 1][2] if i > 0 else None
            nxt_lab = strides[i + 1][2] if i + 1 < len(strides) else None
            if prev_lab != lab or nxt_lab != lab:
                continue
            out.setdefault(lab, []).append(ref.thigh_deg(s, a + (b - a) * np.arange(100) / 100))
    return {k: np.array(v) for k, v in out.items()}


def thigh_stats(cycles: np.ndarray) -> dict[str, float]:
    """Mean over strides of peak flexion, peak extension and range, deg."""
    return {
        "peak_flexion": float(cycles.max(axis=1).mean()),
        "peak_extension": float(cycles.min(axis=1).mean()),
        "range": float((cycles.max(axis=1) - cycles.min(axis=1)).mean()),
    }


def plot_reference(ref: ReferenceTrajectory, path) -> dict[str, dict[str, float]]:
    """PNG at ``path``: mean +- sd reference thigh cycle per terrain (phase 0 = MHE), the
    template curve dashed, and the gait.md bands (peak flexion / extension) shaded.

    Returns the per-terrain thigh statistics that were drawn (deg).
    """
    import matplotlib

    matplotlib.use("Agg")
    from exosim.gait.templates import THIGH_BANDS

    import matplotlib.pyplot as plt

    cyc = thigh_cycles(ref)
    labels = [lab for lab in cv.TERRAIN_LABELS if lab in cyc]
    fig, axes = plt.subplots(1, max(len(labels), 1), figsize=(3.2 * max(len(labels), 1), 3.2))
    axes = np.atleast_1d(axes)
    ph = np.arange(100)
    stats = {}
    for ax, lab in zip(axes, labels, strict=False):
        c = cyc[lab]
        m, sd = c.mean(0), c.std(0)
        (fl, fh), (el, eh), _rng = THIGH_BANDS[lab]
        ax.axhspan(fl, fh, color="tab:green", alpha=0.15, label="band: peak flexion")
        ax.axhspan(el, eh, color="tab:blue", alpha=0.15, label="band: peak extension")
        ax.fill_between(ph, m - sd, m + sd, color="k", alpha=0.2)
        ax.plot(ph, m, "k", label=f"reference (n={len(c)})")
        inc = 9.0 if lab in ("RA", "RD") else 0.0
        ax.plot(ph, template_for(lab, inc).eval("thigh", ph / 100), "r--", lw=1, label="template")
        st = thigh_stats(c)
        stats[lab] = st
        ax.set_title(
            f"{lab}: {st['peak_flexion']:.0f}/{st['peak_extension']:.0f}/{st['range']:.0f}"
        )
        ax.set_xlabel("stride % from MHE")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("thigh angle, deg (+ flexion)")
    axes[0].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return stats
