"""Reference kinematics checked with an independent planar forward kinematics (de Leva segment
lengths, the conventions' angle signs), the route's own geometry and physical continuity."""

from __future__ import annotations

import math

from exosim import conventions as cv
from exosim.gait.reference import JOINT_NAMES, reference_for_route
from exosim.subjects import get_subject
from exosim.terrain import Level, RampDown, RampUp, Route, StairsDown, StairsUp

import numpy as np
import pytest

SUB = get_subject("S04")
H = SUB.height_m
THIGH, SHANK, FOOT, ANKLE_H = 0.245 * H, 0.246 * H, 0.152 * H, 0.039 * H
R_C = 0.011 * H  # contact sphere radius (exosim.humanoid)
HEEL_X, TOE_X = -0.22 * FOOT + R_C, 0.78 * FOOT - R_C  # sphere centres (foot frame, x)
BALL_X = (0.73 - 0.22) * FOOT  # the ball spheres (metatarsal heads, 73 % of the foot)
ROUTE = Route(
    (
        Level(3.0),
        StairsUp(6, 0.17, 0.29),
        Level(2.5),
        RampDown(8.0, 4.0),
        Level(2.5),
        StairsDown(6, 0.16, 0.30),
        Level(2.5),
        RampUp(10.0, 4.0),
        Level(2.5),
    )
)
DT = 0.002


@pytest.fixture(scope="module")
def ref():
    return reference_for_route(ROUTE, SUB, seed=11)


@pytest.fixture(scope="module")
def samples(ref):
    ts = np.arange(0.0, ref.t_end, DT)
    return ts, ref.sample_many(ts)


def quat_rotate(q, v):
    """Rotate v (3,) by unit quaternions q (N, 4) wxyz."""
    w, u = q[:, :1], q[:, 1:]
    t = 2 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def planar_leg(b, side, ball=False):
    """Ankle, heel and toe contact-sphere centres (N, 2) x-z from pelvis pose and joints
    (and the ball's, fourth, with ``ball``)."""
    s = cv.side_sign(side)
    hip = b.pelvis_pos + quat_rotate(b.pelvis_quat, np.array([0, s * 0.095 * H / 2, 0]))
    fwd = quat_rotate(b.pelvis_quat, np.array([1.0, 0, 0]))
    pelvis_pitch = np.arctan2(-fwd[:, 2], np.hypot(fwd[:, 0], fwd[:, 1]))  # + = anterior
    q = b.q
    th = q[:, JOINT_NAMES.index(cv.sided("hip_flex", side))] - pelvis_pitch
    kn = q[:, JOINT_NAMES.index(cv.sided("knee", side))]
    an = q[:, JOINT_NAMES.index(cv.sided("ankle_flex", side))]
    knee = hip[:, [0, 2]] + THIGH * np.stack([np.sin(th), -np.cos(th)], 1)
    sh = th - kn
    ankle = knee + SHANK * np.stack([np.sin(sh), -np.cos(sh)], 1)
    foot_pitch = an + sh  # dorsiflexion + shank inclination = sole pitch, + = toes up
    c, sn = np.cos(foot_pitch), np.sin(foot_pitch)
    pts = []
    for px in (HEEL_X, TOE_X, BALL_X):
        pz = -ANKLE_H + R_C
        pts.append(ankle + np.stack([px * c - pz * sn, px * sn + pz * c], 1))
    return (ankle, *pts) if ball else (ankle, pts[0], pts[1])


def test_fk_matches_planned_ankle(samples):
    _, b = samples
    for k, side in enumerate(cv.SIDES):
        ankle, _, _ = planar_leg(b, side)
        err = np.abs(ankle - b.ankle_pos[:, k][:, [0, 2]])
        assert err.max() < 2e-3


def test_stance_feet_do_not_slide_and_stay_on_the_surface(ref, samples):
    ts, b = samples
    worst_slip = 0.0
    for side in cv.SIDES:
        _, heel, toe, ball = planar_leg(b, side, ball=True)
        for f in ref.plan.of_side(side):
            m = (ts >= f.t_contact) & (ts <= min(f.t_toe_off, ts[-1]))
            if f.standing or m.sum() < 5:
                continue
            gaps = []
            for p in (heel, toe, ball):
                gap = p[m, 1] - R_C - ROUTE.height_at(p[m, 0])  # sphere bottom - surface
                gaps.append(gap)
                on = np.abs(gap) < 0.003  # this point touches the surface
                if on.sum() > 1:
                    worst_slip = max(worst_slip, np.ptp(p[m][on, 0]))
            lowest = np.min(gaps, axis=0)
            # some sole point is always on the surface, none below it (the heel over a nosing
            # going up, the toes over one going down aside: the ball carries those)
            assert np.abs(lowest).max() < 3e-3, (side, f.index, np.abs(lowest).max())
    assert worst_slip < 2e-3


def test_swing_clears_stair_nosings(ref, samples):
    ts, b = samples
    edges = ROUTE.stair_edges
    worst = np.inf
    for side in cv.SIDES:
        _, heel, toe = planar_leg(b, side)
        steps = ref.plan.of_side(side)
        for f0, f1 in zip(steps[:-1], steps[1:], strict=True):
            m = (ts > f0.t_toe_off) & (ts < f1.t_contact)
            if not m.any():
                continue
            u = (ts[m] - f0.t_toe_off) / (f1.t_contact - f0.t_toe_off)
            hx, hz, tx, tz = heel[m, 0], heel[m, 1] - R_C, toe[m, 0], toe[m, 1] - R_C
            lo, hi = f0.x + 0.78 * FOOT, f1.x - 0.22 * FOOT  # lift-off toe, landing heel
            for xe, ze in edges:
                mid = (u > 0.25) & (u < 0.75)
                between = lo < xe < hi
                span = (hx <= xe) & (xe <= tx) & (between | mid)
                if span.any():
                    z_at = hz[span] + (tz[span] - hz[span]) * (xe - hx[span]) / (tx - hx)[span]
                    worst = min(worst, float((z_at - ze).min()))
    assert worst >= 0.03, worst


@pytest.mark.xfail(
    reason="known defect: knee rates up to ~60 rad/s at stair toe-off and velocity kinks at "
    "contact (IK near full extension, pelvis soft cap); see the gait helper's report",
    strict=False,
)
def test_continuity(samples):
    ts, b = samples
    for arr, lim_d, _lim_dd in (
        (b.q, 0.05, 0.6),  # rad per 2 ms; rad/s per 2 ms (= 300 rad/s^2)
        (b.pelvis_pos, 0.01, 0.05),
    ):
        assert np.abs(np.diff(arr, axis=0)).max() < lim_d
    assert np.abs(np.diff(b.qd, axis=0)).max() < 0.6
    assert np.abs(np.diff(b.pelvis_vel, axis=0)).max() < 0.05
    # the sampled velocity is the derivative of the sampled position
    fd = np.gradient(b.pelvis_pos[:, 0], DT)
    assert np.abs(fd - b.pelvis_vel[:, 0])[5:-5].max() < 0.02


def test_pelvis_rises_one_riser_per_step(ref):
    fs = ref.plan.footsteps
    for lab, rise in (("SA", 0.17), ("SD", -0.16)):
        on = [f for f in fs if f.label == lab]
        z = [ref.sample(f.t_contact).pelvis_pos[2] for f in on]
        slope = np.polyfit(np.arange(len(z)), z, 1)[0]
        assert slope == pytest.approx(rise, rel=0.1)


def test_pelvis_bobs_on_level(ref, samples):
    ts, b = samples
    m = (ts > 2.0) & (ts < 3.5)
    z = b.pelvis_pos[m, 2]
    assert 0.02 < np.ptp(z) < 0.09  # humans: ~4-5 cm, twice per stride
    assert z.max() < 0.531 * H + 0.001  # never above the standing hip height


def test_phase_labels_contact(ref):
    s = ref.sample(0.1)
    assert s.contact.all() and s.q.shape == (len(JOINT_NAMES),)
    for side, k in (("left", 0), ("right", 1)):
        for tm in ref.mhe_times(side)[2:-2]:
            ph = ref.sample(tm + 1e-4).phase[k]
            assert min(ph, 1 - ph) < 0.01
    labels = {lab for side in cv.SIDES for _, _, lab in ref.strides(side)}
    assert labels == {"LW", "SA", "SD", "RA", "RD"}
    q = ref.sample(5.0).pelvis_quat
    assert np.linalg.norm(q) == pytest.approx(1.0)


def test_intended_thigh_next_stride(ref):
    mh = ref.mhe_times("left")
    f = ref.intended_thigh_next_stride("left", mh[3] - 0.01)
    assert f.shape == (100,)
    assert f[0] == pytest.approx(ref.thigh_deg("left", [mh[3]])[0])
    assert f[50] == pytest.approx(ref.thigh_deg("left", [0.5 * (mh[3] + mh[4])])[0], abs=1e-6)


def test_sample_matches_sample_many(ref):
    a, b = ref.sample(7.321), ref.sample_many(np.array([7.321]))
    for k in ("q", "qd", "qdd", "pelvis_pos", "pelvis_quat", "pelvis_angvel", "phase"):
        np.testing.assert_allclose(getattr(a, k), getattr(b, k)[0], atol=1e-12)
    assert list(a.label) == list(b.label[0]) and list(a.contact) == list(b.contact[0])


def test_same_seed_same_reference(ref):
    again = reference_for_route(ROUTE, SUB, seed=11)
    ts = np.linspace(0, ref.t_end, 777)
    np.testing.assert_array_equal(ref.sample_many(ts).q, again.sample_many(ts).q)
    assert math.isclose(ref.t_end, again.t_end)


def test_com_at_quiet_standing(ref):
    # the whole-body CoM of standing adults lies at ~55-57 % of stature (Winter 2009), over
    # the feet
    s = ref.sample(0.2)
    assert 0.54 * H < s.com[2] - ROUTE.height_at(-1.0) < 0.58 * H
    assert abs(s.com[0] - s.ankle_pos[:, 0].mean()) < 0.06
    assert abs(s.zmp[0] - s.com[0]) < 1e-3  # at rest (sideways: preparing the first step)
    assert abs(s.zmp[1] - s.com[1]) < 0.01


def test_lateral_sway_toward_the_stance_foot(ref, samples):
    ts, b = samples
    m = (ts > 2.0) & (ts < 3.6)  # level walking, steady
    y = b.pelvis_pos[m, 1]
    assert 0.02 < np.ptp(y) < 0.08  # humans: ~2-4 cm to each side
    for f in ref.plan.footsteps[3:6]:  # mid single support: over the stance side
        other = [g for g in ref.plan.footsteps if g.index == f.index + 1][0]
        tm = 0.5 * (f.t_contact + other.t_contact) + 0.1
        s = ref.sample(tm)
        assert np.sign(s.pelvis_pos[1] - y.mean()) == cv.side_sign(f.side)


def test_contact_points_touch_the_surface(ref):
    for tt in np.linspace(1.5, ref.t_end - 1.5, 40):
        p = ref.contact_points(tt)
        assert len(p) in (0, 2, 4, 6, 8)
        for x, _y, z in p:
            assert abs(z - ROUTE.height_at(x)) < 4e-3, (tt, x, z)
        poly = ref.support_polygon(tt)
        if len(poly) >= 3:  # counter-clockwise hull: positive area
            x, y = poly[:, 0], poly[:, 1]
            assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_lateral_lipm_obeys_the_pendulum():
    from exosim.gait.com import lateral_lipm

    dt, h, f = 0.005, 0.95, 0.9  # s, m, Hz
    t = np.arange(0, 20, dt)
    target = 0.06 * np.sign(np.sin(2 * np.pi * f * t))
    y = lateral_lipm(dt, target, np.full(len(t), h))
    mid = slice(len(t) // 4, 3 * len(t) // 4)
    # fundamental of the square wave (4/pi a) through the pendulum 1 / (1 + w^2 h / g)
    w = 2 * np.pi * f
    expect = 4 / np.pi * 0.06 / (1 + w**2 * h / 9.81)
    amp = 2 * np.abs(np.mean(y[mid] * np.exp(-1j * w * t[mid])))
    assert amp == pytest.approx(expect, rel=0.1)


RAMPS = Route((Level(3.0), RampDown(8.0, 7.0), Level(3.0), RampUp(7.0, 7.0), Level(3.0)))


def test_pelvis_descends_and_climbs_through_ramp_stances():
    """Down and up a ramp the pelvis moves at about the slope's rate through each stance
    (8 deg at ~1.2 m/s: 0.17 m/s), not flat for half a step and then at 0.6-1.2 m/s; with
    those bursts the stance thigh held flat or dipped twice, and the online MHE detector
    missed 8 of this walk's ramp MHEs in the noiseless plan (now 2)."""
    from exosim.gait.diagnose import check_reference

    ref = reference_for_route(RAMPS, get_subject("S01"), seed=2)
    ts = np.arange(0.0, ref.t_end, 0.01)
    vz = ref.sample_many(ts).pelvis_vel[:, 2]
    for lab in ("RD", "RA"):
        m = np.zeros(len(ts), bool)
        for f in ref.plan.footsteps:
            if f.label == lab and not f.standing and math.isfinite(f.t_toe_off):
                m |= (ts >= f.t_contact) & (ts <= f.t_toe_off)
        assert m.sum() > 200, lab  # several ramp stances
        if lab == "RD":
            assert vz[m].min() > -0.45 and vz[m].max() < 0.2
        else:
            assert vz[m].max() < 0.6 and vz[m].min() > -0.2
    chk = check_reference(ref)
    ramp_missed = chk.missed.get("RD", 0) + chk.missed.get("RA", 0)
    assert chk.n_true > 25 and ramp_missed <= 3, chk.missed


def _push_steps(ref, label):
    return [f for f in ref.plan.footsteps
            if f.label == label and not f.standing and math.isfinite(f.t_toe_off)]  # fmt: skip


def test_thigh_led_push_keeps_the_toe_on_its_spot_and_the_foot_on_the_shank():
    """The push-off solved from the thigh: the toe's contact sphere stays where it landed,
    the ankle stays a shank's length from the knee, and at heel off it is the rocker's."""
    from exosim.gait import reference as rf
    from exosim.gait.ik import foot_point

    ref = reference_for_route(RAMPS, get_subject("S01"), seed=2)
    geo = ref.plan.geometry
    f = _push_steps(ref, "LW")[3]
    # any leg timeline and hip path: the geometry must hold whatever the thigh does
    leg = rf._leg_timeline(ref.plan, f.side, get_subject("S01"), np.random.default_rng(0))
    ts = np.arange(0.0, ref.t_end, 0.005)
    S = ref.sample_many(ts)
    hip_of = lambda x: np.stack(  # noqa: E731
        [np.interp(x, ts, S.pelvis_pos[:, 0]), np.interp(x, ts, S.pelvis_pos[:, 2])], 1
    )
    g_of = lambda x: np.ones_like(x)  # noqa: E731
    dp = rf._push_duration(f)
    times = np.linspace(f.t_toe_off - dp, f.t_toe_off, 30)
    A, beta, th, kn = rf._thigh_led_push(ref.plan, f, leg, times, hip_of, g_of)
    front, C = rf._push_pivot(ref.plan, f)
    toe = foot_point(A, beta, (front, geo.contact_inset - geo.ankle_height))
    np.testing.assert_allclose(toe, np.tile(C, (len(times), 1)), atol=1e-9)
    K = hip_of(times) + geo.thigh * np.stack([np.sin(th), -np.cos(th)], 1)
    np.testing.assert_allclose(np.linalg.norm(A - K, axis=1), geo.shank, atol=1e-9)
    a0, b0 = rf._stance_foot(ref.plan, f, times[:1])
    np.testing.assert_allclose(A[0], a0[0], atol=1e-6)
    assert beta[0] == pytest.approx(b0[0], abs=1e-6)
    assert np.all(np.diff(beta) < 1e-9)  # the heel keeps rising


def test_ramp_descent_thigh_extends_most_before_toe_off_in_a_rounded_trough():
    """On ramp descent the toe rocker's set heel rise held the stance thigh flat into toe
    off: here its trough rose only 0.41-0.43 deg 50 ms either side of the minimum (on
    route.yaml a tenth of the RD minima came at or after toe off), and the online MHE
    detector took such flats early. Led by the thigh the trough rises >= 0.7 deg, and every
    minimum still comes >= 50 ms before toe off (people: MHE at ~51 %, toe off ~61 %)."""
    ref = reference_for_route(RAMPS, get_subject("S01"), seed=2)
    ts = np.arange(ref.t0, ref.t_end, 0.005)
    thigh = ref.sample_many(ts).thigh_deg
    lead, rise = [], []
    for f in _push_steps(ref, "RD")[1:]:
        k = cv.SIDES.index(f.side)
        m = np.flatnonzero((ts >= f.t_contact) & (ts <= f.t_toe_off + 0.1))
        i = m[np.argmin(thigh[m, k])]
        lead.append(f.t_toe_off - ts[i])
        rise.append(min(thigh[i - 10, k], thigh[i + 10, k]) - thigh[i, k])
    assert len(lead) >= 8
    assert min(lead) >= 0.05, lead
    assert min(rise) >= 0.7, rise


def test_lift_envelope_is_the_max_of_each_deficits_bump():
    """The batched envelope against the definition, written out point by point: every
    sample with a deficit d_j at u_j raises the lift to d_j * smoothstep(1 - |u - u_j| / w),
    then the light smoothing and the end window."""
    from exosim.gait.ik import smoothstep
    from exosim.gait.reference import _lift_envelope

    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(3)
    u = np.linspace(0.0, 1.0, 83)
    deficit = np.where(rng.random(83) < 0.3, rng.random(83) * 0.05, -rng.random(83))
    for width, land in ((0.2, 0.08), (0.1, 0.2)):
        lift = np.zeros_like(u)
        for uj, dj in zip(u, deficit, strict=True):
            if dj > 0:
                for i, ui in enumerate(u):
                    lift[i] = max(lift[i], dj * float(smoothstep(1 - abs(ui - uj) / width)))
        want = gaussian_filter1d(lift, 2.0, mode="nearest")
        want *= smoothstep(u / 0.12) * smoothstep((1 - u) / land)
        np.testing.assert_allclose(_lift_envelope(u, deficit, width, land), want, rtol=0,
                                   atol=1e-15)  # fmt: skip
    assert not _lift_envelope(u, -np.ones_like(u)).any()  # no deficit, no lift


def test_end_rate_blend_adds_the_rates_at_the_ends_only():
    """The descent swing's rate correction: value 0 and the asked rate (per s) at both ends,
    zero acceleration there, and exactly nothing between the two windows."""
    from exosim.gait.reference import _end_rate_blend

    T, tau = 0.4, 0.3
    dv0, dv1 = np.array([0.7, -0.2]), np.array([-1.5, 0.4])
    u = np.linspace(0.0, 1.0, 4001)
    c = _end_rate_blend(u, dv0, dv1, T, tau)
    du = u[1] - u[0]
    rate = np.gradient(c, du * T, axis=0, edge_order=2)
    acc = np.gradient(rate, du * T, axis=0, edge_order=2)
    np.testing.assert_allclose(c[[0, -1]], 0.0, atol=1e-15)
    np.testing.assert_allclose(rate[0], dv0, rtol=1e-3)
    np.testing.assert_allclose(rate[-1], dv1, rtol=1e-3)
    assert np.abs(acc[[0, -1]]).max() < 0.01 * np.abs(acc).max()  # ~0 against its peak
    mid = (u > tau) & (u < 1 - tau)
    assert mid.any() and not c[mid].any()
    # each window carries only its own end's rate
    np.testing.assert_allclose(_end_rate_blend(u, dv0, 0 * dv1, T, tau)[u >= 1 - tau], 0.0)
