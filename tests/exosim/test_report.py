"""exosim report: run folders built by hand from analytic signals (known RMSEs, power), the
stride arrays run_arrays adds to loop.npz, the legacy fallback, and the command."""

from __future__ import annotations

import json
from types import SimpleNamespace

from exosim import report as rp
from exosim.cli import main
from exosim.errors import ConfigError

import numpy as np
import pytest

DT = 0.01
STRIDE_S = 1.0  # every synthetic stride lasts 1 s: 100 ticks


def _write_run(d, offset_deg=2.0, desired_lag_deg=3.0, with_strides=True, forecaster="oracle"):
    """A 6 s run of both legs: thigh = 20 sin(2 pi phase) deg, strides from t = 0.5 s.

    The forecast is the true curve + ``offset_deg`` (forecast RMSE = offset exactly), the
    desired angle is the actual + ``desired_lag_deg`` (tracking RMSE = that), the exo torque
    is 5 N m at 1 rad/s (power 5 W). Left strides: LW, LW, RA, RA, RA; the third is a
    transition. Right strides are level.
    """
    t = np.arange(0, 6.0, DT) + DT
    n = len(t)
    phase = np.where(t >= 0.5, ((t - 0.5) / STRIDE_S) % 1.0, np.nan)
    thigh = 20 * np.sin(2 * np.pi * np.nan_to_num(phase))
    ticks = {
        "t": t,
        "thigh_deg": np.stack([thigh, thigh], 1),
        "desired_deg": np.stack([thigh, thigh], 1) + desired_lag_deg,
        "exo_torque_nm": np.full((n, 2), 5.0),
        "command_nm": np.full((n, 2), 5.0),
        "exo_velocity_rad_s": np.full((n, 2), 1.0),
        "phase_est": np.stack([phase, phase], 1),
        "phase_true": np.stack([phase, phase], 1),
    }
    arrays = {f"tick/{k}": v for k, v in ticks.items()}
    if with_strides:
        side, t0s, i0s, i1s, labs, trans, fcs = [], [], [], [], [], [], []
        for k, labels in ((0, ["LW", "LW", "RA", "RA", "RA"]), (1, ["LW"] * 5)):
            for j, lab in enumerate(labels):
                t0 = 0.5 + j * STRIDE_S
                i0 = int(np.searchsorted(t, t0 - 1e-9))
                i1 = int(np.searchsorted(t, t0 + STRIDE_S - 1e-9))
                side.append(k), t0s.append(t0), i0s.append(i0), i1s.append(i1), labs.append(lab)
                trans.append(j > 0 and lab != labels[j - 1])
                fcs.append(rp.resample(thigh[i0:i1]) + offset_deg)
        arrays.update({
            "stride/side": np.array(side), "stride/t0": np.array(t0s),
            "stride/t1": np.array(t0s) + STRIDE_S, "stride/i0": np.array(i0s),
            "stride/i1": np.array(i1s), "stride/label": np.array(labs),
            "stride/transition": np.array(trans), "stride/forecast_deg": np.array(fcs),
        })  # fmt: skip
    d.mkdir(parents=True, exist_ok=True)
    np.savez(d / "loop.npz", **arrays)
    g = {"strides": 10, "forecast_rmse_deg": offset_deg, "tracking_rmse_deg": desired_lag_deg}
    scores = {"scenario": "synthetic", "subject": "S01", "seed": 0, "forecaster": forecaster,
              "controller": "impedance", "fell": False, "overall": g,
              "terrain": {"LW": g, "RA": g}, "transitions": g}  # fmt: skip
    (d / "scores.json").write_text(json.dumps(scores))
    return d


def test_per_stride_rmse_and_power_match_the_analytic_values(tmp_path):
    run = rp.load_run(_write_run(tmp_path / "a"))
    assert [s.label for s in run.strides[:5]] == ["LW", "LW", "RA", "RA", "RA"]
    assert run.terrains() == ["LW", "RA"]
    r = rp.stride_rmse(run, "RA")
    assert len(r["forecast"]) == 3
    assert r["forecast"] == pytest.approx([2.0] * 3, abs=1e-9)
    assert r["tracking"] == pytest.approx([3.0] * 3, abs=1e-9)
    power = rp.cycles(run, "LW", "power")
    assert power.shape == (7, 100)  # 2 left + 5 right level strides
    assert np.allclose(power, 5.0)
    cyc = rp.cycles(run, "LW", "thigh_deg")  # one sine period per stride
    assert cyc[:, 25] == pytest.approx(np.full(7, 20.0), abs=0.3)
    assert rp.first_transition(run).t0 == pytest.approx(2.5)


def test_report_side_by_side_writes_figures_and_markdown(tmp_path):
    a = _write_run(tmp_path / "a", offset_deg=2.0)
    b = _write_run(tmp_path / "b", offset_deg=6.0, forecaster="last-stride")
    paths = rp.make_report([a, b], tmp_path / "out")
    names = sorted(p.name for p in paths)
    assert names == ["report.md", "rmse_box.png", "thigh.png", "torque_power.png",
                     "transition.png"]  # fmt: skip
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000
    md = (tmp_path / "out" / "report.md").read_text()
    assert "oracle+impedance" in md and "last-stride+impedance" in md
    assert "| RA | last-stride+impedance | 6 |" in md
    assert "![thigh.png](thigh.png)" in md


def test_same_method_twice_gets_folder_names(tmp_path):
    runs = [rp.load_run(_write_run(tmp_path / n)) for n in ("x", "y")]
    rp.unique_names(runs)
    assert [r.name for r in runs] == ["oracle+impedance (x)", "oracle+impedance (y)"]


def test_older_folders_fall_back_to_phase_wraps(tmp_path):
    run = rp.load_run(_write_run(tmp_path / "old", with_strides=False))
    assert {s.label for s in run.strides} == {"all"}
    assert all(s.forecast is None for s in run.strides)
    assert [round(s.t1 - s.t0, 6) for s in run.strides if s.k == 0] == [1.0] * 4
    assert rp.stride_rmse(run, "all")["tracking"] == pytest.approx([3.0] * 8, abs=1e-9)


def test_missing_files_are_named(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="empty: no scores.json"):
        rp.load_run(tmp_path / "empty")
    assert main(["report", str(tmp_path / "empty")]) == 2


def test_run_arrays_holds_the_scored_strides():
    """Two left strides (LW then RA: a transition) and one right; forecasts matched within
    0.15 s of the true MHE (scoring.MATCH_S), others NaN."""
    t = np.arange(1, 301) * DT
    ticks = {"t": t, "thigh_deg": np.zeros((300, 2))}
    truth = {
        "left": SimpleNamespace(mhe=[0.2, 1.2, 2.2], labels=["LW", "RA"]),
        "right": SimpleNamespace(mhe=[0.7, 1.7], labels=["LW"]),
    }
    fc = np.linspace(-10, 30, 100)
    run = SimpleNamespace(ticks=ticks, truth=truth,
                          forecasts={"left": [(0.25, fc), (1.6, fc)], "right": []})  # fmt: skip
    a = rp.run_arrays(run)
    assert a["tick/t"] is not None
    assert list(a["stride/side"]) == [0, 0, 1]
    assert list(a["stride/t0"]) == [0.2, 1.2, 0.7]
    assert list(a["stride/t1"]) == [1.2, 2.2, 1.7]
    assert list(a["stride/label"]) == ["LW", "RA", "LW"]
    assert list(a["stride/transition"]) == [False, True, False]
    assert np.array_equal(a["stride/forecast_deg"][0], fc)
    assert np.isnan(a["stride/forecast_deg"][1:]).all()  # 1.6 is 0.4 s from 1.2
    assert a["stride/i0"][0] == 19 and a["stride/i1"][0] == 120  # searchsorted(t, 0.2), +1


def test_command_writes_next_to_a_single_run(tmp_path, capsys):
    d = _write_run(tmp_path / "r")
    assert main(["report", str(d)]) == 0
    assert (d / "report" / "report.md").is_file()
    assert "thigh.png" in capsys.readouterr().out
