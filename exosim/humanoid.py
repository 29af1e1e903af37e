"""The person: a subject-scaled MuJoCo humanoid built from ``models/mjcf/humanoid.xml``.

``build_humanoid(subject)`` loads the template (topology, names, classes) with dm_control's
``mjcf`` and sets every dimension, mass, inertia, axis and range from the subject and from
``exosim.conventions``. ``build_subject_model(subject, exo)`` adds the exoskeleton.

Anthropometry (fractions of height H and body mass M; de Leva 1996 via
``shared/reference/gait.md``)
----------------------------------------------------------------------------------------------
- Lengths between joint centres: thigh 0.245 H (hip-knee), shank 0.246 H (knee-ankle), foot
  0.152 H (heel to toe tip), trunk 0.30 H (mid-hip to neck), upper arm 0.17 H, forearm
  0.15 H, hand 0.06 H; ankle 0.039 H above the sole (Winter), so the hip centres stand at
  0.530 H. The head + neck spans the remaining 0.17 H up to the vertex, so the model's
  stature is exactly H (de Leva's 0.13 H head length is used for the head's inertia).
- Masses: the table's fractions, normalised to sum to 1 so the person weighs exactly M.
  The trunk's 0.434 (male) / 0.426 (female) is split into the pelvis = de Leva's lower
  trunk ("LPT", 0.1117 M male / 0.1247 M female) and the torso = the rest (upper and
  middle trunk). Forearm and hand are one body.
- Inertias: limbs and head from de Leva's radii of gyration (sagittal -> about y,
  transverse -> about x, longitudinal -> about the long axis), pelvis and torso as solid
  boxes of their mass. Every body has an explicit ``inertial``; geoms carry no mass.

Frames and pose
---------------
Every body frame is world-aligned at qpos0 (x forward, y left, z up) with its joints at its
origin: pelvis at the mid-point of the hip centres, thigh at the hip, shank at the knee,
foot at the ankle, torso at the lumbar joint, head at the neck. qpos0 is quiet standing,
upright, feet flat, soles at z = 0: the pelvis sits at ``standing_pelvis_height(subject)``.

Sites
-----
- ``imu_back`` (posterior pelvis surface, sacrum level), ``imu_thigh_l/_r`` (anterior skin
  surface, mid-thigh). IMU site frame, identical for all three at qpos0: **x along the
  segment's long axis pointing up (proximal), y to the person's left, z = x cross y pointing
  posterior** (into the thigh; out of the back). The sagittal rotation axis is the site's y
  axis: thigh flexion (knee forward) is a rotation about -y, so flexion rate = -gyro_y; a
  forward trunk/pelvis tilt is a rotation about +y. At rest the accelerometer reads +1 g on x.
- ``thigh_cuff_l/_r``: anterior thigh skin at 0.65 of the thigh length, where the exo cuff
  attaches. ``heel_l/_r``, ``toe_l/_r``: sole-level points under the heel and toe contact
  spheres (mid-way between the medial and lateral sphere). All sites are in group 4.
- Camera ``chest_depth``: on the sternum, fixed to the torso, looking forward and pitched
  down 45 deg, ``fovy`` 58 deg (the sensors set the intrinsics).

Contact: only the six foot spheres per foot (``heel_med/lat``, ``toe_med/lat``,
``ball_med/lat``) collide, with contype ``conventions.FOOT_CONTYPE`` / conaffinity
``TERRAIN_CONTYPE``: they touch the terrain (contype 1) and nothing of the person. Their
priority 1 makes their solref (``FOOT_SOLREF``: 0.005 s, 1; with joint servos the direct
stiffness and damping ``FOOT_SOLREF_SERVO``, see there), solimp and friction (1.0) win over the
terrain's in every foot contact.
Actuators: one ``<motor>`` ``m_<joint>`` (gear 1, N m, + along the joint's sign) per human
hinge, in ``conventions.human_joint_names()`` order, limited to
``JOINT_TORQUE_NM_PER_KG[joint] * M``; or, with a :class:`ServoActuation`, one servo
(``general``, affine bias) per hinge with the same names and force limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from exosim import conventions as cv
from exosim.anthropometry import (  # noqa: F401  (re-exported: the builder's public geometry)
    COM_FRACTION,
    HAND_COM_FRACTION,
    HEAD_LENGTH,
    MASS_FRACTION,
    RADII,
    TRUNK_COM_FROM_NECK,
    SegmentLengths,
    segment_lengths,
    segment_masses,
    standing_pelvis_height,
)
from exosim.config import ExoConfig
from exosim.subjects import Subject

import numpy as np
from dm_control import mjcf

MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "mjcf"
TEMPLATE = MODEL_DIR / "humanoid.xml"
MODEL_NAME = "subject"  # dm_control prefixes attached names with "subject/"
TISSUE_DENSITY = 1050.0  # kg/m^3, for the visual (skin) radii of the limbs only


# --- joint mechanics ----------------------------------------------------------------------------
# Passive viscous damping, N m s/rad, and armature (reflected rotor-like inertia), kg m^2:
# small, physical values; the armature also keeps light distal joints stable at 2 ms. The
# ankle's 0.02 (was 0.01) is for the foot contacts: it is inertia the contact solver sees,
# where the servos' damping is not (see FOOT_SOLREF_SERVO).
JOINT_DAMPING = dict(lumbar=1.0, hip=0.5, knee=0.3, ankle=0.3, shoulder=0.2, elbow=0.1)
JOINT_ARMATURE = dict(lumbar=0.02, hip=0.02, knee=0.01, ankle=0.02, shoulder=0.005, elbow=0.003)


# Sphere geoms of each foot: heel, toe tip and ball (the metatarsal heads: what a forefoot
# stands on when the heel overhangs a stair nosing, as it does on stair ascent).
FOOT_CONTACTS = ("heel_med", "heel_lat", "toe_med", "toe_lat", "ball_med", "ball_lat")
FOOT_SOLREF = (0.005, 1.0)  # s, damping ratio (torque motors): MuJoCo's time-constant form
# With joint servos (ServoActuation, the gait engine) the feet use a direct stiffness and
# damping instead: FOOT_SOLREF_SERVO = (-k, -b), k in 1/s^2, b in 1/s (MuJoCo divides them by
# dmax^2 and dmax). Why: MuJoCo sizes a contact's force for its reference acceleration
# aref = -b v - k d(r) r with the plain mass matrix M, but implicitfast then integrates the
# servos' damping kd with M + dt kd (google-deepmind/mujoco#3443), so only the fraction
# rho = A(M + dt kd) / A(M) of aref is achieved (A: the contact's inverse inertia). A toe
# strike mostly turns the foot about the ankle, whose inertia (0.019 kg m^2 with the old 0.01
# armature) is a seventh of dt kd_ankle (0.002 s x ~1 N m s/rad/kg x 72 kg = 0.14): rho was
# 0.11-0.17 over a strike (measured, route.yaml S01). With the time-constant form (b dt dmax
# = 0.8, which MuJoCo's refsafe keeps <= 1) a 3-3.8 m/s stair-descent toe strike sank 15-18
# mm and bounced (effective damping ratio sqrt(rho) = 0.4). The fix works on both factors:
# the ankle armature 0.02 raises rho there to ~0.17, and b rises to 0.8 of the bound of the
# damper's semi-implicit Euler step, b dt dmax < 2, so a mode nothing damps (rho = 1) stays
# bounded (|1 - b dt dmax| = 0.6: it rebounds at up to 0.6 of its speed, why torque motors
# keep FOOT_SOLREF). k stays the time-constant form's 1/timeconst^2 (10x k made the stance
# foot ring and the walk fall). Static penetration is unchanged: microns, (1 - d) g / (d^2 k)
# for a body resting on a sphere. Tried on route.yaml S01-S10: b at 0.7 of the bound alone
# left 11-13 mm dips; 0.9 alone fell twice on the last stair descent; armature 0.03-0.07 with
# b at 0.7 or the old solref fell on S03's first stair descent.
FOOT_SOLREF_SERVO = (-40000.0, -800.0)  # k = 1/0.005^2; b dt dmax = 1.6 at world's 2 ms step


def foot_contact_geom_names(side: str) -> list[str]:
    """Names of the six contact spheres of the ``side`` foot: ``["heel_med_l", ...]``."""
    return [cv.sided(name, side) for name in FOOT_CONTACTS]


# --- inertia (pure) -----------------------------------------------------------------------------
def radii_inertia(
    mass: float, length: float, radii: tuple[float, float, float], long_axis: int = 2
):
    """Principal inertias (Ixx, Iyy, Izz), kg m^2, from radii of gyration (fractions of length).

    ``radii`` = (sagittal -> about y, transverse -> about x, longitudinal -> about long_axis);
    ``long_axis`` 2 for vertical segments, 0 for the foot (its length runs along x).
    """
    r_sag, r_trans, r_long = (mass * (r * length) ** 2 for r in radii)
    if long_axis == 2:
        return (r_trans, r_sag, r_long)
    if long_axis == 0:
        return (r_long, r_sag, r_trans)
    raise ValueError(f"long_axis must be 0 (x) or 2 (z), got {long_axis!r}")


def box_inertia(mass: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal inertias of a solid box of full side lengths ``size`` (m), kg m^2."""
    a, b, c = size
    return (mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12)


def composite_inertia(parts):
    """Combine rigid parts into one body: returns (mass kg, CoM (3,), inertia (3, 3) about CoM).

    ``parts``: iterable of (mass, com (3,), inertia_about_own_com (3,) principal or (3, 3)),
    all in one frame. Parallel-axis theorem: I = sum(I_i + m_i (|d|^2 E - d d^T)).
    """
    parts = [(float(m), np.asarray(c, float), np.asarray(i, float)) for m, c, i in parts]
    mass = sum(m for m, _, _ in parts)
    if mass <= 0:
        raise ValueError(f"composite mass must be positive, got {mass}")
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, i in parts:
        i = np.diag(i) if i.ndim == 1 else i
        d = c - com
        inertia += i + m * (d @ d * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def full_inertia(inertia) -> list[float]:
    """MJCF ``fullinertia`` (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) of a symmetric (3, 3) matrix."""
    i = np.asarray(inertia, float)
    return [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]


def _set_inertial(body, mass: float, pos, inertia) -> None:
    inertia = np.asarray(inertia, float)
    if inertia.ndim == 2:
        body.inertial.diaginertia = None
        body.inertial.fullinertia = full_inertia(inertia)
    else:
        body.inertial.fullinertia = None
        body.inertial.diaginertia = list(inertia)
    body.inertial.mass = mass
    body.inertial.pos = list(pos)


def skin_radius(mass: float, length: float) -> float:
    """Radius of a uniform tissue cylinder of this mass (kg) and length (m), m."""
    return math.sqrt(mass / (TISSUE_DENSITY * math.pi * length))


# --- the builder --------------------------------------------------------------------------------
def _find(model: mjcf.RootElement, kind: str, name: str):
    el = model.find(kind, name)
    if el is None:
        raise KeyError(f"template {TEMPLATE.name} has no {kind} named {name!r}")
    return el


def _joint_family(joint: str) -> str:
    return joint.split("_")[0]


def _setup_joint(model, joint: str, side: str | None) -> None:
    name = cv.sided(joint, side) if side else joint
    j = _find(model, "joint", name)
    j.axis = list(cv.axis(joint, side))
    lo, hi = cv.JOINT_RANGE_DEG[joint]
    j.range = [math.radians(lo), math.radians(hi)]
    j.damping = JOINT_DAMPING[_joint_family(joint)]
    j.armature = JOINT_ARMATURE[_joint_family(joint)]
    j.pos = [0.0, 0.0, 0.0]


def build_humanoid(subject: Subject, actuation: ServoActuation | None = None) -> mjcf.RootElement:
    """The subject's person, scaled by de Leva (see the module docstring); standing at qpos0.

    ``actuation``: None gives torque motors (ctrl = N m); a :class:`ServoActuation` gives
    joint servos with those gains (ctrl = the servo's set point, see there).
    """
    model = mjcf.from_path(str(TEMPLATE))
    model.model = MODEL_NAME
    g = segment_lengths(subject)
    mass = segment_masses(subject)
    radii = RADII[subject.sex]
    h = g.height

    # pelvis: solid box around the hip centres; free joint at its origin
    pelvis = _find(model, "body", cv.PELVIS)
    pelvis.pos = [0.0, 0.0, g.pelvis_height]
    p_size, p_centre = (0.11 * h, 0.17 * h, 0.10 * h), (-0.015 * h, 0.0, 0.01 * h)
    _set_inertial(pelvis, mass[cv.PELVIS], p_centre, box_inertia(mass[cv.PELVIS], p_size))
    geom = _find(model, "geom", "pelvis_geom")
    geom.pos, geom.size = list(p_centre), [s / 2 for s in p_size]
    _find(model, "site", cv.IMU_BACK).set_attributes(
        pos=[p_centre[0] - p_size[0] / 2, 0.0, 0.035 * h], quat=_IMU_QUAT
    )

    # torso: lumbar joint above the hip centres; CoM so the whole trunk's CoM is de Leva's
    torso = _find(model, "body", cv.TORSO)
    torso.pos = [0.0, 0.0, g.lumbar]
    for j in cv.LUMBAR_JOINTS:
        _setup_joint(model, j, None)
    t_len = g.trunk - g.lumbar
    t_size = (0.11 * h, 0.18 * h, t_len)
    trunk_mass = mass[cv.PELVIS] + mass[cv.TORSO]
    trunk_com_z = g.trunk * (1 - TRUNK_COM_FROM_NECK)  # above the hip centres
    t_com_z = (trunk_mass * trunk_com_z - mass[cv.PELVIS] * p_centre[2]) / mass[cv.TORSO]
    t_centre = (-0.01 * h, 0.0, t_len / 2)
    _set_inertial(
        torso,
        mass[cv.TORSO],
        (t_centre[0], 0.0, t_com_z - g.lumbar),
        box_inertia(mass[cv.TORSO], t_size),
    )
    geom = _find(model, "geom", "torso_geom")
    geom.pos, geom.size = list(t_centre), [s / 2 for s in t_size]
    cam = _find(model, "camera", cv.CHEST_CAMERA)
    c, s = math.cos(math.radians(45.0)), math.sin(math.radians(45.0))
    cam.pos = [t_centre[0] + t_size[0] / 2 + 0.005, 0.0, 0.72 * h - g.pelvis_height - g.lumbar]
    cam.xyaxes = [0.0, -1.0, 0.0, s, 0.0, c]  # image right = person's right; view fwd-down
    cam.mode = "fixed"

    # head: rigid on the torso at the neck; vertex at the stature
    head = _find(model, "body", cv.HEAD)
    head.pos = [0.0, 0.0, g.trunk - g.lumbar]
    r_head = 0.06 * h
    _set_inertial(
        head,
        mass[cv.HEAD],
        (0.0, 0.0, g.head - 0.5 * HEAD_LENGTH * h),
        radii_inertia(mass[cv.HEAD], HEAD_LENGTH * h, radii["head"]),
    )
    _find(model, "geom", "neck_geom").set_attributes(
        fromto=[0, 0, 0, 0, 0, g.head - 2 * r_head], size=[0.03 * h]
    )
    _find(model, "geom", "head_geom").set_attributes(pos=[0, 0, g.head - r_head], size=[r_head])

    for side in cv.SIDES:
        _build_arm(model, subject.sex, g, mass, side)
        _build_leg(model, subject.sex, g, mass, side)

    if actuation is not None:  # the servos' implicit damping hides most of aref: see above
        for side in cv.SIDES:
            for name in foot_contact_geom_names(side):
                _find(model, "geom", name).solref = list(FOOT_SOLREF_SERVO)
    names = cv.human_joint_names()
    if actuation is not None and len(actuation.kp_nm_per_rad) != len(names):
        raise ValueError(
            f"servo gains for {len(actuation.kp_nm_per_rad)} joints, the person has {len(names)}"
        )
    for k, joint in enumerate(names):
        base = joint[:-2] if joint[-2:] in ("_l", "_r") else joint
        tau = cv.JOINT_TORQUE_NM_PER_KG[base] * subject.mass_kg
        if actuation is None:
            model.actuator.add(
                "motor",
                name=cv.muscle(joint),
                joint=joint,
                gear=[1.0],
                ctrllimited=True,
                ctrlrange=[-tau, tau],
                forcelimited=True,
                forcerange=[-tau, tau],
            )
            continue
        kp, kd = float(actuation.kp_nm_per_rad[k]), float(actuation.kd_nm_s_per_rad[k])
        model.actuator.add(
            "general",
            name=cv.muscle(joint),
            joint=joint,
            gear=[1.0],
            gaintype="fixed",
            gainprm=[kp],
            biastype="affine",
            biasprm=[0.0, -kp, -kd],
            ctrllimited=False,
            forcelimited=True,
            forcerange=[-tau, tau],
        )
    return model


@dataclass(frozen=True)
class ServoActuation:
    """The person's joints as servos with torque feed-forward instead of torque motors.

    Each actuator ``m_<joint>`` produces ``kp (ctrl - q) - kd qd`` N m (+ along the joint's
    sign), clamped at the muscle's force range: a driver that wants ``tau_ff + kp (q_ref - q)
    + kd (qd_ref - qd)`` writes ``ctrl = q_ref + (tau_ff + kd qd_ref) / kp``. MuJoCo's
    ``implicitfast`` integrates the damping implicitly, so stiff gains are stable at 2 ms.
    The actuator force is still the person's own torque (what truth records).
    ``kp_nm_per_rad`` / ``kd_nm_s_per_rad``: one per joint, ``conventions.human_joint_names()``
    order, N m/rad and N m s/rad.
    """

    kp_nm_per_rad: tuple[float, ...]
    kd_nm_s_per_rad: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.kp_nm_per_rad) != len(self.kd_nm_s_per_rad):
            raise ValueError(
                f"{len(self.kp_nm_per_rad)} stiffnesses but {len(self.kd_nm_s_per_rad)} dampings"
            )
        for v in (*self.kp_nm_per_rad, *self.kd_nm_s_per_rad):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"servo gains must be finite and >= 0, got {v!r}")
        if any(v <= 0 for v in self.kp_nm_per_rad):
            raise ValueError(f"servo stiffness must be > 0, got {self.kp_nm_per_rad!r}")


# IMU frame: x = body +z (up), y = body +y (left), z = body -x (posterior); rotation about y
# by -90 deg.
_IMU_QUAT = [math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0]


def _build_arm(model, sex: str, g: SegmentLengths, mass, side: str) -> None:
    s, radii, com = cv.side_sign(side), RADII[sex], COM_FRACTION[sex]
    upper = _find(model, "body", cv.sided(cv.UPPER_ARM, side))
    upper.pos = [0.0, s * g.shoulder_width / 2, g.trunk - g.lumbar - g.shoulder_drop]
    for j in ("shoulder_flex", "shoulder_abd"):
        _setup_joint(model, j, side)
    m = mass[cv.UPPER_ARM]
    _set_inertial(
        upper,
        m,
        (0, 0, -com["upper_arm"] * g.upper_arm),
        radii_inertia(m, g.upper_arm, radii["upper_arm"]),
    )
    _find(model, "geom", f"{cv.sided(cv.UPPER_ARM, side)}_geom").set_attributes(
        fromto=[0, 0, 0, 0, 0, -g.upper_arm], size=[skin_radius(m, g.upper_arm)]
    )
    fore = _find(model, "body", cv.sided(cv.FOREARM, side))
    fore.pos = [0.0, 0.0, -g.upper_arm]
    _setup_joint(model, "elbow", side)
    f = MASS_FRACTION[sex]
    m_fa = mass[cv.FOREARM] * f["forearm"] / (f["forearm"] + f["hand"])
    m_h = mass[cv.FOREARM] - m_fa
    m_all, c_all, i_all = composite_inertia(
        [
            (
                m_fa,
                (0, 0, -com["forearm"] * g.forearm),
                radii_inertia(m_fa, g.forearm, radii["forearm"]),
            ),
            (
                m_h,
                (0, 0, -g.forearm - HAND_COM_FRACTION * g.hand),
                radii_inertia(m_h, g.hand, radii["hand"]),
            ),
        ]
    )
    _set_inertial(fore, m_all, c_all, np.diag(i_all))
    r_fa = skin_radius(m_fa, g.forearm)
    _find(model, "geom", f"{cv.sided(cv.FOREARM, side)}_geom").set_attributes(
        fromto=[0, 0, 0, 0, 0, -g.forearm], size=[r_fa]
    )
    _find(model, "geom", f"hand_{cv.SUFFIX[side]}_geom").set_attributes(
        pos=[0, 0, -g.forearm - g.hand / 2], size=[g.hand / 2]
    )


def _build_leg(model, sex: str, g: SegmentLengths, mass, side: str) -> None:
    s, radii, com = cv.side_sign(side), RADII[sex], COM_FRACTION[sex]
    thigh = _find(model, "body", cv.sided(cv.THIGH, side))
    thigh.pos = [0.0, s * g.hip_width / 2, 0.0]
    for j in ("hip_flex", "hip_add", "hip_rot"):
        _setup_joint(model, j, side)
    m = mass[cv.THIGH]
    _set_inertial(
        thigh, m, (0, 0, -com["thigh"] * g.thigh), radii_inertia(m, g.thigh, radii["thigh"])
    )
    r_thigh = skin_radius(m, g.thigh)
    _find(model, "geom", f"{cv.sided(cv.THIGH, side)}_geom").set_attributes(
        fromto=[0, 0, 0, 0, 0, -g.thigh], size=[r_thigh]
    )
    _find(model, "site", cv.sided(cv.IMU_THIGH, side)).set_attributes(
        pos=[r_thigh, 0.0, -0.5 * g.thigh], quat=_IMU_QUAT
    )
    _find(model, "site", cv.sided(cv.THIGH_CUFF, side)).pos = [r_thigh, 0.0, -0.65 * g.thigh]

    shank = _find(model, "body", cv.sided(cv.SHANK, side))
    shank.pos = [0.0, 0.0, -g.thigh]
    _setup_joint(model, "knee", side)
    m = mass[cv.SHANK]
    _set_inertial(
        shank, m, (0, 0, -com["shank"] * g.shank), radii_inertia(m, g.shank, radii["shank"])
    )
    _find(model, "geom", f"{cv.sided(cv.SHANK, side)}_geom").set_attributes(
        fromto=[0, 0, 0, 0, 0, -g.shank], size=[skin_radius(m, g.shank)]
    )

    foot = _find(model, "body", cv.sided(cv.FOOT, side))
    foot.pos = [0.0, 0.0, -g.shank]
    for j in ("ankle_flex", "ankle_inv"):
        _setup_joint(model, j, side)
    m = mass[cv.FOOT]
    _set_inertial(
        foot,
        m,
        (com["foot"] * g.foot_length - g.heel_to_ankle, 0.0, -0.5 * g.ankle_height),
        radii_inertia(m, g.foot_length, radii["foot"], long_axis=0),
    )
    top = 0.6 * g.ankle_height
    _find(model, "geom", f"{cv.sided(cv.FOOT, side)}_geom").set_attributes(
        pos=[g.foot_length / 2 - g.heel_to_ankle, 0.0, -g.ankle_height + top / 2 + 0.002],
        size=[g.foot_length / 2, g.foot_width / 2, top / 2],
    )
    r, z = g.contact_radius, -g.ankle_height + g.contact_radius
    offsets = ((g.heel_x, -0.25), (g.heel_x, 0.25), (g.toe_x, -0.35), (g.toe_x, 0.35),
               (g.ball_x, -0.40), (g.ball_x, 0.40))  # fmt: skip
    for name, (x, y) in zip(foot_contact_geom_names(side), offsets, strict=True):
        geom = _find(model, "geom", name)
        geom.set_attributes(
            pos=[x, s * y * g.foot_width, z],
            size=[r],
            solref=list(FOOT_SOLREF),
            contype=cv.FOOT_CONTYPE,
            conaffinity=cv.TERRAIN_CONTYPE,
        )
    _find(model, "site", cv.sided(cv.HEEL, side)).pos = [g.heel_x, 0.0, -g.ankle_height]
    _find(model, "site", cv.sided(cv.TOE, side)).pos = [g.toe_x, 0.0, -g.ankle_height]


# --- composition ------------------------------------------------------------------------------
def build_subject_model(
    subject: Subject, exo: ExoConfig | None = None, actuation: ServoActuation | None = None
) -> mjcf.RootElement:
    """The person, wearing the exoskeleton unless ``exo`` is None. Root: free joint ``root``.
    ``actuation``: the person's actuators (:func:`build_humanoid`).

    Standalone, every name is exactly the ``conventions`` name. Attached to an arena with
    ``attach_to_arena``, every name gains the prefix ``"subject/"`` (see ``qualified``).
    """
    from exosim.exo import attach_exo  # exo builds on this module's inertia helpers

    model = build_humanoid(subject, actuation)
    if exo is not None:
        attach_exo(model, exo)
    return model


def attach_to_arena(arena: mjcf.RootElement, model: mjcf.RootElement):
    """Attach the subject model to ``arena`` (mutates both); returns the attachment frame.

    MuJoCo allows a free joint only on a top-level body, so the pelvis' free joint moves to
    dm_control's attachment frame, which takes the pelvis' standing pose (the pelvis then
    sits at the frame's origin, so the root qpos is the pelvis pose as before). Final names:
    ``qualified(name)``, e.g. ``"subject/imu_back"``; the root joint is ``"subject/root/"``.
    """
    pelvis = model.find("body", cv.PELVIS)
    joint = model.find("joint", cv.ROOT)
    if joint is not None:
        joint.remove()
    pos = [0.0, 0.0, 0.0] if pelvis.pos is None else list(pelvis.pos)
    quat = None if pelvis.quat is None else list(pelvis.quat)
    pelvis.pos, pelvis.quat = None, None
    frame = arena.attach(model)
    frame.pos = pos
    if quat is not None:
        frame.quat = quat
    frame.add("freejoint", name=cv.ROOT)
    return frame


def qualified(name: str, prefix: str = MODEL_NAME) -> str:
    """Full name of a subject element after ``attach_to_arena``: ``"subject/" + name``.

    The root free joint lives on the attachment frame, which dm_control names
    ``"subject/root/"``.
    """
    return f"{prefix}/{name}/" if name == cv.ROOT else f"{prefix}/{name}"
