"""What a finished walk or closed-loop run adds to its rerun recording.

Some signals exist only once the run is over and its strides are known: the ground-truth
events (heel strike, toe off and MHE per leg, terrain transitions), the true gait phase,
the forecast at the true phase, and per-stride scores. The run's loop calls these right
before the recorder closes. They log, on the same ``sim_time`` timeline:

- ``events/heel_strike``, ``events/toe_off``, ``events/mhe``, ``events/transition``,
  ``events/fault``: one text line each ("left MHE", "right: LW -> SA", ...);
- ``gait/<side>/phase_true``, ``torque/<side>/human_hip_nm``, ``torque/<side>/exo_nm``;
- run only: ``thigh/<side>/forecast_deg``: the forecast of the stride in progress at the
  true phase (what the forecaster said this moment would be);
- ``stride/<side>/<score>`` (one point at each stride's end, and a line on
  ``events/stride``): walk: duration_s, peak_flexion_deg, peak_extension_deg; run: also
  tracking_rmse_deg, forecast_rmse_deg, phase_rmse_pct, peak_exo_torque_nm.
"""

from __future__ import annotations

import math

from exosim import conventions as cv

import numpy as np


def log_truth_events(rec, legs) -> None:
    """Ground-truth events of every leg (``legs``: side -> LegTruth) and terrain changes."""
    for side, g in legs.items():
        for name, times in (("heel_strike", g.heel_strike), ("toe_off", g.toe_off),
                            ("mhe", g.mhe)):  # fmt: skip
            text = f"{side} {name.replace('_', ' ') if name != 'mhe' else 'MHE'}"
            for t in np.asarray(times, float):
                rec.log_event(float(t), name, text)
        for i in range(1, len(g.labels)):
            if g.labels[i] != g.labels[i - 1]:
                rec.log_event(float(g.mhe[i]), "transition",
                              f"{side}: {g.labels[i - 1]} -> {g.labels[i]}")  # fmt: skip


def _stride_basics(th: np.ndarray, t0: float, t1: float) -> dict[str, float]:
    """Duration and thigh peaks of the stride t0..t1 whose thigh angles (deg) are ``th``."""
    scores = {"duration_s": t1 - t0}
    if th.size:
        scores |= {"peak_flexion_deg": float(th.max()), "peak_extension_deg": float(th.min())}
    return scores


def _log_strides(rec, side: str, rows) -> None:
    for t_end, scores in rows:
        rec.log_stride(t_end, {k: v for k, v in scores.items() if math.isfinite(v)}, side=side)


def log_walk(rec, arrays: dict[str, np.ndarray], legs) -> None:
    """A walk's truth (``TruthRecorder.arrays()``, ``derive``'s legs) onto the recording."""
    log_truth_events(rec, legs)
    t = arrays["truth/t"]
    hip = [cv.human_joint_names().index(cv.sided("hip_flex", s)) for s in cv.SIDES]
    for k, side in enumerate(cv.SIDES):
        g = legs[side]
        rec.log_series(f"gait/{side}/phase_true", t, g.phase)
        rec.log_series(f"torque/{side}/human_hip_nm", t, arrays["truth/human_torque_nm"][:, hip[k]])
        rec.log_series(f"torque/{side}/exo_nm", t, arrays["truth/exo_torque_nm"][:, k])
        thigh = arrays["truth/thigh_deg"][:, k]
        rows = []
        for a, b in zip(g.mhe[:-1], g.mhe[1:], strict=True):
            sl = slice(int(np.searchsorted(t, a)), int(np.searchsorted(t, b)) + 1)
            rows.append((float(b), _stride_basics(thigh[sl], float(a), float(b))))
        _log_strides(rec, side, rows)


def log_closed_loop(rec, run, faults=()) -> None:
    """A closed-loop run (:class:`exosim.loop.LoopRun`) and its faults onto the recording."""
    from exosim.scoring import resample, stride_table

    from controllers.phase import phase_rmse_pct

    log_truth_events(rec, run.truth)
    x = run.ticks
    t = x["t"]
    forecast = np.full(x["thigh_deg"].shape, np.nan)
    rows: dict[str, list] = {s: [] for s in cv.SIDES}
    for s in stride_table(run):
        k, sl, side = s["k"], s["ticks"], s["side"]
        th, de = x["thigh_deg"][sl, k], x["desired_deg"][sl, k]
        scores = _stride_basics(th, s["t0"], s["t1"])
        pe, pt = x["phase_est"][sl, k], x["phase_true"][sl, k]
        ok, okp = np.isfinite(de), np.isfinite(pe) & np.isfinite(pt)
        if ok.any():
            scores["tracking_rmse_deg"] = float(np.sqrt(np.mean((th[ok] - de[ok]) ** 2)))
        if okp.any():
            scores["phase_rmse_pct"] = float(phase_rmse_pct(pe[okp], pt[okp]))
        if th.size:
            scores["peak_exo_torque_nm"] = float(np.abs(x["exo_torque_nm"][sl, k]).max())
        if s["forecast"] is not None and th.size > 2:
            fc = np.asarray(s["forecast"], float)
            scores["forecast_rmse_deg"] = float(np.sqrt(np.mean((fc - resample(th)) ** 2)))
            grid = np.arange(len(fc)) / len(fc)
            forecast[sl, k] = np.interp(np.clip(pt, 0.0, 1.0), grid, fc)
        rows[side].append((s["t1"], scores))
    for k, side in enumerate(cv.SIDES):
        rec.log_series(f"gait/{side}/phase_true", t, x["phase_true"][:, k])
        rec.log_series(f"torque/{side}/human_hip_nm", t, x["human_hip_nm"][:, k])
        rec.log_series(f"torque/{side}/exo_nm", t, x["exo_torque_nm"][:, k])
        ok = np.isfinite(forecast[:, k])
        rec.log_series(f"thigh/{side}/forecast_deg", t[ok], forecast[ok, k])
        _log_strides(rec, side, rows[side])
    for f in faults:
        where = f" on {f.sensor}" if f.kind == "imu_dropout" else ""
        rec.log_event(float(f.start_s), "fault",
                      f"{f.kind}{where} for {f.duration_s:g} s", level="WARN")  # fmt: skip
