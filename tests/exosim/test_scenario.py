"""Scenario files: the shipped ones load with the values written in them; bad ones fail well."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

from exosim import cli
from exosim.config import ExoConfig, ImuNoiseConfig, PersonConfig, SensorConfig
from exosim.errors import ScenarioError
from exosim.scenario import (
    SCENARIOS_DIR,
    SECTIONS,
    load_scenario,
    scenario_from_dict,
    scenario_from_yaml,
    stairs_ascent,
)
from exosim.terrain import Level, RampDown, RampUp, StairsDown, StairsUp

import pytest

ROOT = Path(__file__).resolve().parents[2]
BAD = Path(__file__).parent / "bad_scenarios"
SHIPPED = sorted(SCENARIOS_DIR.glob("*.yaml"))

# file -> (field path the message must name, words it must contain, line it must quote)
BAD_CASES = {
    "syntax_error.yaml": ("line 5, column 1", "invalid YAML", None),
    "empty.yaml": ("empty file", "subject", None),
    "top_level_list.yaml": ("the top level is a list", "mapping", None),
    "duplicate_key.yaml": ("seed", "duplicate key", None),
    "unknown_key.yaml": ("colour", "unknown key; allowed: name, seed", 6),
    "wrong_type.yaml": ("seed", "must be a valid integer, got 'seven'", 2),
    "negative_rise.yaml": ("terrain[1].stairs_up.rise", "0 < rise <= 0.25 m", 6),
    "huge_rise.yaml": ("terrain[1].stairs_up.rise", "0.4 is out of range", 6),
    "zero_steps.yaml": ("terrain[1].stairs_down.steps", "1 <= steps <= 60", 6),
    "fractional_steps.yaml": ("terrain[1].stairs_up.steps", "integer, got 8.5", 6),
    "steep_ramp.yaml": ("terrain[1].ramp_up.incline_deg", "0 < incline_deg <= 20 deg", 6),
    "unknown_subject.yaml": ("subject", "unknown subject 'S11'; allowed: S01..S10", 3),
    "impossible_body.yaml": ("subject", "BMI 62.2", 3),
    "giant_subject.yaml": ("subject.height", "1.4 <= height <= 2.1 m", 3),
    "empty_terrain.yaml": ("terrain", "at least one segment", 4),
    "missing_terrain.yaml": ("terrain", "missing", None),
    "unknown_segment_kind.yaml": ("terrain[1]", "unknown segment kind 'escalator'", 6),
    "unknown_segment_field.yaml": ("terrain[1].stairs_up.colour", "allowed: steps, rise", 6),
    "missing_tread.yaml": ("terrain[1].stairs_up.tread", "missing", 6),
    "segment_not_mapping.yaml": ("terrain[0]", "one-key mapping", 5),
    "negative_torque.yaml": ("exo.peak_torque_nm", "0 <= peak_torque_nm <= 100 N m", 6),
    "bad_noise.yaml": ("sensors.noise", "allowed: default, none", 6),
    "ramp_into_stairs_down.yaml": ("terrain", "landing", None),
    "random_zero_segments.yaml": ("terrain.random.segments", "1 <= segments <= 200", 4),
}


def test_every_bad_fixture_has_an_expectation():
    assert sorted(p.name for p in BAD.glob("*.yaml")) == sorted(BAD_CASES)
    assert len(BAD_CASES) >= 12


@pytest.mark.parametrize("name", sorted(BAD_CASES))
def test_bad_scenario_gives_one_line_naming_file_and_field(name, capsys):
    path = str(BAD / name)
    field, words, line = BAD_CASES[name]
    assert cli.main(["scenario", "check", path]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines  # each fixture holds exactly one problem
    assert lines[0].startswith(f"exosim scenario: error: {path}: {field}")
    assert words in lines[0]
    if line is not None:
        assert lines[0].endswith(f"(line {line})")


def test_cli_subprocess_exit_code_and_no_traceback():
    bad = [str(BAD / n) for n in sorted(BAD_CASES)]
    good = [str(p) for p in SHIPPED]
    proc = subprocess.run(
        [sys.executable, "-m", "exosim", "scenario", "check", *good, *bad],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    err = proc.stderr.strip().splitlines()
    assert len(err) == len(bad)  # one line per problem, one problem per fixture
    for f in bad:
        assert sum(line.startswith(f"exosim scenario: error: {f}: ") for line in err) == 1
    assert [line.split()[1] for line in proc.stdout.splitlines()] == good


def test_shipped_scenarios_pass_check(capsys):
    assert len(SHIPPED) >= 5
    assert cli.main(["scenario", "check", *map(str, SHIPPED)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    assert [line.split()[:2] for line in out.splitlines()] == [["ok", str(p)] for p in SHIPPED]


def test_several_problems_are_all_reported_one_line_each():
    text = """
seed: -1
subject: {height: 1.8, mass: 75, sex: other}
terrain:
  - stairs_up: {steps: 0, rise: 0.5, tread: 0.29}
  - ramp_down: {incline_deg: 30, length: 5, width: 3}
exo: {peak_torque_nm: 20, colour: red}
"""
    with pytest.raises(ScenarioError) as exc:
        scenario_from_yaml(text, source="multi.yaml")
    lines = str(exc.value).splitlines()
    fields = [line.split(": ")[1] for line in lines]
    assert fields == [
        "seed",
        "subject.sex",
        "terrain[0].stairs_up.steps",
        "terrain[0].stairs_up.rise",
        "terrain[1].ramp_down.incline_deg",
        "terrain[1].ramp_down.width",
        "exo.colour",
    ]
    assert all(line.startswith("multi.yaml: ") for line in lines)


def test_stairs_yaml_values():
    sc = load_scenario(SCENARIOS_DIR / "stairs.yaml")
    assert (sc.name, sc.seed, sc.subject.id) == ("stairs", 2, "S03")
    assert sc.subject.height_m == 1.84 and sc.duration_s is None
    r = sc.route
    assert r.segments == (
        Level(4.0),
        StairsUp(10, 0.17, 0.29),
        Level(3.0),
        StairsDown(10, 0.17, 0.29),
        Level(3.0),
    )
    # by hand: 4 + 2.9 + 3 + 2.9 + 3 m long; the top landing is 10 * 0.17 m up; back to 0
    assert r.end_x == pytest.approx(15.8)
    assert r.height_at(8.0) == pytest.approx(1.70)
    assert r.height_at(15.0) == pytest.approx(0.0)
    assert sc.exo == ExoConfig(peak_torque_nm=20) and sc.sensors == SensorConfig()


def test_route_yaml_covers_every_terrain_and_transition():
    r = load_scenario("route").route  # a bare name finds the shipped file
    labels = [b[2] for b in r.segment_bounds]
    pairs = set(zip(labels, labels[1:], strict=False))
    for t in ("SA", "SD", "RA", "RD"):
        assert ("LW", t) in pairs and (t, "LW") in pairs
        assert labels.count(t) >= 2
    # ramp <-> stairs changes across short landings
    via = {(a, c) for (a, b, c) in zip(labels, labels[1:], labels[2:], strict=False) if b == "LW"}
    assert {("RD", "SD"), ("RA", "SA"), ("SA", "RD"), ("SD", "RA")} <= via
    for seg in r.segments:
        if isinstance(seg, StairsUp | StairsDown):
            assert seg.steps >= 8
        if isinstance(seg, RampUp | RampDown):
            assert seg.length >= 6.0
    assert r.total_length < 120  # walkable in a couple of minutes at ~1 m/s


def test_random_terrain_follows_the_seed():
    d = {"seed": 5, "subject": "S02", "terrain": {"random": {"segments": 10, "width": 3.0}}}
    a, b = scenario_from_dict(dict(d)), scenario_from_dict(dict(d))
    c = scenario_from_dict({**d, "seed": 6})
    assert a.route == b.route and a.route != c.route
    assert len(a.route.segments) == 10 and a.route.width == 3.0
    assert load_scenario("random").route == load_scenario("random").route


def test_inline_subject_exo_none_and_sensor_overrides():
    sc = scenario_from_dict(
        {
            "name": "inline",
            "subject": {
                "height": 1.80,
                "mass": 75,
                "sex": "male",
                "id": "P1",
                "level_speed_mps": 1.1,
            },
            "duration_s": 30,
            "terrain": [{"level": {"length": 5}}],
            "route": {"width": 1.5, "end_apron_m": 4},
            "exo": "none",
            "sensors": {"noise": {"gyro_white_dps": 0.5}, "rgb": True, "imu_rate_hz": 200},
        }
    )
    s = sc.subject
    assert (s.id, s.height_m, s.mass_kg, s.sex, s.style.level_speed_mps) == (
        "P1",
        1.80,
        75.0,
        "male",
        1.1,
    )
    assert sc.exo is None and sc.duration_s == 30.0
    assert sc.route.width == 1.5 and sc.route.x_max == pytest.approx(5 + 4)
    assert sc.sensors.rgb and sc.sensors.imu_rate_hz == 200.0
    assert sc.sensors.imu_noise == ImuNoiseConfig(gyro_white_dps=0.5)
    ideal = scenario_from_dict(
        {
            "subject": "S01",
            "terrain": [{"level": {"length": 5}}],
            "exo": None,
            "sensors": {"noise": "none"},
        }
    )
    assert ideal.exo is None and ideal.sensors == SensorConfig.ideal()
    assert ideal.name == "dict" and ideal.seed == 0


def test_recipes_read_like_sentences():
    sc = stairs_ascent(subject="S03", seed=1)
    assert sc.subject.id == "S03" and sc.seed == 1
    assert [b[2] for b in sc.route.segment_bounds] == ["LW", "SA", "LW"]
    assert sc.route.end_height == pytest.approx(10 * 0.17)
    assert math.isclose(sc.route.segment_bounds[1][1] - sc.route.segment_bounds[1][0], 2.9)


def test_a_new_section_is_one_registry_entry(monkeypatch):
    def parse_controller(raw, ctx, out):
        if raw is not None and not isinstance(raw, dict):
            out.add("controller", "expected a mapping")
        return raw

    monkeypatch.setitem(SECTIONS, "controller", parse_controller)
    sc = scenario_from_dict(
        {"subject": "S01", "terrain": [{"level": {"length": 5}}], "controller": {"k": 1}}
    )
    assert sc.extras["controller"] == {"k": 1}
    with pytest.raises(ScenarioError, match="controller: expected a mapping"):
        scenario_from_dict(
            {"subject": "S01", "terrain": [{"level": {"length": 5}}], "controller": 3}
        )


def test_a_seed_given_at_load_redraws_a_random_terrain():
    """``load_scenario(path, seed=N)`` is the file with ``seed: N``: a ``random:`` terrain is
    drawn from it (``exosim walk scenarios/random.yaml --seed N`` walks route N); a fixed
    terrain keeps its segments."""
    path = SCENARIOS_DIR / "random.yaml"
    text = path.read_text()
    assert "seed: 7" in text
    s3 = load_scenario(path, seed=3)
    same = scenario_from_yaml(text.replace("seed: 7", "seed: 3"), source=str(path))
    assert s3.seed == 3 and s3.route.segments == same.route.segments
    assert load_scenario(path, seed=4).route.segments != s3.route.segments
    assert load_scenario(path).route.segments == load_scenario(path, seed=7).route.segments
    level = SCENARIOS_DIR / "level.yaml"
    assert load_scenario(level, seed=9).route == load_scenario(level).route
    assert load_scenario(level, seed=9).seed == 9


def test_person_section_sets_the_swing_hip_and_refuses_out_of_range():
    text = "subject: S01\nterrain: [{level: {length: 3}}]\nperson: {swing_hip_stiffness: 0.1}\n"
    assert scenario_from_yaml(text).person == PersonConfig(swing_hip_stiffness=0.1)
    plain = "subject: S01\nterrain: [{level: {length: 3}}]\n"
    assert scenario_from_yaml(plain).person == PersonConfig()  # default: stance-stiff swing
    with pytest.raises(ScenarioError, match=r"person.swing_hip_stiffness: .*out of range"):
        scenario_from_yaml(text.replace("0.1}", "0.0}"))
    with pytest.raises(ScenarioError, match=r"person.swing_hip: unknown key"):
        scenario_from_yaml(text.replace("swing_hip_stiffness", "swing_hip"))
