"""Footstep plan and templates: geometry checked against the route's own segment numbers and
the literature bands of shared/reference/gait.md, not against the planner's internals."""

from __future__ import annotations

from pathlib import Path

from exosim.errors import TerrainError
from exosim.gait import plan_footsteps
from exosim.gait.templates import THIGH_BANDS, template_for
from exosim.subjects import get_subject
from exosim.terrain import Level, RampDown, RampUp, Route, StairsDown, StairsUp

import numpy as np
import pytest

MARGIN = 0.03  # no contact point within 3 cm of an edge
BALL_TO_NOSING = 0.01  # but a descent's ball, at least 1 cm behind the nosing ahead


def foot_points(height_m: float, x_ref: float) -> tuple[float, float, float]:
    """Contact points x: heel sphere, ball, toe sphere, from de Leva's foot length (0.152 h),
    the ankle 22 % of it ahead of the heel, contact spheres of radius 0.011 h at the sole
    ends (as exosim.humanoid) and the ball at 73 % of the foot."""
    L, r = 0.152 * height_m, 0.011 * height_m
    heel = x_ref - 0.22 * L
    return heel + r, heel + 0.73 * L, heel + L - r


STAIRS = Route(
    (Level(3.0), StairsUp(6, 0.17, 0.28), Level(2.5), StairsDown(7, 0.16, 0.30), Level(3.0))
)
MIXED = Route((Level(3.0), RampUp(8.0, 4.0), Level(2.0), RampDown(10.0, 4.0), Level(3.0)))


def treads(route):
    out = []
    x = 0.0
    for seg in route.segments:
        if isinstance(seg, StairsUp | StairsDown):
            asc = isinstance(seg, StairsUp)
            out += [(x + i * seg.tread, x + (i + 1) * seg.tread, asc) for i in range(seg.steps)]
        x += seg.length
    return out


@pytest.fixture(scope="module", params=["S01", "S06", "S07"])
def stair_plan(request):
    sub = get_subject(request.param)
    return sub, plan_footsteps(STAIRS, sub, np.random.default_rng(3))


def test_one_foot_per_tread_alternating(stair_plan):
    sub, plan = stair_plan
    sides = [f.side for f in plan.footsteps]
    assert all(a != b for a, b in zip(sides[:-1], sides[1:], strict=True))
    for a, b, _asc in treads(STAIRS):
        balls = [foot_points(sub.height_m, f.x)[1] for f in plan.footsteps]
        assert sum(a <= x <= b for x in balls) == 1, (a, b)


def test_feet_fully_on_treads(stair_plan):
    sub, plan = stair_plan
    for a, b, asc in treads(STAIRS):
        (f,) = [f for f in plan.footsteps if a <= foot_points(sub.height_m, f.x)[1] <= b]
        heel, ball, toe = foot_points(sub.height_m, f.x)
        # the ball well on the tread; going down it may come nearer the nosing ahead (its
        # contact stays on the tread), as people's does with the toes over the edge
        assert a + MARGIN <= ball <= b - (MARGIN if asc else BALL_TO_NOSING)
        if asc:  # toe clear of the next riser; heel on the tread or hanging off by >= 3 cm
            assert toe <= b - 0.02
            assert abs(heel - a) >= MARGIN - 1e-9
            assert a - heel <= 0.35 * (toe - heel)  # at most about a third of the foot
        else:  # heel clear of the riser behind; toe on the tread or hanging over the nosing
            assert heel >= a + 0.02
            assert toe <= b - MARGIN + 1e-9 or toe >= b + 0.01 - 1e-9
            # as people stand on a descent: the ball near the nosing, the toes over it
            assert b - 0.05 <= ball and toe > b
        assert f.label == ("SA" if asc else "SD")
        # the footstep stands on its tread's plane, even with the ankle over the nosing
        assert f.z == pytest.approx(STAIRS.height_at(0.5 * (a + b)), abs=1e-9)


@pytest.mark.parametrize("route", [STAIRS, MIXED], ids=["stairs", "ramps"])
def test_no_foot_near_an_edge(route):
    sub = get_subject("S03")
    plan = plan_footsteps(route, sub, np.random.default_rng(1))
    edges = np.vstack([route.stair_edges, route.ramp_ends])  # [x, z]
    on_tread = [(a, b) for a, b, _ in treads(route)]
    for f in plan.footsteps:
        heel, ball, toe = foot_points(sub.height_m, f.x)
        for xe, ze in edges:
            for name, p in (("heel", heel), ("ball", ball), ("toe", toe)):  # sagittal, sole level
                descent_ball = name == "ball" and f.label == "SD" and xe > ball
                near = BALL_TO_NOSING if descent_ball else MARGIN
                assert np.hypot(p - xe, route.height_at(p) - ze) >= near - 1e-6, (f.index, p)
        edges_x = edges[:, 0]
        if not any(a <= ball <= b for a, b in on_tread):  # level / ramp: no edge under the foot
            assert not any(heel - MARGIN < e < toe + MARGIN for e in edges_x), f.index


@pytest.mark.parametrize("sid", ["S01", "S07", "S10"])
def test_level_speed_and_cadence(sid):
    sub = get_subject(sid)
    plan = plan_footsteps(Route((Level(25.0),)), sub, np.random.default_rng(0))
    fs = [f for f in plan.footsteps if not f.standing][4:-4]  # steady state
    dist = fs[-1].x - fs[0].x
    dur = fs[-1].t_contact - fs[0].t_contact
    assert dist / dur == pytest.approx(sub.style.level_speed_mps, rel=0.05)
    cadence = 60.0 * (len(fs) - 1) / dur
    assert 100 <= cadence <= 125  # healthy adults, steps/min


def test_stair_stride_time(stair_plan):
    _, plan = stair_plan
    fs = plan.footsteps
    for i in range(len(fs) - 2):
        if fs[i].label in ("SA", "SD") and fs[i + 2].label == fs[i].label:
            assert 1.1 <= fs[i + 2].t_contact - fs[i].t_contact <= 1.4 * 1.1  # + variability


def test_ramp_cadence():
    sub = get_subject("S05")
    route = Route((Level(2.0), RampUp(9.0, 12.0), Level(2.0), RampDown(9.0, 12.0), Level(2.0)))
    plan = plan_footsteps(route, sub, np.random.default_rng(0))
    for lab, hz in (("RA", 0.92), ("RD", 0.99)):
        fs = [f for f in plan.footsteps if f.label == lab and not f.transition][1:-1]
        stride = 2 * (fs[-1].t_contact - fs[0].t_contact) / (len(fs) - 1)
        assert 1 / stride == pytest.approx(hz, rel=0.06)


def test_events_per_leg_in_order(stair_plan):
    _, plan = stair_plan
    for side in ("left", "right"):
        ev = sorted((e for e in plan.events if e.side == side), key=lambda e: e.t)
        kinds = [e.kind for e in ev]
        for a, b in zip(kinds[:-1], kinds[1:], strict=True):
            assert (a, b) in {("HS", "MHE"), ("MHE", "TO"), ("TO", "HS")}, kinds
        for f in plan.of_side(side):
            if not f.standing and np.isfinite(f.t_toe_off):
                assert f.t_contact < f.t_mhe < f.t_toe_off


def test_same_seed_same_plan_other_seed_differs():
    sub = get_subject("S02")
    a = plan_footsteps(STAIRS, sub, np.random.default_rng(7))
    b = plan_footsteps(STAIRS, sub, np.random.default_rng(7))
    c = plan_footsteps(STAIRS, sub, np.random.default_rng(8))
    assert a == b
    ta = np.diff([f.t_contact for f in a.footsteps[2:]])
    tc = np.diff([f.t_contact for f in c.footsteps[2:]])
    n = min(len(ta), len(tc))
    rel = np.abs(ta[:n] - tc[:n]) / ta[:n]
    assert 0.005 < rel.mean() < 0.1  # a few percent


# --- templates ----------------------------------------------------------------------------
CASES = [("LW", 0), ("SA", 0), ("SD", 0), ("RA", 5), ("RA", 9), ("RA", 13), ("RD", 5),
         ("RD", 9), ("RD", 13)]  # fmt: skip


@pytest.mark.parametrize("label,inc", CASES)
@pytest.mark.parametrize("amp", [0.96, 1.0, 1.04])
def test_template_thigh_in_bands(label, inc, amp):
    t = template_for(label, inc).scaled(amp)
    th = t.eval("thigh", np.arange(1000) / 1000)
    (fl, fh), (el, eh), (rl, rh) = THIGH_BANDS[label]
    assert fl + 1 <= th.max() <= fh - 1
    assert el + 1 <= th.min() <= eh - 1
    assert rl + 1 <= th.max() - th.min() <= rh - 1
    k = int(np.argmin(th))
    assert min(k, 1000 - k) <= 30  # the minimum (MHE) at phase 0 within 3 %


def test_template_orderings():
    st = {lab: template_for(lab, 9.0 if lab[0] == "R" else 0.0).thigh_stats() for lab in
          ("LW", "SA", "SD", "RA", "RD")}  # fmt: skip
    assert st["SA"][0] > st["RA"][0] > st["LW"][0] > st["RD"][0]
    assert st["SA"][2] > st["LW"][2] > st["SD"][2]


def test_template_events_and_knee():
    sa, sd, lw = template_for("SA"), template_for("SD"), template_for("LW")
    # Bovi 2011: SA thigh peaks near foot contact, SD knee flexes deeply for the step down
    assert abs(sa.eval("thigh", sa.phase_hs) - sa.thigh_stats()[0]) < 3
    assert sd.eval("knee", np.linspace(0, 1, 200)).max() > 80
    assert sd.eval("ankle", sd.phase_hs) < -10  # forefoot landing: plantarflexed
    assert lw.eval("ankle", lw.phase_hs) > -5  # heel strike
    assert lw.phase_to == pytest.approx(0.61 - 0.52, abs=0.01)


def test_lw_template_matches_myoassist():
    from pathlib import Path

    p = Path("/work/shared/reference/gait-data/myoassist_ref_kinematics_radians.csv")
    if not p.exists():
        pytest.skip("shared reference data not present")
    d = np.loadtxt(p, delimiter=",")
    hip = np.degrees(np.pi - d[:, 1])  # README: hip flexion = pi - col (left)
    i0 = int(np.argmin(hip))
    hip = np.roll(hip, -i0)
    t = template_for("LW").eval("thigh", np.arange(100) / 100)
    assert np.sqrt(np.mean((t - hip) ** 2)) < 1.0


def test_leg_geometry_is_de_leva():
    from exosim.gait import LegGeometry

    sub = get_subject("S06")
    h = sub.height_m
    geo = LegGeometry.from_subject(sub)
    assert geo == LegGeometry.from_height(h)
    assert geo.thigh == pytest.approx(0.245 * h) and geo.shank == pytest.approx(0.246 * h)
    assert geo.foot_length == pytest.approx(0.152 * h)
    assert geo.heel_back + geo.toe_fwd == pytest.approx(geo.foot_length)
    assert geo.contact_inset == pytest.approx(0.011 * h)


def _choose_step_loop(x, anchor, L, zones, cap):
    """The step choice written as plain loops (the rule of ``footsteps._choose_step``, one
    candidate and one remaining step count at a time), the vectorised planner's reference."""
    import math

    D = anchor - x
    if D <= 1e-9:
        return 0.0
    kmax = max(1, int(D / (0.55 * L)) + 1)
    grid = list(np.arange(0.55 * L, min(cap, 1.4 * L, D) + 1e-9, 0.004))
    grid += [D / k for k in range(1, kmax + 1) if 0.5 * L <= D / k <= min(1.45 * L, cap)]
    best, best_cost = None, math.inf
    for s in grid:
        xn = x + s
        if s > D + 1e-9 or (any(lo < xn < hi for lo, hi in zones) and abs(xn - anchor) > 1e-9):
            continue
        rest = D - s
        cost = (s / L - 1.0) ** 2
        if rest > 1e-6:
            fut = math.inf
            for k in range(max(1, int(rest / (1.45 * L))), int(rest / (0.5 * L)) + 2):
                sk = rest / k
                c = k * (sk / L - 1.0) ** 2
                pos = x + s + sk * np.arange(1, k)
                if any(((pos > lo) & (pos < hi)).any() for lo, hi in zones):
                    c += 0.5
                fut = min(fut, c)
            cost += fut / max(1.0, (rest / L) / 3.0) ** 2
        if cost < best_cost:
            best, best_cost = float(s), cost
    return best


def test_vectorised_step_choice_equals_the_loop_rule():
    from exosim.gait import footsteps as fp

    rng = np.random.default_rng(11)
    for _ in range(150):
        x, L = rng.uniform(-1, 5), rng.uniform(0.25, 0.9)
        anchor = x + rng.uniform(0.0, 10.0)
        cs = np.sort(rng.uniform(x, anchor + 1, rng.integers(0, 10)))
        zones = fp._merge([(c - rng.uniform(0.05, 0.3), c + rng.uniform(0.02, 0.1)) for c in cs])
        cap = rng.uniform(0.3, 1.5)
        want = _choose_step_loop(x, anchor, L, zones, cap)
        if want is None:
            with pytest.raises(TerrainError):
                fp._choose_step(x, anchor, L, zones, cap)
        else:
            assert fp._choose_step(x, anchor, L, zones, cap) == want


def test_steps_off_a_flight_grow_gradually(stair_plan):
    """Off the last tread a person does not take a full level stride at once: each free step
    is at most the previous one plus 0.2 of the level step, or 0.6 of a (jittered) level step
    if that is more (the planner's growth rule, which the candidate counts of the last steps
    before an anchor must obey as well)."""
    from exosim.gait.footsteps import nominal_step

    sub, plan = stair_plan
    L_lw = nominal_step(sub, "LW")[0]
    moving = [f for f in plan.footsteps if not f.standing]
    xs = [f.x for f in moving]
    flights = [(a, b) for a, b, _ in treads(STAIRS)]
    last_tread_ends = [flights[5][1], flights[12][1]]  # the ends of the two flights
    for x_end in last_tread_ends:
        i = next(k for k, x in enumerate(xs) if x > x_end)  # the first step off the flight
        steps = np.diff(xs[i - 1 : i + 3])
        prev = xs[i - 1] - xs[i - 2]
        for s in steps:
            assert s <= max(prev + 0.2 * L_lw, 0.6 * 1.05 * L_lw) * 1.02 + 1e-6, (x_end, steps)
            prev = s


def test_a_route_that_ends_on_a_flight_stops_on_the_apron():
    """Nobody stops dead on the last step of a flight: the walk goes on a few steps onto the
    level end apron (the route's own geometry: ``end_x`` and ``x_max``)."""
    route = Route((Level(3.0), StairsDown(6, 0.16, 0.30)))
    sub = get_subject("S01")
    plan = plan_footsteps(route, sub, np.random.default_rng(2))
    last = plan.footsteps[-1]
    assert route.end_x + 0.5 < last.x < route.x_max
    assert last.label == "LW"
    assert route.height_at(last.x) == pytest.approx(route.height_at(route.x_max - 0.01))


@pytest.mark.parametrize("seed,subject", [(1, "S01"), (10, "S03"), (26, "S10"), (36, "S01")])
def test_random_routes_always_get_a_plan(seed, subject):
    """Every drawn building route can be walked: where the growth rule and the edge margins
    leave no foothold before a flight, the planner takes a longer step (or steps straight onto
    the tread) instead of giving up. These draws once ended in "no admissible footstep"."""
    from exosim.scenario import load_scenario

    sc = load_scenario(Path(__file__).parents[2] / "scenarios" / "random.yaml", seed=seed)
    plan = plan_footsteps(sc.route, get_subject(subject), np.random.default_rng(sc.seed))
    xs = [f.x for f in plan.footsteps if not f.standing]
    assert xs[-1] > sc.route.end_x - 2.0  # it gets to the end of the route
    assert all(b >= a - 1e-9 for a, b in zip(xs[:-1], xs[1:], strict=False))  # onwards only


def test_template_eval_all_equals_each_channels_eval():
    from exosim.gait.templates import CHANNELS, template_for

    phi = np.linspace(-0.3, 1.7, 57)
    for lab, inc in (("LW", 0.0), ("SD", 0.0), ("RA", 9.0)):
        T = template_for(lab, inc)
        got = T.eval_all(phi)
        assert set(got) == set(CHANNELS)
        for c in CHANNELS:
            np.testing.assert_array_equal(got[c], T.eval(c, phi))
