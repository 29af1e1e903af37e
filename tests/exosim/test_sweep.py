"""exosim sweep: case expansion and grouping, the flat table (exact round trip), and real
tiny runs giving the same table in this process, a spawn pool and (slow) Ray."""

from __future__ import annotations

import math

from exosim import sweep as sw
from exosim.cli import main
from exosim.errors import ConfigError
from exosim.sweep import Case

import pytest

TINY = """name: tiny
seed: 5
subject: S01
duration_s: 3.5
terrain:
  - level: {length: 3.0}
exo: {peak_torque_nm: 20}
"""


def test_expand_is_every_combination_scenario_major():
    cases = sw.expand(["a.yaml", "b.yaml"], ["S01", "S02"], [1], ["oracle", "last-stride"],
                      ["impedance"])  # fmt: skip
    assert len(cases) == 2 * 2 * 1 * 2
    assert [c.scenario for c in cases[:4]] == ["a.yaml"] * 4
    assert [(c.subject, c.forecaster) for c in cases[:4]] == [
        ("S01", "oracle"), ("S01", "last-stride"), ("S02", "oracle"), ("S02", "last-stride"),
    ]  # fmt: skip


def test_units_share_one_zero_torque_walk_per_scenario_subject_seed():
    cases = sw.expand(["a.yaml"], ["S01", "S02"], [1, 2], ["oracle", "last-stride"], ["impedance"])
    units = sw.group_units(cases)
    assert len(units) == 4
    assert all(len(u.cases) == 2 for u in units)
    with pytest.raises(ConfigError, match="listed twice"):
        sw.group_units([cases[0], cases[0]])


def test_bad_backend_and_workers_are_refused():
    with pytest.raises(ConfigError, match="dask"):
        sw.run_cases([Case("a.yaml")], backend="dask")
    with pytest.raises(ConfigError, match="0"):
        sw.run_cases([Case("a.yaml")], workers=0)


def test_flatten_scores_names_group_and_metric():
    g = {"tracking_rmse_deg": 3.5, "strides": 4}
    scores = {
        "overall": {**g, "faults_handled": {"imu_stale": 2}},
        "terrain": {"LW": g, "SA": {"strides": 0}},
        "transitions": {"strides": 0},
    }
    flat = sw.flatten_scores(scores)
    assert flat["overall.tracking_rmse_deg"] == 3.5
    assert flat["LW.strides"] == 4
    assert flat["SA.strides"] == 0 and flat["RD.strides"] == 0  # absent terrain: 0 strides
    assert flat["faults.imu_stale"] == 2
    assert "overall.faults_handled" not in flat


def test_csv_round_trips_floats_exactly(tmp_path):
    x = 0.1 + 0.2  # 0.30000000000000004: needs repr, not %g
    row = {"case": "c", "fell": False, "overall.tracking_rmse_deg": x, "LW.strides": 3}
    row.update({"overall.forecast_pcc": None, "faults.imu_stale": 1, "RA.phase_rmse_pct": math.nan})
    rows = [row]
    cols = sw.write_csv(tmp_path / "t.csv", rows)
    assert cols.index("overall.tracking_rmse_deg") < cols.index("LW.strides")
    assert cols.index("RA.phase_rmse_pct") < cols.index("faults.imu_stale")
    (back,) = sw.read_csv(tmp_path / "t.csv")
    assert float(back["overall.tracking_rmse_deg"]) == x
    assert back["fell"] == "false" and back["overall.forecast_pcc"] == ""
    assert back["RA.phase_rmse_pct"] == ""


def test_case_ids_name_what_differs():
    c = Case("x.yaml", forecaster="oracle", impedance_k=10.0)
    assert sw.case_id("lvl", "S02", 3, c) == "lvl/S02/seed3/oracle/impedance/k=10"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    p = tmp_path_factory.mktemp("sc") / "tiny.yaml"
    p.write_text(TINY)
    return str(p)


@pytest.fixture(scope="module")
def serial_table(tiny, tmp_path_factory):
    """The command, serial backend, two subjects x one forecaster, runs saved."""
    out = tmp_path_factory.mktemp("serial")
    rc = main(["sweep", "--scenarios", tiny, "--subjects", "S01,S02", "--forecasters",
               "oracle", "--backend", "serial", "--out", str(out), "--save-runs"])  # fmt: skip
    assert rc == 0
    return out


def test_sweep_command_writes_table_report_and_runs(serial_table):
    rows = sw.read_csv(serial_table / "results.csv")
    assert [(r["subject"], r["forecaster"], r["seed"]) for r in rows] == [
        ("S01", "oracle", "5"), ("S02", "oracle", "5")
    ]  # fmt: skip
    assert all(r["fell"] == "false" for r in rows)
    assert all(float(r["sim_s"]) == pytest.approx(3.5, abs=0.02) for r in rows)
    assert "wall_s" not in rows[0]
    assert (serial_table / "report.md").read_text().startswith("# exosim sweep")
    assert (serial_table / "rmse_box.png").stat().st_size > 5000
    saved = sorted(p.name for p in (serial_table / "runs").iterdir())
    assert saved == ["tiny__S01__seed5__oracle__impedance", "tiny__S02__seed5__oracle__impedance"]
    assert main(["report", str(serial_table / "runs" / saved[0])]) == 0


def test_process_pool_gives_the_same_table(serial_table, tiny, tmp_path):
    cases = sw.expand([tiny], ["S01", "S02"], [None], ["oracle"], ["impedance"])
    res = sw.run_cases(cases, backend="process", workers=2)
    sw.write_csv(tmp_path / "p.csv", res.rows)
    assert (tmp_path / "p.csv").read_text() == (serial_table / "results.csv").read_text()


@pytest.mark.slow
def test_ray_local_cluster_gives_the_same_table(serial_table, tiny, tmp_path):
    pytest.importorskip("ray")
    cases = sw.expand([tiny], ["S01", "S02"], [None], ["oracle"], ["impedance"])
    res = sw.run_cases(cases, backend="ray", workers=2)
    sw.write_csv(tmp_path / "r.csv", res.rows)
    assert (tmp_path / "r.csv").read_text() == (serial_table / "results.csv").read_text()
