"""exosim regress: tolerance rules (hand-computed cases), the baseline file, the command's exit
codes on synthetic rows, and (slow) the committed CI set against its golden values."""

from __future__ import annotations

import json
import math

from exosim import regress as rg
from exosim.cli import main
from exosim.errors import ConfigError
from exosim.regress import Baseline, Tolerance, compare_case, compare_value, tolerance_for
from exosim.sweep import Case

import pytest

LOWER = Tolerance("lower", abs=0.5, rel=0.1)


# --- the rules ---------------------------------------------------------------------------------
def test_limit_is_the_larger_of_abs_and_rel():
    assert LOWER.limit(2.0) == 0.5  # 10 % of 2 is 0.2 < 0.5
    assert LOWER.limit(-20.0) == pytest.approx(2.0)  # 10 % of |-20|


@pytest.mark.parametrize(
    ("golden", "new", "status"),
    [
        (10.0, 10.0, None),  # unchanged: not listed
        (10.0, 10.9, "within"),  # +0.9 <= tol 1.0
        (10.0, 11.2, "regressed"),  # +1.2 > 1.0, larger is worse
        (10.0, 8.5, "improved"),  # -1.5 beyond tol, smaller is better
        (10.0, None, "regressed"),  # the metric disappeared
        (None, 3.0, "new"),
        (None, None, None),
        (math.nan, math.nan, None),
    ],
)
def test_lower_is_better(golden, new, status):
    got = compare_value(golden, new, LOWER)
    assert (got[0] if got else None) == status


def test_higher_is_better_mirrors_lower():
    tol = Tolerance("higher", abs=0.02)
    assert compare_value(0.90, 0.87, tol)[0] == "regressed"
    assert compare_value(0.90, 0.93, tol)[0] == "improved"
    assert compare_value(0.90, 0.885, tol)[0] == "within"


def test_either_direction_beyond_tolerance_is_a_regression():
    tol = Tolerance("either", abs=1)
    assert compare_value(7, 9, tol)[0] == "regressed"
    assert compare_value(7, 5, tol)[0] == "regressed"
    assert compare_value(7, 8, tol)[0] == "within"


def test_falling_is_always_a_regression():
    tol = Tolerance("false")
    assert compare_value(False, True, tol) == ("regressed", None)
    assert compare_value(True, False, tol) == ("improved", None)
    assert compare_value(False, False, tol) is None


def test_bad_tolerance_is_refused_quoting_the_value():
    with pytest.raises(ConfigError, match="sideways"):
        Tolerance("sideways")
    with pytest.raises(ConfigError, match="-1"):
        Tolerance("lower", abs=-1)


def test_tolerance_lookup_exact_then_metric_then_prefix():
    table = {
        "tracking_rmse_deg": Tolerance("lower", abs=1),
        "RA.tracking_rmse_deg": Tolerance("lower", abs=3),
        "faults.*": Tolerance("either", abs=2),
        "fell": Tolerance("false"),
    }
    assert tolerance_for("LW.tracking_rmse_deg", table).abs == 1
    assert tolerance_for("RA.tracking_rmse_deg", table).abs == 3
    assert tolerance_for("faults.imu_stale", table).abs == 2
    assert tolerance_for("fell", table).better == "false"
    with pytest.raises(ConfigError, match="LW.mystery"):
        tolerance_for("LW.mystery", table)


def test_defaults_cover_every_metric_the_scores_have():
    from exosim.scoring import _group_scores  # noqa: F401  (the metric list lives there)

    metrics = [
        "forecast_rmse_deg", "forecast_pcc", "tracking_rmse_deg", "phase_rmse_pct",
        "exo_positive_work_j_per_stride", "exo_negative_work_j_per_stride", "assist_fraction",
        "human_hip_torque_rms_nm", "human_hip_torque_rms_change_pct",
        "interaction_force_rms_n", "peak_torque_nm", "saturation_fraction", "strides",
    ]  # fmt: skip
    for m in metrics:
        tolerance_for(f"overall.{m}", rg.DEFAULT_TOLERANCES)
    assert tolerance_for("tracking_rmse_deg", rg.DEFAULT_TOLERANCES).better == "lower"
    assert tolerance_for("assist_fraction", rg.DEFAULT_TOLERANCES).better == "higher"


def test_absent_fault_counter_counts_as_zero():
    table = {"faults.*": Tolerance("either", abs=2)}
    got = compare_case("c", {"faults.imu_stale": 3}, {}, table)
    assert [(c.metric, c.golden, c.new, c.status) for c in got] == [
        ("faults.imu_stale", 3, 0, "regressed")
    ]


# --- the baseline file and the command (synthetic rows: no simulation) -------------------------
def _row(case="ci_x/S01/seed1/oracle/impedance", sha="abc", **metrics):
    m = {
        "fell": False,
        "sim_s": 8.0,
        "overall.tracking_rmse_deg": 12.0,
        "overall.assist_fraction": 0.03,
        "overall.strides": 7,
    }
    m.update(metrics)
    return {
        "case": case, "scenario": "ci_x", "scenario_file": "scenarios/ci/x.yaml",
        "scenario_sha256": sha, "subject": "S01", "seed": 1, "forecaster": "oracle",
        "controller": "impedance", "phase_estimator": "aligned", "impedance_k": None,
        "impedance_b": None, **m,
    }  # fmt: skip


def test_baseline_round_trip_keeps_tolerances_and_records_the_code(tmp_path):
    p = tmp_path / "b.json"
    b = rg.new_baseline([_row()], None, merge=False)
    b.tolerances["tracking_rmse_deg"] = Tolerance("lower", abs=0.1)  # a hand-tuned rule
    b.write(p)
    back = Baseline.load(p)
    assert back.tolerances["tracking_rmse_deg"] == Tolerance("lower", abs=0.1)
    assert back.cases["ci_x/S01/seed1/oracle/impedance"]["metrics"]["overall.strides"] == 7
    assert back.meta["code"]["exosim"]
    assert "git_commit" in back.meta["code"]
    assert back.case_list() == [Case("scenarios/ci/x.yaml", "S01", 1, "oracle", "impedance")]
    again = rg.new_baseline([_row()], back, merge=False)  # --update keeps the file's rules
    assert again.tolerances["tracking_rmse_deg"].abs == 0.1


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match="no baseline file"):
        Baseline.load(tmp_path / "none.json")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": 99}))
    with pytest.raises(ConfigError, match="bad.json: format 99"):
        Baseline.load(bad)


def test_check_rows_flags_a_changed_scenario_and_a_missing_case():
    b = rg.new_baseline([_row()], None, merge=False)
    changes, problems = rg.check_rows(b, [_row(sha="other"), _row(case="new/case")])
    assert changes == []
    assert any("changed since the baseline" in p for p in problems)
    assert any("new/case: no golden values" in p for p in problems)


@pytest.fixture
def fake_runs(monkeypatch):
    """``run_cases`` replaced: one synthetic row per case, with ``state["metrics"]`` applied."""
    import exosim.sweep

    state = {"metrics": {}, "cases": None}

    def fake(cases, **kw):
        state["cases"] = list(cases)
        rows = [
            _row(case=f"ci_x/S01/seed1/{c.forecaster}/{c.controller}", **state["metrics"])
            for c in cases
        ]
        return exosim.sweep.SweepResult(rows, 0.1, "serial", 1)

    monkeypatch.setattr(exosim.sweep, "run_cases", fake)
    return state


def test_command_update_then_pass_then_fail_naming_the_metric(tmp_path, fake_runs, capsys):
    scen = tmp_path / "x.yaml"
    scen.write_text("subject: S01\nterrain:\n  - level: {length: 4.0}\n")
    p = str(tmp_path / "golden.json")
    assert main(["regress", str(scen), "--baseline", p, "--update"]) == 0
    assert [c.forecaster for c in fake_runs["cases"]] == ["oracle", "last-stride"]
    assert len(Baseline.load(p).cases) == 2
    assert main(["regress", "--baseline", p]) == 0
    assert "OK" in capsys.readouterr().out
    fake_runs["metrics"] = {"overall.tracking_rmse_deg": 14.0}  # +2 deg > tol 0.75
    assert main(["regress", "--baseline", p]) == 1
    out = capsys.readouterr().out
    assert "overall.tracking_rmse_deg" in out and "REGRESSED" in out
    fake_runs["metrics"] = {"overall.tracking_rmse_deg": 12.5}  # within tolerance
    assert main(["regress", "--baseline", p]) == 0
    fake_runs["metrics"] = {"fell": True}
    assert main(["regress", "--baseline", p]) == 1
    assert "fell" in capsys.readouterr().out


def test_what_if_gains_keep_the_golden_case_ids(tmp_path, fake_runs):
    p = str(tmp_path / "golden.json")
    rg.new_baseline([_row()], None, merge=False).write(p)
    assert main(["regress", "--baseline", p, "--impedance-k", "5"]) == 0  # fake rows: same
    assert fake_runs["cases"][0].impedance_k == 5.0
    assert main(["regress", "--baseline", p, "--impedance-k", "5", "--update"]) == 2


# --- the committed CI set ---------------------------------------------------------------------
def test_ci_set_files_are_valid_scenarios_listed_in_the_baseline():
    from exosim.scenario import load_scenario

    files = rg.ci_scenarios()
    assert len(files) >= 2
    b = Baseline.load(rg.DEFAULT_BASELINE)
    for f in files:
        sc = load_scenario(rg.resolve_case_path(f))
        assert sc.exo is not None
        assert any(e["scenario_file"] == f for e in b.cases.values()), f
    forecasters = {e["forecaster"] for e in b.cases.values()}
    assert {"oracle", "last-stride"} <= forecasters


@pytest.mark.slow
def test_ci_set_matches_the_committed_baseline(capsys):
    """The gate itself (about 30 s on 2 cores): the committed code reproduces its golden file."""
    rc = main(["regress"])
    out = capsys.readouterr().out
    assert rc == 0, out


@pytest.mark.slow
def test_ci_set_catches_a_worsened_impedance_gain_in_tracking(capsys):
    """K 30 -> 300 N m/rad: the CI set's person gives way to the exo (person:
    swing_hip_stiffness 0.05), the over-stiff exo drives the thigh off its desired angle and
    the gate fails naming the tracking metric (about 60 s on 2 cores)."""
    rc = main(["regress", "--impedance-k", "300"])
    out = capsys.readouterr().out
    assert rc == 1, out
    assert any("tracking_rmse_deg" in line and "REGRESSED" in line for line in out.splitlines())


@pytest.mark.slow
def test_ci_set_catches_a_weakened_impedance_gain(capsys):
    """K 30 -> 3 N m/rad: the exo's torque and work fall by half, and the gate fails naming
    the torque (the thigh's tracking hardly moves: the forecasts the CI set's person walks
    to are close to what it does anyway)."""
    rc = main(["regress", "--impedance-k", "3"])
    out = capsys.readouterr().out
    assert rc == 1, out
    assert any("peak_torque_nm" in line and "REGRESSED" in line for line in out.splitlines())
