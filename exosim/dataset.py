"""Stride datasets from the simulator, in the released TIHK layout.

``export(config, out)`` walks every subject over ``config.runs`` seeded random routes and
writes, per (subject, run) *unit*::

    OUT/S01/01/meta_left.csv, meta_right.csv   one row per stride (forecaster.data.write_run)
    OUT/S01/01/depth/000123.png                16-bit PNG, mm (only the key frames)
    OUT/S01/01/color/000123.png                when RGB is on
    OUT/manifest.json                          counts, seeds, code version, sha256 per file

Each run is one segment of a route like the paper's: ``config.segments`` segments starting
and ending level, the non-level ones drawn from ``config.terrains``
(:func:`route_for_unit`). The person wears the exo (zero torque: transparent) with the
default sensors; the driver (``scripted`` today, ``gait`` once the gait engine exists) moves
them until the pelvis is ``STOP_BEFORE_END_M`` before the end of the route's end apron, the
driver says ``done`` (one that sets ``fell`` loses the strides ending within
``FALL_MARGIN_S`` of the fall), the subject's quota is met, or ``max_run_s`` passes. A run
may hold no stride at all (an early fall). How each run ended is kept beside the layout in
``OUT/.runs/Sxx-rr.json`` and listed in the manifest's ``units`` (``run``: ``fell``,
``sim_s``, ``end_x_m``, ``route_end_x_m``), so a job's falls can be counted and compared
between code versions without walking again. The MHEs come
from ``config.segmentation`` (offline zero-phase by default) of the on-board thigh angles;
samples are cut by :func:`exosim.strides.samples.assemble_samples`; the label of a stride
is the driver's ``stride_label(t_start, t_end, side)`` if it has one, else the route's label
under the pelvis at mid-stride (:func:`exosim.strides.samples.route_label_fn`).

Seeds: unit (subject Sxx, run r) draws everything from ``SeedSequence(seed, spawn_key=(xx,
r))`` (:func:`unit_seeds`): the same seed gives the same files, whatever the worker count
or the subjects listed beside it.

Resuming: a unit is written to ``OUT/.partial/Sxx-rr`` and renamed to ``OUT/Sxx/rr`` when
complete; on start, ``.partial`` is cleared and finished units are skipped, so a killed
job, run again, loses and duplicates nothing. The manifest is rewritten from the files at
the end of every job.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from multiprocessing import get_context
from pathlib import Path

import exosim
from exosim.conventions import SIDES, TERRAIN_LABELS
from exosim.errors import ConfigError
from exosim.io import write_json
from exosim.subjects import get_subject

import numpy as np

SEGMENTATIONS = ("offline", "online", "truth")
DRIVERS = ("scripted", "gait")
NON_LEVEL = ("SA", "SD", "RA", "RD")
STOP_BEFORE_END_M = 1.0  # stop this far before the end of the end apron (m, pelvis x)
PARTIAL_DIR = ".partial"
RUNS_DIR = ".runs"  # how each unit's run ended (fell, simulated seconds), beside the layout
MANIFEST = "manifest.json"
MANIFEST_VERSION = 1
SCRIPTED_STRIDE_M = 0.9  # scripted motion: carried forward this far per stride
GAIT_STRIDE_M = 1.4  # a generous human stride length, for sizing routes to a quota
FALL_MARGIN_S = 1.0  # after a fall (driver.fell), strides ending this close to it are dropped


@dataclass(frozen=True)
class DatasetConfig:
    """What a dataset job makes. ``strides_per_subject`` None: every stride of every run."""

    subjects: tuple[str, ...]
    runs: int = 3
    strides_per_subject: int | None = None
    seed: int = 0
    driver: str = "scripted"
    segments: int = 5  # route segments per run: level, X, level, Y, level
    terrains: tuple[str, ...] = NON_LEVEL  # the non-level kinds drawn (empty: level only)
    segmentation: str = "offline"
    rgb: bool = False  # also write color/ (software RGB rendering is slow)
    max_run_s: float = 600.0  # simulated seconds per run at most

    def __post_init__(self) -> None:
        object.__setattr__(self, "subjects", tuple(self.subjects))
        object.__setattr__(self, "terrains", tuple(self.terrains))
        if not self.subjects:
            raise ConfigError("dataset: no subjects given")
        for s in self.subjects:
            get_subject(s)  # SubjectError quoting the id
        if len(set(self.subjects)) != len(self.subjects):
            raise ConfigError(f"dataset: subjects listed twice in {self.subjects}")
        if not (isinstance(self.runs, int) and 1 <= self.runs <= 99):
            raise ConfigError(f"dataset: --runs must be an integer 1..99, got {self.runs!r}")
        n = self.strides_per_subject
        if n is not None and not (isinstance(n, int) and n >= self.runs):
            raise ConfigError(
                f"dataset: --strides-per-subject must be an integer >= --runs ({self.runs}), "
                f"got {n!r}"
            )
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ConfigError(f"dataset: --seed must be an integer >= 0, got {self.seed!r}")
        if self.driver not in DRIVERS:
            raise ConfigError(f"dataset: driver {self.driver!r} is not one of {DRIVERS}")
        if not (isinstance(self.segments, int) and 1 <= self.segments <= 199):
            raise ConfigError(f"dataset: --segments must be 1..199, got {self.segments!r}")
        bad = [k for k in self.terrains if k not in NON_LEVEL]
        if bad or len(set(self.terrains)) != len(self.terrains):
            raise ConfigError(
                f"dataset: terrains {self.terrains} must be distinct kinds from {NON_LEVEL}"
            )
        if self.segmentation not in SEGMENTATIONS:
            raise ConfigError(
                f"dataset: segmentation {self.segmentation!r} is not one of {SEGMENTATIONS}"
            )
        if not (math.isfinite(self.max_run_s) and self.max_run_s > 0):
            raise ConfigError(f"dataset: max_run_s must be > 0 s, got {self.max_run_s!r}")


@dataclass(frozen=True)
class Unit:
    """One (subject, run) of a job; ``quota``: its share of the subject's strides (or None)."""

    subject: str
    run: int
    quota: int | None = None

    @property
    def relpath(self) -> str:
        return f"{self.subject}/{self.run:02d}"

    @property
    def key(self) -> str:
        return f"{self.subject}-{self.run:02d}"


def plan_units(config: DatasetConfig) -> list[Unit]:
    """Every unit of the job, subject-major; quotas split the subject's strides evenly."""
    out = []
    for s in config.subjects:
        for r in range(1, config.runs + 1):
            q = None
            if config.strides_per_subject is not None:
                base, extra = divmod(config.strides_per_subject, config.runs)
                q = base + (1 if r <= extra else 0)
            out.append(Unit(s, r, q))
    return out


def unit_seeds(seed: int, unit: Unit) -> dict[str, int]:
    """The unit's seeds (route, world, driver), drawn from its own SeedSequence."""
    ss = np.random.SeedSequence(seed, spawn_key=(int(unit.subject[1:]), unit.run))
    route, world, driver = (int(v) for v in ss.generate_state(3, dtype=np.uint32))
    return {"route": route, "world": world, "driver": driver}


# --- routes ---------------------------------------------------------------------------------
def _kind_route(rng: np.random.Generator, segments: int, kinds: tuple[str, ...]):
    """Alternating level / non-level segments of ``kinds`` (shuffled rounds), heights kept
    within the generator's bound by turning a segment around; the ranges of
    ``exosim.terrain.random``."""
    from exosim.terrain import Level, RampDown, RampUp, Route, StairsDown, StairsUp
    from exosim.terrain import random as tr

    flip = {"SA": "SD", "SD": "SA", "RA": "RD", "RD": "RA"}
    out, queue, h = [], [], 0.0
    for i in range(segments):
        if i % 2 == 0 or not kinds:
            out.append(Level(round(float(rng.uniform(*tr.LEVEL_M)), 2)))
            continue
        if not queue:
            queue = [str(k) for k in rng.permutation(list(kinds))]
        kind = queue.pop()
        cls = {"SA": StairsUp, "SD": StairsDown, "RA": RampUp, "RD": RampDown}
        if kind in ("SA", "SD"):
            rise = round(float(rng.uniform(*tr.RISE_M)), 3)
            lo = max(tr.TREAD_M[0], tr.BLONDEL_M[0] - 2 * rise)
            hi = min(tr.TREAD_M[1], tr.BLONDEL_M[1] - 2 * rise)
            tread = round(float(rng.uniform(lo, hi)), 3)
            steps = int(rng.integers(tr.FLIGHT_STEPS[0], tr.FLIGHT_STEPS[1] + 1))
            args: tuple = (steps, rise, tread)
        else:
            deg = round(float(rng.uniform(*tr.RAMP_DEG)), 1)
            length = round(float(rng.uniform(*tr.RAMP_LENGTH_M)), 2)
            args = (deg, length)
        seg = cls[kind](*args)
        if abs(h + seg.height_change) > tr.MAX_ABS_HEIGHT_M:
            seg = cls[flip[kind]](*args)
        out.append(seg)
        h += seg.height_change
    return Route(tuple(out))


def route_for_unit(config: DatasetConfig, unit: Unit, route_seed: int):
    """The unit's route: ``config.segments`` segments (more if the quota needs the length)."""
    from exosim.terrain import random_route

    stride_m = SCRIPTED_STRIDE_M if config.driver == "scripted" else GAIT_STRIDE_M
    need_m = 0.0 if unit.quota is None else (unit.quota / 2 + 4) * stride_m
    segments = config.segments
    while True:
        rng = np.random.default_rng(route_seed)
        if tuple(sorted(config.terrains)) == tuple(sorted(NON_LEVEL)):
            route = random_route(rng, segments)
        else:
            route = _kind_route(rng, segments, config.terrains)
        if route.total_length >= need_m or segments >= 199:
            return route
        segments = min(199, segments + 2)


def make_driver(name: str, rng: np.random.Generator):
    """A world driver: ``scripted`` (carried leg swing, stride 0.8-1.0 Hz drawn from
    ``rng``) or ``gait`` (``exosim.gait.engine.GaitEngine()``)."""
    if name == "scripted":
        from exosim.scripted import ScriptedDriver, ScriptedMotion

        hz = round(float(rng.uniform(0.8, 1.0)), 3)
        return ScriptedDriver(ScriptedMotion(stride_hz=hz, speed_mps=SCRIPTED_STRIDE_M * hz))
    if name == "gait":
        return gait_engine_class()()
    raise ConfigError(f"dataset: driver {name!r} is not one of {DRIVERS}")


def gait_engine_class() -> type:
    """``exosim.gait.engine.GaitEngine``, or a ConfigError saying it is not there yet."""
    try:
        from exosim.gait.engine import GaitEngine
    except ImportError as exc:
        raise ConfigError(
            f"dataset: --driver gait needs exosim.gait.engine.GaitEngine, which cannot be "
            f"imported ({exc}); use --driver scripted"
        ) from None
    return GaitEngine


# --- one unit ---------------------------------------------------------------------------------
@dataclass
class UnitResult:
    """What a finished unit wrote: stride counts by (side, terrain), simulated seconds."""

    unit: Unit
    counts: dict[str, int] = field(default_factory=dict)
    sim_s: float = 0.0
    skipped: bool = False

    @property
    def strides(self) -> int:
        return sum(self.counts.values())


def simulate_unit(config: DatasetConfig, unit: Unit):
    """Run the unit's world; return (samples, recorder, outcome). Samples are truncated to
    the quota (the first ones by end time, both sides together); ``outcome`` says how the
    run ended: ``fell`` (the driver's), ``sim_s``, ``end_x_m`` (pelvis), ``route_end_x_m``."""
    from exosim.config import SensorConfig
    from exosim.scenario import Scenario
    from exosim.strides import OnlineMheDetector
    from exosim.strides.mhe import MheConfig
    from exosim.strides.samples import StrideRecorder
    from exosim.world import World

    seeds = unit_seeds(config.seed, unit)
    route = route_for_unit(config, unit, seeds["route"])
    scenario = Scenario(
        name=f"dataset-{unit.key}",
        seed=seeds["world"],
        subject=get_subject(unit.subject),
        duration_s=None,
        route=route,
        sensors=SensorConfig(rgb=config.rgb),
    )
    driver = make_driver(config.driver, np.random.default_rng(seeds["driver"]))
    # the camera renders only the frames kept (the key frames, about 1 in 8): the rest are
    # never looked at, and the ones kept come out pixel for pixel as rendered live
    world = World(scenario, driver=driver, defer_depth=True)
    mhe = MheConfig(rate_hz=scenario.sensors.imu_rate_hz)
    try:
        obs = world.reset(seed=seeds["world"])
        rec = StrideRecorder()
        # online detectors only to stop at the quota (the samples use config.segmentation)
        counters = {s: OnlineMheDetector(mhe) for s in SIDES} if unit.quota else {}
        x_stop = route.x_max - STOP_BEFORE_END_M
        h = world.handles
        while obs.t < config.max_run_s:
            obs = world.step(None)
            x = float(world.data.qpos[h.root_qpos])
            rec.add(obs, x)
            for smp in obs.imu:
                side = smp.sensor.removesuffix("_thigh")
                if side in counters:
                    counters[side].step(smp.t, smp.angle_deg)
            if x >= x_stop or getattr(driver, "done", False):
                break
            found = sum(max(0, len(d.events) - 2) for d in counters.values())
            if unit.quota is not None and found >= unit.quota + 4:
                break
        samples = _unit_samples(config, unit, route, driver, rec, mhe)
        rec.resolve(k for s in samples for k in (s.frame_prev, s.frame_next))
    finally:
        world.close()
    outcome = {
        "fell": bool(getattr(driver, "fell", False)),
        "sim_s": round(float(rec.tick_t[-1]), 3) if rec.tick_t else 0.0,
        "end_x_m": round(float(rec.pelvis_x[-1]), 3) if rec.pelvis_x else 0.0,
        "route_end_x_m": round(float(route.x_max), 3),
    }
    return samples, rec, outcome


def _unit_samples(config: DatasetConfig, unit: Unit, route, driver, rec, mhe) -> list:
    """The unit's samples from its recording: MHEs by ``config.segmentation``, cut by
    :func:`assemble_samples`, the strides into a fall dropped, truncated to the quota (the
    first ones by end time, both sides together)."""
    from exosim.strides import OnlineMheDetector, segment_offline
    from exosim.strides.mhe import find_minima
    from exosim.strides.samples import assemble_samples, route_label_fn

    streams = rec.streams()
    events = {}
    for side in SIDES:
        if config.segmentation == "offline":
            events[side] = segment_offline(streams.thigh_deg[side], mhe)
        elif config.segmentation == "online":
            det = OnlineMheDetector(mhe)
            for ti, ai in zip(streams.t, streams.thigh_deg[side], strict=True):
                det.step(ti, ai)
            events[side] = [e.index for e in det.events]
        else:
            y = streams.true_thigh_deg[side]
            events[side] = find_minima(y, mhe.rate_hz, mhe.min_prominence_deg, mhe.min_stride_s)
    label_fn: Callable = getattr(driver, "stride_label", None) or route_label_fn(
        route, np.array(rec.tick_t), np.array(rec.pelvis_x)
    )
    samples = assemble_samples(
        streams, events, np.array(rec.frame_t), label_fn, subject=unit.subject,
        run=f"{unit.run:02d}", config=mhe,
    )  # fmt: skip
    if getattr(driver, "fell", False) and rec.tick_t:  # the strides into a fall are not gait
        t_fall = rec.tick_t[-1]
        samples = [s for s in samples if s.t_end <= t_fall - FALL_MARGIN_S]
    if unit.quota is not None and len(samples) > unit.quota:
        keep = sorted(samples, key=lambda s: (s.t_end, s.side))[: unit.quota]
        kept = {id(s) for s in keep}
        samples = [s for s in samples if id(s) in kept]
    return samples


def write_unit(root: Path, unit: Unit, samples, rec) -> dict[str, int]:
    """Write the unit under ``root/.partial`` and rename it into place; counts by
    ``"side/terrain"``."""
    from forecaster.data import write_run

    tmp = root / PARTIAL_DIR / unit.key
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    from exosim.strides.samples import frame_name

    used = sorted({k for s in samples for k in (s.frame_prev, s.frame_next)})
    depth = {frame_name(k): rec.depth_mm[k] / 1000.0 for k in used}
    color = {frame_name(k): rec.rgb[k] for k in used if rec.rgb[k] is not None}
    for i, side in enumerate(SIDES):
        rows = [s.record() for s in samples if s.side == side]
        write_run(tmp, side, rows, depth_m=depth if i == 0 else None, color=color or None)
    final = root / unit.relpath
    final.parent.mkdir(parents=True, exist_ok=True)
    os.rename(tmp, final)
    return dict(Counter(f"{s.side}/{s.terrain}" for s in samples))


def run_unit(config: DatasetConfig, unit: Unit, root: str) -> UnitResult:
    """Simulate and write one unit (a worker's job; builds its own World and renderer).
    The run's outcome is written (atomically) before the unit is renamed into place, so a
    finished unit always has it."""
    samples, rec, outcome = simulate_unit(config, unit)
    write_json(Path(root) / RUNS_DIR / f"{unit.key}.json", outcome)
    counts = write_unit(Path(root), unit, samples, rec)
    return UnitResult(unit, counts, sim_s=outcome["sim_s"])


def unit_outcome(root: Path, unit: Unit) -> dict | None:
    """How ``unit``'s run ended (:func:`simulate_unit`), or None when it was not recorded
    (a dataset written before the outcomes were kept)."""
    p = Path(root) / RUNS_DIR / f"{unit.key}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def unit_done(root: Path, unit: Unit) -> bool:
    d = root / unit.relpath
    return all((d / f"meta_{s}.csv").is_file() for s in SIDES)


# --- the job ----------------------------------------------------------------------------------
@dataclass
class ExportReport:
    """A job's outcome: the manifest, and wall-clock figures (not written to any file)."""

    manifest: dict
    results: list[UnitResult]
    wall_s: float

    @property
    def new_strides(self) -> int:
        return sum(r.strides for r in self.results if not r.skipped)

    @property
    def strides_per_s(self) -> float:
        return self.new_strides / self.wall_s if self.wall_s > 0 else math.nan


def export(
    config: DatasetConfig, out: str | Path, *, workers: int = 2, progress: bool = True
) -> ExportReport:
    """Make (or finish) the dataset in ``out``; see the module docstring."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"dataset: --workers must be an integer >= 1, got {workers!r}")
    if config.driver == "gait":
        gait_engine_class()  # fail here, in one line, not in every worker
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(root / PARTIAL_DIR, ignore_errors=True)  # a killed job's leftovers
    units = plan_units(config)
    todo = [u for u in units if not unit_done(root, u)]
    results = [UnitResult(u, skipped=True) for u in units if u not in todo]
    wall0 = time.perf_counter()
    bar = _progress(len(units), len(units) - len(todo), progress)
    try:
        if workers == 1 or len(todo) <= 1:
            for u in todo:
                results.append(run_unit(config, u, str(root)))
                _tick(bar, results[-1])
        else:
            ctx = get_context("spawn")  # fresh processes: one GL context each, no fork state
            with ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx) as ex:
                futs = [ex.submit(run_unit, config, u, str(root)) for u in todo]
                for f in as_completed(futs):
                    results.append(f.result())
                    _tick(bar, results[-1])
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - wall0
    manifest = build_manifest(root, config)
    write_json(root / MANIFEST, manifest)
    shutil.rmtree(root / PARTIAL_DIR, ignore_errors=True)
    return ExportReport(manifest, results, wall)


def _progress(total: int, done: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", desc="dataset", dynamic_ncols=True)


def _tick(bar, result: UnitResult) -> None:
    if bar is not None:
        bar.set_postfix_str(f"{result.unit.key}: {result.strides} strides")
        bar.update(1)


def code_version() -> dict[str, str | None]:
    """exosim's version and the git commit of the source tree (None outside a checkout)."""
    commit = None
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return {"exosim": exosim.__version__, "git_commit": commit}


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def build_manifest(root: Path, config: DatasetConfig) -> dict:
    """The manifest of ``root`` as it is on disk: counts read back from the CSVs."""
    from forecaster.data import read_csv_rows, terrain_label

    units = plan_units(config)
    by_subject: dict[str, dict[str, int]] = {}
    by_terrain: dict[str, dict[str, int]] = {t: {s: 0 for s in SIDES} for t in TERRAIN_LABELS}
    by_unit: dict[str, dict] = {}
    transitions = 0
    for u in units:
        if not unit_done(root, u):
            continue
        per = by_subject.setdefault(u.subject, {s: 0 for s in SIDES})
        uc: dict[str, dict[str, int]] = {}
        for side in SIDES:
            _, rows = read_csv_rows(root / u.relpath / f"meta_{side}.csv")
            labels = [terrain_label(r[2]) for r in rows]
            per[side] += len(rows)
            for lab in labels:
                by_terrain[lab][side] += 1
            transitions += sum(a != b for a, b in zip(labels, labels[1:], strict=False))
            uc[side] = dict(sorted(Counter(labels).items()))
        by_unit[u.relpath] = {"seeds": unit_seeds(config.seed, u), "quota": u.quota, **uc,
                              "run": unit_outcome(root, u)}  # fmt: skip
    for per in by_subject.values():
        per["total"] = sum(per[s] for s in SIDES)
    files = {
        p.relative_to(root).as_posix(): sha256_file(p)
        for p in sorted(root.rglob("*"))
        if p.is_file() and _listed(p.relative_to(root))
    }
    return {
        "format": "TIHK",
        "manifest_version": MANIFEST_VERSION,
        "code_version": code_version(),
        "config": asdict(config),
        "seed": config.seed,
        "complete": all(unit_done(root, u) for u in units),
        "counts": {
            "total": sum(p["total"] for p in by_subject.values()),
            "by_subject": by_subject,
            "by_terrain": by_terrain,
            "transitions": transitions,
            "runs_fell": sorted(k for k, v in by_unit.items() if (v["run"] or {}).get("fell")),
        },
        "units": by_unit,
        "files": files,
    }


def _listed(rel: Path) -> bool:
    """Data files only: not the manifest, not hidden folders (partial units, reader caches)."""
    return rel.as_posix() != MANIFEST and not any(p.startswith(".") for p in rel.parts)
