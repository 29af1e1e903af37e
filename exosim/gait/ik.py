"""Planar leg geometry of the gait reference: forward and inverse kinematics, Jacobians, the
sole's points, and the smooth interpolants the reference is made of.

Sagittal plane of :mod:`exosim.conventions` (x forward, z up). Angles rad: ``thigh`` the
world inclination of the hip->knee segment from vertical (+ = knee forward), ``knee`` the
knee flexion (+ = flexion); the shank's world inclination is ``thigh - knee``; a foot
pitch (+ = toes up) is ``dorsiflexion + thigh - knee``.
"""

from __future__ import annotations

import math

from exosim.gait.footsteps import LegGeometry

import numpy as np

KNEE_MIN_RAD = math.radians(0.5)  # the IK never straightens the knee further
KNEE_MAX_RAD = math.radians(170.0)


def smoothstep(u):
    """Quintic 0 -> 1 on [0, 1] with zero first and second derivatives at both ends."""
    u = np.minimum(np.maximum(u, 0.0), 1.0)  # np.clip, without its per-call wrapper
    return u**3 * (10 - 15 * u + 6 * u**2)


def hermite5_basis(u):
    """The six quintic Hermite basis polynomials at ``u``: (h0, h1, h2, h3, h4, h5) weigh
    the start's position, rate, acceleration, the end's acceleration, rate, position."""
    u2, u3, u4, u5 = u * u, u**3, u**4, u**5
    h0 = 1 - 10 * u3 + 15 * u4 - 6 * u5
    h1 = u - 6 * u3 + 8 * u4 - 3 * u5
    h2 = 0.5 * u2 - 1.5 * u3 + 1.5 * u4 - 0.5 * u5
    h3 = 0.5 * u3 - u4 + 0.5 * u5
    h4 = -4 * u3 + 7 * u4 - 3 * u5
    h5 = 10 * u3 - 15 * u4 + 6 * u5
    return h0, h1, h2, h3, h4, h5


def hermite5(u, p0, v0, a0, p1, v1, a1, T):
    """Quintic Hermite at ``u`` in [0, 1] over duration T: positions, velocities (per s),
    accelerations (per s^2) at both ends. Broadcasts over trailing dimensions of p."""
    u = np.asarray(u)[:, None] if np.ndim(p0) else np.asarray(u)
    h0, h1, h2, h3, h4, h5 = hermite5_basis(u)
    return h0 * p0 + h1 * T * v0 + h2 * T**2 * a0 + h3 * T**2 * a1 + h4 * T * v1 + h5 * p1


def leg_fk(geo: LegGeometry, thigh, knee):
    """Ankle minus hip (dx, dz), m, from world thigh angle and knee flexion, rad."""
    sh = thigh - knee
    dx = geo.thigh * np.sin(thigh) + geo.shank * np.sin(sh)
    dz = -geo.thigh * np.cos(thigh) - geo.shank * np.cos(sh)
    return dx, dz


def leg_jacobian(geo: LegGeometry, thigh, knee) -> np.ndarray:
    """(..., 2, 2) d(ankle - hip)/d(thigh, knee), m/rad; rows (dx, dz), columns (thigh, knee)."""
    thigh, knee = np.broadcast_arrays(np.asarray(thigh, float), np.asarray(knee, float))
    sh = thigh - knee
    J = np.empty(thigh.shape + (2, 2))
    J[..., 0, 0] = geo.thigh * np.cos(thigh) + geo.shank * np.cos(sh)
    J[..., 0, 1] = -geo.shank * np.cos(sh)
    J[..., 1, 0] = geo.thigh * np.sin(thigh) + geo.shank * np.sin(sh)
    J[..., 1, 1] = -geo.shank * np.sin(sh)
    return J


def leg_reach(geo: LegGeometry, knee):
    """Hip-to-ankle distance, m, at knee flexion ``knee`` (rad)."""
    return np.sqrt(geo.thigh**2 + geo.shank**2 + 2 * geo.thigh * geo.shank * np.cos(knee))


def leg_ik(geo: LegGeometry, dx, dz):
    """(thigh, knee), rad, putting the ankle at (dx, dz) from the hip; knee flexed forward.

    The distance is clipped into the reachable annulus (knee 0.5-170 deg).
    """
    L1, L2 = geo.thigh, geo.shank
    d = np.hypot(dx, dz)
    d = np.clip(d, leg_reach(geo, KNEE_MAX_RAD), leg_reach(geo, KNEE_MIN_RAD))
    knee = np.pi - np.arccos(np.clip((L1**2 + L2**2 - d**2) / (2 * L1 * L2), -1, 1))
    alpha = np.arccos(np.clip((L1**2 + d**2 - L2**2) / (2 * L1 * d), -1, 1))
    return np.arctan2(dx, -dz) + alpha, knee


def sole_points(geo: LegGeometry, n: int = 7) -> np.ndarray:
    """(n, 2) foot-frame (x, z) points along the sole from heel to toe, m."""
    xs = np.linspace(-geo.heel_back, geo.toe_fwd, n)
    return np.stack([xs, np.full(n, -geo.ankle_height)], axis=1)


def foot_point(ankle_xz, pitch, local):
    """World (x, z) of foot-frame point ``local`` (2,) for ankle positions (N, 2), pitch (N,)."""
    c, s = np.cos(pitch), np.sin(pitch)
    return np.stack(
        [
            ankle_xz[:, 0] + c * local[0] - s * local[1],
            ankle_xz[:, 1] + s * local[0] + c * local[1],
        ],
        axis=1,
    )


def rotate_xz(beta, x, z):
    """Rotate foot-frame (x, z) by pitch beta (+ = toes up) into the world x-z plane."""
    c, s = np.cos(beta), np.sin(beta)
    return x * c - z * s, x * s + z * c
