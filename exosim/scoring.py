"""Scores of a closed-loop run, per terrain, on transition strides and overall.

A stride is one leg's true MHE_k -> MHE_k+1 (the gait engine's ground truth) with the true
label of that stride; a *transition* stride has a label other than the leg's previous
stride. Per group (``overall``, each terrain present, ``transitions``):

- ``forecast_rmse_deg`` / ``forecast_pcc``: the forecast made at the detected MHE that
  starts the stride (within ``MATCH_S`` of the true one) against the thigh IMU's on-board
  angle over the stride, both on 100 samples; mean over the group's strides;
- ``tracking_rmse_deg``: on-board thigh angle vs the controller's desired angle, over the
  group's ticks where a desired angle exists;
- ``phase_rmse_pct``: estimated vs true gait phase, % of stride (wrap-around aware);
- ``exo_positive_work_j_per_stride`` / ``exo_negative_work_j_per_stride``;
- ``assist_fraction``: sum(tau_exo * tau_total) / sum(tau_total^2) with tau_total = the
  person's hip flexion torque + the exo's (signed: + when the exo pushes with the person);
- ``human_hip_torque_rms_change_pct``: the person's hip torque RMS against a zero-torque
  run with the same seed, same group (negative: the person works less); None without one;
- ``interaction_force_rms_n``, ``peak_torque_nm``, ``saturation_fraction``, ``strides``.
"""

from __future__ import annotations

import math

from exosim import conventions as cv

import numpy as np

from controllers.metrics import exo_work_j, saturation_fraction
from controllers.phase import phase_rmse_pct

MATCH_S = 0.15  # a detected MHE this close to the true one starts the same stride


def resample(x: np.ndarray, n: int = 100) -> np.ndarray:
    """Linear resampling of a series to ``n`` points over its full span (the paper's way)."""
    x = np.asarray(x, float)
    return np.interp(np.linspace(0, len(x) - 1, n), np.arange(len(x)), x)


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's r of two equal-length series (NaN if either is constant)."""
    a, b = np.asarray(a, float) - np.mean(a), np.asarray(b, float) - np.mean(b)
    den = math.sqrt(float(a @ a) * float(b @ b))
    return float(a @ b / den) if den > 0 else math.nan


def stride_table(run) -> list[dict]:
    """One row per true stride of each leg: side, label, transition, true MHE times t0 and
    t1 (s), tick slice, forecast."""
    t = run.ticks["t"]
    rows = []
    for k, side in enumerate(cv.SIDES):
        g = run.truth[side]
        fc_t = np.array([ft for ft, _ in run.forecasts[side]])
        prev = None
        for i in range(len(g.mhe) - 1):
            t0, t1, label = g.mhe[i], g.mhe[i + 1], g.labels[i]
            sl = slice(int(np.searchsorted(t, t0)), int(np.searchsorted(t, t1)) + 1)
            forecast = None
            if fc_t.size:
                j = int(np.argmin(np.abs(fc_t - t0)))
                if abs(fc_t[j] - t0) <= MATCH_S:
                    forecast = run.forecasts[side][j][1]
            rows.append(
                dict(
                    side=side,
                    k=k,
                    label=label,
                    transition=prev is not None and label != prev,
                    t0=float(t0),
                    t1=float(t1),
                    ticks=sl,
                    forecast=forecast,
                )
            )
            prev = label
    return rows


def _group_scores(run, strides: list[dict], baseline=None) -> dict:
    x = run.ticks
    if not strides:
        return {"strides": 0}
    f_rmse, f_pcc, pos, neg = [], [], [], []
    idx = {0: [], 1: []}
    for s in strides:
        k, sl = s["k"], s["ticks"]
        actual = x["thigh_deg"][sl, k]
        if s["forecast"] is not None and len(actual) > 2:
            a = resample(actual)
            f_rmse.append(float(np.sqrt(np.mean((s["forecast"] - a) ** 2))))
            f_pcc.append(pearson(s["forecast"], a))
        tt = x["t"][sl]
        if len(tt) > 1:
            p, n = exo_work_j(x["exo_torque_nm"][sl, k], x["exo_velocity_rad_s"][sl, k], tt)
            pos.append(p)
            neg.append(n)
        idx[k].extend(range(sl.start, min(sl.stop, len(x["t"]))))
    cols = [(k, np.array(sorted(set(v)), dtype=int)) for k, v in idx.items() if v]
    th = np.concatenate([x["thigh_deg"][i, k] for k, i in cols])
    de = np.concatenate([x["desired_deg"][i, k] for k, i in cols])
    pe = np.concatenate([x["phase_est"][i, k] for k, i in cols])
    pt = np.concatenate([x["phase_true"][i, k] for k, i in cols])
    exo = np.concatenate([x["exo_torque_nm"][i, k] for k, i in cols])
    hum = np.concatenate([x["human_hip_nm"][i, k] for k, i in cols])
    cuff = np.concatenate([np.linalg.norm(x["cuff_force_n"][i, k], axis=-1) for k, i in cols])
    cmd = np.concatenate([x["command_nm"][i, k] for k, i in cols])
    ok = np.isfinite(de)
    okp = np.isfinite(pe) & np.isfinite(pt)
    total = hum + exo
    out = {
        "forecast_rmse_deg": _mean(f_rmse),
        "forecast_pcc": _mean(f_pcc),
        "tracking_rmse_deg": float(np.sqrt(np.mean((th[ok] - de[ok]) ** 2))) if ok.any() else None,
        "phase_rmse_pct": phase_rmse_pct(pe[okp], pt[okp]) if okp.any() else None,
        "exo_positive_work_j_per_stride": _mean(pos),
        "exo_negative_work_j_per_stride": _mean(neg),
        "assist_fraction": float(exo @ total / (total @ total)) if total.any() else None,
        "human_hip_torque_rms_nm": float(np.sqrt(np.mean(hum**2))),
        "human_hip_torque_rms_change_pct": None,
        "interaction_force_rms_n": float(np.sqrt(np.mean(cuff**2))),
        "peak_torque_nm": float(np.max(np.abs(exo))),
        "saturation_fraction": saturation_fraction(cmd, run.peak_torque_limit_nm),
        "strides": len(strides),
    }
    if baseline is not None and baseline.get("human_hip_torque_rms_nm"):
        b = baseline["human_hip_torque_rms_nm"]
        out["human_hip_torque_rms_change_pct"] = 100.0 * (out["human_hip_torque_rms_nm"] - b) / b
    return out


def _mean(v: list[float]) -> float | None:
    v = [a for a in v if a is not None and math.isfinite(a)]
    return float(np.mean(v)) if v else None


def score(run, baseline_run=None) -> dict:
    """``{"overall", "terrain": {label: ...}, "transitions"}`` (see the module docstring)."""
    strides = stride_table(run)
    base = score(baseline_run) if baseline_run is not None else None

    def group(name, rows):
        b = None
        if base is not None:
            b = base["overall"] if name == "overall" else (
                base["transitions"] if name == "transitions" else base["terrain"].get(name)
            )  # fmt: skip
        return _group_scores(run, rows, b)

    out = {
        "overall": group("overall", strides),
        "terrain": {
            lab: group(lab, [s for s in strides if s["label"] == lab]) for lab in cv.TERRAIN_LABELS
        },
        "transitions": group("transitions", [s for s in strides if s["transition"]]),
    }
    out["overall"]["faults_handled"] = dict(run.faults_handled)
    return out
