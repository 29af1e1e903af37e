"""Terrain segments: the pieces a route is laid from, each validated on construction.

Every segment runs along +x. ``length`` is always the horizontal extent in metres and
``height_change`` the signed change of surface height across the segment (m, + = up).
Limits are physical (a rise above 0.25 m is no stair, a ramp steeper than 20 deg no ramp);
the narrower *building* ranges used by the random generator live in ``exosim.terrain.random``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import ClassVar

from exosim.errors import TerrainError


@dataclass(frozen=True)
class Bound:
    """An allowed interval for one parameter; ``open_lo``/``open_hi`` exclude the end points."""

    lo: float | None
    hi: float | None
    unit: str = ""
    open_lo: bool = False
    open_hi: bool = False
    integer: bool = False

    def describe(self, name: str) -> str:
        """``"0 < rise <= 0.25 m"``, ``"steps >= 1 (an integer)"``."""
        lo_op = "<" if self.open_lo else "<="
        hi_op = "<" if self.open_hi else "<="
        if self.lo is not None and self.hi is not None:
            text = f"{_num(self.lo)} {lo_op} {name} {hi_op} {_num(self.hi)}"
        elif self.lo is not None:
            text = f"{name} {'>' if self.open_lo else '>='} {_num(self.lo)}"
        elif self.hi is not None:
            text = f"{name} {hi_op} {_num(self.hi)}"
        else:
            text = f"any {name}"
        if self.unit:
            text += f" {self.unit}"
        if self.integer:
            text += " (an integer)"
        return text

    def contains(self, value: float) -> bool:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return False
        if self.integer and not isinstance(value, numbers.Integral):
            return False
        if not math.isfinite(value):
            return False
        if self.lo is not None and (value < self.lo or (self.open_lo and value == self.lo)):
            return False
        if self.hi is not None and (value > self.hi or (self.open_hi and value == self.hi)):
            return False
        return True

    def check(self, owner: str, name: str, value: float) -> None:
        """Raise TerrainError quoting ``value`` and the allowed range unless it is inside."""
        if not self.contains(value):
            unit = f" {self.unit}" if self.unit else ""
            raise TerrainError(
                f"{owner}: {name} {value!r}{unit} is not allowed; allowed: {self.describe(name)}"
            )


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e16 else f"{x:g}"


class Segment:
    """Mixin of every segment dataclass: kind name, label, bounds and validation."""

    kind: ClassVar[str]  # the key used in scenario files, e.g. "stairs_up"
    label: ClassVar[str]  # terrain label, one of conventions.TERRAIN_LABELS
    BOUNDS: ClassVar[dict[str, Bound]]

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            bound, value = self.BOUNDS[f.name], getattr(self, f.name)
            bound.check(self.kind, f.name, value)
            # plain Python numbers (not numpy scalars) so reprs and files stay clean
            object.__setattr__(self, f.name, int(value) if bound.integer else float(value))

    # Every segment also provides ``length`` (horizontal, m) and ``height_change`` (m, + = up).


_LENGTH = Bound(0.0, 200.0, "m", open_lo=True)
_STEPS = Bound(1, 60, integer=True)
_RISE = Bound(0.0, 0.25, "m", open_lo=True)
_TREAD = Bound(0.15, 0.60, "m")
_INCLINE = Bound(0.0, 20.0, "deg", open_lo=True)
_RAMP_LENGTH = Bound(0.0, 100.0, "m", open_lo=True)


@dataclass(frozen=True)
class Level(Segment):
    """Level walking: ``length`` m of flat floor."""

    length: float

    kind: ClassVar[str] = "level"
    label: ClassVar[str] = "LW"
    BOUNDS: ClassVar[dict[str, Bound]] = {"length": _LENGTH}

    @property
    def height_change(self) -> float:
        return 0.0


@dataclass(frozen=True)
class _Stairs(Segment):
    """A straight flight of ``steps`` risers of ``rise`` m and treads of ``tread`` m.

    Layout, with x0 the segment start and s = +1 up, -1 down: stair edges (risers going up,
    nosings going down) at ``x0 + i * tread`` for i = 0..steps-1, and tread i at height
    ``h0 + s * (i + 1) * rise`` over ``[x0 + i * tread, x0 + (i + 1) * tread]``. The last tread
    is flush with what follows, so the segment is ``steps * tread`` long and every tread a
    foot lands on while on the flight is part of it.
    """

    steps: int
    rise: float
    tread: float

    BOUNDS: ClassVar[dict[str, Bound]] = {"steps": _STEPS, "rise": _RISE, "tread": _TREAD}
    direction: ClassVar[int]

    @property
    def length(self) -> float:
        return self.steps * self.tread

    @property
    def height_change(self) -> float:
        return self.direction * self.steps * self.rise


@dataclass(frozen=True)
class StairsUp(_Stairs):
    __doc__ = _Stairs.__doc__
    kind: ClassVar[str] = "stairs_up"
    label: ClassVar[str] = "SA"
    direction: ClassVar[int] = 1


@dataclass(frozen=True)
class StairsDown(_Stairs):
    __doc__ = _Stairs.__doc__
    kind: ClassVar[str] = "stairs_down"
    label: ClassVar[str] = "SD"
    direction: ClassVar[int] = -1


@dataclass(frozen=True)
class _Ramp(Segment):
    """A straight ramp inclined ``incline_deg`` degrees over a horizontal ``length`` m."""

    incline_deg: float
    length: float

    BOUNDS: ClassVar[dict[str, Bound]] = {"incline_deg": _INCLINE, "length": _RAMP_LENGTH}
    direction: ClassVar[int]

    @property
    def slope(self) -> float:
        """dz/dx of the surface, signed (+ = rising along +x)."""
        return self.direction * math.tan(math.radians(self.incline_deg))

    @property
    def height_change(self) -> float:
        return self.slope * self.length


@dataclass(frozen=True)
class RampUp(_Ramp):
    __doc__ = _Ramp.__doc__
    kind: ClassVar[str] = "ramp_up"
    label: ClassVar[str] = "RA"
    direction: ClassVar[int] = 1


@dataclass(frozen=True)
class RampDown(_Ramp):
    __doc__ = _Ramp.__doc__
    kind: ClassVar[str] = "ramp_down"
    label: ClassVar[str] = "RD"
    direction: ClassVar[int] = -1


SEGMENT_KINDS: dict[str, type[Segment]] = {
    cls.kind: cls for cls in (Level, StairsUp, StairsDown, RampUp, RampDown)
}
