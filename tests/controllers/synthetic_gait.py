"""Synthetic thigh trajectories with an analytically known gait phase (test fixture).

The cycle shape is the level-walking hip flexion curve of
``/work/shared/reference/gait-data/myoassist_ref_kinematics_radians.csv`` (left hip,
``flexion = pi - column``), fitted with a few Fourier harmonics and shifted so that its
minimum (MHE) lies at phase 0. A walk is ``angle(t) = offset(t) + gain(t) * f(p(t))`` with
``p(t) = integral of 1 / T(t) dt``; the true phase is ``p mod 1`` and the rate is the exact
time derivative (taken on a 1 kHz grid), both before noise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import minimize_scalar

REF_CSV = Path("/work/shared/reference/gait-data/myoassist_ref_kinematics_radians.csv")
_FALLBACK = ((5.0, 0.0), (-19.0, -9.0), (-1.5, 2.0), (0.5, -1.0))  # (a_k, b_k), deg, if no file


@dataclass(frozen=True)
class ThighCycle:
    """``f(p) = a0 + sum_k a_k cos(2 pi k (p + p0)) + b_k sin(...)``, deg; min at p = 0."""

    a0: float
    a: np.ndarray
    b: np.ndarray
    p0: float

    def __call__(self, p):
        p = np.asarray(p, dtype=float) + self.p0
        k = np.arange(1, len(self.a) + 1)
        arg = 2 * np.pi * np.multiply.outer(p, k)
        return self.a0 + np.cos(arg) @ self.a + np.sin(arg) @ self.b


def hip_cycle(n_harmonics: int = 6) -> ThighCycle:
    """The reference hip curve as a :class:`ThighCycle` (deg), minimum at phase 0."""
    if REF_CSV.exists():
        col = np.loadtxt(REF_CSV, delimiter=",")[:, 1]
        flex = np.degrees(np.pi - col)  # (100,), row i at phase i / 100
        c = np.fft.rfft(flex) / len(flex)
        a0 = float(c[0].real)
        a = 2 * c[1 : n_harmonics + 1].real
        b = -2 * c[1 : n_harmonics + 1].imag
    else:  # pragma: no cover - the shared reference is part of the project
        a0 = 5.0
        a = np.array([ab[0] for ab in _FALLBACK])
        b = np.array([ab[1] for ab in _FALLBACK])
    raw = ThighCycle(a0, a, b, 0.0)
    grid = np.linspace(0, 1, 2001)
    i = int(np.argmin(raw(grid)))
    res = minimize_scalar(
        lambda p: float(raw(p)),
        bounds=(grid[i] - 1e-3, grid[i] + 1e-3),
        method="bounded",
        options={"xatol": 1e-10},
    )
    return ThighCycle(a0, a, b, float(res.x))


@dataclass(frozen=True)
class Walk:
    t: np.ndarray  # (N,) s
    angle_deg: np.ndarray  # (N,) with noise
    rate_dps: np.ndarray  # (N,) with noise
    phase: np.ndarray  # (N,) true phase in [0, 1)
    stride_time_s: np.ndarray  # (N,) true instantaneous stride time
    mhe_times: np.ndarray  # true MHE times (p crosses an integer)


def synth_walk(
    duration_s: float = 60.0,
    stride_time=lambda t: 1.1 + 0.05 * np.sin(2 * np.pi * t / 40.0),
    gain=lambda t: np.ones_like(t),
    offset=lambda t: np.zeros_like(t),
    noise_deg: float = 0.3,
    noise_dps: float = 3.0,
    fs: float = 100.0,
    seed: int = 0,
    cycle: ThighCycle | None = None,
) -> Walk:
    """Sample a walk at ``fs`` (Hz); ``stride_time``, ``gain``, ``offset`` are functions of t."""
    cycle = cycle or hip_cycle()
    up = 10
    tf = np.arange(int(round(duration_s * fs * up))) / (fs * up)
    st = stride_time(tf)
    p = np.concatenate([[0.0], np.cumsum(0.5 * (1 / st[1:] + 1 / st[:-1]) * np.diff(tf))])
    ang = offset(tf) + gain(tf) * cycle(p % 1.0)
    rate = np.gradient(ang, tf)
    rng = np.random.default_rng(seed)
    sl = slice(None, None, up)
    n = len(tf[sl])
    k = np.arange(1, int(p[-1]) + 1)
    mhe = np.interp(k, p, tf)
    return Walk(
        t=tf[sl],
        angle_deg=ang[sl] + noise_deg * rng.standard_normal(n),
        rate_dps=rate[sl] + noise_dps * rng.standard_normal(n),
        phase=p[sl] % 1.0,
        stride_time_s=st[sl],
        mhe_times=mhe,
    )


def step_fn(t_change: float, before: float, after: float, blend_s: float = 0.0):
    """A function of t that steps (or blends linearly over ``blend_s``) from before to after."""

    def f(t):
        t = np.asarray(t, dtype=float)
        if blend_s <= 0:
            return np.where(t < t_change, before, after)
        w = np.clip((t - t_change) / blend_s, 0.0, 1.0)
        return before + (after - before) * w

    return f
