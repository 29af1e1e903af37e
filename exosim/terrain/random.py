"""Random routes drawn within building ranges, from one explicit ``np.random.Generator``.

Ranges (metres, degrees), chosen to match ordinary public buildings:
- stairs: rise 0.15-0.19 m, tread 0.25-0.32 m with 2R + G in 0.55-0.70 m (Blondel's rule,
  which these two ranges satisfy everywhere), flights of 3-12 steps;
- ramps: 4-15 deg over 3-8 m horizontal;
- level segments 1.2-6 m; one always separates two non-level segments (a landing).
The route starts with a level segment, then alternates non-level / level. Non-level kinds
come in shuffled rounds of all four so the mix stays even; a segment that would take the
route beyond +-4 m is turned around (up <-> down).
"""

from __future__ import annotations

from dataclasses import fields

from exosim.errors import TerrainError
from exosim.terrain.route import Route
from exosim.terrain.segments import Level, RampDown, RampUp, Segment, StairsDown, StairsUp

import numpy as np

RISE_M = (0.15, 0.19)
TREAD_M = (0.25, 0.32)
BLONDEL_M = (0.55, 0.70)  # 2 * rise + tread
FLIGHT_STEPS = (3, 12)
RAMP_DEG = (4.0, 15.0)
RAMP_LENGTH_M = (3.0, 8.0)
LEVEL_M = (1.2, 6.0)
MAX_ABS_HEIGHT_M = 4.0
MAX_SEGMENTS = 200

_KINDS = ("stairs_up", "stairs_down", "ramp_up", "ramp_down")


def _draw(rng: np.random.Generator, kind: str) -> Segment:
    if kind.startswith("stairs"):
        rise = round(float(rng.uniform(*RISE_M)), 3)
        lo = max(TREAD_M[0], BLONDEL_M[0] - 2 * rise)
        hi = min(TREAD_M[1], BLONDEL_M[1] - 2 * rise)
        tread = round(float(rng.uniform(lo, hi)), 3)
        steps = int(rng.integers(FLIGHT_STEPS[0], FLIGHT_STEPS[1] + 1))
        return (StairsUp if kind == "stairs_up" else StairsDown)(steps, rise, tread)
    deg = round(float(rng.uniform(*RAMP_DEG)), 1)
    length = round(float(rng.uniform(*RAMP_LENGTH_M)), 2)
    return (RampUp if kind == "ramp_up" else RampDown)(deg, length)


def random_route(rng: np.random.Generator, segments: int, width: float = 2.0) -> Route:
    """A random route of ``segments`` segments (landings included), ``width`` m wide.

    Same generator state -> same route. ``segments`` must be 1..200.
    """
    if isinstance(segments, bool) or not isinstance(segments, int | np.integer):
        raise TerrainError(f"random route: segments {segments!r} must be an integer 1..200")
    if not 1 <= segments <= MAX_SEGMENTS:
        raise TerrainError(
            f"random route: segments {segments} is not allowed; allowed: 1 <= segments <= "
            f"{MAX_SEGMENTS}"
        )
    out: list[Segment] = []
    queue: list[str] = []
    h = 0.0
    for i in range(int(segments)):
        if i % 2 == 0:
            out.append(Level(round(float(rng.uniform(*LEVEL_M)), 2)))
            continue
        if not queue:
            queue = [str(k) for k in rng.permutation(_KINDS)]
        seg = _draw(rng, queue.pop())
        if abs(h + seg.height_change) > MAX_ABS_HEIGHT_M:
            seg = _draw_flipped(seg)
        out.append(seg)
        h += seg.height_change
    return Route(tuple(out), width=width)


def _draw_flipped(seg: Segment) -> Segment:
    """The same segment with its direction reversed (same numbers, so the draw stays fixed)."""
    cls = {StairsUp: StairsDown, StairsDown: StairsUp, RampUp: RampDown, RampDown: RampUp}
    return cls[type(seg)](*[getattr(seg, f.name) for f in fields(seg)])
