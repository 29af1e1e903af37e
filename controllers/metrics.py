"""Scores of a closed-loop run as pure functions of logged arrays.

Signs: hip torques N m, + = flexion; angular velocities rad/s, + = flexion; times s.
``tau_total = tau_human + tau_exo`` is the total hip flexion/extension moment.

Example::

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 1001)
    >>> pos, neg = exo_work_j(np.full_like(t, 2.0), np.sin(2 * np.pi * t), t)
    >>> round(pos, 4), round(neg, 4)  # 2 N m x (1 / pi) rad each way
    (0.6366, -0.6366)
"""

from __future__ import annotations

import numpy as np

from controllers.errors import ControllerInputError
from controllers.phase import phase_rmse_pct

__all__ = [
    "assist_fraction",
    "exo_work_j",
    "exo_work_per_stride",
    "human_hip_torque_rms_change_pct",
    "interaction_force_rms_n",
    "peak_torque_nm",
    "phase_rmse_pct",
    "rms",
    "saturation_fraction",
    "tracking_rmse_deg",
]


def _arr(name: str, x, ndim: int | None = 1) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if ndim is not None and a.ndim != ndim:
        raise ControllerInputError(f"{name} must be {ndim}-D, got shape {a.shape}")
    if a.size == 0:
        raise ControllerInputError(f"{name} is empty")
    return a


def _same(*pairs) -> None:
    shapes = {name: np.shape(a) for name, a in pairs}
    if len(set(shapes.values())) > 1:
        raise ControllerInputError(f"arrays must have one shape, got {shapes}")


def rms(x) -> float:
    """Root mean square of ``x`` (any shape)."""
    a = _arr("x", x, None)
    return float(np.sqrt(np.mean(a * a)))


def tracking_rmse_deg(actual_deg, desired_deg) -> float:
    """RMS of ``actual - desired`` (deg); samples where either is NaN are left out."""
    a, d = _arr("actual_deg", actual_deg), _arr("desired_deg", desired_deg)
    _same(("actual_deg", a), ("desired_deg", d))
    ok = np.isfinite(a) & np.isfinite(d)
    if not ok.any():
        raise ControllerInputError("tracking_rmse_deg: no sample where both are finite")
    e = a[ok] - d[ok]
    return float(np.sqrt(np.mean(e * e)))


def exo_work_j(tau_nm, omega_rad_s, t_s) -> tuple[float, float]:
    """Positive and negative mechanical work of the exo, J: (``>= 0``, ``<= 0``).

    Power ``P = tau * omega`` (W, exo torque times the exo joint's angular velocity, both +
    = flexion); the positive and negative parts of P are integrated over ``t`` separately
    (trapezoids, each sign change located by linear interpolation), so pos + neg = net work.
    """
    tau, om, t = _arr("tau_nm", tau_nm), _arr("omega_rad_s", omega_rad_s), _arr("t_s", t_s)
    _same(("tau_nm", tau), ("omega_rad_s", om), ("t_s", t))
    if np.any(np.diff(t) <= 0):
        raise ControllerInputError("t_s must increase strictly")
    p = tau * om
    pos = neg = 0.0
    for p0, p1, dt in zip(p[:-1], p[1:], np.diff(t), strict=True):
        if p0 * p1 >= 0:  # same sign (or a zero end): one trapezoid
            area = 0.5 * (p0 + p1) * dt
            if area >= 0:
                pos += area
            else:
                neg += area
        else:  # crosses zero at fraction f of the step
            f = p0 / (p0 - p1)
            a0, a1 = 0.5 * p0 * f * dt, 0.5 * p1 * (1 - f) * dt
            pos += max(a0, 0.0) + max(a1, 0.0)
            neg += min(a0, 0.0) + min(a1, 0.0)
    return float(pos), float(neg)


def exo_work_per_stride(tau_nm, omega_rad_s, t_s, stride_starts_s) -> np.ndarray:
    """Per-stride (positive, negative) work, J, shape (n_strides, 2).

    Stride i runs from ``stride_starts_s[i]`` to ``stride_starts_s[i + 1]`` (the MHE
    times); samples in [start, end] are used, so n_strides = len(stride_starts_s) - 1.
    """
    tau, om, t = _arr("tau_nm", tau_nm), _arr("omega_rad_s", omega_rad_s), _arr("t_s", t_s)
    starts = np.asarray(stride_starts_s, dtype=float)
    if starts.ndim != 1 or np.any(np.diff(starts) <= 0):
        raise ControllerInputError(f"stride_starts_s must increase strictly, got {starts!r}")
    out = np.zeros((max(len(starts) - 1, 0), 2))
    for i, (a, b) in enumerate(zip(starts[:-1], starts[1:], strict=True)):
        m = (t >= a) & (t <= b)
        if m.sum() >= 2:
            out[i] = exo_work_j(tau[m], om[m], t[m])
    return out


def assist_fraction(tau_exo_nm, tau_total_nm) -> float:
    """Exo share of the total hip flexion/extension moment, signed:

    ``sum(tau_exo * tau_total) / sum(tau_total^2)`` (the projection of the exo torque on the
    total moment). 1 = the exo supplies everything, 0 = no net share (transparent or
    orthogonal), < 0 = the exo works against the required moment.
    """
    e, tot = _arr("tau_exo_nm", tau_exo_nm), _arr("tau_total_nm", tau_total_nm)
    _same(("tau_exo_nm", e), ("tau_total_nm", tot))
    den = float(np.sum(tot * tot))
    if den == 0:
        raise ControllerInputError("assist_fraction: the total moment is zero throughout")
    return float(np.sum(e * tot) / den)


def human_hip_torque_rms_change_pct(tau_human_nm, tau_human_reference_nm) -> float:
    """``100 (rms(assisted) / rms(reference) - 1)``: negative = the person works less.

    ``tau_human_reference_nm`` comes from a zero-torque run with the same seed; the two
    arrays may differ in length (RMS over each run).
    """
    ref = rms(tau_human_reference_nm)
    if ref == 0:
        raise ControllerInputError("the reference human torque is zero throughout")
    return float(100.0 * (rms(tau_human_nm) / ref - 1.0))


def interaction_force_rms_n(force_n) -> float:
    """RMS magnitude of the cuff interaction force, N: (N,) signed or (N, 3) vectors."""
    f = _arr("force_n", force_n, None)
    if f.ndim == 2:
        f = np.linalg.norm(f, axis=1)
    elif f.ndim != 1:
        raise ControllerInputError(f"force_n must be (N,) or (N, 3), got shape {f.shape}")
    return rms(f)


def peak_torque_nm(tau_nm) -> float:
    """Largest |torque|, N m."""
    return float(np.max(np.abs(_arr("tau_nm", tau_nm, None))))


def saturation_fraction(tau_nm, peak_nm: float, rel_tol: float = 1e-3) -> float:
    """Fraction of samples with |tau| >= peak (1 - rel_tol), i.e. at the torque limit."""
    if not peak_nm > 0:
        raise ControllerInputError(f"peak_nm must be > 0, got {peak_nm!r}")
    tau = _arr("tau_nm", tau_nm, None)
    return float(np.mean(np.abs(tau) >= peak_nm * (1.0 - rel_tol)))
