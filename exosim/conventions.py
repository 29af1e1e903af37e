"""Every name, axis and sign convention of the exosim world, in one place.

Frames
------
World: z up, the route runs along +x, the person's left is +y. The sagittal plane of a
person walking the route is the world x-z plane.

Signs (all angles in radians inside the simulator; degrees only at the paper's edges)
-----------------------------------------------------------------------------------
- hip_flex:  + = flexion (knee forward).                 axis (0, -1, 0), both sides
- hip_add:   + = adduction (foot toward the midline).    axis (-1, 0, 0) left, (+1, 0, 0) right
- hip_rot:   + = internal rotation (toes toward midline). axis (0, 0, -1) left, (0, 0, +1) right
- knee:      + = flexion (heel toward buttock).          axis (0, +1, 0)
- ankle_flex:+ = dorsiflexion (toes up).                 axis (0, -1, 0)
- ankle_inv: + = inversion (sole toward the midline).    axis (-1, 0, 0) left, (+1, 0, 0) right
- lumbar_flex: + = trunk leans forward.                  axis (0, +1, 0)
- lumbar_bend: + = trunk bends to its left.              axis (-1, 0, 0)
- lumbar_rot:  + = trunk turns to its left.              axis (0, 0, +1)
- exo_hip:   + = flexion, coaxial with hip_flex.         axis (0, -1, 0)
- exo_abd:   passive exo abduction hinge, + = abduction. axis (+1, 0, 0) left, (-1, 0, 0) right

Thigh angle: the thigh's sagittal inclination from vertical, flexion (knee forward)
positive: ``thigh_angle = atan2(dx, -dz)`` of the hip-to-knee vector (dx forward, dz up),
so a thigh hanging straight down reads 0 and a knee ahead of the hip reads > 0.

Hip torque, exo torque: N m about the flexion axis, + = flexion.

Names are resolved to ids once after compiling (``exosim.world.Handles``); nothing else
in the code uses literal ids.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")
SUFFIX: dict[str, str] = {"left": "l", "right": "r"}


def side_sign(side: str) -> float:
    """+1 for the left side, -1 for the right: mirrors lateral (y) quantities."""
    if side not in SUFFIX:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return 1.0 if side == "left" else -1.0


def sided(name: str, side: str) -> str:
    """``sided("thigh", "left") -> "thigh_l"``."""
    side_sign(side)  # validates
    return f"{name}_{SUFFIX[side]}"


# --- bodies -------------------------------------------------------------------------------
PELVIS = "pelvis"
TORSO = "torso"
HEAD = "head"
UPPER_ARM = "upper_arm"  # sided
FOREARM = "forearm"  # sided (forearm + hand lumped)
THIGH = "thigh"  # sided
SHANK = "shank"  # sided
FOOT = "foot"  # sided

# --- human joints (all hinges except the free root) -------------------------------------------
ROOT = "root"
LUMBAR_JOINTS = ("lumbar_flex", "lumbar_bend", "lumbar_rot")
LEG_JOINTS = ("hip_flex", "hip_add", "hip_rot", "knee", "ankle_flex", "ankle_inv")  # sided
ARM_JOINTS = ("shoulder_flex", "shoulder_abd", "elbow")  # sided

# Joint axes in the parent-aligned body frame (see module docstring). Lateral axes are
# given for the LEFT side; axis() mirrors their x and z components for the right side.
_AXES_LEFT: dict[str, tuple[float, float, float]] = {
    "hip_flex": (0.0, -1.0, 0.0),
    "hip_add": (-1.0, 0.0, 0.0),
    "hip_rot": (0.0, 0.0, -1.0),
    "knee": (0.0, 1.0, 0.0),
    "ankle_flex": (0.0, -1.0, 0.0),
    "ankle_inv": (-1.0, 0.0, 0.0),
    "shoulder_flex": (0.0, -1.0, 0.0),  # + = arm swings forward
    "shoulder_abd": (1.0, 0.0, 0.0),  # + = arm away from the body
    "elbow": (0.0, -1.0, 0.0),  # + = flexion (hand forward/up)
    "exo_hip": (0.0, -1.0, 0.0),
    "exo_abd": (1.0, 0.0, 0.0),
}
_MIRRORED = {"hip_add", "hip_rot", "ankle_inv", "shoulder_abd", "exo_abd"}
AXES_CENTRE: dict[str, tuple[float, float, float]] = {
    "lumbar_flex": (0.0, 1.0, 0.0),
    "lumbar_bend": (-1.0, 0.0, 0.0),
    "lumbar_rot": (0.0, 0.0, 1.0),
}


def axis(joint: str, side: str | None = None) -> tuple[float, float, float]:
    """Joint axis of ``joint`` (unsided name) on ``side``, per the sign table above."""
    if joint in AXES_CENTRE:
        return AXES_CENTRE[joint]
    if joint not in _AXES_LEFT:
        raise KeyError(f"no axis convention for joint {joint!r}")
    x, y, z = _AXES_LEFT[joint]
    if joint in _MIRRORED:
        s = side_sign(side or "")
        return (x * s, y, z * s)
    side_sign(side or "")  # validates
    return (x, y, z)


# Human joint ranges, degrees (lower, upper) in the sign convention above.
# Sources: AAOS normal ranges of motion, widened slightly for stair walking.
JOINT_RANGE_DEG: dict[str, tuple[float, float]] = {
    "lumbar_flex": (-30.0, 60.0),
    "lumbar_bend": (-30.0, 30.0),
    "lumbar_rot": (-35.0, 35.0),
    "hip_flex": (-30.0, 120.0),
    "hip_add": (-45.0, 30.0),
    "hip_rot": (-45.0, 45.0),
    "knee": (0.0, 140.0),
    "ankle_flex": (-50.0, 30.0),
    "ankle_inv": (-20.0, 35.0),
    "shoulder_flex": (-60.0, 150.0),
    "shoulder_abd": (-10.0, 150.0),
    "elbow": (0.0, 145.0),
}

# Peak torque of each human "muscle" actuator, N m per kg of body mass (generous: the gait
# engine's controller, not the actuator limit, should shape the motion).
JOINT_TORQUE_NM_PER_KG: dict[str, float] = {
    "lumbar_flex": 4.0,
    "lumbar_bend": 3.0,
    "lumbar_rot": 2.0,
    "hip_flex": 4.0,
    "hip_add": 3.0,
    "hip_rot": 1.5,
    "knee": 4.0,
    "ankle_flex": 4.0,
    "ankle_inv": 1.5,
    "shoulder_flex": 0.8,
    "shoulder_abd": 0.8,
    "elbow": 0.5,
}


def human_joint_names() -> list[str]:
    """Every human hinge joint name in a fixed order (the actuator order too)."""
    names = list(LUMBAR_JOINTS)
    for side in SIDES:
        names += [sided(j, side) for j in LEG_JOINTS]
    for side in SIDES:
        names += [sided(j, side) for j in ARM_JOINTS]
    return names


def muscle(joint_name: str) -> str:
    """Actuator name of a human joint: ``muscle("knee_l") -> "m_knee_l"``."""
    return f"m_{joint_name}"


# --- exoskeleton ----------------------------------------------------------------------------
EXO_BELT = "exo_belt"
EXO_LINK = "exo_link"  # sided body: the thigh link
EXO_HIP = "exo_hip"  # sided joint, actuated, coaxial with hip_flex
EXO_ABD = "exo_abd"  # sided joint, passive
EXO_MOTOR = "exo_motor"  # sided actuator
EXO_CUFF = "exo_cuff"  # sided: site on the link; the equality constraint has this name
THIGH_CUFF = "thigh_cuff"  # sided site on the human thigh, where the cuff attaches

# --- sensors ------------------------------------------------------------------------------
IMU_BACK = "imu_back"  # site on the posterior pelvis
IMU_THIGH = "imu_thigh"  # sided site on the anterior mid-thigh
IMU_SITES = {"back": IMU_BACK, "left_thigh": "imu_thigh_l", "right_thigh": "imu_thigh_r"}
CHEST_CAMERA = "chest_depth"  # camera on the sternum
HEEL = "heel"  # sided site at the heel contact
TOE = "toe"  # sided site at the toe contact

# --- terrain ------------------------------------------------------------------------------
TERRAIN_LABELS = ("LW", "SA", "SD", "RA", "RD")
# The released TIHK files use these spellings of the same labels.
TIHK_LABEL = {"LW": "LG", "SA": "US", "SD": "DS", "RA": "UR", "RD": "DR"}
TERRAIN_GEOM_PREFIX = "terrain_"
HUMAN_GEOM_GROUP = 2  # the person's geoms (hidden from the chest camera)
EXO_GEOM_GROUP = 3  # the exo's geoms (hidden from the chest camera)
TERRAIN_GEOM_GROUP = 0
# Collision bits (MuJoCo contype/conaffinity). Terrain geoms keep MuJoCo's defaults
# (contype 1, conaffinity 1). The person's foot contacts are contype FOOT_CONTYPE with
# conaffinity TERRAIN_CONTYPE: they touch the terrain but not each other; every other human
# and exo geom has contype 0 / conaffinity 0 (visual only).
TERRAIN_CONTYPE = 1
FOOT_CONTYPE = 2


def thigh_angle(hip: np.ndarray, knee: np.ndarray) -> float:
    """Thigh angle, rad, + = flexion: sagittal inclination of the hip->knee vector from vertical.

    ``hip`` and ``knee`` are world positions (m). Uses the x-z plane (walking along +x).
    """
    d = np.asarray(knee, dtype=float) - np.asarray(hip, dtype=float)
    return math.atan2(d[0], -d[2])
