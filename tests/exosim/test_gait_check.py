"""exosim.gait.check and ``exosim gait-check``: issue 3's limits applied to walk summaries,
the batch's resume, and one real walk checked end to end."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

from exosim.errors import ConfigError
from exosim.gait import check as gc

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Values inside every band of gait.md, ordered as it asks (peak flexion SA > RA > LW > RD,
# range SA > LW > SD).
GOOD_THIGH = {
    "LW": {"peak_flexion": 30.0, "peak_extension": -15.0, "range": 45.0},
    "SA": {"peak_flexion": 60.0, "peak_extension": -5.0, "range": 65.0},
    "SD": {"peak_flexion": 30.0, "peak_extension": 5.0, "range": 25.0},
    "RA": {"peak_flexion": 40.0, "peak_extension": -10.0, "range": 50.0},
    "RD": {"peak_flexion": 24.0, "peak_extension": -15.0, "range": 40.0},
}


def _summary(**over) -> dict:
    """A route walk's summary.json with every value exactly at issue 3's limit."""
    s = {
        "fell": False,
        "distance_m": 63.0,
        "sim_seconds": 60.0,
        "realtime_factor": 10.0,
        "strides": {lab: 4 for lab in GOOD_THIGH},
        "thigh_deg": json.loads(json.dumps(GOOD_THIGH)),
        "residual_force_bw": {"mean": 0.10, "p95": 0.25},
        "residual_torque_bwh": {"mean": 0.02, "p95": 0.05},
        "foot_penetration_m_max": 0.01,
        "stance_slip_m_p95": 0.02,
        "mhe_online": None,
    }
    s.update(over)
    return s


def _failed(summary: dict) -> list[str]:
    return [c.name for c in gc.route_checks(summary) if not c.ok]


def test_a_walk_at_every_limit_passes():
    checks = gc.route_checks(_summary())
    assert [c.name for c in checks if not c.ok] == []
    # every limit of the issue is there: fall, 5 stride counts, 15 bands, 2 orderings,
    # 3 residuals, penetration, slip, real-time factor
    assert len(checks) == 1 + 5 + 15 + 2 + 3 + 1 + 1 + 1


def test_each_limit_fails_on_its_own():
    assert _failed(_summary(fell=True)) == ["no fall"]
    assert _failed(_summary(realtime_factor=9.99)) == ["real-time factor"]
    assert _failed(_summary(residual_force_bw={"mean": 0.1, "p95": 0.2501})) == [
        "residual force p95"
    ]
    assert _failed(_summary(residual_force_bw={"mean": 0.11, "p95": 0.2})) == [
        "residual force mean"
    ]
    assert _failed(_summary(residual_torque_bwh={"mean": 0.0, "p95": 0.051})) == [
        "residual torque p95"
    ]
    assert _failed(_summary(foot_penetration_m_max=0.0101)) == ["foot penetration max"]
    assert _failed(_summary(stance_slip_m_p95=0.021)) == ["stance slip p95"]
    assert _failed(_summary(realtime_factor=None)) == ["real-time factor"]
    s = _summary()
    s["strides"]["SA"] = 3
    assert _failed(s) == ["SA strides"]
    s = _summary()
    s["thigh_deg"]["SD"]["peak_extension"] = -0.1  # SD's thigh never extends (gait.md)
    assert _failed(s) == ["SD peak extension"]
    s = _summary()
    s["residual_force_bw"]["p95"] = math.nan
    assert _failed(s) == ["residual force p95"]


def test_orderings_are_checked_apart_from_the_bands():
    s = _summary()
    s["thigh_deg"]["LW"]["peak_flexion"] = 34.0  # in LW's band, above RA's 33
    s["thigh_deg"]["RA"]["peak_flexion"] = 33.0  # in RA's band
    assert _failed(s) == ["peak flexion SA > RA > LW > RD"]
    s = _summary()
    s["thigh_deg"]["SD"]["range"] = 29.0
    s["thigh_deg"]["LW"]["range"] = 40.0
    s["thigh_deg"]["SA"]["range"] = 55.0
    assert _failed(s) == []
    s["thigh_deg"]["SA"]["range"] = 39.0
    assert _failed(s) == ["SA range", "range SA > LW > SD"]


def test_a_terrain_never_walked_fails_its_counts_bands_and_orderings():
    s = _summary()
    s["strides"]["RD"] = 0
    del s["thigh_deg"]["RD"]
    assert _failed(s) == [
        "RD strides",
        "RD peak flexion",
        "RD peak extension",
        "RD range",
        "peak flexion SA > RA > LW > RD",
    ]


def test_random_walks_are_checked_for_falls_only():
    s = _summary(residual_force_bw={"mean": 0.5, "p95": 0.9})
    assert [c.ok for c in gc.random_checks(s)] == [True]
    assert [c.ok for c in gc.random_checks(_summary(fell=True))] == [False]


def test_wilson_interval():
    from scipy.stats import norm

    z = float(norm.ppf(0.975))
    lo, hi = gc.wilson_interval(0, 60)
    assert lo == 0.0 and hi == pytest.approx(z * z / (60 + z * z), rel=1e-9)
    # 8 of 60: centre (p + z^2/2n) / (1 + z^2/n), half-width by hand: 0.0691 .. 0.2417
    lo, hi = gc.wilson_interval(8, 60)
    assert lo == pytest.approx(0.0691, abs=2e-4) and hi == pytest.approx(0.2417, abs=2e-4)
    lo2, hi2 = gc.wilson_interval(52, 60)  # the mirror image
    assert lo2 == pytest.approx(1 - hi) and hi2 == pytest.approx(1 - lo)
    assert gc.wilson_interval(0, 0) == (0.0, 1.0)


def test_seed_lists():
    assert gc.parse_seed_list("1..3") == [1, 2, 3]
    assert gc.parse_seed_list("4, 9") == [4, 9]
    for bad in ("3..1", "a", "-1", "", "1..x"):
        with pytest.raises(ConfigError):
            gc.parse_seed_list(bad)


def test_the_default_batch_is_the_issues():
    walks = gc.plan_walks()
    assert len(walks) == 10 + 3 * 20
    assert [w.subject for w in walks if w.kind == "route"] == [f"S{i:02d}" for i in range(1, 11)]
    rand = [(w.subject, w.seed) for w in walks if w.kind == "random"]
    assert rand == [(s, k) for s in ("S01", "S05", "S07") for k in range(1, 21)]
    assert len({w.name for w in walks}) == len(walks)
    with pytest.raises(ConfigError, match="twice"):
        gc.plan_walks(["S01", "S01"], [], [])
    with pytest.raises(ConfigError, match="nothing to walk"):
        gc.plan_walks([], ["S01"], [])


def test_bad_worker_counts_are_refused(tmp_path):
    walks = gc.plan_walks(["S01"], [], [])
    for bad in (0, -1, 1.5, "2"):
        with pytest.raises(ConfigError, match="--workers"):
            gc.run_batch(walks, tmp_path, workers=bad, progress=False, walk_fn=_fake_walk)


def test_assess_pools_mhe_and_counts_falls():
    def mhe(rec_l, n_l, det_l, rec_r, n_r, det_r):
        matched = rec_l * n_l + rec_r * n_r
        return {"recall": matched / (n_l + n_r), "precision": matched / (det_l + det_r),
                "per_side": {
                    "left": {"recall": rec_l, "n_true": n_l, "n_detected": det_l},
                    "right": {"recall": rec_r, "n_true": n_r, "n_detected": det_r}}}  # fmt: skip

    route = [
        (gc.Walk("route", "r.yaml", "S01"), _summary(mhe_online=mhe(1.0, 10, 10, 0.9, 10, 11))),
        (gc.Walk("route", "r.yaml", "S02"), _summary(mhe_online=mhe(0.5, 4, 2, 1.0, 6, 6))),
    ]
    rand = [(gc.Walk("random", "q.yaml", "S01", k), _summary(fell=k == 2)) for k in (1, 2, 3)]
    rep = gc.assess(route + rand)
    assert rep["passed"] is False
    assert rep["random_falls"]["n_falls"] == 1 and rep["random_falls"]["n_walks"] == 3
    assert rep["random_falls"]["falls"][0]["seed"] == 2
    assert rep["checks"]["random: no fall"] == {"ok": 2, "n": 3}
    assert rep["checks"]["route: residual force p95"] == {"ok": 2, "n": 2}
    # matched 10 + 9 + 2 + 6 = 27 of 30 true, 29 detected
    m = rep["mhe_online_route"]
    assert (m["n_matched"], m["n_true"], m["n_detected"]) == (27, 30, 29)
    assert m["recall"] == pytest.approx(0.9) and m["precision"] == pytest.approx(27 / 29)
    assert rep["route_realtime_factor"] == {"min": 10.0, "median": 10.0, "max": 10.0}
    md = gc.report_markdown(rep)
    assert "1 falls in 3 walks" in md and "| S01 | 2 |" in md


_CALLS: list[str] = []


def _fake_walk(walk: gc.Walk) -> dict:
    _CALLS.append(walk.name)
    return _summary(fell=walk.seed == 2)


def test_the_batch_resumes_and_rewalks_when_the_scenario_changes(tmp_path):
    scen = tmp_path / "route.yaml"
    shutil.copy(ROOT / "scenarios" / "ci" / "level_short.yaml", scen)
    walks = gc.plan_walks(["S01", "S02"], ["S03"], [1, 2], str(scen), str(scen))
    out = tmp_path / "gc"
    _CALLS.clear()
    first = gc.run_batch(walks, out, workers=1, progress=False, walk_fn=_fake_walk)
    assert sorted(_CALLS) == sorted(w.name for w in walks)
    assert sorted(p.name for p in (out / "walks").iterdir()) == sorted(
        f"{w.name}.json" for w in walks
    )
    _CALLS.clear()
    again = gc.run_batch(walks, out, workers=1, progress=False, walk_fn=_fake_walk)
    assert _CALLS == [] and again == first
    (out / "walks" / "random-S03-s1.json").write_text("{not json")  # a damaged file
    gc.run_batch(walks, out, workers=1, progress=False, walk_fn=_fake_walk)
    assert _CALLS == ["random-S03-s1"]
    _CALLS.clear()
    scen.write_text(scen.read_text() + "\n# edited\n")  # other input: walk it all again
    gc.run_batch(walks, out, workers=1, progress=False, walk_fn=_fake_walk)
    assert sorted(_CALLS) == sorted(w.name for w in walks)
    _CALLS.clear()
    gc.run_batch(walks, out, workers=1, progress=False, fresh=True, walk_fn=_fake_walk)
    assert len(_CALLS) == len(walks)


def test_gait_check_command_walks_as_exosim_walk_does(tmp_path, capsys):
    """One short real walk: the command's stored summary is exosim walk's (wall time
    aside), the report names what fails, and the exit status says so."""
    from exosim.cli import main

    scen = str(ROOT / "scenarios" / "ci" / "level_short.yaml")
    out = tmp_path / "gc"
    rc = main(["gait-check", "--out", str(out), "--subjects", "S02", "--random-subjects", "",
               "--route-scenario", scen, "--workers", "1", "--json"])  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert rc == 1 and report["passed"] is False  # a level route has no stairs or ramps
    (walk,) = report["walks"]
    failed = {c["name"] for c in walk["checks"] if not c["ok"]}
    assert {"SA strides", "SD strides", "RA strides", "RD strides"} <= failed
    assert "no fall" not in failed and "LW strides" not in failed
    assert main(["walk", scen, "--subject", "S02", "--out", str(tmp_path / "w"), "--json"]) == 0
    direct = json.loads(capsys.readouterr().out)
    mine = walk["summary"]
    for s in (direct, mine):
        s.pop("wall_seconds")
        s.pop("realtime_factor")
    assert mine == direct
    assert (out / "gait_check.md").read_text().startswith("# Gait engine checks")


def test_the_batchs_own_code_does_not_invalidate_stored_walks(tmp_path, monkeypatch):
    """Only what the walks depend on enters the digest: the report's code does not."""
    for rel in ("exosim/a.py", "exosim/gait/check.py", "exosim/commands/gait_check.py",
                "controllers/b.py", "models/mjcf/h.xml"):  # fmt: skip
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(rel)
    monkeypatch.setattr(gc, "ROOT", tmp_path)
    d0 = gc.source_digest()
    (tmp_path / "exosim/gait/check.py").write_text("edited")
    (tmp_path / "exosim/commands/gait_check.py").write_text("edited")
    assert gc.source_digest() == d0
    for rel in ("exosim/a.py", "controllers/b.py", "models/mjcf/h.xml"):
        (tmp_path / rel).write_text("edited")
        assert gc.source_digest() != d0
        d0 = gc.source_digest()


def test_the_report_figure(tmp_path):
    route = [(gc.Walk("route", "r.yaml", f"S0{i}"), _summary()) for i in (1, 2)]
    rand = [(gc.Walk("random", "q.yaml", s, k), _summary(fell=k == 1)) for s in ("S01", "S05")
            for k in (1, 2, 3)]  # fmt: skip
    gc.plot_report(gc.assess(route + rand), tmp_path / "gc.png")
    head = (tmp_path / "gc.png").read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width = int.from_bytes(head[16:20], "big")
    assert width > 1000  # five panels side by side
    gc.plot_report(gc.assess(rand), tmp_path / "only_random.png")  # no route walks: no error


def test_logs_are_kept_as_asked(tmp_path):
    """``logs="all"`` keeps exosim walk's files; ``"falls"`` keeps none of a walk that
    walked; a reused walk is not walked again for its log."""
    scen = str(ROOT / "scenarios" / "ci" / "level_short.yaml")
    walks = gc.plan_walks(["S02"], [], [], scen, scen)
    out = tmp_path / "gc"
    ((_, s),) = gc.run_batch(walks, out, workers=1, progress=False, logs="falls")
    assert s["fell"] is False and not (out / "logs").exists()
    gc.run_batch(walks, out / "again", workers=1, progress=False, logs="all")
    got = sorted(p.name for p in (out / "again" / "logs" / "route-S02").iterdir())
    assert got == ["gait.png", "log.npz", "summary.json"]
    with pytest.raises(ConfigError, match="--logs"):
        gc.run_batch(walks, out, workers=1, progress=False, logs="some")
