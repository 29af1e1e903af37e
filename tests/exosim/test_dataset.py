"""``exosim dataset``: the released layout, manifest, determinism, resume after a kill."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from exosim.cli import main
from exosim.dataset import (
    NON_LEVEL,
    STOP_BEFORE_END_M,
    DatasetConfig,
    Unit,
    _kind_route,
    export,
    make_driver,
    plan_units,
    route_for_unit,
    unit_seeds,
)
from exosim.errors import ConfigError, SubjectError

import numpy as np
import pytest
from PIL import Image

REPO = Path(__file__).resolve().parents[2]
# One short level segment per run: ~8-12 s simulated, ~15 strides per run.
TINY = dict(runs=2, segments=1, terrains=(), seed=5)


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and not any(s.startswith(".") for s in p.relative_to(root).parts)
    }


def _manifest(root: Path) -> dict:
    m = json.loads((root / "manifest.json").read_text())
    m.pop("code_version")  # the git commit may move while the tests run
    return m


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("tiny")
    export(DatasetConfig(subjects=("S02",), **TINY), out, workers=1, progress=False)
    return out


# --- configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"runs": 0}, "0"),
        ({"strides_per_subject": 1, "runs": 3}, "1"),
        ({"driver": "puppet"}, "puppet"),
        ({"terrains": ("SA", "XX")}, "XX"),
        ({"segmentation": "magic"}, "magic"),
        ({"seed": -1}, "-1"),
        ({"subjects": ("S01", "S01")}, "S01"),
    ],
)
def test_bad_config_raises_config_error_quoting_the_value(kwargs, match):
    base = {"subjects": ("S01",), **kwargs}
    with pytest.raises(ConfigError, match=match):
        DatasetConfig(**base)


def test_unknown_subject_is_a_subject_error():
    with pytest.raises(SubjectError, match="S99"):
        DatasetConfig(subjects=("S99",))


def test_quotas_split_the_subject_strides():
    units = plan_units(DatasetConfig(subjects=("S01", "S02"), runs=3, strides_per_subject=10))
    assert [(u.subject, u.run, u.quota) for u in units[:3]] == [
        ("S01", 1, 4),
        ("S01", 2, 3),
        ("S01", 3, 3),
    ]
    assert sum(u.quota for u in units) == 20


def test_unit_seeds_depend_only_on_seed_subject_and_run():
    a = unit_seeds(3, Unit("S04", 2))
    assert a == unit_seeds(3, Unit("S04", 2, quota=7))
    assert len({a["route"], a["world"], a["driver"]}) == 3
    others = [unit_seeds(4, Unit("S04", 2)), unit_seeds(3, Unit("S05", 2))]
    others.append(unit_seeds(3, Unit("S04", 3)))
    assert all(o != a for o in others)


def test_routes_draw_only_the_chosen_kinds_and_alternate_with_level():
    for kinds in (("SA",), ("RA", "RD"), NON_LEVEL):
        route = _kind_route(np.random.default_rng(1), 9, kinds)
        labels = [route.label_at(0.5 * (a + b)) for a, b, *_ in route.segment_bounds]
        assert labels[0::2] == ["LW"] * 5
        allowed = set(kinds) | {{"SA": "SD", "SD": "SA", "RA": "RD", "RD": "RA"}[k] for k in kinds}
        assert set(labels[1::2]) <= allowed
    level = _kind_route(np.random.default_rng(1), 3, ())
    assert set(level.label_at(np.linspace(0, level.end_x, 50))) == {"LW"}


def test_a_quota_lengthens_the_route():
    cfg = DatasetConfig(subjects=("S01",), runs=1, segments=1, strides_per_subject=60)
    route = route_for_unit(cfg, plan_units(cfg)[0], 123)
    assert route.total_length >= (60 / 2 + 4) * 0.9
    assert len(route.segments) > 1


def test_gait_driver_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "exosim.gait.engine", None)  # import fails
    with pytest.raises(ConfigError, match="GaitEngine"):
        make_driver("gait", np.random.default_rng(0))
    code = main(["dataset", "--subjects", "S01", "--driver", "gait", "--out", "/nonexistent/x"])
    assert code == 2


def test_cli_rejects_bad_arguments_with_exit_2(tmp_path, capsys):
    assert main(["dataset", "--subjects", "S01", "--runs", "0", "--out", str(tmp_path)]) == 2
    assert "--runs" in capsys.readouterr().err
    assert main(["dataset", "--subjects", "S01..S99", "--out", str(tmp_path)]) == 2


# --- the files --------------------------------------------------------------------------------
def test_layout_loads_in_the_forecaster_reader(tiny):
    from forecaster.data import read_run
    from forecaster.packed import load_packed

    assert sorted(p.name for p in tiny.iterdir() if not p.name.startswith(".")) == [
        "S02",
        "manifest.json",
    ]
    assert sorted(p.name for p in (tiny / "S02").iterdir()) == ["01", "02"]
    run = tiny / "S02" / "01"
    assert {p.name for p in run.iterdir()} == {"meta_left.csv", "meta_right.csv", "depth"}
    packed = load_packed(tiny)
    n_rows = 0
    for side in ("left", "right"):
        for r in ("01", "02"):
            recs = read_run(tiny / "S02" / r, side)
            n_rows += len(recs)
            assert len(recs) >= 4
            for a, b in zip(recs, recs[1:], strict=False):
                # sandwich: this row's ensuing stride is the next row's previous stride
                np.testing.assert_array_equal(a.cur.thigh_deg, b.pre.thigh_deg)
                assert a.image_next == b.image_prev
            for rec in recs:
                n = rec.pre.thigh_deg.size
                assert 50 <= n <= 250  # 0.5-2.5 s at 100 Hz
                assert rec.terrain == "LW"
                for name in (rec.image_prev, rec.image_next):
                    with Image.open(tiny / "S02" / r / "depth" / name) as im:
                        assert im.mode.startswith("I;16") and im.size == (224, 224)
                        mm = np.array(im)
                    assert 100 < np.median(mm) <= 5000  # millimetres of a floor ahead
    assert len(packed) == n_rows
    assert packed.kin.shape == (n_rows, 19, 100)
    # the thigh's own IMU: the kinematic channel 0 is the CSV's side's thigh angle
    left = packed.side == "left"
    assert np.ptp(packed.prev_deg[left], axis=1).min() > 20  # a swinging thigh


def test_manifest_counts_equal_csv_rows_and_checksums_match(tiny):
    m = _manifest(tiny)
    total = 0
    for side in ("left", "right"):
        rows = []
        for r in ("01", "02"):
            with open(tiny / "S02" / r / f"meta_{side}.csv", newline="") as f:
                rows += list(csv.reader(f))[1:]
        assert m["counts"]["by_subject"]["S02"][side] == len(rows)
        assert m["counts"]["by_terrain"]["LW"][side] == sum(r[2] == "LG" for r in rows)
        total += len(rows)
    assert m["counts"]["total"] == total and m["complete"] is True
    beside = {".forecaster-cache", ".runs"}  # the reader's cache, the runs' outcomes
    files = [p for p in tiny.rglob("*") if p.is_file() and not beside & set(p.parts)]
    listed = {k for k in m["files"]}
    assert listed == {p.relative_to(tiny).as_posix() for p in files} - {"manifest.json"}
    for rel, digest in m["files"].items():
        assert hashlib.sha256((tiny / rel).read_bytes()).hexdigest() == digest
    assert set(m["units"]) == {"S02/01", "S02/02"}
    assert m["units"]["S02/01"]["seeds"] == unit_seeds(5, Unit("S02", 1))
    # how each run ended: walked to the stop point, STOP_BEFORE_END_M before the route's end
    assert m["counts"]["runs_fell"] == []
    for run in m["units"].values():
        out = run["run"]
        assert out["fell"] is False and out["sim_s"] > 5.0
        assert out["end_x_m"] == pytest.approx(out["route_end_x_m"] - STOP_BEFORE_END_M, abs=0.05)


def test_a_run_that_falls_is_recorded_and_loses_the_strides_into_the_fall(
    tiny, tmp_path, monkeypatch
):
    from exosim import dataset as ds
    from exosim.scripted import ScriptedDriver

    walked = _manifest(tiny)["units"]["S02/01"]
    t_fall = round(0.6 * walked["run"]["sim_s"], 1)

    class Falls(ScriptedDriver):  # "falls" at t_fall: the dataset must say so and cut there
        fell = done = False

        def apply(self, world, t):
            super().apply(world, t)
            if t >= t_fall:
                self.fell = self.done = True

    made = ds.make_driver
    monkeypatch.setattr(ds, "make_driver", lambda name, rng: Falls(made(name, rng).motion))
    export(DatasetConfig(subjects=("S02",), **TINY), tmp_path, workers=1, progress=False)
    m = _manifest(tmp_path)
    out = m["units"]["S02/01"]["run"]
    assert out["fell"] is True and out["sim_s"] == pytest.approx(t_fall, abs=0.05)
    assert "S02/01" in m["counts"]["runs_fell"]
    # fewer strides than the same run walked to the end
    n = lambda u: sum(sum(u[s].values()) for s in ("left", "right"))  # noqa: E731
    assert 0 < n(m["units"]["S02/01"]) < n(walked)


def test_same_seed_same_files_and_resume_skips_finished_units(tiny, tmp_path):
    # a job interrupted after one unit: S02/01 finished, S02/02 half written in .partial
    cfg = DatasetConfig(subjects=("S02",), **TINY)
    (tmp_path / "S02").mkdir()
    os.rename(_copy_tree(tiny / "S02" / "01", tmp_path / "stash"), tmp_path / "S02" / "01")
    _copy_tree(tiny / ".runs", tmp_path / ".runs")  # its outcome, written before the rename
    (tmp_path / ".runs" / "S02-02.json").unlink()
    junk = tmp_path / ".partial" / "S02-02"
    junk.mkdir(parents=True)
    (junk / "meta_left.csv").write_text("garbage")
    before = (tmp_path / "S02" / "01" / "meta_left.csv").stat().st_mtime_ns
    report = export(cfg, tmp_path, workers=1, progress=False)
    assert [r.skipped for r in report.results] == [True, False]
    assert (tmp_path / "S02" / "01" / "meta_left.csv").stat().st_mtime_ns == before
    assert not (tmp_path / ".partial").exists()
    assert _files(tmp_path) != {}
    assert {k: v for k, v in _files(tmp_path).items() if k != "manifest.json"} == {
        k: v for k, v in _files(tiny).items() if k != "manifest.json"
    }
    assert _manifest(tmp_path) == _manifest(tiny)


def _copy_tree(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def test_quota_caps_the_strides(tmp_path):
    cfg = DatasetConfig(subjects=("S07",), runs=1, segments=1, terrains=(), strides_per_subject=9)
    report = export(cfg, tmp_path, workers=1, progress=False)
    assert report.manifest["counts"]["by_subject"]["S07"]["total"] == 9


@pytest.mark.slow
def test_kill_9_then_rerun_equals_an_uninterrupted_run(tmp_path):
    """Two workers; the job is killed (SIGKILL, whole process group) right after its first
    unit lands; run again, the files and checksums equal those of an uninterrupted run."""
    args = ["--subjects", "S03,S04", "--runs", "2", "--segments", "1", "--terrains", "none"]
    args += ["--seed", "11", "--workers", "2", "--no-progress"]
    full, killed = tmp_path / "full", tmp_path / "killed"
    cmd = [sys.executable, "-m", "exosim", "dataset", *args]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    subprocess.run([*cmd, "--out", str(full)], check=True, env=env, capture_output=True)
    proc = subprocess.Popen(
        [*cmd, "--out", str(killed)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 300
    while not any((killed / s).is_dir() and any((killed / s).iterdir()) for s in ("S03", "S04")):
        assert proc.poll() is None, "the job ended before it could be killed"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (killed / "manifest.json").exists()
    n_done = sum(1 for s in ("S03", "S04") for _ in (killed / s).glob("0*"))
    assert 1 <= n_done < 4
    subprocess.run([*cmd, "--out", str(killed)], check=True, env=env, capture_output=True)
    assert _files(killed).keys() == _files(full).keys()
    assert {k: v for k, v in _files(killed).items() if k != "manifest.json"} == {
        k: v for k, v in _files(full).items() if k != "manifest.json"
    }
    assert _manifest(killed) == _manifest(full)
    # one worker in-process: the same files as two spawned workers
    one = tmp_path / "one"
    cfg = DatasetConfig(subjects=("S03", "S04"), runs=2, segments=1, terrains=(), seed=11)
    export(cfg, one, workers=1, progress=False)
    assert _files(one).keys() == _files(full).keys()
    assert _manifest(one) == _manifest(full)
