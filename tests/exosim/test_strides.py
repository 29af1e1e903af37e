"""MHE detection (online, offline) and sandwich samples, against independent expectations.

Synthetic thigh curves are built so their minima are known exactly: the angle is
``g(phi(t))`` with ``g`` minimal only at integer stride phase (a sum of ``a_k (1 - cos)``
terms of a warped phase, all ``a_k >= 0``), so the true MHEs are where ``phi`` crosses an
integer, whatever the cadence does.
"""

from __future__ import annotations

import math
from dataclasses import replace

from exosim.sensors.imu import ImuSample
from exosim.strides import (
    ImuStreams,
    MheConfig,
    OnlineMheDetector,
    assemble_samples,
    confirmation_bound_s,
    detect_online,
    frame_name,
    key_frame,
    score_confirmations,
    score_events,
    segment_offline,
    true_mhe_times,
)
from exosim.strides.mhe import StreamingSos

import numpy as np
import pytest
from scipy.signal import butter, sosfilt, sosfilt_zi

RATE = 100.0

# (minimum deg, harmonic amplitudes deg, phase warp): level walking (range ~43 deg, peak
# ~35% after MHE), stair ascent (range ~66), a shallow stair descent (range ~19, min +6).
CURVES = {
    "LW": (-16.0, (20.0, 1.5, 0.5), 0.8),
    "SA": (-6.0, (30.0, 3.0, 1.0), 0.6),
    "SD": (6.0, (9.0, 0.5, 0.2), 0.3),
}


def thigh_shape(phi: np.ndarray, base: float, amps, warp: float) -> np.ndarray:
    """Thigh angle, deg, at stride phase ``phi`` (0 = MHE); minimum ``base`` at phi = 0."""
    psi = phi + warp * np.sin(2 * np.pi * phi) / (2 * np.pi)
    return base + sum(a * (1 - np.cos(2 * np.pi * (k + 1) * psi)) for k, a in enumerate(amps))


def smootherstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def synthetic_walk(seed: int, seconds: float = 90.0, noise_deg: float = 0.1, drift=0.3):
    """(t, noisy angle, clean angle, true MHE times): cadence 0.7-1.15 Hz in steps every
    3-10 s, the curve blending into a random terrain's curve over every stride, white
    noise ``noise_deg`` and a random-walk drift of ``drift`` deg/sqrt(s)."""
    rng = np.random.default_rng(seed)
    n = int(seconds * RATE)
    t = np.arange(1, n + 1) / RATE
    f = np.empty(n)
    k = 0
    while k < n:
        m = int(rng.uniform(3, 10) * RATE)
        f[k : k + m] = rng.uniform(0.7, 1.15)
        k += m
    phi = np.concatenate([[0.0], np.cumsum(f[:-1]) / RATE]) + rng.uniform(0.2, 0.8)
    stride = np.floor(phi).astype(int)
    frac = phi - stride
    labels = rng.choice(list(CURVES), size=stride.max() + 2)
    cur = np.empty(n)
    nxt = np.empty(n)
    for s in np.unique(stride):
        m = stride == s
        cur[m] = thigh_shape(frac[m], *CURVES[labels[s]])
        nxt[m] = thigh_shape(frac[m], *CURVES[labels[s + 1]])
    w = smootherstep(frac)  # zero slope and curvature at the MHEs: minima stay put
    clean = (1 - w) * cur + w * nxt
    truth = np.interp(np.arange(math.ceil(phi[0]), math.floor(phi[-1]) + 1), phi, t)
    noisy = clean + noise_deg * rng.standard_normal(n)
    noisy += np.cumsum(drift / math.sqrt(RATE) * rng.standard_normal(n))
    return t, noisy, clean, truth


# --- filter and configuration ---------------------------------------------------------------
def test_online_filter_is_the_causal_butterworth_with_carried_state():
    rng = np.random.default_rng(0)
    x = 10 * np.sin(np.arange(300) / 15) + rng.standard_normal(300)
    det = OnlineMheDetector()
    out = []
    for i, v in enumerate(x):
        det.step(i / RATE, v)
        out.append(det.filtered_deg)
    sos = MheConfig().sos()
    assert sos.shape == (1, 6)  # one section: a 2nd-order filter
    want, _ = sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])
    np.testing.assert_array_equal(out, want)  # the same floats, not just close


@pytest.mark.parametrize("order, cutoff", [(2, 0.3), (4, 0.2), (6, 0.05)])
def test_streaming_sos_gives_sosfilts_floats_for_any_number_of_sections(order, cutoff):
    sos = butter(order, cutoff, output="sos")
    x = np.random.default_rng(order).standard_normal(2000).cumsum()
    zi = sosfilt_zi(sos) * x[0]
    want, zf = sosfilt(sos, x, zi=zi)
    f = StreamingSos(sos)
    f.set_state(zi)
    np.testing.assert_array_equal([f.step(float(v)) for v in x], want)
    np.testing.assert_array_equal(f.state, zf)
    with pytest.raises(ValueError, match="a0 = 1"):
        StreamingSos(np.ones((1, 6)) * 2)


def test_butterworth_gain_matches_the_analytic_response():
    # bilinear 2nd-order Butterworth: |H| = 1 / sqrt(1 + (tan(pi f/fs) / tan(pi fc/fs))^4)
    sos = MheConfig().sos()
    for f in (2.0, 15.0, 30.0, 40.0):
        t = np.arange(4000) / RATE
        y = sosfilt(sos, np.sin(2 * np.pi * f * t))[2000:]
        gain = np.sqrt(2) * np.std(y)
        ratio = math.tan(math.pi * f / RATE) / math.tan(math.pi * 30.0 / RATE)
        assert gain == pytest.approx(1 / math.sqrt(1 + ratio**4), rel=0.02), f


@pytest.mark.parametrize(
    "kwargs",
    [
        {"cutoff_hz": 60.0},
        {"rate_hz": 0.0},
        {"order": 0},
        {"rise_deg": 2.0},
        {"refractory_frac": 1.0},
        {"min_prominence_deg": -1.0},
        {"depth_window_s": -2.0},
    ],
)
def test_bad_config_is_rejected_quoting_the_value(kwargs):
    with pytest.raises(ValueError, match=str(next(iter(kwargs.values())))):
        MheConfig(**kwargs)


def test_confirmation_bound_formula():
    c = MheConfig()
    # steep minimum: the hold time rules; shallow: the time to rise rise_deg = 0.2 deg
    assert confirmation_bound_s(1e4, c) == pytest.approx(0.02 + 0.01)
    assert confirmation_bound_s(50.0, c) == pytest.approx(math.sqrt(2 * 0.2 / 50.0) + 0.01)
    with pytest.raises(ValueError, match="-1"):
        confirmation_bound_s(-1.0)


# --- online detection -----------------------------------------------------------------------
def test_online_on_a_cosine_finds_each_minimum_within_the_bound():
    amp, hz = 20.0, 0.9
    t = np.arange(1, 2000) / RATE
    y = amp * np.cos(2 * np.pi * hz * t)
    events = detect_online(t, y)
    truth = (np.arange(30) + 0.5) / hz
    truth = truth[truth < t[-1] - 0.1]
    score = score_events([e.t for e in events], truth, tol_s=0.1)
    assert score.recall == 1.0 and score.precision == 1.0
    assert np.all(np.abs(score.delays_s) <= 0.011)  # the minimum sample (+ filter delay)
    bound = confirmation_bound_s(amp * (2 * np.pi * hz) ** 2)
    confirm = score_events([e.t_confirmed for e in events], truth, tol_s=0.2)
    assert np.all(confirm.delays_s <= bound + 0.011)
    assert all(0 < e.delay_s <= bound + 1e-9 for e in events)


@pytest.mark.parametrize("noise_deg", [0.02, 0.1, 0.2])
def test_online_on_synthetic_human_curves_with_cadence_changes(noise_deg):
    n_true = n_match = n_det = 0
    delays = []
    for seed in range(4):
        t, noisy, _, truth = synthetic_walk(seed, noise_deg=noise_deg)
        events = detect_online(t, noisy)
        s = score_events([e.t_confirmed for e in events], truth, tol_s=0.2)
        n_true, n_det, n_match = n_true + s.n_true, n_det + s.n_detected, n_match + s.n_matched
        delays.append(s.delays_s)
    d = np.concatenate(delays)
    assert n_match / n_true >= 0.99 and n_match / n_det >= 0.99
    assert d.max() <= 0.060
    assert d.min() >= (0.0 if noise_deg < 0.05 else -0.05)  # noise may confirm a dip early


def test_offline_on_synthetic_curves_locates_every_minimum():
    for seed in range(3):
        t, noisy, clean, truth = synthetic_walk(seed, noise_deg=0.1)
        s = score_events(t[segment_offline(noisy)], truth, tol_s=0.1)
        assert s.recall == 1.0 and s.precision == 1.0
        assert np.abs(s.delays_s).max() <= 0.03
        exact = score_events(true_mhe_times(t, clean), truth, tol_s=0.05)
        assert exact.recall == 1.0 and np.abs(exact.delays_s).max() <= 0.002


def test_a_double_trough_gives_one_detection_per_stride():
    # a W-shaped bottom: two dips 0.16 s apart split by a 3 deg bump (< the prominence)
    t = np.arange(1, 1500) / RATE
    phase = (t * 0.9) % 1.0
    y = 20 * (1 - np.cos(2 * np.pi * phase)) - 15
    for c in (0.0, 1.0):  # dips at phase 0 +- 0.07, the bump at 0
        d = ((phase - c + 0.5) % 1.0) - 0.5
        y += 3.0 * np.exp(-((d / 0.05) ** 2)) - 6 * 20 * np.pi**2 * d**2 * (np.abs(d) < 0.1)
    events = detect_online(t, y)
    gaps = np.diff([e.t for e in events])
    assert len(events) >= 10
    assert np.all(gaps > 0.9)  # 1.11 s strides, never two in one trough
    off = segment_offline(y)
    assert np.all(np.diff(t[off]) > 0.9)


def test_an_artefact_inside_the_refractory_window_is_not_an_mhe():
    t = np.arange(1, 1200) / RATE
    y = 20 * np.cos(2 * np.pi * t)  # minima at 0.5, 1.5, ...
    m = (t > 1.75) & (t < 1.9)  # a sharp 25 deg dip and recovery 0.25 s after an MHE
    y[m] -= 25 * np.sin(np.pi * (t[m] - 1.75) / 0.15)
    events = detect_online(t, y)
    s = score_events([e.t for e in events], np.arange(0.5, 11.9, 1.0), tol_s=0.05)
    assert s.precision == 1.0 and s.recall == 1.0


def test_standing_still_gives_no_event():
    rng = np.random.default_rng(3)
    t = np.arange(1, 1000) / RATE
    assert detect_online(t, 0.1 * rng.standard_normal(t.size)) == []
    assert segment_offline(0.1 * rng.standard_normal(t.size)).size == 0


# --- scoring --------------------------------------------------------------------------------
def test_score_events_by_hand():
    s = score_events([1.02, 2.0, 2.05, 5.0], [1.0, 2.01, 3.0], tol_s=0.1)
    # 1.02 <-> 1.0; 2.0 <-> 2.01 (closer than 2.05); 3.0 missed; 2.05 and 5.0 spurious
    assert (s.n_true, s.n_detected, s.n_matched) == (3, 4, 2)
    assert s.recall == pytest.approx(2 / 3) and s.precision == pytest.approx(0.5)
    np.testing.assert_allclose(s.delays_s, [0.02, -0.01], atol=1e-12)
    np.testing.assert_allclose(s.missed, [3.0])
    np.testing.assert_allclose(s.spurious, [2.05, 5.0])
    with pytest.raises(ValueError, match="0"):
        score_events([], [], tol_s=0)


def test_score_confirmations_counts_only_detections_within_the_delay_after_the_event():
    # 1.03: 30 ms after 1.0, matched; 1.95: before 2.0 (another minimum), not matched;
    # 3.07: 70 ms after 3.0, too late; 4.06: exactly at the bound, matched
    s = score_confirmations([1.03, 1.95, 3.07, 4.06], [1.0, 2.0, 3.0, 4.0], max_delay_s=0.06)
    assert (s.n_true, s.n_detected, s.n_matched) == (4, 4, 2)
    np.testing.assert_allclose(s.delays_s, [0.03, 0.06], atol=1e-9)
    np.testing.assert_allclose(s.missed, [2.0, 3.0])
    np.testing.assert_allclose(s.spurious, [1.95, 3.07])


def test_online_mhe_score_of_a_walk_summary():
    from exosim.gait.summary import online_mhe_score

    t = np.arange(0, 10, 1 / RATE)
    ang = 20 * np.cos(2 * np.pi * t / 1.1)  # minima at 0.55 + 1.1 k
    truth = 0.55 + 1.1 * np.arange(9)
    good = online_mhe_score({"left": (t, ang), "right": (t, ang)}, {"left": truth, "right": truth})
    assert good["recall"] == 1.0 and good["precision"] == 1.0
    assert 0 < good["delay_median_s"] <= good["delay_max_s"] <= 0.06
    late = online_mhe_score({"left": (t, ang), "right": (t, ang)},
                            {"left": truth + 0.2, "right": truth})  # fmt: skip
    assert late["per_side"]["left"]["recall"] == 0.0 and late["recall"] == 0.5


# --- the scripted world ----------------------------------------------------------------------
def _scripted_recording(subject: str, seed: int, seconds: float):
    from exosim.config import SensorConfig
    from exosim.scenario import Scenario
    from exosim.scripted import ScriptedDriver
    from exosim.subjects import get_subject
    from exosim.terrain import Level, Route
    from exosim.world import World

    sc = Scenario(
        name="mhe",
        seed=seed,
        subject=get_subject(subject),
        duration_s=None,
        route=Route((Level(10.0),)),
        sensors=SensorConfig(camera_rate_hz=1.0),  # default IMU noise; few frames: fast
    )
    world = World(sc, driver=ScriptedDriver())
    try:
        world.reset(seed=seed)
        samples = []
        for _ in range(round(seconds * RATE)):
            samples.extend(world.step().imu)
    finally:
        world.close()
    return ImuStreams.from_samples(samples)


def test_online_mhe_in_the_scripted_world_three_subjects():
    for subject, seed in (("S01", 1), ("S05", 2), ("S09", 3)):
        st = _scripted_recording(subject, seed, 12.0)
        for side in ("left", "right"):
            truth = true_mhe_times(st.t, st.true_thigh_deg[side])
            assert len(truth) >= 10
            events = detect_online(st.t, st.thigh_deg[side])
            s = score_events([e.t_confirmed for e in events], truth, tol_s=0.2)
            assert s.recall >= 0.99 and s.precision >= 0.99, (subject, side, s.summary())
            assert 0.0 <= s.delays_s.min() and s.delays_s.max() <= 0.060, s.summary()
            off = score_events(st.t[segment_offline(st.thigh_deg[side])], truth, tol_s=0.1)
            assert off.recall == 1.0 and off.precision == 1.0
            assert np.abs(off.delays_s).max() <= 0.02


# --- sandwich samples -----------------------------------------------------------------------
def _streams(n: int) -> ImuStreams:
    """Channels with recognisable values: acc[i, j] = 10 i + j + k / 1000 at sample k."""
    k = np.arange(n) / 1000.0
    acc = np.array([[10 * i + j + k for j in range(3)] for i in range(3)])
    gyro = -acc
    return ImuStreams(
        t=np.arange(n) / RATE,
        thigh_deg={"left": 100 + k, "right": 200 + k},
        true_thigh_deg={"left": 100 + k, "right": 200 + k},
        back_deg=300 + k,
        acc_g=acc,
        gyro_dps=gyro,
    )


def test_sandwich_samples_channels_lengths_frames_labels():
    st = _streams(600)
    events = {"left": [50, 160, 270, 380], "right": [100, 210, 320]}
    frame_t = np.arange(0, 6, 1 / 15)
    terrain = {0: "LW", 1: "LW", 2: "SA", 3: "SA"}  # by which second the stride starts

    def label(t0, t1, side):
        return terrain[int(t0)]

    out = assemble_samples(st, events, frame_t, label, subject="S03", run="02")
    assert [(s.side, round(s.t_start, 2)) for s in out] == [
        ("left", 1.6),
        ("left", 2.7),
        ("right", 2.1),
    ]
    s = out[0]
    assert (s.subject, s.run, s.t_prev, s.t_end) == ("S03", "02", 0.5, 2.7)
    kin = s.kinematics
    assert kin.shape == (19, 111)  # samples 50..160 inclusive
    np.testing.assert_allclose(kin[0], 100 + np.arange(50, 161) / 1000)  # own thigh angle
    # acc X,Y,Z of left, right, back, then gyro: row 1 + 3 i + j holds 10 i + j
    for i in range(3):
        for j in range(3):
            np.testing.assert_allclose(kin[1 + 3 * i + j, 0], 10 * i + j + 0.05)
            np.testing.assert_allclose(kin[10 + 3 * i + j, 0], -(10 * i + j + 0.05))
    np.testing.assert_allclose(s.next_thigh_deg, 100 + np.arange(160, 271) / 1000)
    assert s.cur.thigh_deg[0] == s.pre.thigh_deg[-1]  # MHE_n closes pre and opens cur
    # last frame at or before 0.5 s and 1.6 s: frame 7 (0.467 s) and 24 (1.6 s itself)
    assert (s.frame_prev, s.frame_next) == (7, 24)
    assert (s.terrain, s.prev_terrain, s.transition) == ("LW", "LW", False)
    assert (out[1].terrain, out[1].prev_terrain, out[1].transition) == ("SA", "LW", True)
    assert out[2].kinematics[0, 0] == pytest.approx(200.1)  # the right thigh for the right leg
    rec = s.record()
    assert (rec.image_prev, rec.image_next, rec.terrain) == ("000007.png", "000024.png", "LW")


def test_strides_out_of_range_or_without_a_frame_are_dropped():
    st = _streams(900)
    frame_t = np.arange(0.4, 9, 1 / 15)  # first frame at 0.4 s
    # left: 0.3 (before the first frame) - 1.4 - 2.5 - 2.7 (0.2 s stride) - 3.8 - 4.9 - 8.5
    events = {"left": [30, 140, 250, 270, 380, 490, 850]}
    out = assemble_samples(st, events, frame_t, lambda a, b, s: "LW", subject="S01", run="01")
    # only 2.7-3.8-4.9: the others have a 0.2 s or a 3.6 s stride, or no frame before 0.3 s
    assert [(s.t_prev, s.t_start, s.t_end) for s in out] == [(2.7, 3.8, 4.9)]
    with pytest.raises(ValueError, match="XX"):
        assemble_samples(st, events, frame_t, lambda a, b, s: "XX", subject="S01", run="01")


def test_streams_from_imu_samples_group_by_sensor():
    def smp(t, sensor, v):
        return ImuSample(t, sensor, np.array([v, v + 1, v + 2]), -np.array([v, v + 1, v + 2]),
                         v + 0.5, v + 0.25)  # fmt: skip

    samples = []
    for k in range(5):
        t = (k + 1) / RATE
        samples += [smp(t, "back", 30 + k), smp(t, "left_thigh", 10 + k)]
        samples += [smp(t, "right_thigh", 20 + k)]
    st = ImuStreams.from_samples(samples)
    assert len(st) == 5
    np.testing.assert_allclose(st.thigh_deg["right"], 20.5 + np.arange(5))
    np.testing.assert_allclose(st.true_thigh_deg["left"], 10.25 + np.arange(5))
    np.testing.assert_allclose(st.back_deg, 30.5 + np.arange(5))
    np.testing.assert_allclose(st.acc_g[2, 1], 31 + np.arange(5))  # back, Y
    np.testing.assert_allclose(st.gyro_dps[0, 2], -(12 + np.arange(5)))  # left thigh, Z
    with pytest.raises(ValueError, match="back"):
        ImuStreams.from_samples([s for s in samples if s.sensor != "back"])


def test_key_frame_and_names():
    ft = np.array([0.0, 1 / 15, 2 / 15])
    assert key_frame(ft, 2 / 15) == 2 and key_frame(ft, 0.1) == 1 and key_frame(ft, -0.1) is None
    assert frame_name(42) == "000042.png"


def test_a_late_swing_wiggle_of_a_large_first_step_is_not_an_mhe():
    # standing at 0 deg, a first swing to 46 deg whose way down holds a 1 deg wiggle at
    # 32 deg (14 deg below the peak: it passes the prominence), then the true MHE at -12 deg
    t = np.arange(1, 300) / RATE
    knots_t = [0.0, 0.5, 1.0, 1.15, 1.2, 1.7, 2.2, 2.99]
    knots_y = [0.0, 0.0, 46.0, 32.0, 33.0, -12.0, 30.0, 30.0]
    y = np.interp(t, knots_t, knots_y)
    events = detect_online(t, y)
    assert len(events) == 1 and abs(events[0].t - 1.7) <= 0.02


def test_an_mhe_high_in_the_range_from_the_last_mhe_to_the_peak_is_rejected():
    # MHE at -12 deg, peak 32 deg, then a 1 deg dip at 23 deg (9 deg of prominence, but
    # above 60 % of the way up, -12 + 0.6 * 44 = 14.4 deg): not an MHE; the next one is
    t = np.arange(1, 400) / RATE
    knots_t = [0.0, 0.5, 1.0, 1.5, 2.0, 2.1, 2.15, 2.6, 3.1, 3.99]
    knots_y = [20.0, 20.0, -12.0, 32.0, 26.0, 23.0, 24.0, -12.0, 30.0, 30.0]
    y = np.interp(t, knots_t, knots_y)
    # the angle limit (15 deg) alone rejects a dip at 23 deg; with it out of the way (25 deg)
    # the depth check must
    for cfg in (MheConfig(), MheConfig(max_angle_deg=25.0)):
        events = detect_online(t, y, cfg)
        assert [round(e.t, 1) for e in events] == [1.0, 2.6]
    # with both off the dip is taken, and its refractory window then hides
    # the true MHE 0.5 s later (the checks are what reject the dip)
    loose = MheConfig(max_height_frac=1.0, max_angle_deg=25.0)
    assert [round(e.t, 1) for e in detect_online(t, y, loose)] == [1.0, 2.1]
    # the revision (opt-in) replaces such a dip by the deeper minimum, after a false alarm
    det = OnlineMheDetector(replace(loose, revise=True))
    issued = [e for ti, yi in zip(t, y, strict=True) if (e := det.step(ti, yi))]
    assert [round(e.t, 1) for e in det.events] == [1.0, 2.6] and det.n_revised == 1
    assert [e.revises for e in issued] == [False, False, True]


def test_a_dip_once_taken_for_an_mhe_does_not_lock_the_detector_onto_later_dips():
    # strides of 1.1 s: MHE -15 deg at k T, swing peak +30; a heel-strike dip to ~+20 deg
    # 0.45 s before each MHE (10 deg below the peak: it passes the prominence). The record
    # starts in a swing, so the first dip is the lowest angle seen and is taken for an MHE;
    # the true MHE 0.45 s later falls in its refractory time. Every later dip lies high in
    # the range from the recent low (the true MHEs) to the peak and is rejected.
    T = 1.1
    t = np.arange(0.55, 9.0, 1 / RATE)
    y = 7.5 - 22.5 * np.cos(2 * np.pi * t / T)
    for k in range(1, 10):
        y = y - 6.0 * np.exp(-(((t - (k * T - 0.45)) / 0.04) ** 2))
    # the angle limit (15 deg) rejects every dip; with it at 25 deg the depth check must
    events = [e.t for e in detect_online(t, y, MheConfig(max_angle_deg=25.0))]
    assert abs(events[0] - (T - 0.45)) < 0.05  # the dip, the first thing the detector saw
    true = np.arange(2, 9) * T
    true = true[true < t[-1] - 0.1]
    s = score_events(events[1:], true, tol_s=0.03)
    assert s.recall == 1.0 and s.precision == 1.0  # back on the true MHEs from stride 2 on
    s = score_events([e.t for e in detect_online(t, y)], np.arange(1, 9) * T, tol_s=0.03)
    assert s.recall == 1.0 and s.precision == 1.0  # the default: the true MHEs from the first


def test_a_dip_just_before_a_stair_descent_landing_is_not_an_mhe():
    # stair descent in the physics walks: the swing peaks at +45 deg, the thigh comes down
    # fast, stops for 30 ms at +21..+23 (the foot meets the tread) and goes on down to the
    # true MHE at +5 deg 0.15 s later; the previous MHE was +4 deg. The dip passes the
    # prominence (22 deg below the peak), the rise (2 deg) and the depth check (0.44 of the
    # range), but no stance minimum lies that high (gait.md: SD at most +10 deg)
    t = np.arange(1, 250) / RATE
    knots_t = [0.0, 0.3, 1.0, 1.3, 1.33, 1.36, 1.40, 1.48, 1.6, 2.49]
    knots_y = [20.0, 4.0, 45.0, 23.0, 21.0, 23.0, 20.0, 5.0, 9.0, 30.0]
    y = np.interp(t, knots_t, knots_y)
    events = [e.t for e in detect_online(t, y)]  # (the filter lags a sample)
    assert len(events) == 2 and np.allclose(events, [0.3, 1.48], atol=0.02)
    # at the old 25 deg limit the dip is confirmed and the true MHE falls in its refractory
    old = [e.t for e in detect_online(t, y, MheConfig(max_angle_deg=25.0))]
    assert len(old) == 2 and np.allclose(old, [0.3, 1.33], atol=0.02)


REVISE = MheConfig(revise=True)


def _issued(cfg, t, y):
    """(every event the detector returned, in order; the detector)."""
    det = OnlineMheDetector(cfg)
    return [e for ti, yi in zip(t, y, strict=True) if (e := det.step(ti, yi))], det


def test_a_double_trough_is_revised_to_its_deeper_minimum_in_time():
    # level/ramp stance in the physics walks: a first dip at the other foot's heel strike
    # (-15 deg), a 0.5 deg bump, the deeper minimum at toe off 0.12 s later (-16 deg), then
    # the swing; the previous MHE at 0.5 s
    t = np.arange(1, 300) / RATE
    knots_t = [0.0, 0.5, 1.0, 1.55, 1.61, 1.67, 1.8, 2.99]
    knots_y = [20.0, -16.0, 30.0, -15.0, -14.5, -16.0, 0.0, 30.0]
    y = np.interp(t, knots_t, knots_y)
    issued, det = _issued(REVISE, t, y)  # (the filter lags the angle by a sample)
    assert np.allclose([e.t for e in issued[1:]], [1.55, 1.67], atol=0.015)  # dip, revised
    assert [e.revises for e in issued] == [False, False, True]
    assert np.allclose([e.t for e in det.events], [0.5, 1.67], atol=0.015)
    assert det.n_revised == 1
    assert issued[-1].delay_s <= 0.06  # confirmed within the detector's bound of the minimum
    assert det._strides == pytest.approx([1.67 - 0.5], abs=0.015)  # the stride moved too
    # without the revision (the default) the first dip stays the MHE
    _, old = _issued(MheConfig(), t, y)
    assert np.allclose([e.t for e in old.events], [0.5, 1.55], atol=0.015)
    assert old.n_revised == 0


def test_the_landing_dip_after_a_flight_is_revised_to_the_stance_minimum():
    # the last step of a stair descent: the foot lands at +28, the thigh dips to +6, rises to
    # +15 as the knee flexes and extends to -10 0.45 s after the dip (the stance minimum)
    t = np.arange(1, 350) / RATE
    knots_t = [0.0, 0.4, 1.0, 1.3, 1.5, 1.75, 1.95, 2.4, 3.49]
    knots_y = [20.0, 5.0, 45.0, 28.0, 6.0, 15.0, -10.0, 30.0, 30.0]
    y = np.interp(t, knots_t, knots_y)
    issued, det = _issued(REVISE, t, y)
    assert np.allclose([e.t for e in det.events], [0.4, 1.95], atol=0.015)
    assert [e.revises for e in issued] == [False, False, True]
    assert issued[1].t == pytest.approx(1.5, abs=0.015)  # the landing dip, issued first


def test_no_revision_once_the_swing_has_begun():
    # strides whose minima deepen by 1 deg each: every MHE is followed by a 45 deg swing, so
    # each next one is a new MHE, never a revision of the last
    T = 1.1
    t = np.arange(0.0, 6.0, 1 / RATE)
    y = 7.5 - 22.5 * np.cos(2 * np.pi * t / T) - t / T
    issued, det = _issued(REVISE, t, y)
    assert len(det.events) == 5 and det.n_revised == 0
    assert not any(e.revises for e in issued)
    assert np.allclose([e.t for e in det.events], np.arange(1, 6) * T, atol=0.03)


@pytest.mark.parametrize(
    "field, value",
    [
        ("revise_rise_deg", 0.0),
        ("revise_max_s", -1.0),
        ("revise_margin_deg", -0.1),
        ("revise_margin_deg", math.nan),
    ],  # fmt: skip
)
def test_revision_settings_are_validated(field, value):
    with pytest.raises(ValueError, match=field):
        MheConfig(**{field: value})
