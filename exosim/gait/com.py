"""Where the body goes: the lateral sway of a linear inverted pendulum over the footsteps, and
the whole-body centre of mass (CoM) of the reference kinematics.

World frame of :mod:`exosim.conventions` (x forward, y left, z up), metres, seconds, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

from exosim.gait.footsteps import LegGeometry

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

G = 9.81  # m/s^2


def _difference(n: int, order: int, dt: float) -> sp.csr_matrix:
    """(n - order, n) finite difference of ``order``, per s^order."""
    stencil = {1: [-1, 1], 2: [1, -2, 1], 3: [-1, 3, -3, 1]}[order]
    diags = [np.full(n - order, float(c)) for c in stencil]
    D = sp.diags(diags, list(range(order + 1)), shape=(n - order, n), format="csr")
    return D / dt**order


def lateral_lipm(
    dt: float, zmp_target: np.ndarray, height: np.ndarray, lam: float = 1e-6
) -> np.ndarray:
    """(n,) lateral CoM y, m, whose linear-inverted-pendulum ZMP ``y - h y''/g`` tracks
    ``zmp_target`` (n,) in least squares; ``height`` (n,) CoM height over the support, m;
    ``lam`` (m/s^3)^-2-weighted jerk keeps it smooth."""
    n = len(zmp_target)
    D2 = _difference(n, 2, dt)
    D2f = sp.vstack([D2[:1], D2, D2[-1:]]).tocsr()
    L = (sp.identity(n) - sp.diags(height / G) @ D2f).tocsr()
    D3 = _difference(n, 3, dt)
    A = (L.T @ L + lam * (D3.T @ D3) + 1e-9 * sp.identity(n)).tocsc()
    return spsolve(A, L.T @ zmp_target)


@dataclass(frozen=True)
class BodyPose:
    """What the CoM needs of the reference on its grid (n samples), world frame, m and rad.

    ``pelvis`` (n, 3) pelvis origin; ``trunk`` (n,) trunk lean forward from vertical;
    per leg (dicts keyed by side): ``hip``, ``knee``, ``ankle`` (n, 3) joint centres,
    ``foot_pitch`` (n,) (+ = toes up), ``shoulder`` (n,) arm flexion from the trunk (+ =
    forward), ``elbow`` (n,) flexion.
    """

    pelvis: np.ndarray
    trunk: np.ndarray
    hip: dict
    knee: dict
    ankle: dict
    foot_pitch: dict
    shoulder: dict
    elbow: dict


def body_com(subject, geo: LegGeometry, pose: BodyPose) -> np.ndarray:
    """(n, 3) whole-body centre of mass, m: de Leva masses and segment CoM fractions
    (:mod:`exosim.anthropometry`) on a planar chain per limb; the upper body hinges at the
    pelvis origin by the trunk lean (lumbar and neck straight)."""
    from exosim import anthropometry as an
    from exosim import conventions as cv

    seg = an.segment_lengths(subject)
    m = an.segment_masses(subject)
    frac = an.COM_FRACTION[subject.sex]
    up = np.stack([np.sin(pose.trunk), 0 * pose.trunk, np.cos(pose.trunk)], 1)  # trunk axis
    pel = pose.pelvis
    acc = m[cv.PELVIS] * (pel + 0.35 * seg.lumbar * up)
    torso_len = seg.trunk - seg.lumbar
    acc += m[cv.TORSO] * (pel + (seg.lumbar + (1 - an.TRUNK_COM_FROM_NECK) * torso_len) * up)
    acc += m[cv.HEAD] * (pel + (seg.trunk + 0.5 * seg.head) * up)
    shoulder_h = seg.trunk - seg.shoulder_drop
    total = m[cv.PELVIS] + m[cv.TORSO] + m[cv.HEAD]
    for s in cv.SIDES:
        sh = pel + shoulder_h * up
        a1 = pose.trunk + pose.shoulder[s]  # upper arm from vertical, + = forward
        d1 = np.stack([np.sin(a1), 0 * a1, -np.cos(a1)], 1)
        elbow = sh + seg.upper_arm * d1
        a2 = a1 + pose.elbow[s]
        d2 = np.stack([np.sin(a2), 0 * a2, -np.cos(a2)], 1)
        acc += m[cv.UPPER_ARM] * (sh + frac["upper_arm"] * seg.upper_arm * d1)
        fore = seg.forearm + seg.hand
        acc += m[cv.FOREARM] * (elbow + 0.5 * fore * d2)
        hip, knee, ankle = pose.hip[s], pose.knee[s], pose.ankle[s]
        acc += m[cv.THIGH] * (hip + frac["thigh"] * (knee - hip))
        acc += m[cv.SHANK] * (knee + frac["shank"] * (ankle - knee))
        b = pose.foot_pitch[s]
        lx = frac["foot"] * seg.foot_length - seg.heel_to_ankle
        lz = -0.5 * seg.ankle_height
        foot = ankle + np.stack(
            [lx * np.cos(b) - lz * np.sin(b), 0 * b, lx * np.sin(b) + lz * np.cos(b)], 1
        )
        acc += m[cv.FOOT] * foot
        total += m[cv.UPPER_ARM] + m[cv.FOREARM] + m[cv.THIGH] + m[cv.SHANK] + m[cv.FOOT]
    return acc / total
