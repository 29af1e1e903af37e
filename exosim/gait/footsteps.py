"""Footstep planning: where and when each foot lands on a route, from quiet standing to the end.

World frame as in :mod:`exosim.conventions`: x along the route, y to the person's left, z up.
A footstep is described by its *reference point*: the point of the sole straight below the
ankle joint when the foot is flat on the surface. Heel, ball (metatarsal heads) and toe tip
lie along the sole at fixed distances from it (:class:`LegGeometry`).

Rules (human gait facts from ``shared/reference/gait.md``):

- Level ground and ramps: step length and cadence from the subject's speed (stride frequency
  ``f = 0.455 + 0.38 v`` Hz through 0.74 Hz at 0.75 m/s and 0.93 Hz at 1.25 m/s), ramps a bit
  slower uphill and at a higher cadence downhill (about 0.92 / 0.99 Hz near 9 deg).
- Stairs: step-over-step, exactly one foot per tread, stride time ``2 tread / stair_speed``
  clipped to 1.1-1.4 s. On ascent the ball sits well on the tread and the toe keeps clear of
  the next riser (the heel may overhang the nosing by at least 3 cm where the tread is short);
  on descent the ball sits just behind the nosing with the toes over it.
- No contact point (heel, ball, toe) within ``EDGE_MARGIN_M`` of a stair edge or ramp end
  (but a descent's ball, which may come to ``DESCENT_BALL_GAP_M`` of the nosing ahead);
  before an anchor (a stair tread) or an edge, the last 2-3 steps are stretched or shortened
  evenly so the foot lands where it may.
- Stride-to-stride variability: step times and lengths jitter by ``GaitStyle.variability``
  (coefficient of variation), drawn from the caller's ``rng``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from exosim.anthropometry import SegmentLengths, segment_lengths
from exosim.conventions import SIDES, Side, side_sign
from exosim.errors import TerrainError
from exosim.subjects import Subject

import numpy as np

STAIRS = ("SA", "SD")  # the stair labels (one foot per tread)
EDGE_MARGIN_M = 0.035  # keep every contact point this far from an edge (>= 3 cm asked)
RISER_GAP_M = 0.025  # heel contact this far from the riser wall behind (descent)
TOE_OVERHANG_M = 0.01  # a toe contact over a nosing (descent) lies at least this far beyond it
# On descent the ball may come this close to the nosing ahead, the toes over it, as people
# stand going down: the heel then lands 8-9 cm clear of the nosing behind on 0.29-0.30 m
# treads (2-3 cm with the toe 3.5 cm inside the nosing, the rule before). With the descent
# swing of exosim.gait.reference (no forward lead, end rates matched locally), measured
# with exosim gait-check: route.yaml's stair-descent peak flexion 36-41 deg against 40-46,
# and 17 falls in 180 random walks against 21 (docs/gait_engine.md); with the ball at
# EDGE_MARGIN_M behind the nosing instead, S05 and S07 fell on route.yaml.
DESCENT_BALL_GAP_M = 0.015
TOE_RISER_GAP_M = 0.065  # toe contact this far from the next riser (ascent): room to lift
ASCENT_TOE_GAP_M = 0.08  # preferred toe contact to the next riser (ascent); the ball spheres
# carry a heel that overhangs the nosing behind
START_X_M = -1.0  # the person stands here (pelvis above the feet' reference points)
STAND_S = 0.8  # quiet standing before the first step, s
END_STAND_S = 1.0  # quiet standing after the last step, s
END_MARGIN_M = 0.4  # the leading foot stops this far before the end of the route
STOP_AFTER_M = 1.5  # ... or this far beyond it, on the end apron, after a last flight or ramp

# Fraction of the stride (from foot contact) at which toe off and maximum hip extension
# happen, per terrain (Bovi 2011 for LW/SA/SD; ramps interpolated from the literature).
DUTY = {"LW": 0.61, "SA": 0.67, "SD": 0.68, "RA": 0.62, "RD": 0.62}
# A free step is at most the previous one plus this fraction of the level step: off a flight
# the speed builds up over three steps (0.3: two steps, and the pelvis then surged).
STEP_GROWTH_FRAC = 0.2
MHE_FRACTION = {"LW": 0.52, "SA": 0.63, "SD": 0.36, "RA": 0.57, "RD": 0.53}


@dataclass(frozen=True)
class LegGeometry:
    """Leg and foot dimensions, m (de Leva 1996 fractions of height; see gait.md).

    The foot frame has its origin at the ankle joint; the sole is ``ankle_height`` below it.
    Heel, ball and toe are at ``-heel_back``, ``+ball_fwd`` and ``+toe_fwd`` along the sole.
    ``hip_width`` is the distance between the two hip joint centres.
    """

    thigh: float
    shank: float
    foot_length: float
    ankle_height: float
    heel_back: float
    ball_fwd: float
    toe_fwd: float
    hip_width: float
    step_width: float
    contact_inset: float  # heel/toe contact points lie this far inside the sole's ends
    foot_width: float = 0.0  # across the forefoot (contact spheres at +-0.25 / +-0.35 of it)

    @staticmethod
    def from_lengths(seg: SegmentLengths) -> LegGeometry:
        """Geometry from the subject's body numbers (:mod:`exosim.anthropometry`, the same the
        humanoid is built from); ball at 73 % of the foot, step width 0.07 of the height."""
        return LegGeometry(
            thigh=seg.thigh,
            shank=seg.shank,
            foot_length=seg.foot_length,
            ankle_height=seg.ankle_height,
            heel_back=seg.heel_to_ankle,
            ball_fwd=seg.ball_x,  # metatarsal heads
            toe_fwd=seg.foot_length - seg.heel_to_ankle,
            hip_width=seg.hip_width,
            step_width=0.07 * seg.height,
            contact_inset=seg.contact_radius,  # the humanoid's contact sphere radius
            foot_width=seg.foot_width,
        )

    @staticmethod
    def from_subject(subject: Subject) -> LegGeometry:
        """Geometry of ``subject`` (:func:`exosim.anthropometry.segment_lengths`)."""
        return LegGeometry.from_lengths(segment_lengths(subject))

    @staticmethod
    def from_height(height_m: float) -> LegGeometry:
        """Geometry of a person ``height_m`` tall (the anthropometry depends on height only)."""
        h = float(height_m)
        return LegGeometry.from_subject(Subject("geometry", h, 22.0 * h * h, "male"))

    @property
    def leg_length(self) -> float:
        """Hip joint to ankle joint with the knee straight, m."""
        return self.thigh + self.shank

    @property
    def standing_hip_height(self) -> float:
        """Hip joint height above the sole when standing (knee at 2 deg), m."""
        k = math.radians(2.0)
        d = math.sqrt(self.thigh**2 + self.shank**2 + 2 * self.thigh * self.shank * math.cos(k))
        return d + self.ankle_height


@dataclass(frozen=True)
class Footstep:
    """One foot placement. Positions m (world), times s, pitch rad (+ = toes up).

    ``x, y, z``: the reference point (sole below the ankle) on the surface. ``pitch`` is the
    surface incline under the foot. ``t_contact`` is heel contact on level/ramps and forefoot
    contact on stairs; ``t_toe_off`` is ``inf`` for the final stance. ``label`` is the terrain
    of the stride that lands here; ``transition`` is true when it differs from the label of
    the previous footstep of either foot. ``standing`` marks the two feet of quiet standing
    at the start (their ``t_contact`` is 0).
    """

    index: int
    side: Side
    t_contact: float
    t_toe_off: float
    x: float
    y: float
    z: float
    pitch: float
    label: str
    transition: bool = False
    standing: bool = False
    t_mhe: float = math.nan  # planned maximum hip extension of this leg during this stance


@dataclass(frozen=True)
class GaitEvent:
    """A gait event of one leg: ``kind`` in {"HS", "TO", "MHE"}, time s, footstep index."""

    t: float
    side: Side
    kind: str
    footstep: int


@dataclass(frozen=True)
class FootstepPlan:
    """The whole walk: footsteps in time order (sides alternate), events, geometry, timing."""

    footsteps: tuple[Footstep, ...]
    events: tuple[GaitEvent, ...]
    geometry: LegGeometry
    t_end: float
    stair_edges: tuple[tuple[float, float], ...] = field(default=())  # (x, z of the nosing)
    ramp_ends: tuple[float, ...] = field(default=())

    def of_side(self, side: str) -> list[Footstep]:
        side_sign(side)
        return [f for f in self.footsteps if f.side == side]

    def events_of(self, side: str, kind: str) -> np.ndarray:
        """Times, s, of the events ``kind`` of leg ``side`` in order."""
        return np.array([e.t for e in self.events if e.side == side and e.kind == kind])


# --- route queries ----------------------------------------------------------------------------
def _call(obj, name):
    v = getattr(obj, name)
    return v() if callable(v) else v


def route_segments(route) -> list[tuple[float, float, str, object]]:
    """``route.segment_bounds`` as a list of ``(x0, x1, label, segment)``."""
    return [tuple(s) for s in _call(route, "segment_bounds")]


def stair_flights(route) -> list[tuple[str, list[tuple[float, float]]]]:
    """Per stair segment: (label, treads as ``(x_back, x_front)``), m, in route order.

    Tread i of a flight spans ``[x0 + i tread, x0 + (i + 1) tread]`` (the last one flush with
    what follows; see :class:`exosim.terrain.segments.StairsUp`).
    """
    out = []
    for x0, _x1, label, seg in route_segments(route):
        if label in STAIRS:
            g = float(seg.tread)
            out.append((label, [(x0 + i * g, x0 + (i + 1) * g) for i in range(int(seg.steps))]))
    return out


def edge_positions(route) -> tuple[np.ndarray, np.ndarray]:
    """(stair edges ``[x, z]`` (K, 2), ramp ends ``[x, z]`` (2R, 2)) of the route, m."""
    return (
        np.asarray(_call(route, "stair_edges"), float).reshape(-1, 2),
        np.asarray(_call(route, "ramp_ends"), float).reshape(-1, 2),
    )


def surface_pitch(route, x: float, label: str) -> float:
    """Surface incline at x, rad, + = rising along +x (0 on level ground and treads)."""
    if label not in ("RA", "RD"):
        return 0.0
    dz = route.height_at(x + 0.01) - route.height_at(x - 0.01)
    return math.atan2(dz, 0.02)


# --- nominal gait parameters -------------------------------------------------------------------
def stride_frequency_hz(speed_mps: float) -> float:
    """Level-walking stride frequency, Hz, through 0.74 Hz at 0.75 m/s and 0.93 at 1.25."""
    return 0.455 + 0.38 * speed_mps


def nominal_step(
    subject: Subject, label: str, incline_deg: float = 0.0, tread_m: float = 0.28
) -> tuple[float, float]:
    """(step length m, step time s) on terrain ``label`` (ramps: |incline| in deg)."""
    st = subject.style
    v = st.level_speed_mps
    f = stride_frequency_hz(v)
    if label == "LW":
        pass
    elif label == "RA":
        v *= 1.0 - 0.012 * abs(incline_deg)  # ~11 % slower at 9 deg
        f *= 1.0 - 0.0012 * abs(incline_deg)  # ~0.92 Hz at 9 deg
    elif label == "RD":
        v *= 1.0 - 0.004 * abs(incline_deg)
        f *= 1.0 + 0.0075 * abs(incline_deg)  # ~0.99 Hz at 9 deg
    elif label in STAIRS:
        stride_t = float(np.clip(2.0 * tread_m / st.stair_speed_mps, 1.1, 1.4))
        return tread_m, 0.5 * stride_t
    else:
        raise TerrainError(f"unknown terrain label {label!r}; expected LW, SA, SD, RA, RD")
    step_t = 0.5 / f
    return v * step_t * st.step_length_scale, step_t


# --- foot placement on a tread ----------------------------------------------------------------
def place_on_tread(
    geo: LegGeometry, x_back: float, x_front: float, ascent: bool, margin: float = EDGE_MARGIN_M
) -> float:
    """Reference-point x of a foot on the tread ``[x_back, x_front]`` (walking +x), m.

    Contact points: heel and toe contact spheres (``contact_inset`` inside the sole ends) and
    the ball. The riser walls (one ``rise`` below their nosing) only need ``RISER_GAP_M``.
    Ascent: a riser rises at ``x_front``; toe contact at least ``TOE_RISER_GAP_M`` from it,
    ball at least ``margin`` ahead of the nosing at ``x_back``; the heel contact either on the
    tread or overhanging the nosing by at least ``margin``; preferred toe contact
    ``ASCENT_TOE_GAP_M`` from the riser. Descent: a riser rises behind at ``x_back``; heel
    contact ``RISER_GAP_M`` from it, ball at least ``DESCENT_BALL_GAP_M`` before the nosing
    at ``x_front``; the toe contact either on the tread ``margin`` inside the nosing or at
    least ``TOE_OVERHANG_M`` beyond it; preferred: the ball that close to the nosing, the toes
    over it, as people stand on a descent (the heel then lands as far from the nosing behind
    as the foot allows, which the descent swing needs: :mod:`exosim.gait.reference`).
    Chooses the admissible position closest to the preferred one (the least violation of the
    rules if none is admissible). Raises TerrainError if the tread is too short for the ball.
    """
    if x_front - x_back < 2 * margin + 0.02:
        raise TerrainError(f"tread {x_front - x_back:.3f} m is too short to stand on")
    cands = np.arange(x_back - geo.toe_fwd, x_front + geo.heel_back, 0.001)
    r = geo.contact_inset  # heel and toe contacts are spheres this far inside the sole ends
    heel, ball, toe = cands - geo.heel_back + r, cands + geo.ball_fwd, cands + geo.toe_fwd - r
    front = margin if ascent else min(margin, DESCENT_BALL_GAP_M)
    viol = np.maximum(0, x_back + margin - ball) + np.maximum(0, ball - (x_front - front))
    if ascent:
        viol += np.maximum(0, toe - (x_front - TOE_RISER_GAP_M))
        viol += np.maximum(0, margin - np.abs(heel - x_back))
        pref = x_front - ASCENT_TOE_GAP_M + r - geo.toe_fwd
    else:
        viol += np.maximum(0, x_back + RISER_GAP_M - heel)
        # the toe contact on the tread (margin inside the nosing) or hanging beyond the edge
        viol += np.where(toe < x_front, np.maximum(0, toe - (x_front - margin)),
                         np.maximum(0, x_front + TOE_OVERHANG_M - toe))  # fmt: skip
        pref = x_front - front - geo.ball_fwd
    cost = viol * 1e3 + np.abs(cands - pref)
    k = int(np.argmin(cost))
    if viol[k] > 0 and margin > 0.0305:  # too tight for this foot: accept the 3 cm minimum
        return place_on_tread(geo, x_back, x_front, ascent, 0.0305)
    return float(cands[k])


def forbidden_intervals(geo: LegGeometry, edge_xs: list[float], margin: float) -> list:
    """Reference-point x intervals (lo, hi) in which the foot would touch within ``margin``
    of one of ``edge_xs``, merged and sorted."""
    return _merge([(x - geo.toe_fwd - margin, x + geo.heel_back + margin) for x in edge_xs])


def _merge(intervals) -> list:
    iv = sorted(intervals)
    merged: list[list[float]] = []
    for lo, hi in iv:
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return [tuple(m) for m in merged]


# --- the planner ---------------------------------------------------------------------------
def _in_zones(p: np.ndarray, zones) -> np.ndarray:
    """Boolean mask of ``p`` lying strictly inside one of the open intervals ``zones``."""
    if not zones:
        return np.zeros(p.shape, bool)
    z = np.asarray(zones, float).reshape(-1, 2)
    if np.all(z[1:, 0] > z[:-1, 1]) and np.all(z[:, 1] >= z[:, 0]):  # sorted, disjoint
        i = np.searchsorted(z[:, 0], p, side="left") - 1  # last zone with lo < p
        ok = i >= 0
        return ok & (p < z[np.maximum(i, 0), 1])
    return ((p[..., None] > z[:, 0]) & (p[..., None] < z[:, 1])).any(-1)


def _choose_step(x, anchor, L, zones, cap):
    """Next step length from reference x towards the fixed foothold ``anchor``, m.

    Minimises the squared relative deviation from ``L`` of this step plus the evenly spread
    remaining steps to the anchor, with every foothold outside the forbidden ``zones``. Far
    from the anchor this is the nominal step; the last few steps absorb the remainder.
    (Vectorised over the candidate steps and remaining step counts; first minimum wins.)
    """
    D = anchor - x
    if D <= 1e-9:
        return 0.0
    kmax = max(1, int(D / (0.55 * L)) + 1)
    grid = np.arange(0.55 * L, min(cap, 1.4 * L, D) + 1e-9, 0.004)
    grid = np.concatenate(
        [grid, [D / k for k in range(1, kmax + 1) if 0.5 * L <= D / k <= min(1.45 * L, cap)]]
    )
    xn = x + grid
    ok = grid <= D + 1e-9
    ok &= ~(_in_zones(xn, zones) & (np.abs(xn - anchor) > 1e-9))
    s = grid[ok]
    if not len(s):
        raise TerrainError(f"no admissible footstep from x={x:.3f} m towards {anchor:.3f} m")
    rest = D - s
    cost = (s / L - 1.0) ** 2
    far = rest > 1e-6
    if far.any():
        sf, rf = s[far], rest[far]
        k_lo = np.maximum(1, (rf / (1.45 * L)).astype(int))
        k_hi = (rf / (0.5 * L)).astype(int) + 1  # inclusive
        fut = np.full(len(sf), math.inf)
        ks = np.arange(1, int(k_hi.max()) + 1)
        # chunks over the candidates keep the (candidate, k, j) position array small
        step = max(1, int(2e6 // max(1, len(ks) * max(1, len(ks) - 1))))
        for a in range(0, len(sf), step):
            b = min(a + step, len(sf))
            r_, base = rf[a:b, None], (x + sf[a:b])[:, None]
            sk = r_ / ks  # (c, K)
            c = ks * (sk / L - 1.0) ** 2
            valid = (ks >= k_lo[a:b, None]) & (ks <= k_hi[a:b, None])
            if len(ks) > 1:
                j = np.arange(1, len(ks))
                pos = base[:, :, None] + sk[:, :, None] * j  # (c, K, J)
                hit = (_in_zones(pos, zones) & (j < ks[:, None])).any(-1)
                c = c + np.where(hit, 0.5, 0.0)  # a later foothold on an edge: if unavoidable
            fut[a:b] = np.where(valid, c, math.inf).min(1)
        # only the next few steps weigh: far-away remainders are absorbed later anyway
        den = np.maximum(1.0, (rf / L) / 3.0) ** 2
        cost[far] = cost[far] + fut / den
    return float(s[int(np.argmin(cost))])


def plan_footsteps(route, subject: Subject, rng: np.random.Generator) -> FootstepPlan:
    """Plan every footstep of ``subject`` walking ``route`` from quiet standing at x=-1 m.

    ``route`` needs ``height_at(x)``, ``label_at(x)`` and ``segment_bounds`` (see
    :mod:`exosim.terrain`). The right foot moves first. Same ``rng`` state, same plan.
    """
    geo = LegGeometry.from_subject(subject)
    var = float(subject.style.variability)
    segs = route_segments(route)
    if not segs:
        raise TerrainError("route has no segments")
    x_route_end = float(segs[-1][1])
    edges, ramp_ends = edge_positions(route)
    edge_xs = [float(e) for e in edges[:, 0]] + [float(e) for e in ramp_ends[:, 0]]
    zones = forbidden_intervals(geo, edge_xs, EDGE_MARGIN_M)

    # Fixed footholds: one per tread, in order, then the stop position. A free step after a
    # flight must leave its last tread entirely (heel beyond the tread's far end).
    anchors: list[tuple[float, float]] = []  # (x_ref, tread length)
    for label, treads in stair_flights(route):
        for a, b in treads:
            anchors.append((place_on_tread(geo, a, b, ascent=label == "SA"), b - a))
        a, b = treads[-1]
        zones.append((a - geo.toe_fwd - EDGE_MARGIN_M, b + geo.heel_back + 0.005))
    zones = _merge(zones)
    x_stop = x_route_end - END_MARGIN_M
    if segs[-1][2] != "LW":  # a route that ends on stairs or a ramp: stop on the end apron,
        # a few steps on (a stop straight off a flight must shed the descent in one step)
        apron = float(getattr(route, "x_max", x_route_end)) - x_route_end
        x_stop = max(x_stop, x_route_end + min(STOP_AFTER_M, apron - END_MARGIN_M))
    for lo, hi in zones:
        if lo < x_stop < hi:
            x_stop = lo - 0.01
    anchors.append((x_stop, 0.0))

    def terrain_at(x):
        lab = route.label_at(float(x))
        pitch = surface_pitch(route, float(x), lab)
        return lab, pitch

    L_lw, T_lw = nominal_step(subject, "LW")
    xs: list[float] = []
    x, prev = START_X_M, 0.6 * L_lw / 1.3  # first step about 0.6 L
    for ax, tread in anchors:
        while ax - x > 1e-9:
            lab, pitch = terrain_at(min(x + 0.5 * L_lw, ax))
            if lab in STAIRS and tread > 0:
                L = tread
            else:
                L = nominal_step(subject, lab, math.degrees(abs(pitch)))[0]
            L *= 1.0 + 0.5 * var * float(np.clip(rng.standard_normal(), -2.5, 2.5))
            cap = max(prev + STEP_GROWTH_FRAC * L_lw, 0.6 * L)
            try:
                s = _choose_step(x, ax, L, zones, cap)
            except TerrainError:  # no foothold clear of the edges within the growth cap
                # and the nominal step (short, a tread, just before a flight): a level step,
                # else one step straight onto the fixed foothold
                try:
                    s = _choose_step(x, ax, L_lw, zones, 1.4 * L_lw)
                except TerrainError:
                    s = ax - x
            x += s
            if abs(x - ax) < 1e-6:
                x = ax
            xs.append(x)
            prev = s
    xs.append(xs[-1])  # the trailing foot comes alongside

    # Times: each step takes the mean of the nominal step times of the two terrains it joins.
    n = len(xs)
    # the terrain under the ball: on stair ascent the ankle may stand behind the nosing
    labels, pitches = zip(*(terrain_at(v + geo.ball_fwd) for v in xs), strict=True)
    tread_of = {round(ax, 6): tr for ax, tr in anchors if tr > 0}

    def step_time(i):
        lab = labels[i]
        tr = tread_of.get(round(xs[i], 6), 0.28)
        return nominal_step(subject, lab, math.degrees(abs(pitches[i])), tr)[1]

    jitter = np.clip(rng.standard_normal(n), -2.5, 2.5) * var
    times = []
    t = STAND_S
    for i in range(n):
        base = step_time(i) if i == 0 else 0.5 * (step_time(i) + step_time(i - 1))
        if i == 0:
            base *= 0.85  # gait initiation: a short first swing
        if i == n - 1:
            base *= 0.9
        t += base * (1.0 + jitter[i])
        times.append(t)

    # Assemble: the two standing feet (right moves first), then the moving steps.
    w = geo.step_width / 2
    ys = np.clip(rng.standard_normal(n), -2.5, 2.5) * 0.2 * var * geo.step_width
    z0 = float(route.height_at(START_X_M))
    raw = [
        ("right", 0.0, START_X_M, -w, z0, 0.0, "LW", True),
        ("left", 0.0, START_X_M, w, z0, 0.0, "LW", True),
    ]
    for i in range(n):
        side = SIDES[1] if i % 2 == 0 else SIDES[0]
        raw.append(
            (
                side,
                times[i],
                xs[i],
                side_sign(side) * w + ys[i],
                # on stairs the plane of the tread under the ball (the ankle of an ascending
                # foot may hang over the nosing behind), else the surface below the ankle
                float(route.height_at(xs[i] + (geo.ball_fwd if labels[i] in STAIRS else 0.0))),
                pitches[i],
                labels[i],
                False,
            )
        )
    tc = [r[1] for r in raw]
    N = len(raw)
    steps: list[Footstep] = []
    events: list[GaitEvent] = []
    for i, (side, t_c, xr, yr, zr, pr, lab, standing) in enumerate(raw):
        if i + 2 < N:
            if standing:
                t_to = STAND_S if i == 0 else tc[2] + 0.12
            else:
                t_to = t_c + DUTY[lab] * (tc[i + 2] - t_c)
            lo = tc[i + 1] + 0.06 if i + 1 < N else t_c
            t_to = float(np.clip(t_to, lo, tc[i + 2] - 0.3))
        else:
            t_to = math.inf
        t_mhe = math.nan
        if not standing and math.isfinite(t_to):
            t_mhe = min(t_c + MHE_FRACTION[lab] * (tc[i + 2] - t_c), t_to - 0.02)
        prev_labels = [raw[j][6] for j in (i - 1, i - 2) if j >= 2]
        trans = any(pl != lab for pl in prev_labels)
        steps.append(Footstep(i, side, t_c, t_to, xr, yr, zr, pr, lab, trans, standing, t_mhe))
        if not standing:
            events.append(GaitEvent(t_c, side, "HS", i))
        if math.isfinite(t_to):
            events.append(GaitEvent(t_to, side, "TO", i))
        if math.isfinite(t_mhe):
            events.append(GaitEvent(t_mhe, side, "MHE", i))
    events.sort(key=lambda e: (e.t, e.side))
    return FootstepPlan(
        footsteps=tuple(steps),
        events=tuple(events),
        geometry=geo,
        t_end=float(times[-1] + END_STAND_S),
        stair_edges=tuple((float(e[0]), float(e[1])) for e in edges),
        ramp_ends=tuple(float(e) for e in ramp_ends[:, 0]),
    )
