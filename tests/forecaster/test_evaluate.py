import numpy as np
import pytest

from forecaster.evaluate import format_report, plot_terrains, stride_pcc, stride_rmse, summarise

PHASE = np.linspace(0, 1, 100)
TRUE = 10 + 20 * np.cos(2 * np.pi * PHASE)


def test_rmse_and_pcc_hand_values():
    np.testing.assert_allclose(stride_rmse(TRUE + 3.0, TRUE), 3.0)
    assert stride_pcc(TRUE + 3.0, TRUE) == pytest.approx(1.0)
    assert stride_pcc(2 * TRUE, TRUE) == pytest.approx(1.0)  # scale-free
    assert stride_pcc(20 - TRUE, TRUE) == pytest.approx(-1.0)
    s = np.sin(2 * np.pi * PHASE[:-1])  # orthogonal to a cosine over whole periods
    c = np.cos(2 * np.pi * PHASE[:-1])
    assert stride_pcc(s, c) == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(stride_pcc(np.ones(100), TRUE))  # a constant forecast has no r


def test_group_means_then_mean_and_sd_over_groups():
    true = np.stack([TRUE] * 4)
    offsets = np.array([1.0, 3.0, 6.0, 2.0])  # per-stride RMSE equals the offset
    pred = true + offsets[:, None]
    subject = np.array(["S01", "S01", "S02", "S01"])
    terrain = np.array(["LW", "LW", "LW", "SA"])
    trans = np.array([False, False, False, True])
    r = summarise(pred, true, subject, terrain, trans)
    # groups: (S01, LW) = mean(1, 3) = 2; (S02, LW) = 6; (S01, SA) = 2
    assert r["overall"]["rmse_deg"] == pytest.approx((2 + 6 + 2) / 3)
    assert r["overall"]["rmse_sd_deg"] == pytest.approx(np.std([2, 6, 2]))
    assert r["overall"]["n"] == 4 and r["overall"]["pcc"] == pytest.approx(1.0)
    assert r["terrain"]["LW"]["rmse_deg"] == pytest.approx(4.0)
    assert r["terrain"]["LW"]["rmse_sd_deg"] == pytest.approx(2.0)
    assert set(r["terrain"]) == {"LW", "SA"}
    assert r["transitions"]["rmse_deg"] == pytest.approx(2.0) and r["transitions"]["n"] == 1
    keys = {"rmse_deg", "rmse_sd_deg", "pcc", "pcc_sd", "n"}
    assert keys <= set(r["overall"]) and keys <= set(r["transitions"])
    assert "LW" in format_report(r)


def test_plots_are_written(tmp_path):
    true = np.stack([TRUE] * 3)
    paths = plot_terrains(true + 1, true, np.array(["LW", "SA", "SA"]), tmp_path)
    assert all(p.is_file() and p.stat().st_size > 1000 for p in paths)
