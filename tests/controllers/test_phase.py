"""Phase estimators vs synthetic thigh walks whose true phase is known analytically."""

import math

import numpy as np
import pytest

from controllers.errors import ControllerConfigError, ControllerInputError
from controllers.phase import (
    ESTIMATORS,
    AdaptiveOscillatorPhase,
    AlignConfig,
    ForecastAlignedPhase,
    OscillatorConfig,
    PhasePortraitPhase,
    PortraitConfig,
    StrideConfig,
    ThighSample,
    TimeBasedPhase,
    align_stride_time,
    phase_portrait_angle,
    phase_rmse_pct,
    time_based_phase,
    wrap_phase_error,
)
from tests.controllers.synthetic_gait import hip_cycle, step_fn, synth_walk

T_CHANGE = 30.0


@pytest.fixture(scope="module")
def steady():
    """40 s at a slowly drifting stride time (1.1 +- 0.05 s), 0.3 deg / 3 deg/s noise."""
    return synth_walk(40.0, seed=1)


@pytest.fixture(scope="module")
def transition():
    """Cadence step 1.1 -> 0.85 s at 30 s, with a larger, higher swing (a terrain change)."""
    return synth_walk(
        50.0,
        stride_time=step_fn(T_CHANGE, 1.1, 0.85),
        gain=step_fn(T_CHANGE, 1.0, 1.3, 0.5),
        offset=step_fn(T_CHANGE, 0.0, 8.0, 0.5),
        seed=2,
    )


def run(est, walk, fed=False):
    events = set(np.round(walk.mhe_times * 100).astype(int).tolist()) if fed else set()
    out = np.empty((len(walk.t), 3))
    for i, (t, a, r) in enumerate(zip(walk.t, walk.angle_deg, walk.rate_dps, strict=True)):
        e = est.update(ThighSample(t, a, r), t, (i in events) if fed else None)
        out[i] = e.phase, e.stride_time_s, e.confidence
    return out


# --- pure functions ------------------------------------------------------------------------
def test_time_based_phase_values():
    assert time_based_phase(0.55, 1.1) == pytest.approx(0.5)
    assert time_based_phase(-0.1, 1.1) == 0.0
    assert 0.999 < time_based_phase(5.0, 1.1) < 1.0
    with pytest.raises(ControllerInputError, match="-1.0"):
        time_based_phase(0.1, -1.0)


def test_phase_portrait_angle_of_a_sinusoid_is_its_phase():
    A, c, T = 20.0, 5.0, 1.2
    for p in np.linspace(0, 0.99, 23):
        theta = c - A * math.cos(2 * math.pi * p)
        omega = 2 * math.pi * A / T * math.sin(2 * math.pi * p)
        got = phase_portrait_angle(theta, omega, (c, 0.0), (A, 2 * math.pi * A / T))
        assert abs(wrap_phase_error(got, p)) < 1e-12
    with pytest.raises(ControllerInputError, match="scale"):
        phase_portrait_angle(0.0, 0.0, (0.0, 0.0), (0.0, 1.0))


def test_phase_rmse_wraps_around():
    assert phase_rmse_pct([0.99], [0.01]) == pytest.approx(2.0)
    assert phase_rmse_pct([0.01, 0.51], [0.96, 0.46]) == pytest.approx(5.0)
    assert phase_rmse_pct(np.full(4, 0.3), np.full(4, 0.3)) == 0.0


def test_thigh_sample_from_imu_uses_minus_gyro_y():
    from exosim.sensors.imu import ImuSample

    s = ImuSample(1.0, "left_thigh", np.zeros(3), np.array([1.0, -50.0, 2.0]), 12.0, 12.0)
    assert ThighSample.from_imu(s) == ThighSample(1.0, 12.0, 50.0)
    with pytest.raises(ControllerInputError, match="'nose'"):
        ThighSample.from_imu(ImuSample(1.0, "nose", np.zeros(3), np.zeros(3), 0.0, 0.0))


# --- estimators ----------------------------------------------------------------------------
# (steady RMSE, RMSE over the 5 strides after the change, RMSE 10 s after it), % of stride
LIMITS = {
    "time": (2.5, 9.0, 2.0),
    "oscillator": (1.5, 6.0, 1.5),
    "portrait": (3.5, 6.0, 3.5),
    "aligned": (2.5, 9.0, 2.0),  # without forecasts (none fed here) it is the time-based phase
}


@pytest.mark.parametrize("name", sorted(ESTIMATORS))
def test_estimator_converges_and_tracks_a_cadence_change(name, steady, transition):
    out = run(ESTIMATORS[name](), steady)
    assert np.all((out[:, 0] >= 0) & (out[:, 0] < 1))
    assert np.all((out[:, 2] >= 0) & (out[:, 2] <= 1))
    m = steady.t > 15
    rmse_steady = phase_rmse_pct(out[m, 0], steady.phase[m])
    assert np.median(out[m, 2]) > 0.5
    assert np.median(np.abs(out[m, 1] - steady.stride_time_s[m])) < 0.03
    out2 = run(ESTIMATORS[name](), transition)
    after = (transition.t > T_CHANGE) & (transition.t < T_CHANGE + 5 * 0.85)
    late = transition.t > T_CHANGE + 10
    rmse_after = phase_rmse_pct(out2[after, 0], transition.phase[after])
    rmse_late = phase_rmse_pct(out2[late, 0], transition.phase[late])
    print(
        f"{name}: steady {rmse_steady:.2f} %, after change {rmse_after:.2f} %, "
        f"settled {rmse_late:.2f} %"
    )
    lim = LIMITS[name]
    assert rmse_steady < lim[0] and rmse_after < lim[1] and rmse_late < lim[2]
    assert np.median(np.abs(out2[late, 1] - 0.85)) < 0.03


def test_time_based_with_fed_events_is_exact_at_constant_cadence():
    w = synth_walk(10.0, stride_time=lambda t: np.full_like(t, 1.1), seed=3)
    out = run(TimeBasedPhase(), w, fed=True)
    m = w.t > 2.3  # two strides seen
    assert phase_rmse_pct(out[m, 0], w.phase[m]) < 0.2
    assert np.all(out[m, 1] == pytest.approx(1.1, abs=0.006))


@pytest.mark.parametrize("cls", [AdaptiveOscillatorPhase, PhasePortraitPhase])
def test_estimators_accept_fed_events(cls, steady):
    out = run(cls(), steady, fed=True)
    m = steady.t > 15
    assert phase_rmse_pct(out[m, 0], steady.phase[m]) < 3.5


def test_before_any_mhe_confidence_is_zero_and_reset_repeats():
    est = AdaptiveOscillatorPhase()
    w = synth_walk(6.0, seed=5)
    first = run(est, w)
    assert np.all(first[w.t < 0.9, 2] == 0.0)
    est.reset()
    assert np.array_equal(run(est, w), first)


def test_portrait_without_table_is_worse_than_with():
    w = synth_walk(30.0, seed=6)
    m = w.t > 15
    plain = run(PhasePortraitPhase(PortraitConfig(linearise=False)), w)
    table = run(PhasePortraitPhase(), w)
    assert phase_rmse_pct(table[m, 0], w.phase[m]) < phase_rmse_pct(plain[m, 0], w.phase[m])


def test_bad_configs_and_inputs_raise_quoting_the_value():
    with pytest.raises(ControllerConfigError, match="0"):
        StrideConfig(n_strides=0)
    with pytest.raises(ControllerInputError, match="inf"):
        TimeBasedPhase().update(ThighSample(0.0, math.inf, 0.0), 0.0)
    est = AdaptiveOscillatorPhase()
    est.update(ThighSample(1.0, 0.0, 0.0), 1.0)
    with pytest.raises(ControllerInputError, match="backwards"):
        est.update(ThighSample(0.5, 0.0, 0.0), 0.5)


def test_synthetic_cycle_matches_the_reference_hip_range():
    # the fixture itself: the reference LW hip curve, -14.1 .. +28.9 deg (gait-data README)
    v = hip_cycle()(np.linspace(0, 1, 1001))
    assert v.min() == pytest.approx(-14.1, abs=0.3) and v.max() == pytest.approx(28.9, abs=0.5)
    assert np.argmin(v) == 0


def _timer_feed(est, events, t_end, angle=lambda t: 0.0):
    """Feed ``est`` at 100 Hz with MHEs at ``events`` (s); return the last estimate."""
    ev = {round(x * 100) for x in events}
    e = None
    for i in range(1, round(t_end * 100) + 1):
        t = i / 100
        e = est.update(ThighSample(t, angle(t), 0.0), t, i in ev)
    return e


def test_the_gait_initiation_stride_is_not_in_the_stride_time():
    # MHEs at 1.0 (standing start), 1.8 (a 0.8 s first stride), 2.9, 4.0 (1.1 s strides)
    est = TimeBasedPhase(StrideConfig(n_strides=3))
    e = _timer_feed(est, [1.0, 1.8], 2.3)
    assert e.stride_time_s == pytest.approx(1.1)  # the initial guess, not 0.8
    e = _timer_feed(est, [2.9, 4.0], 4.55)
    assert e.stride_time_s == pytest.approx(1.1)
    assert e.phase == pytest.approx(0.55 / 1.1, abs=1e-9)
    keep = TimeBasedPhase(StrideConfig(n_strides=3, skip_first_strides=0))
    assert _timer_feed(keep, [1.0, 1.8], 2.3).stride_time_s == pytest.approx(0.8)


def test_a_deeper_minimum_just_after_an_mhe_moves_it():
    # MHEs fed at 1.0 and 2.1 s; after 2.1 the angle falls 3 deg below its value there
    # until 2.25 s (inside a quarter stride): the MHE moves to 2.25, the stride to 1.25 s
    def angle(t):
        return -20.0 - 20.0 * min(max(t - 2.1, 0.0), 0.15) if t < 2.3 else 0.0

    est = TimeBasedPhase(StrideConfig(skip_first_strides=0))
    e = _timer_feed(est, [1.0, 2.1], 2.5, angle)
    assert est.timer.last_mhe_t == pytest.approx(2.25)
    assert e.stride_time_s == pytest.approx(1.25)
    assert e.phase == pytest.approx(0.25 / 1.25, abs=1e-9)
    # a dip smaller than the margin (1 deg) moves nothing
    est = TimeBasedPhase(StrideConfig(skip_first_strides=0))
    _timer_feed(est, [1.0, 2.1], 2.5, lambda t: -20.0 - 0.5 * (2.1 < t < 2.3))
    assert est.timer.last_mhe_t == pytest.approx(2.1)


def test_learning_estimators_return_the_time_based_phase_while_warming_up():
    # before the third MHE the oscillator and the portrait give (t - MHE) / stride time
    for cls in (AdaptiveOscillatorPhase, PhasePortraitPhase):
        est = cls()
        e = _timer_feed(est, [1.0, 2.1], 2.65, lambda t: 20 * math.sin(2 * math.pi * t / 1.1))
        assert e.phase == pytest.approx(0.55 / 1.1, abs=1e-9)


def test_oscillator_frequency_stays_near_the_measured_stride_frequency():
    """MHEs 1.0 s apart measure the stride; a thigh signal that would drag a free oscillator
    to a 0.3 Hz sub-harmonic cannot take its frequency outside ``omega_band`` of 1 Hz."""
    cfg = OscillatorConfig(warmup_mhe=1)
    est = AdaptiveOscillatorPhase(cfg)
    dt = 0.01
    for k in range(3000):
        t = k * dt
        theta = 20.0 * math.cos(2 * math.pi * 0.3 * t)  # slow: a free oscillator follows it
        mhe = bool(k % 100 == 0 and k > 0)  # the strides measured between MHEs: 1.0 s
        est.update(ThighSample(t, theta, 0.0), t, mhe)
    f = est.omega / (2 * math.pi)
    assert 1.0 / cfg.omega_band - 1e-9 <= f <= cfg.omega_band + 1e-9, f
    with pytest.raises(ControllerConfigError, match="omega_band"):
        OscillatorConfig(omega_band=0.8)


# --- forecast-aligned phase --------------------------------------------------------------------
def run_with_forecasts(est, walk, forecast_of):
    """Like ``run``; at every MHE the estimator confirms, ``forecast_of(t_mhe)`` (deg, (100,))
    is handed over as that stride's reference (what the closed loop does)."""
    out = np.empty((len(walk.t), 2))
    for i, (t, a, r) in enumerate(zip(walk.t, walk.angle_deg, walk.rate_dps, strict=True)):
        e = est.update(ThighSample(t, a, r), t)
        if e.event is not None:
            est.set_reference(forecast_of(e.event.t), e.event.t)
        out[i] = e.phase, e.stride_time_s
    return out


def test_aligned_phase_follows_a_cadence_change_that_time_based_misses(transition):
    """A cadence step 1.1 -> 0.85 s with a higher swing: given each stride's shape (not its
    duration) the forecast-aligned phase stays within a few % where the time-based one,
    still timing with the old strides, is off by ~10 %."""
    f = hip_cycle()
    gain, offset = step_fn(T_CHANGE, 1.0, 1.3, 0.5), step_fn(T_CHANGE, 0.0, 8.0, 0.5)
    u = np.arange(100) / 100

    def shape(t_mhe):  # the stride's true shape: what a perfect forecaster would give
        return float(offset(t_mhe + 0.5)) + float(gain(t_mhe + 0.5)) * f(u)

    aligned = run_with_forecasts(ForecastAlignedPhase(), transition, shape)
    timed = run(TimeBasedPhase(), transition)
    after = (transition.t > T_CHANGE) & (transition.t < T_CHANGE + 5 * 0.85)
    steady = (transition.t > 15) & (transition.t < T_CHANGE)
    err_aligned = phase_rmse_pct(aligned[after, 0], transition.phase[after])
    err_timed = phase_rmse_pct(timed[after, 0], transition.phase[after])
    print(f"after the change: aligned {err_aligned:.2f} %, time-based {err_timed:.2f} %")
    assert err_timed > 5.0  # the case is hard for the time-based phase
    assert err_aligned < 0.5 * err_timed and err_aligned < 4.0
    assert phase_rmse_pct(aligned[steady, 0], transition.phase[steady]) < 2.5
    assert np.all((aligned[:, 0] >= 0) & (aligned[:, 0] < 1))


def test_align_stride_time_ignores_a_constant_offset_and_uses_the_prior_early():
    f = hip_cycle()(np.arange(100) / 100)
    ts = np.arange(0.0, 0.7, 0.01)
    truth = np.interp(ts / 1.25, np.arange(100) / 100, f)
    exact = AlignConfig(prior_weight=0.0, bias_samples=0.0)  # the offset fitted in full
    T, rms = align_stride_time(ts, truth + 6.0, f, prior_s=1.0, config=exact)  # 6 deg above
    assert T == pytest.approx(1.25, abs=0.01) and rms < 0.2  # linear interpolation
    T, _ = align_stride_time(ts, truth, f, prior_s=1.0)  # defaults: the prior pulls a little
    assert 1.15 < T < 1.27
    # two samples say little: the prior wins
    T2, _ = align_stride_time(ts[:2], truth[:2], f, prior_s=1.0)
    assert T2 == pytest.approx(1.0, abs=0.1)
    with pytest.raises(ControllerConfigError):
        AlignConfig(t_min_s=2.0, t_max_s=1.0)


def test_aligned_phase_rejects_invalid_and_stale_forecasts():
    est = ForecastAlignedPhase()
    w = synth_walk(6.0, seed=4)
    mhe = []
    for t, a, r in zip(w.t, w.angle_deg, w.rate_dps, strict=True):
        e = est.update(ThighSample(t, a, r), t)
        if e.event is not None:
            mhe.append(e.event.t)
    good = hip_cycle()(np.arange(100) / 100)
    assert not est.set_reference(np.full(100, np.nan), mhe[-1])  # the guard's NaN check
    assert not est.set_reference(good[:50], mhe[-1])  # wrong shape
    assert not est.set_reference(good, mhe[-1] - 1.0)  # the previous stride's, late
    assert est.set_reference(good, mhe[-1])


def test_stride_timer_move_last_shifts_the_mhe_and_its_stride():
    from controllers.phase import StrideConfig, StrideTimer, ThighSample

    timer = StrideTimer(StrideConfig(skip_first_strides=0))
    for t in (1.0, 2.1):
        timer.update(ThighSample(t, -15.0, 0.0), t, mhe_event=t)
    assert list(timer.strides) == [pytest.approx(1.1)]
    timer.move_last(2.25)  # a detector revised the MHE of 2.1 s to 2.25 s
    assert timer.last_mhe_t == 2.25 and list(timer.strides) == [pytest.approx(1.25)]
    timer.update(ThighSample(3.35, -15.0, 0.0), 3.35, mhe_event=3.35)
    assert list(timer.strides) == [pytest.approx(1.25), pytest.approx(1.1)]
