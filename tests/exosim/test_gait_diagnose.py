"""The reference trough check: the online MHE detector on a noiseless thigh angle."""

from exosim import cli
from exosim.gait.diagnose import check_reference, stance_trough_score
from exosim.gait.reference import reference_for_route
from exosim.scenario import load_scenario

import numpy as np
from scipy.interpolate import PchipInterpolator

RATE = 100.0


def strides(n=6, T=1.1):
    """A thigh-like angle: flexion 30, extension -15 at t = k T (the MHEs), stances
    [MHE - 0.5 T, MHE + 0.1 T] around each."""
    t = np.arange(0.0, n * T, 1 / RATE)
    y = 7.5 - 22.5 * np.cos(2 * np.pi * t / T)
    mhe = np.arange(1, n) * T
    return t, y, mhe - 0.5 * T, mhe + 0.1 * T, mhe


def test_clean_troughs_are_all_found():
    t, y, on, off, mhe = strides()
    s = stance_trough_score(t, y, on, off)
    assert s.n_true == len(mhe)
    assert s.recall == 1.0 and s.precision == 1.0
    assert np.all((s.delays_s >= 0) & (s.delays_s <= 0.06))


def test_a_double_trough_is_a_miss():
    t, y, on, off, mhe = strides()
    # stride 3's trough: a first dip 0.2 s before the minimum, 1 deg above it, a 1 deg rise
    m = mhe[2]
    w = (t >= m - 0.45) & (t <= m + 0.25)
    base = lambda x: 7.5 - 22.5 * np.cos(2 * np.pi * x / 1.1)  # noqa: E731
    knots = [m - 0.45, m - 0.2, m - 0.1, m, m + 0.25]
    vals = [base(m - 0.45), -12.0, -11.0, -13.0, base(m + 0.25)]
    y = y.copy()
    y[w] = PchipInterpolator(knots, vals)(t[w])
    s = stance_trough_score(t, y, on, off)
    assert s.n_true == len(mhe)
    assert s.n_matched == len(mhe) - 1
    assert np.allclose(s.missed, [m], atol=0.011)
    assert np.allclose(s.spurious, [m - 0.2], atol=0.06)  # confirmed at the first dip


def test_check_reference_counts_add_up():
    sc = load_scenario("scenarios/level.yaml")
    chk = check_reference(reference_for_route(sc.route, sc.subject, sc.seed))
    assert chk.n_true > 20
    assert 0.0 <= chk.recall <= 1.0
    assert sum(chk.missed.values()) == round((1 - chk.recall) * chk.n_true)
    assert set(chk.missed) <= {"LW"} and set(chk.thigh) == {"LW"}
    lw = chk.thigh["LW"]
    # zeroed at standing: the level-walking extremes straddle zero like the IMU's angle
    assert lw["peak_flexion"] > 15 and lw["peak_extension"] < -5
    assert abs(lw["range"] - (lw["peak_flexion"] - lw["peak_extension"])) < 1.0


def test_scenario_reference_command_prints_both_checks(capsys):
    assert cli.main(["scenario", "reference", "scenarios/level.yaml", "--subject", "S02"]) == 0
    out = capsys.readouterr().out
    assert "reference of level (S02" in out and "recall" in out
    assert out.splitlines()[-1].startswith("LW")
