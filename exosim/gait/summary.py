"""Walk summary metrics as pure functions of the recorded arrays (see ``exosim walk``).

``thigh_deg``: per terrain, the means over that terrain's strides of the per-stride peak
flexion (max), peak extension (min) and range of the thigh IMU's on-board angle (deg,
+ = flexion, zeroed at quiet standing), each stride cut at the leg's true MHEs (both legs
pooled). ``residual_force_bw``: |F| / (m g) per control tick; ``residual_torque_bwh``:
|T| / (m g h), h the subject's height; mean and 95th percentile. ``mhe_online``: the
causal MHE detector on the thigh IMUs against the true MHEs (:func:`online_mhe_score`).
"""

from __future__ import annotations

import math

from exosim import conventions as cv

import numpy as np

G = 9.81


def stride_extrema(t: np.ndarray, angle: np.ndarray, mhe: np.ndarray) -> np.ndarray:
    """(K-1, 3) [max, min, range] of ``angle`` over each stride [mhe_k, mhe_k+1) (deg)."""
    out = []
    for a, b in zip(mhe[:-1], mhe[1:], strict=True):
        m = (t >= a) & (t < b)
        if m.sum() < 2:
            out.append([math.nan] * 3)
            continue
        hi, lo = float(angle[m].max()), float(angle[m].min())
        out.append([hi, lo, hi - lo])
    return np.array(out).reshape(-1, 3)


def stride_cycles(t: np.ndarray, angle: np.ndarray, mhe: np.ndarray, n: int = 100) -> np.ndarray:
    """(K-1, n) ``angle`` resampled over each stride, uniform in time from its MHE."""
    rows = []
    for a, b in zip(mhe[:-1], mhe[1:], strict=True):
        rows.append(np.interp(a + (b - a) * np.arange(n) / n, t, angle))
    return np.array(rows).reshape(-1, n)


def thigh_by_terrain(per_side: dict[str, tuple[np.ndarray, tuple[str, ...]]]) -> dict:
    """Per label in ``conventions.TERRAIN_LABELS`` with strides: peak_flexion, peak_extension,
    range (deg, means over strides). ``per_side``: side -> ((K, 3) extrema, K labels)."""
    out = {}
    for lab in cv.TERRAIN_LABELS:
        rows = [ext[i] for ext, labs in per_side.values() for i, lb in enumerate(labs) if lb == lab]
        rows = [r for r in rows if np.all(np.isfinite(r))]
        if rows:
            a = np.array(rows)
            out[lab] = {
                "peak_flexion": float(a[:, 0].mean()),
                "peak_extension": float(a[:, 1].mean()),
                "range": float(a[:, 2].mean()),
            }
    return out


def stride_counts(labels: dict[str, tuple[str, ...]]) -> dict[str, int]:
    """Strides per terrain label, both legs pooled (every label present, 0 if none)."""
    return {lab: int(sum(ls.count(lab) for ls in labels.values())) for lab in cv.TERRAIN_LABELS}


MHE_MAX_DELAY_S = 0.06  # the online MHE detector's bound (stride segmentation issue)


def online_mhe_score(
    imu: dict[str, tuple[np.ndarray, np.ndarray]],
    truth_mhe: dict[str, np.ndarray],
    max_delay_s: float = MHE_MAX_DELAY_S,
) -> dict:
    """The causal MHE detector (:class:`exosim.strides.mhe.OnlineMheDetector`, defaults) run
    on each thigh IMU's on-board angle ``imu[side] = (t, angle_deg)`` and scored against
    the true MHEs (:func:`exosim.strides.mhe.score_confirmations`): a detection counts when
    confirmed 0 .. ``max_delay_s`` after a true MHE. Both legs pooled, and per side."""
    from exosim.strides.mhe import detect_online, score_confirmations

    per, n_true, n_det, n_match, delays = {}, 0, 0, 0, []
    for s in cv.SIDES:
        t, ang = imu[s]
        events = detect_online(t, ang) if len(t) else []
        sc = score_confirmations([e.t_confirmed for e in events], truth_mhe[s], max_delay_s)
        per[s] = {"recall": sc.recall, "precision": sc.precision, "n_true": sc.n_true,
                  "n_detected": sc.n_detected}  # fmt: skip
        n_true, n_det, n_match = n_true + sc.n_true, n_det + sc.n_detected, n_match + sc.n_matched
        delays.extend(sc.delays_s.tolist())
    d = np.asarray(delays)
    return {
        "max_delay_s": max_delay_s,
        "recall": n_match / n_true if n_true else 1.0,
        "precision": n_match / n_det if n_det else 1.0,
        "delay_median_s": float(np.median(d)) if d.size else math.nan,
        "delay_max_s": float(d.max()) if d.size else math.nan,
        "per_side": per,
    }


def norm_stats(x: np.ndarray, scale: float) -> dict[str, float]:
    """Mean and 95th percentile of the row norms of ``x`` (K, 3) divided by ``scale``."""
    v = np.linalg.norm(np.asarray(x, float).reshape(-1, 3), axis=1) / scale
    if v.size == 0:
        return {"mean": 0.0, "p95": 0.0}
    return {"mean": float(v.mean()), "p95": float(np.percentile(v, 95))}


def summary_dict(
    *,
    scenario: str,
    subject: str,
    seed: int,
    sim_seconds: float,
    wall_seconds: float,
    fell: bool,
    distance_m: float,
    strides: dict[str, int],
    thigh_deg: dict,
    residual_force: np.ndarray,
    residual_torque: np.ndarray,
    mass_kg: float,
    height_m: float,
    penetration_m: np.ndarray,
    slip_m: np.ndarray,
    mhe_online: dict | None = None,
) -> dict:
    """The ``exosim walk --json`` object, keys in the documented order."""
    w = mass_kg * G
    return {
        "scenario": scenario,
        "subject": subject,
        "seed": int(seed),
        "sim_seconds": float(sim_seconds),
        "wall_seconds": float(wall_seconds),
        "realtime_factor": float(sim_seconds / wall_seconds) if wall_seconds > 0 else None,
        "fell": bool(fell),
        "distance_m": float(distance_m),
        "strides": strides,
        "thigh_deg": thigh_deg,
        "residual_force_bw": norm_stats(residual_force, w),
        "residual_torque_bwh": norm_stats(residual_torque, w * height_m),
        "foot_penetration_m_max": float(np.max(penetration_m)) if np.size(penetration_m) else 0.0,
        "stance_slip_m_p95": float(np.percentile(slip_m, 95)) if np.size(slip_m) else 0.0,
        "mhe_online": mhe_online,
    }
