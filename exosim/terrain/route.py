"""A route: segments laid along +x from x = 0, with level aprons before and after.

Geometry (world frame, z up, walking along +x, metres)
------------------------------------------------------
- The surface height is 0 at x = 0 and continuous from one segment to the next; inside a
  stair flight it steps at each stair edge. The start apron is level at height 0 over
  ``[-start_apron_m, 0]``; the end apron is level at the final height over
  ``[end_x, end_x + end_apron_m]``. The person starts standing at ``START_X = -1.0``.
- Beyond the aprons there is only the ground plane at ``floor_z`` (just below the lowest
  surface), and the queries say so: height ``floor_z``, normal +z, label ``"LW"``.
- At a stair edge the surface is the *upper* of the two treads (what a ray cast straight down
  hits first), so ``height_at`` is exact everywhere, edges included.
- Labels: a flight is ``SA``/``SD`` over its whole extent ``[x0, x0 + steps * tread)``: from
  its first edge to the far end of its last tread (flush with what follows). Ramps are
  ``RA``/``RD`` over their horizontal extent, everything else ``LW``. Labels are
  right-continuous: the first riser of a flight already belongs to the flight.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, overload

from exosim.errors import TerrainError
from exosim.terrain.segments import (
    Bound,
    Level,
    RampUp,
    Segment,
    StairsDown,
    _Ramp,
    _Stairs,
)

import numpy as np

if TYPE_CHECKING:
    from dm_control import mjcf

START_X = -1.0  # where the person stands at the start, m (on the start apron)
FLOOR_DROP_M = 0.005  # the ground plane lies this far below the lowest surface
MAX_ABS_HEIGHT_M = 30.0
RAMP_SLAB_M = 0.10  # thickness of the tilted box that forms a ramp's surface
_MIN_RAMP_TO_STAIRS_DOWN_M = 0.05  # landing needed between a ramp_up's top and a stairs_down

ROUTE_BOUNDS = {  # Route's own parameters (the start apron must hold the standing person)
    "width": Bound(0.5, 50.0, "m"),
    "start_apron_m": Bound(1.5, 50.0, "m"),
    "end_apron_m": Bound(0.5, 50.0, "m"),
}


@dataclass(frozen=True)
class SurfacePiece:
    """One planar strip of the walking surface: a tread, a ramp, a level floor or an apron.

    Spans ``[x0, x1]`` (m); height ``z0`` at x0 rising with ``slope`` (dz/dx); ``segment``
    is the index in ``Route.segments`` (-1 for the start apron, len(segments) for the end).
    """

    x0: float
    x1: float
    z0: float
    slope: float
    label: str
    segment: int

    @property
    def z1(self) -> float:
        return self.z0 + self.slope * (self.x1 - self.x0)


@dataclass(frozen=True)
class Route:
    """A walkable route of ``segments`` along +x, ``width`` m wide (centred on y = 0)."""

    segments: tuple[Segment, ...]
    width: float = 2.0
    start_apron_m: float = 3.0
    end_apron_m: float = 3.0
    pieces: tuple[SurfacePiece, ...] = field(init=False, repr=False, compare=False)

    start_x_for_subject = START_X

    def __post_init__(self) -> None:
        segs = tuple(self.segments)
        object.__setattr__(self, "segments", segs)
        if not segs:
            raise TerrainError("route: the route needs at least one segment")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise TerrainError(f"route: segment {i} is {s!r}, not a terrain segment")
        for name, bound in ROUTE_BOUNDS.items():
            bound.check("route", name, getattr(self, name))
        _check_ramp_then_stairs_down(segs)
        pieces = _lay_pieces(segs, self.start_apron_m, self.end_apron_m)
        object.__setattr__(self, "pieces", pieces)
        zs = [p.z0 for p in pieces] + [p.z1 for p in pieces]
        if max(abs(z) for z in zs) > MAX_ABS_HEIGHT_M:
            raise TerrainError(
                f"route: the surface reaches {max(zs, key=abs):.2f} m; allowed: heights "
                f"within +-{MAX_ABS_HEIGHT_M:g} m of the start"
            )
        cache = {  # query arrays; not part of the value (eq/hash use the fields above)
            "x0": np.array([p.x0 for p in pieces]),
            "x1": np.array([p.x1 for p in pieces]),
            "z0": np.array([p.z0 for p in pieces]),
            "slope": np.array([p.slope for p in pieces]),
            "label": np.array([p.label for p in pieces]),
            "range": (min(zs), max(zs)),
            # the same as Python lists, for the scalar path of height_at (control ticks)
            "x0_list": [p.x0 for p in pieces],
            "x1_list": [p.x1 for p in pieces],
        }
        object.__setattr__(self, "_cache", cache)

    # --- extents --------------------------------------------------------------------------
    @property
    def end_x(self) -> float:
        """x of the end of the last segment (start of the end apron), m."""
        return self.pieces[-1].x0

    @property
    def total_length(self) -> float:
        """Horizontal length of the segments alone (== end_x), m; aprons excluded."""
        return self.end_x

    @property
    def x_min(self) -> float:
        """Start of the start apron, m."""
        return self.pieces[0].x0

    @property
    def x_max(self) -> float:
        """End of the end apron, m."""
        return self.pieces[-1].x1

    @property
    def end_height(self) -> float:
        return self.pieces[-1].z0

    @property
    def height_range(self) -> tuple[float, float]:
        """(lowest, highest) surface height, m."""
        return self._cache["range"]

    @property
    def floor_z(self) -> float:
        """Height of the ground plane under everything, m."""
        return self.height_range[0] - FLOOR_DROP_M

    @property
    def segment_bounds(self) -> tuple[tuple[float, float, str, Segment], ...]:
        """``(x0, x1, label, segment)`` of every segment, in order (aprons excluded)."""
        out, x = [], 0.0
        for s in self.segments:
            out.append((x, x + s.length, s.label, s))
            x += s.length
        return tuple(out)

    def segment_at(self, x: float) -> tuple[float, float, str, Segment] | None:
        """The ``segment_bounds`` entry containing x (right-continuous), None off the segments."""
        for b in self.segment_bounds:
            if b[0] <= x < b[1]:
                return b
        return None

    @property
    def stair_edges(self) -> np.ndarray:
        """(K, 2) ``[x, z]`` of every stair edge (nosing), m, in order along the route.

        Going up, the nosing is the top of the riser at x (tread height after the edge);
        going down, it is the edge of the tread one leaves (tread height before the edge).
        The riser's foot lies ``rise`` below the nosing.
        """
        rows: list[tuple[float, float]] = []
        h = 0.0
        for x0, _, _, s in self.segment_bounds:
            if isinstance(s, _Stairs):
                for i in range(s.steps):
                    z = h + (i + 1) * s.rise if s.direction > 0 else h - i * s.rise
                    rows.append((x0 + i * s.tread, z))
            h += s.height_change
        return np.array(rows, dtype=float).reshape(-1, 2)

    @property
    def ramp_ends(self) -> np.ndarray:
        """(2R, 2) ``[x, z]`` of the start and end of every ramp, m, in order."""
        rows: list[tuple[float, float]] = []
        h = 0.0
        for x0, x1, _, s in self.segment_bounds:
            if isinstance(s, _Ramp):
                rows += [(x0, h), (x1, h + s.height_change)]
            h += s.height_change
        return np.array(rows, dtype=float).reshape(-1, 2)

    # --- queries --------------------------------------------------------------------------
    def _locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Piece indices for x: the surface piece (upper at edges), the labelling piece and
        a mask of x off the route."""
        c = self._cache
        n = len(self.pieces)
        right = np.searchsorted(c["x0"], x, side="right") - 1  # last piece with x0 <= x
        left = np.searchsorted(c["x1"], x, side="left")  # first piece with x1 >= x
        off = (right < 0) | (left >= n)
        right_c = np.minimum(np.maximum(right, 0), n - 1)  # np.clip without its wrapper
        left_c = np.minimum(np.maximum(left, 0), n - 1)
        z_r = c["z0"][right_c] + c["slope"][right_c] * (x - c["x0"][right_c])
        z_l = c["z0"][left_c] + c["slope"][left_c] * (x - c["x0"][left_c])
        surface = np.where(z_l > z_r, left_c, right_c)
        return surface, right_c, off

    @overload
    def height_at(self, x: float) -> float: ...
    @overload
    def height_at(self, x: np.ndarray) -> np.ndarray: ...
    def height_at(self, x):
        """Surface height at x (m, world z): a float for a float, an array for an array."""
        if isinstance(x, float):
            return self._height_at_scalar(x)
        xa = np.asarray(x, dtype=float)
        k, _, off = self._locate(xa)
        c = self._cache
        z = np.where(off, self.floor_z, c["z0"][k] + c["slope"][k] * (xa - c["x0"][k]))
        return float(z) if z.ndim == 0 else z

    def _height_at_scalar(self, x: float) -> float:
        """:meth:`height_at` of one float, the same arithmetic without numpy: the gait engine
        asks it every control tick, where numpy's per-call overhead was 80 us of 480."""
        c = self._cache
        n = len(self.pieces)
        right = bisect.bisect_right(c["x0_list"], x) - 1
        left = bisect.bisect_left(c["x1_list"], x)
        if right < 0 or left >= n:
            return float(self.floor_z)
        z0, slope, x0 = c["z0"], c["slope"], c["x0"]
        z_r = float(z0[right]) + float(slope[right]) * (x - float(x0[right]))
        z_l = float(z0[left]) + float(slope[left]) * (x - float(x0[left]))
        return z_l if z_l > z_r else z_r

    def normal_at(self, x):
        """Unit surface normal at x in the x-z plane: shape (3,) for a float, (N, 3) for (N,)."""
        xa = np.asarray(x, dtype=float)
        k, _, off = self._locate(xa)
        slope = np.where(off, 0.0, self._cache["slope"][k])
        n = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def label_at(self, x):
        """Terrain label at x ("LW", "SA", "SD", "RA", "RD"): a str, or an array of str."""
        xa = np.asarray(x, dtype=float)
        _, k, off = self._locate(xa)
        lab = np.where(off, "LW", self._cache["label"][k])
        return str(lab) if lab.ndim == 0 else lab

    # --- building ---------------------------------------------------------------------------
    def build_mjcf(self, scenery: bool = False) -> mjcf.RootElement:
        """The arena: box geoms of this route, ground plane, lights (and walls/handrails)."""
        from exosim.terrain.arena import build_arena

        return build_arena(self, scenery=scenery)

    def describe(self) -> str:
        """A short human summary: ``"21 segments, 84.6 m, heights -2.10..1.33 m"``."""
        lo, hi = self.height_range
        return (
            f"{len(self.segments)} segment{'s' if len(self.segments) > 1 else ''}, "
            f"{self.total_length:.1f} m, "
            f"heights {lo:+.2f}..{hi:+.2f} m"
        )


def _lay_pieces(
    segs: tuple[Segment, ...], start_apron: float, end_apron: float
) -> tuple[SurfacePiece, ...]:
    pieces = [SurfacePiece(-start_apron, 0.0, 0.0, 0.0, "LW", -1)]
    x = h = 0.0
    for i, s in enumerate(segs):
        if isinstance(s, _Stairs):
            for j in range(s.steps):
                z = h + s.direction * (j + 1) * s.rise
                pieces.append(
                    SurfacePiece(x + j * s.tread, x + (j + 1) * s.tread, z, 0.0, s.label, i)
                )
        elif isinstance(s, _Ramp):
            pieces.append(SurfacePiece(x, x + s.length, h, s.slope, s.label, i))
        else:
            pieces.append(SurfacePiece(x, x + s.length, h, 0.0, s.label, i))
        x += s.length
        h += s.height_change
        # remove rounding drift so the next piece starts exactly where this one ends
        pieces[-1] = SurfacePiece(
            pieces[-1].x0, x, pieces[-1].z0, pieces[-1].slope, pieces[-1].label, i
        )
    pieces.append(SurfacePiece(x, x + end_apron, h, 0.0, "LW", len(segs)))
    return tuple(pieces)


def _check_ramp_then_stairs_down(segs: tuple[Segment, ...]) -> None:
    """A ramp_up's slab would show above a stairs_down that starts right at its top edge."""
    for i, s in enumerate(segs):
        if not isinstance(s, RampUp):
            continue
        gap, j = 0.0, i + 1
        while j < len(segs) and isinstance(segs[j], Level):
            gap += segs[j].length
            j += 1
        if j < len(segs) and isinstance(segs[j], StairsDown) and gap < _MIN_RAMP_TO_STAIRS_DOWN_M:
            raise TerrainError(
                f"route: segment {j} (stairs_down) starts {gap:.3f} m after the top of the "
                f"ramp_up (segment {i}); allowed: a level landing of at least "
                f"{_MIN_RAMP_TO_STAIRS_DOWN_M} m between them"
            )
