"""Procedural terrain: segments, routes along +x, their MJCF arena and a random generator.

>>> from exosim.terrain import Route, Level, StairsUp
>>> r = Route([Level(2.0), StairsUp(steps=3, rise=0.17, tread=0.30)])
>>> round(r.height_at(2.65), 2), r.label_at(2.65), round(r.end_x, 2)
(0.51, 'SA', 2.9)

See ``exosim.terrain.route`` for the geometry and labelling conventions.
"""

from exosim.terrain.random import random_route
from exosim.terrain.route import START_X, Route, SurfacePiece
from exosim.terrain.segments import (
    SEGMENT_KINDS,
    Bound,
    Level,
    RampDown,
    RampUp,
    Segment,
    StairsDown,
    StairsUp,
)

__all__ = [
    "SEGMENT_KINDS",
    "START_X",
    "Bound",
    "Level",
    "RampDown",
    "RampUp",
    "Route",
    "Segment",
    "StairsDown",
    "StairsUp",
    "SurfacePiece",
    "random_route",
]
