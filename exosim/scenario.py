"""Scenarios: what to run (subject, route, exoskeleton, sensors), read from YAML or built in Python.

A scenario file (see ``scenarios/*.yaml``)::

    name: route
    seed: 7
    subject: S01                  # or {height: 1.80, mass: 75, sex: male}
    duration_s: 120               # optional; default: until the end of the route
    terrain:                      # or: {random: {segments: 12}}
      - level: {length: 4.0}
      - stairs_up: {steps: 8, rise: 0.16, tread: 0.29}
    route: {width: 2.0}           # optional: width, start_apron_m, end_apron_m
    exo: {peak_torque_nm: 20}     # or: none (no exoskeleton); omitted: the default exo
    sensors: {noise: default, rgb: false}
    person: {swing_hip_stiffness: 1.0}   # optional: how the person gives way to the exo

``subject`` and ``terrain`` are required; ``name`` defaults to the file's stem, ``seed`` to 0.
Every problem in a file is reported at once, one line each, as
``FILE: field.path: what is wrong; allowed: ... (line N)`` in a :class:`ScenarioError`.
pydantic checks the file at this edge only; the rest of exosim sees the frozen
:class:`Scenario`. A new section (``controller:``, ``forecaster:``, ...) is one entry in
``SECTIONS``; until ``Scenario`` grows a field for it, its parsed value is in ``extras``.

In Python, recipes read like sentences: ``stairs_ascent(subject="S03", seed=1)``.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Literal

from exosim.config import ExoConfig, ImuNoiseConfig, PersonConfig, SensorConfig
from exosim.errors import ScenarioError, SubjectError, TerrainError
from exosim.subjects import (
    BUILTIN,
    HEIGHT_RANGE_M,
    MASS_RANGE_KG,
    GaitStyle,
    Subject,
    get_subject,
    validate_body,
)
from exosim.terrain import (
    SEGMENT_KINDS,
    Bound,
    Level,
    RampDown,
    RampUp,
    Route,
    Segment,
    StairsDown,
    StairsUp,
    random_route,
)
from exosim.terrain.route import ROUTE_BOUNDS

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, ValidationError, create_model

SCENARIOS_DIR = Path(__file__).resolve().parents[1] / "scenarios"
TERRAIN_STREAM = 1  # SeedSequence spawn key of the random-terrain stream (the run uses 0)


@dataclass(frozen=True)
class Scenario:
    """One run's setting. ``exo`` None: no exoskeleton; ``duration_s`` None: to the end."""

    name: str
    seed: int
    subject: Subject
    duration_s: float | None
    route: Route
    exo: ExoConfig | None = field(default_factory=ExoConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    scenery: bool = False  # walls and handrails the camera sees (they also collide)
    person: PersonConfig = field(default_factory=PersonConfig)
    source: str = "<python>"
    extras: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    def rng(self) -> np.random.Generator:
        """The run's random generator (independent of the random-terrain stream)."""
        return np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(0,)))

    def summary(self) -> str:
        exo = "no exo" if self.exo is None else f"exo {self.exo.peak_torque_nm:g} N m"
        k = self.person.swing_hip_stiffness
        person = "" if k == 1.0 else f", swing hip stiffness x{k:g}"
        return (f"{self.name}: {self.subject.id}{person}, {self.route.describe()}, {exo}, "
                f"seed {self.seed}")  # fmt: skip


def terrain_rng(seed: int) -> np.random.Generator:
    """The generator that draws a scenario's ``{random: ...}`` terrain from its seed."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(TERRAIN_STREAM,)))


# --- pydantic models, generated from the dataclasses they fill -----------------------------
_STRICT = ConfigDict(extra="forbid", strict=True)


def _bounded(name: str, bound: Bound) -> AfterValidator:
    def check(value):
        if not bound.contains(value):
            raise ValueError(f"{value!r} is out of range; allowed: {bound.describe(name)}")
        return value

    return AfterValidator(check)


def _model(
    title: str,
    fields: Mapping[str, tuple[Any, bool]],
    bounds: Mapping[str, Bound],
    validator: Callable[[BaseModel], None] | None = None,
) -> type[BaseModel]:
    """A strict pydantic model; ``fields`` maps name -> (type, required)."""
    spec = {}
    for name, (tp, required) in fields.items():
        ann = Annotated[tp, _bounded(name, bounds[name])] if name in bounds else tp
        spec[name] = (ann, ... if required else None)
    model = create_model(title, __config__=_STRICT, **spec)
    model.bounds = dict(bounds)  # type: ignore[attr-defined]  (for messages)
    model.check = validator  # type: ignore[attr-defined]
    return model


def _dataclass_fields(cls, exclude=()) -> dict[str, tuple[Any, bool]]:
    hints = typing.get_type_hints(cls)
    return {
        f.name: (
            hints[f.name],
            f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING,
        )
        for f in dataclasses.fields(cls)
        if f.name not in exclude
    }


def _b(lo, hi, unit="", **kw) -> Bound:
    return Bound(lo, hi, unit, **kw)


EXO_BOUNDS = {
    "peak_torque_nm": _b(0, 100, "N m"),
    "time_constant_s": _b(0, 0.5, "s"),
    "viscous_nm_s_per_rad": _b(0, 5, "N m s/rad"),
    "coulomb_nm": _b(0, 10, "N m"),
    "command_delay_s": _b(0, 0.5, "s"),
    "belt_mass_kg": _b(0, 10, "kg", open_lo=True),
    "link_mass_kg": _b(0, 5, "kg", open_lo=True),
    "cuff_timeconst_s": _b(0.002, 1, "s"),
    "cuff_dampratio": _b(0, 10, open_lo=True),
}
SENSOR_BOUNDS = {
    "imu_rate_hz": _b(0, 2000, "Hz", open_lo=True),
    "imu_delay_s": _b(0, 1, "s"),
    "camera_rate_hz": _b(0, 120, "Hz", open_lo=True),
    "camera_delay_s": _b(0, 1, "s"),
    "camera_size": _b(16, 1024, "px", integer=True),
    "depth_noise_frac": _b(0, 0.1),
    "calibration_s": _b(0, 30, "s"),
}
NOISE_BOUNDS = {
    f.name: _b(0, None, open_lo=f.name.endswith("range_g") or f.name.endswith("range_dps"))
    for f in dataclasses.fields(ImuNoiseConfig)
}
SUBJECT_BOUNDS = {
    "height": _b(*HEIGHT_RANGE_M, "m"),
    "mass": _b(*MASS_RANGE_KG, "kg"),
    "age_y": _b(5, 100, "years"),
    "level_speed_mps": _b(0.3, 2.5, "m/s"),
    "stair_speed_mps": _b(0.1, 1.5, "m/s"),
    "step_length_scale": _b(0.5, 1.5),
    "amplitude_scale": _b(0.5, 1.5),
    "variability": _b(0, 0.2),
}
PERSON_BOUNDS = {"swing_hip_stiffness": _b(0.02, 1.0)}
RANDOM_BOUNDS = {"segments": _b(1, 200, integer=True), "width": ROUTE_BOUNDS["width"]}


def _check_body(m: BaseModel) -> None:
    try:
        validate_body(m.height, m.mass, m.sex, where="subject")
    except SubjectError as exc:
        raise ValueError(str(exc).removeprefix("subject: ")) from None
    if m.id in BUILTIN:
        raise ValueError(f"id {m.id!r} is a built-in subject's; allowed: any other name")


ExoModel = _model("exo", _dataclass_fields(ExoConfig), EXO_BOUNDS)
SensorsModel = _model(
    "sensors",
    {"noise": (Any, False), **_dataclass_fields(SensorConfig, exclude=("imu_noise",))},
    SENSOR_BOUNDS,
)
PersonModel = _model("person", _dataclass_fields(PersonConfig), PERSON_BOUNDS)
NoiseModel = _model("sensors.noise", _dataclass_fields(ImuNoiseConfig), NOISE_BOUNDS)
SubjectModel = _model(
    "subject",
    {
        "height": (float, True),
        "mass": (float, True),
        "sex": (Literal["male", "female"], True),
        "id": (str, False),
        "age_y": (float, False),
        **_dataclass_fields(GaitStyle),
    },
    SUBJECT_BOUNDS,
    _check_body,
)
RouteModel = _model("route", {k: (float, False) for k in ROUTE_BOUNDS}, ROUTE_BOUNDS)
FaultModel = _model(
    "fault",
    {"kind": (str, True), "start_s": (float, True), "duration_s": (float, True),
     "sensor": (str, False)},
    {},
)  # fmt: skip
RandomModel = _model("random", {"segments": (int, True), "width": (float, False)}, RANDOM_BOUNDS)
SEGMENT_MODELS = {
    kind: _model(kind, _dataclass_fields(cls), cls.BOUNDS) for kind, cls in SEGMENT_KINDS.items()
}


# --- parsing ---------------------------------------------------------------------------------
class _Problems:
    """Collects (path, message) pairs while a file is parsed."""

    def __init__(self) -> None:
        self.items: list[tuple[str, str]] = []

    def add(self, path: str, msg: str) -> None:
        self.items.append((path, msg))


def _allowed(model: type[BaseModel], name: str) -> str:
    if name in model.bounds:
        return model.bounds[name].describe(name)
    tp = model.model_fields[name].annotation
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(map(str, typing.get_args(tp)))
    return {float: "a number", int: "an integer", bool: "true or false", str: "a string"}.get(
        tp, str(tp)
    )


def _validate(model: type[BaseModel], raw: Any, path: str, out: _Problems) -> dict | None:
    """Validate ``raw`` against ``model``; the fields given, or None after adding problems."""
    if not isinstance(raw, dict):
        keys = ", ".join(model.model_fields)
        out.add(path, f"expected a mapping, got {_show(raw)}; allowed keys: {keys}")
        return None
    try:
        m = model.model_validate(raw)
        if model.check is not None:
            try:
                model.check(m)
            except ValueError as exc:
                out.add(path, str(exc))
                return None
    except ValidationError as exc:
        for e in exc.errors(include_url=False):
            name = str(e["loc"][0]) if e["loc"] else ""
            where = f"{path}.{name}" if path and name else (name or path)
            if e["type"] == "extra_forbidden":
                near = difflib.get_close_matches(name, list(model.model_fields), n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                out.add(where, f"unknown key{hint}; allowed: {', '.join(model.model_fields)}")
            elif e["type"] == "missing":
                out.add(where, f"missing; allowed: {_allowed(model, name)}")
            elif e["type"] == "value_error":
                out.add(where, e["msg"].removeprefix("Value error, "))
            else:
                msg = e["msg"].replace("Input should be", "must be")
                out.add(where, f"{msg}, got {_show(e['input'])}; allowed: {_allowed(model, name)}")
        return None
    return m.model_dump(exclude_unset=True)


def _show(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def _scalar(key: str, tp: Any, bound: Bound | None, default: Any):
    model = _model(key, {key: (tp, True)}, {key: bound} if bound else {})

    def parse(raw: Any, ctx: dict, out: _Problems) -> Any:
        if raw is _MISSING:
            return default(ctx) if callable(default) else default
        got = _validate(model, {key: raw}, "", out)
        return None if got is None else got[key]

    return parse


def _parse_duration(raw, ctx, out):
    if raw is _MISSING or raw is None:
        return None
    return _scalar("duration_s", float, _b(0, 3600, "s", open_lo=True), None)(raw, ctx, out)


def _parse_subject(raw, ctx, out):
    if raw is _MISSING:
        out.add("subject", "missing; allowed: a built-in id S01..S10, or {height, mass, sex}")
        return None
    if isinstance(raw, str):
        try:
            return get_subject(raw)
        except SubjectError:
            ids = list(BUILTIN)
            out.add(
                "subject",
                f"unknown subject {raw!r}; allowed: {ids[0]}..{ids[-1]}, or {{height, mass, sex}}",
            )
            return None
    if not isinstance(raw, dict):
        out.add(
            "subject",
            f"expected an id or a mapping, got {_show(raw)}; allowed: S01..S10, "
            "or {height, mass, sex}",
        )
        return None
    got = _validate(SubjectModel, raw, "subject", out)
    if got is None:
        return None
    style = {k: got.pop(k) for k in list(got) if k in GaitStyle.__dataclass_fields__}
    return Subject(
        got.get("id", "custom"),
        got["height"],
        got["mass"],
        got["sex"],
        got.get("age_y", 22.0),
        dataclasses.replace(GaitStyle(), **style),
    )


def _parse_route(raw, ctx, out):
    if raw is _MISSING:
        return {}
    return _validate(RouteModel, raw, "route", out) or {}


def _parse_segments(raw: list, out: _Problems) -> list[Segment] | None:
    kinds = ", ".join(SEGMENT_KINDS)
    segs: list[Segment] = []
    ok = True
    for i, item in enumerate(raw):
        path = f"terrain[{i}]"
        if not isinstance(item, dict) or len(item) != 1:
            out.add(
                path,
                f"expected a one-key mapping like {{level: {{length: 4.0}}}}, got "
                f"{_show(item) if not isinstance(item, dict) else 'keys ' + str(list(item))}"
                f"; allowed kinds: {kinds}",
            )
            ok = False
            continue
        ((kind, params),) = item.items()
        if kind not in SEGMENT_KINDS:
            near = difflib.get_close_matches(str(kind), list(SEGMENT_KINDS), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            out.add(path, f"unknown segment kind {kind!r}{hint}; allowed: {kinds}")
            ok = False
            continue
        got = _validate(SEGMENT_MODELS[kind], params, f"{path}.{kind}", out)
        if got is None:
            ok = False
            continue
        try:
            segs.append(SEGMENT_KINDS[kind](**got))
        except TerrainError as exc:
            out.add(f"{path}.{kind}", str(exc).removeprefix(f"{kind}: "))
            ok = False
    return segs if ok else None


def _parse_terrain(raw, ctx, out):
    opts = dict(ctx.get("route") or {})
    if raw is _MISSING or raw is None:
        out.add("terrain", "missing; allowed: a list of segments, or {random: {segments: N}}")
        return None
    if isinstance(raw, dict):
        if list(raw) != ["random"]:
            out.add(
                "terrain",
                f"expected a list of segments or {{random: {{segments: N}}}}, got keys {list(raw)}",
            )
            return None
        got = _validate(RandomModel, raw["random"], "terrain.random", out)
        if got is None or ctx.get("seed") is None:
            return None
        if "width" in got and "width" in opts and got["width"] != opts["width"]:
            out.add(
                "terrain.random.width",
                f"{got['width']} differs from route.width "
                f"{opts['width']}; allowed: give the width once",
            )
            return None
        opts.setdefault("width", got.get("width", 2.0))
        segs = list(random_route(terrain_rng(ctx["seed"]), got["segments"]).segments)
    elif isinstance(raw, list):
        if not raw:
            out.add("terrain", "empty; allowed: at least one segment")
            return None
        segs = _parse_segments(raw, out)
        if segs is None:
            return None
    else:
        out.add(
            "terrain",
            f"expected a list of segments or {{random: {{segments: N}}}}, got {_show(raw)}",
        )
        return None
    try:
        return Route(tuple(segs), **opts)
    except TerrainError as exc:
        out.add("terrain", str(exc).removeprefix("route: "))
        return None


def _parse_exo(raw, ctx, out):
    if raw is _MISSING:
        return ExoConfig()
    if raw is None or raw == "none":
        return None
    if not isinstance(raw, dict):
        out.add(
            "exo",
            f"expected a mapping or none, got {_show(raw)}; allowed keys: "
            f"{', '.join(ExoModel.model_fields)}",
        )
        return None
    got = _validate(ExoModel, raw, "exo", out)
    return None if got is None else ExoConfig(**got)


def _parse_sensors(raw, ctx, out):
    if raw is _MISSING or raw is None:
        return SensorConfig()
    got = _validate(SensorsModel, raw, "sensors", out)
    if got is None:
        return None
    noise = got.pop("noise", "default")
    if noise == "default":
        imu = ImuNoiseConfig()
    elif noise == "none" or noise is None:
        imu = ImuNoiseConfig.ideal()
        got.setdefault("depth_noise_frac", 0.0)
    elif isinstance(noise, dict):
        fields = _validate(NoiseModel, noise, "sensors.noise", out)
        if fields is None:
            return None
        imu = ImuNoiseConfig(**fields)
    else:
        out.add(
            "sensors.noise",
            f"{_show(noise)} is not allowed; allowed: default, none, or a "
            f"mapping of {', '.join(NoiseModel.model_fields)}",
        )
        return None
    return SensorConfig(imu_noise=imu, **got)


def _parse_person(raw, ctx, out):
    if raw is _MISSING or raw is None:
        return PersonConfig()
    got = _validate(PersonModel, raw, "person", out)
    return None if got is None else PersonConfig(**got)


def _parse_faults(raw, ctx, out):
    """``faults:`` a list of {kind, start_s, duration_s, sensor?} -> tuple of Fault."""
    from exosim.errors import ConfigError
    from exosim.faults import Fault

    if raw is _MISSING or raw is None:
        return ()
    if not isinstance(raw, list):
        out.add("faults", f"expected a list, got {_show(raw)}; allowed: a list of faults")
        return None
    faults = []
    for i, item in enumerate(raw):
        path = f"faults[{i}]"
        if not isinstance(item, dict):
            out.add(path, f"expected a mapping, got {_show(item)}; allowed: {{kind, start_s, "
                    "duration_s, sensor}")  # fmt: skip
            continue
        got = _validate(FaultModel, item, path, out)
        if got is None:
            continue
        try:
            faults.append(Fault(**got))
        except ConfigError as exc:
            out.add(path, str(exc))
    return tuple(faults)


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


_MISSING = _Missing()
Parser = Callable[[Any, dict, _Problems], Any]

# Section name -> parser, in parsing order (a parser sees the sections parsed before it).
SECTIONS: dict[str, Parser] = {
    "name": _scalar("name", str, None, lambda ctx: ctx["_stem"]),
    "seed": _scalar("seed", int, _b(0, 2**32 - 1, integer=True), 0),
    "subject": _parse_subject,
    "duration_s": _parse_duration,
    "route": _parse_route,
    "terrain": _parse_terrain,
    "exo": _parse_exo,
    "sensors": _parse_sensors,
    "scenery": _scalar("scenery", bool, None, False),
    "person": _parse_person,
    "faults": _parse_faults,  # -> Scenario.extras["faults"]
}
# Sections that fill Scenario's own fields ("route" and "terrain" together make its Route);
# any later section's parsed value goes to Scenario.extras under its name.
_BUILT_IN_SECTIONS = frozenset(SECTIONS) - {"faults"}


def _parse(data: Any, source: str, stem: str, lines: dict[str, int]) -> Scenario:
    out = _Problems()
    if data is None:
        raise ScenarioError(
            source, ["empty file; expected a mapping with at least 'subject' and 'terrain'"]
        )
    if not isinstance(data, dict):
        raise ScenarioError(
            source,
            [
                f"the top level is {_show(data)}; expected a mapping of "
                f"sections: {', '.join(SECTIONS)}"
            ],
        )
    for key in data:
        if key not in SECTIONS:
            near = difflib.get_close_matches(str(key), list(SECTIONS), n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            out.add(str(key), f"unknown key{hint}; allowed: {', '.join(SECTIONS)}")
    ctx: dict[str, Any] = {"_stem": stem}
    for key, parse in SECTIONS.items():
        ctx[key] = parse(data.get(key, _MISSING), ctx, out)
    if out.items:
        raise ScenarioError(source, [_with_line(p, m, lines) for p, m in out.items])
    core = {
        k: ctx[k]
        for k in ("name", "seed", "subject", "duration_s", "exo", "sensors", "scenery", "person")
    }
    extras = {k: ctx[k] for k in SECTIONS if k not in _BUILT_IN_SECTIONS}
    return Scenario(**core, route=ctx["terrain"], source=source, extras=MappingProxyType(extras))


def _with_line(path: str, msg: str, lines: dict[str, int]) -> str:
    p = path
    while p and p not in lines:
        p = p[: max(p.rfind("."), p.rfind("["), 0)]
    suffix = f" (line {lines[p]})" if p in lines else ""
    return f"{path}: {msg}{suffix}"


def _line_map(text: str, source: str) -> dict[str, int]:
    """Path -> 1-based line of every key and list item; raises on duplicate keys."""
    lines: dict[str, int] = {}
    dups: list[str] = []

    def walk(node, path):
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for k, v in node.value:
                key = str(k.value)
                sub = f"{path}.{key}" if path else key
                if key in seen:
                    dups.append(
                        f"{sub}: duplicate key (line {k.start_mark.line + 1}); "
                        "allowed: each key once"
                    )
                seen.add(key)
                lines.setdefault(sub, k.start_mark.line + 1)
                walk(v, sub)
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                sub = f"{path}[{i}]"
                lines.setdefault(sub, v.start_mark.line + 1)
                walk(v, sub)

    walk(yaml.compose(text, Loader=yaml.SafeLoader), "")
    if dups:
        raise ScenarioError(source, dups)
    return lines


def scenario_from_yaml(
    text: str, source: str = "<yaml>", stem: str = "scenario", seed: int | None = None
) -> Scenario:
    """Parse scenario YAML ``text``; problems are reported against ``source``. ``seed``
    replaces the file's ``seed`` before parsing, so a ``random:`` terrain is drawn from it."""
    try:
        lines = _line_map(text, source)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = " ".join(str(exc.problem or exc.context or "").split())
        if exc.context and exc.context_mark and exc.problem:
            what += f" ({exc.context} at line {exc.context_mark.line + 1})"
        raise ScenarioError(source, [f"{where}invalid YAML: {what}"]) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(source, [f"invalid YAML: {' '.join(str(exc).split())}"]) from None
    if seed is not None and isinstance(data, dict):
        data = {**data, "seed": seed}
    return _parse(data, source, stem, lines)


def scenario_from_dict(d: dict, source: str = "<dict>") -> Scenario:
    """A scenario from a mapping shaped like a scenario file (validated the same way)."""
    return _parse(d, source, source.strip("<>") or "scenario", {})


def resolve_scenario_path(path: str | Path) -> Path:
    """``path`` if it exists, else the shipped ``scenarios/<path>.yaml`` (``"route"`` works)."""
    p = Path(path)
    if not p.exists() and p.parent == Path(".") and p.suffix == "":
        shipped = SCENARIOS_DIR / f"{p.name}.yaml"
        if shipped.exists():
            return shipped
    return p


def load_scenario(path: str | Path, seed: int | None = None) -> Scenario:
    """Load and validate a scenario file (or a shipped scenario by name, e.g. ``"stairs"``).

    ``seed`` replaces the file's seed (the run's, and the route's where the terrain is
    ``random:``): ``exosim walk scenarios/random.yaml --seed 3`` walks random route 3."""
    p = resolve_scenario_path(path)
    source = str(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise ScenarioError(source, [f"cannot read the file: {exc.strerror or exc}"]) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, [f"not UTF-8 text (byte {exc.start})"]) from None
    return scenario_from_yaml(text, source=source, stem=p.stem, seed=seed)


# --- recipes ---------------------------------------------------------------------------------
def make_scenario(
    name: str,
    terrain: Route | list[Segment],
    subject: str | Subject = "S01",
    seed: int = 0,
    exo: ExoConfig | None = ExoConfig(),  # noqa: B008  (frozen: safe as a default)
    sensors: SensorConfig = SensorConfig(),  # noqa: B008
    duration_s: float | None = None,
) -> Scenario:
    """A scenario from Python objects; ``subject`` is a built-in id or a Subject."""
    subj = get_subject(subject) if isinstance(subject, str) else subject
    route = terrain if isinstance(terrain, Route) else Route(tuple(terrain))
    return Scenario(name, seed, subj, duration_s, route, exo, sensors)


def level_walk(subject: str | Subject = "S01", seed: int = 0, length: float = 20.0, **kw):
    """Walking ``length`` m on the level."""
    return make_scenario("level_walk", [Level(length)], subject, seed, **kw)


def stairs_ascent(subject="S01", seed=0, steps=10, rise=0.17, tread=0.29, **kw) -> Scenario:
    """A landing, one flight up, a landing."""
    segs = [Level(3.0), StairsUp(steps, rise, tread), Level(3.0)]
    return make_scenario("stairs_ascent", segs, subject, seed, **kw)


def stairs_descent(subject="S01", seed=0, steps=10, rise=0.17, tread=0.29, **kw) -> Scenario:
    """A landing, one flight down, a landing."""
    segs = [Level(3.0), StairsDown(steps, rise, tread), Level(3.0)]
    return make_scenario("stairs_descent", segs, subject, seed, **kw)


def ramp_ascent(subject="S01", seed=0, incline_deg=8.0, length=8.0, **kw) -> Scenario:
    """A landing, one ramp up, a landing."""
    segs = [Level(3.0), RampUp(incline_deg, length), Level(3.0)]
    return make_scenario("ramp_ascent", segs, subject, seed, **kw)


def ramp_descent(subject="S01", seed=0, incline_deg=8.0, length=8.0, **kw) -> Scenario:
    """A landing, one ramp down, a landing."""
    segs = [Level(3.0), RampDown(incline_deg, length), Level(3.0)]
    return make_scenario("ramp_descent", segs, subject, seed, **kw)


def random_walk(subject="S01", seed=0, segments=12, **kw) -> Scenario:
    """A random building route of ``segments`` segments drawn from ``seed``."""
    route = random_route(terrain_rng(seed), segments)
    return make_scenario("random_walk", route, subject, seed, **kw)
