"""``exosim walk`` / ``exosim plot-gait``: JSON shape, files, error handling."""

from __future__ import annotations

import json

from exosim.cli import main

import pytest

SHORT = """\
name: short
seed: 4
subject: S01
duration_s: 2.0
terrain:
  - level: {length: 4.0}
exo: {peak_torque_nm: 20}
sensors: {noise: default, rgb: false}
"""

KEYS = ["scenario", "subject", "seed", "sim_seconds", "wall_seconds", "realtime_factor", "fell",
        "distance_m", "strides", "thigh_deg", "residual_force_bw", "residual_torque_bwh",
        "foot_penetration_m_max", "stance_slip_m_p95", "mhe_online"]  # fmt: skip


def test_walk_json_is_exactly_the_summary(tmp_path, capsys):
    sc = tmp_path / "short.yaml"
    sc.write_text(SHORT)
    out = tmp_path / "run"
    assert (
        main(["walk", str(sc), "--subject", "S02", "--seed", "9", "--out", str(out), "--json"]) == 0
    )
    printed = json.loads(capsys.readouterr().out)
    assert list(printed) == KEYS
    assert printed == json.loads((out / "summary.json").read_text())
    assert printed["subject"] == "S02" and printed["seed"] == 9
    assert list(printed["strides"]) == ["LW", "SA", "SD", "RA", "RD"]
    assert set(printed["residual_force_bw"]) == {"mean", "p95"}
    mh = printed["mhe_online"]
    assert mh["max_delay_s"] == 0.06 and 0 <= mh["recall"] <= 1 and 0 <= mh["precision"] <= 1
    assert set(mh["per_side"]) == {"left", "right"}
    assert printed["sim_seconds"] == pytest.approx(2.0, abs=0.011)
    assert (out / "log.npz").is_file() and (out / "gait.png").is_file()
    assert main(["plot-gait", str(out), "--out", str(tmp_path / "g.png")]) == 0
    assert (tmp_path / "g.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "argv",
    [
        ["walk", "no/such/scenario.yaml"],
        ["walk", "level", "--subject", "S99"],
        ["plot-gait", "/nonexistent"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"exosim {argv[0]}: error:")


def test_walk_rerun_recording_holds_the_body_and_walk_signals(tmp_path):
    from exosim.recordings.readback import read_recording

    sc = tmp_path / "short.yaml"
    sc.write_text(SHORT.replace("duration_s: 2.0", "duration_s: 1.0"))
    rrd = tmp_path / "walk.rrd"
    assert main(["walk", str(sc), "--out", str(tmp_path / "w"), "--json", "--rerun", str(rrd)]) == 0
    got = read_recording(rrd)
    for path, hz in (("world/body/human/capsules", 29.0), ("thigh/left/true_deg", 99.0),
                     ("residual/force_n", 99.0), ("imu/left_thigh/gyro_dps", 99.0)):  # fmt: skip
        assert path in got, sorted(got)
        assert got[path].rate_hz >= hz
    assert got["world/terrain/boxes"].static_rows >= 1
