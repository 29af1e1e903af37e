"""The closed loop: forecaster -> controller -> exo on a walking person, faults, scores."""

from __future__ import annotations

import json

from exosim import conventions as cv
from exosim.errors import ConfigError
from exosim.faults import Fault
from exosim.loop import (
    ORACLE_STEP_MARGIN,
    ImuBuffer,
    LoopConfig,
    build_forecast_fn,
    oracle_forecast_fn,
    oracle_stride_window,
    run_closed_loop,
)
from exosim.scenario import scenario_from_dict
from exosim.scoring import pearson, resample, score
from exosim.sensors.imu import ImuSample

import numpy as np
import pytest

from controllers.impedance import ImpedanceConfig
from controllers.safety import check_forecast

SHORT = {"name": "short", "seed": 2, "subject": "S01", "terrain": [{"level": {"length": 5.0}}]}


@pytest.fixture(scope="module")
def faulted_run():
    """One short walk with every fault kind, each in its own window."""
    faults = (
        Fault("imu_dropout", 2.0, 0.3, "left_thigh"),
        Fault("camera_blackout", 2.8, 0.6),
        Fault("forecast_nan", 3.6, 1.2),
        Fault("forecaster_error", 4.9, 1.2),
    )
    sc = scenario_from_dict(SHORT)
    return run_closed_loop(sc, LoopConfig(forecaster="oracle"), faults=faults), faults


def test_pure_helpers():
    np.testing.assert_allclose(resample(np.array([0.0, 10.0]), 5), [0, 2.5, 5, 7.5, 10])
    x = np.linspace(0, 1, 50)
    assert pearson(x, 2 * x + 1) == pytest.approx(1.0)
    assert pearson(x, -x) == pytest.approx(-1.0)
    with pytest.raises(ConfigError, match="fault kind"):
        Fault("gremlins", 1.0, 1.0)
    with pytest.raises(ConfigError, match="duration_s"):
        Fault("imu_dropout", 1.0, 0.0)
    with pytest.raises(ConfigError, match="controller"):
        LoopConfig(controller="pid")


def test_oracle_stride_window_starts_at_the_detected_mhe_and_lasts_the_planned_stride():
    planned = np.array([1.0, 2.1, 3.3])
    assert oracle_stride_window(planned, 2.0, 9.0) == (2.0, pytest.approx(1.2))  # nearest 2.1
    assert oracle_stride_window(planned, 1.2, 9.0) == (1.2, pytest.approx(1.1))  # nearest 1.0
    assert oracle_stride_window(planned, 3.2, 5.0) == (3.2, pytest.approx(1.8))  # last: to end
    assert oracle_stride_window(planned, 3.2, 3.4) == (3.2, 0.5)  # at least 0.5 s
    assert oracle_stride_window(np.array([]), 1.0, 4.0) == (1.0, 3.0)


def test_oracle_is_the_intention_in_the_imus_calibration_frame():
    class Ref:  # V-shaped thigh, 10 deg/s from its minima at the planned MHEs; standing (t 0)
        t0, t_end = 0.0, 20.0  # at 10 + 4 deg (left) / 10 + 3 deg (right)

        def thigh_deg(self, side, ts):
            ts = np.asarray(ts, float).reshape(-1)
            v = 10.0 * np.min(np.abs(ts[:, None] - self.mhe_times(side)[None, :]), axis=1)
            return v + (4.0 if side == "left" else 3.0) * (ts == 0.0)

        def mhe_times(self, side):
            return np.array([1.0, 2.2, 3.2])

    class Engine:
        reference = Ref()
        tau = 2.3  # reference clock now

        def intended_thigh_deg(self, side, ts):  # the set point: 0.5 deg above after 1 s
            ts = np.asarray(ts, float).reshape(-1)
            return self.reference.thigh_deg(side, ts) + 0.5 * (ts > 1.0)

    now = [5.1]
    fn = oracle_forecast_fn(Engine(), clock=lambda: now[0])
    # the MHE was detected 0.2 s ago (t_mhe 4.9): reference time 2.1, nearest planned MHE 2.2,
    # planned stride 1.0 s: 2.1 .. 3.1, whose ends move to the intended minima 2.2 and 3.2
    # (within ORACLE_SNAP_S); samples at 2.2 + 0.01 i, the set point's 0.5 deg on top, less
    # the standing 14 deg
    got = fn("left", None, None, None, 4.9)
    i = np.arange(100)
    np.testing.assert_allclose(got, 10.0 * np.minimum(0.01 * i, 1.0 - 0.01 * i) + 0.5 - 14.0)
    np.testing.assert_allclose(fn("right", None, None, None, 4.9)[0], 0.5 - 13.0, atol=1e-9)
    # without a clock the MHE is taken to be now: tau 2.3, whose window snaps to 2.2 .. 3.2
    fn_now = oracle_forecast_fn(Engine())
    np.testing.assert_allclose(fn_now("left", None, None, None, 0)[0], 0.5 - 14.0, atol=1e-9)


def test_the_oracle_stays_inside_the_forecast_guards_step_limit():
    # an intention that flexes 30 deg within one sample (a stair-ascent swing at toe off
    # moves the set point 8-10 deg per 1/100 stride): the guard would throw that forecast
    # away, so the oracle gives the intention rate-limited (zero phase) inside the limit
    class Ref:
        t0, t_end = 0.0, 20.0

        def thigh_deg(self, side, ts):
            ts = np.asarray(ts, float).reshape(-1)
            return np.where(ts < 2.6, 0.0, 30.0) + 2.0 * np.sin(2 * np.pi * ts)

        def mhe_times(self, side):
            return np.array([1.0, 2.0, 3.0, 4.0])

    class Engine:
        reference = Ref()
        tau = 2.0

        def intended_thigh_deg(self, side, ts):
            return self.reference.thigh_deg(side, ts)

    limits = ImpedanceConfig().forecast_limits
    raw = oracle_forecast_fn(Engine())("left", None, None, None, 0)
    assert check_forecast(raw, limits) is not None  # the jump: rejected as it stands
    fn = build_forecast_fn(LoopConfig(forecaster="oracle"), Engine())
    got = fn("left", None, None, None, 0)
    assert check_forecast(got, limits) is None
    assert np.max(np.abs(np.diff(got))) <= ORACLE_STEP_MARGIN * limits.max_step_deg + 1e-9
    # away from the jump (the sine moves 0.13 deg per sample) the intention is kept as is
    far = np.r_[0:40, 80:100]
    np.testing.assert_allclose(got[far], raw[far], atol=1e-12)


def test_imu_buffer_cuts_the_forecasters_19_channels():
    buf = ImuBuffer()
    for i in range(50):
        t = i * 0.01
        for k, name in enumerate(("left_thigh", "right_thigh", "back")):
            acc = np.array([k + 0.1, k + 0.2, k + 0.3])
            buf.add(ImuSample(t, name, acc, -acc * 100, angle_deg=10 * k + t, true_angle_deg=0.0))
    kin = buf.stride("right", 0.1, 0.3)
    assert kin.shape == (19, 21)  # samples 10..30 inclusive
    np.testing.assert_allclose(kin[0], 10 + np.arange(10, 31) * 0.01)  # the right thigh angle
    np.testing.assert_allclose(kin[1:4, 0], [0.1, 0.2, 0.3])  # acc X Y Z of the left thigh
    np.testing.assert_allclose(kin[7:10, 0], [2.1, 2.2, 2.3])  # acc of the back
    np.testing.assert_allclose(kin[10:13, 0], [-10, -20, -30])  # gyro of the left thigh


def test_a_revised_mhe_moves_the_stride_and_is_forecast_again():
    # the left thigh: MHEs at 0.5 s and, after a swing, a double trough (a dip at 1.55 s, a
    # 0.5 deg bump, the minimum at 1.67 s). A revising detector first takes the dip, then
    # replaces it: the stack forecasts the stride again from the revised MHE, drops nothing
    # twice, and restarts the phase from 1.67 s
    from exosim.loop import ExoAssist
    from exosim.strides.mhe import MheConfig, OnlineMheDetector

    from controllers.base import TorqueLimits

    calls = []

    def fc(side, kin, img_prev, img_next, t_mhe):
        calls.append((side, round(t_mhe, 2), kin.shape[1]))
        return np.full(100, 10.0) + 10 * np.sin(np.linspace(0, 2 * np.pi, 100))

    exo = ExoAssist(LoopConfig(latency_s=0.0), TorqueLimits(), fc, 0.01)
    exo.legs["left"].detector = OnlineMheDetector(MheConfig(revise=True))
    knots_t = [0.0, 0.5, 1.0, 1.55, 1.61, 1.67, 1.8, 2.99]
    knots_y = [20.0, -16.0, 30.0, -15.0, -14.5, -16.0, 0.0, 30.0]
    exo.frames.append((0.0, np.zeros((4, 4), np.float32)))
    for i in range(1, 250):
        t = i / 100
        for name in ("left_thigh", "right_thigh", "back"):
            ang = float(np.interp(t, knots_t, knots_y)) if name == "left_thigh" else 0.0
            smp = ImuSample(t, name, np.zeros(3), np.zeros(3), ang, ang)
            exo.imu.add(smp)
            if name == "left_thigh":
                exo._thigh_sample("left", smp)
    leg = exo.legs["left"]
    assert np.allclose(leg.mhe_t, [0.5, 1.67], atol=0.015)  # the dip's place taken
    assert [c[:2] for c in calls] == [("left", 1.56), ("left", 1.67)]  # and forecast again
    assert calls[1][2] > calls[0][2]  # the revised stride is the longer one
    assert len(leg.pending) == 1 and leg.pending[0][2] == pytest.approx(1.67, abs=0.015)
    assert leg.estimator.timer.last_mhe_t == pytest.approx(1.67, abs=0.015)
    # the phase counts from the revised MHE, not from the dip 0.11 s before it
    T = leg.phase.stride_time_s
    assert leg.phase.phase == pytest.approx((2.49 - leg.estimator.timer.last_mhe_t) / T)
    assert leg.phase.phase < (2.49 - 1.6) / T


def test_faults_never_stop_the_run_and_limits_hold(faulted_run):
    run, faults = faulted_run
    x = run.ticks
    assert run.sim_s > 6.0 and not run.fell
    assert np.all(np.abs(x["command_nm"]) <= run.peak_torque_limit_nm + 1e-9)
    assert np.all(np.abs(x["exo_torque_nm"]) <= run.peak_torque_limit_nm + 1e-6)
    rate = np.abs(np.diff(x["command_nm"], axis=0)) / np.diff(x["t"])[:, None]
    assert rate.max() <= 400.0 + 1e-6  # TorqueLimits.rate_nm_per_s
    handled = run.faults_handled
    assert handled.get("forecaster_error", 0) >= 1
    assert handled.get("forecast_rejected", 0) >= 1  # the NaN forecasts
    assert handled.get("imu_stale", 0) >= 1 and handled.get("camera_stale", 0) >= 1


@pytest.mark.parametrize("kind", ["imu_dropout", "camera_blackout"])
def test_stale_sensors_ramp_the_torque_down(faulted_run, kind):
    run, faults = faulted_run
    f = next(f for f in faults if f.kind == kind)
    x = run.ticks
    # watchdog timeout (30 ms IMU / 200 ms camera) + the 100 ms fault ramp, one tick of slack
    stated = (0.03 if kind == "imu_dropout" else 0.2) + 0.1 + 0.01
    late = (x["t"] >= f.start_s + stated) & (x["t"] < f.start_s + f.duration_s)
    assert late.any()
    assert np.all(np.abs(x["command_nm"][late]) < 1e-6)


def test_scores_have_the_documented_shape(faulted_run):
    run, _ = faulted_run
    s = score(run)
    assert set(s) == {"overall", "terrain", "transitions"}
    assert set(s["terrain"]) == set(cv.TERRAIN_LABELS)
    o = s["overall"]
    for key in ("forecast_rmse_deg", "tracking_rmse_deg", "phase_rmse_pct", "assist_fraction",
                "exo_positive_work_j_per_stride", "interaction_force_rms_n", "peak_torque_nm",
                "saturation_fraction", "strides", "faults_handled"):  # fmt: skip
        assert key in o
    assert o["strides"] == s["terrain"]["LW"]["strides"] >= 4
    assert o["exo_positive_work_j_per_stride"] >= 0 >= o["exo_negative_work_j_per_stride"]
    assert o["peak_torque_nm"] <= 20.0 + 1e-6


def test_run_cli_prints_the_scores(tmp_path, capsys):
    from exosim.cli import main

    f = tmp_path / "s.yaml"
    f.write_text(json.dumps({**SHORT, "terrain": [{"level": {"length": 3.0}}]}))
    out = tmp_path / "out"
    assert main(["run", str(f), "--forecaster", "oracle", "--out", str(out), "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    for key in ("scenario", "subject", "seed", "forecaster", "controller", "fell",
                "realtime_factor", "overall", "terrain", "transitions"):  # fmt: skip
        assert key in got
    assert got["overall"]["human_hip_torque_rms_change_pct"] is not None  # zero-torque baseline
    assert (out / "scores.json").is_file() and (out / "loop.npz").is_file()


def test_the_cli_lists_every_phase_estimator():
    """exosim run/sweep spell the estimator names out (their parsers stay light)."""
    from exosim.commands.run import PHASE_ESTIMATORS

    from controllers.phase import DEFAULT_ESTIMATOR, ESTIMATORS

    assert sorted(PHASE_ESTIMATORS) == sorted(ESTIMATORS)
    assert DEFAULT_ESTIMATOR in PHASE_ESTIMATORS


def test_the_loop_runs_torch_on_one_thread_and_gives_the_count_back():
    """A forecast must not depend on how many cores the process may use (two threads sum
    in another order than one): the loop puts torch at one thread and returns the count."""
    from exosim.loop import _one_torch_thread

    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert _one_torch_thread() == 2
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


def test_a_forecast_a_little_over_the_guards_step_is_rate_limited_not_rejected():
    from exosim.loop import STEP_REPAIR_FACTOR, STEP_REPAIR_MARGIN, repair_forecast_steps

    limits = ImpedanceConfig().forecast_limits
    lim = limits.max_step_deg
    ph = np.linspace(0, 1, 100)
    base = 20 * np.sin(2 * np.pi * ph)  # at most 1.3 deg per sample, flat near sample 25
    for over in (1.05, 1.2):  # one step over the limit, inside the repair band
        f = base.copy()
        f[25:] += over * lim
        assert check_forecast(f, limits) is not None  # the guard alone would reject it
        g = repair_forecast_steps(f, lim)
        assert check_forecast(g, limits) is None
        assert np.max(np.abs(np.diff(g))) <= STEP_REPAIR_MARGIN * lim + 1e-9
        far = np.r_[0:10, 40:100]  # away from the step, the forecast is kept
        np.testing.assert_allclose(g[far], f[far], atol=1e-9)
    f = base.copy()
    f[25:] += 1.01 * STEP_REPAIR_FACTOR * lim  # beyond the band: for the guard to reject
    assert repair_forecast_steps(f, lim) is f and check_forecast(f, limits) is not None
    assert repair_forecast_steps(base, lim) is base  # within the limit: untouched
    nan = base.copy()
    nan[3] = np.nan
    assert repair_forecast_steps(nan, lim) is nan
