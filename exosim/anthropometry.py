"""Anthropometry: de Leva's (1996) segment fractions and the body geometry of a subject.

Pure (no MuJoCo, no dm_control), so planners and analyses can use the same numbers as the
model builder (``exosim.humanoid``), which reads everything from here.
"""

from __future__ import annotations

from dataclasses import dataclass

from exosim import conventions as cv
from exosim.subjects import Subject

# --- de Leva 1996 (fractions) -----------------------------------------------------------------
MASS_FRACTION = {
    "male": dict(
        head=0.069,
        trunk=0.434,
        pelvis=0.1117,
        upper_arm=0.027,
        forearm=0.016,
        hand=0.006,
        thigh=0.142,
        shank=0.043,
        foot=0.014,
    ),
    "female": dict(
        head=0.067,
        trunk=0.426,
        pelvis=0.1247,
        upper_arm=0.026,
        forearm=0.014,
        hand=0.006,
        thigh=0.148,
        shank=0.048,
        foot=0.013,
    ),
}
# Centre of mass from the proximal joint (heel for the foot), fraction of segment length.
COM_FRACTION = {
    "male": dict(upper_arm=0.5772, forearm=0.4574, thigh=0.4095, shank=0.4459, foot=0.4415),
    "female": dict(upper_arm=0.5754, forearm=0.4559, thigh=0.3612, shank=0.4416, foot=0.4014),
}
TRUNK_COM_FROM_NECK = 0.49  # trunk (pelvis + torso) CoM below the neck, fraction of trunk
HAND_COM_FRACTION = 0.45  # hand CoM from the wrist, fraction of the hand length
# Radii of gyration about the CoM, fraction of segment length: (sagittal, transverse, long).
RADII = {
    "male": dict(
        head=(0.362, 0.376, 0.312),
        upper_arm=(0.285, 0.269, 0.158),
        forearm=(0.276, 0.265, 0.121),
        hand=(0.628, 0.513, 0.401),
        thigh=(0.329, 0.329, 0.149),
        shank=(0.255, 0.249, 0.103),
        foot=(0.257, 0.245, 0.124),
    ),
    "female": dict(
        head=(0.271, 0.295, 0.261),
        upper_arm=(0.278, 0.260, 0.148),
        forearm=(0.261, 0.257, 0.094),
        hand=(0.531, 0.454, 0.335),
        thigh=(0.369, 0.364, 0.162),
        shank=(0.271, 0.267, 0.093),
        foot=(0.299, 0.279, 0.139),
    ),
}
HEAD_LENGTH = 0.13  # de Leva head + neck length (vertex to C7), H; for the head's inertia


@dataclass(frozen=True)
class SegmentLengths:
    """Body geometry of one subject, metres. Heights are above the sole at quiet standing."""

    height: float  # stature, sole to vertex
    ankle_height: float  # sole to ankle joint centre
    shank: float  # knee to ankle
    thigh: float  # hip to knee
    pelvis_height: float  # sole to the hip joint centres (= the pelvis body origin)
    hip_width: float  # between the two hip joint centres
    lumbar: float  # hip centres up to the lumbar joint
    trunk: float  # hip centres up to the neck (head body origin)
    head: float  # neck to vertex
    shoulder_drop: float  # shoulder joint centres below the neck
    shoulder_width: float  # between the two shoulder joint centres
    upper_arm: float  # shoulder to elbow
    forearm: float  # elbow to wrist
    hand: float  # wrist to fingertip
    foot_length: float  # heel (back) to toe tip
    heel_to_ankle: float  # horizontal, heel back to ankle joint centre
    foot_width: float  # across the forefoot
    contact_radius: float  # radius of the heel and toe contact spheres

    @property
    def heel_x(self) -> float:
        """x of the heel contact point (sphere bottom) in the foot frame, m (behind: < 0)."""
        return -self.heel_to_ankle + self.contact_radius

    @property
    def ball_x(self) -> float:
        """x of the ball contact point (the metatarsal heads, 73 % of the foot from the heel)
        in the foot frame, m (ahead: > 0)."""
        return 0.73 * self.foot_length - self.heel_to_ankle

    @property
    def toe_x(self) -> float:
        """x of the toe contact point (sphere bottom) in the foot frame, m (ahead: > 0)."""
        return self.foot_length - self.heel_to_ankle - self.contact_radius

    @property
    def leg_length(self) -> float:
        """Hip centre to ankle centre with the knee straight, m."""
        return self.thigh + self.shank


def segment_lengths(subject: Subject) -> SegmentLengths:
    """The subject's body geometry (m), from fractions of its height."""
    h = subject.height_m
    ankle, shank, thigh, trunk = 0.039 * h, 0.246 * h, 0.245 * h, 0.300 * h
    foot = 0.152 * h
    return SegmentLengths(
        height=h,
        ankle_height=ankle,
        shank=shank,
        thigh=thigh,
        pelvis_height=ankle + shank + thigh,
        hip_width=0.095 * h,
        lumbar=0.060 * h,
        trunk=trunk,
        head=h - (ankle + shank + thigh + trunk),
        shoulder_drop=0.015 * h,
        shoulder_width=0.230 * h,
        upper_arm=0.170 * h,
        forearm=0.150 * h,
        hand=0.060 * h,
        foot_length=foot,
        heel_to_ankle=0.22 * foot,
        foot_width=0.055 * h,
        contact_radius=0.011 * h,
    )


def standing_pelvis_height(subject: Subject) -> float:
    """Height of the pelvis origin (mid-point of the hip centres) at quiet standing, m."""
    return segment_lengths(subject).pelvis_height


def segment_masses(subject: Subject) -> dict[str, float]:
    """Mass of every body (unsided base names; each limb body per side), kg; sums to M."""
    f = MASS_FRACTION[subject.sex]
    raw = {
        cv.PELVIS: f["pelvis"],
        cv.TORSO: f["trunk"] - f["pelvis"],
        cv.HEAD: f["head"],
        cv.UPPER_ARM: f["upper_arm"],
        cv.FOREARM: f["forearm"] + f["hand"],
        cv.THIGH: f["thigh"],
        cv.SHANK: f["shank"],
        cv.FOOT: f["foot"],
    }
    paired = (cv.UPPER_ARM, cv.FOREARM, cv.THIGH, cv.SHANK, cv.FOOT)
    total = sum(v * (2 if k in paired else 1) for k, v in raw.items())
    return {k: subject.mass_kg * v / total for k, v in raw.items()}
