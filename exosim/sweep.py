"""Sweeps: many closed-loop runs (subjects x scenarios x seeds x forecasters x controllers).

A :class:`Case` is one scored run; cases that share (scenario, subject, seed, phase
estimator) form one :class:`Unit`, the piece of work a worker does: it walks the zero-torque
baseline once (the reference of ``human_hip_torque_rms_change_pct``) and then each of the
unit's configurations. Each case gives one row of flat, deterministic values
(:func:`flatten_scores`): the same cases give the same table whichever backend ran them,
since every run is a pure function of its seed. Wall-clock figures never go in the table.

Backends (:func:`run_cases`): ``serial`` (this process), ``process`` (a spawn-context
process pool, the default) and ``ray`` (``pip install 'exosim[ray]'``; a local cluster of
``workers`` CPUs unless ``ray_address`` names one).

    >>> from exosim.sweep import Case, run_cases  # doctest: +SKIP
    >>> rows = run_cases([Case("scenarios/ci/level_short.yaml", "S02", None, "oracle")])
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from exosim import conventions as cv
from exosim.errors import ConfigError

from controllers.phase import DEFAULT_ESTIMATOR

BACKENDS = ("process", "ray", "serial")
ZERO = "zero"
GROUPS = ("overall", *cv.TERRAIN_LABELS, "transitions")
# Identity columns of a results row, in table order (then outcome, then metrics).
ID_COLUMNS = (
    "case",
    "scenario",
    "scenario_file",
    "scenario_sha256",
    "subject",
    "seed",
    "forecaster",
    "controller",
    "phase_estimator",
    "impedance_k",
    "impedance_b",
)
OUTCOME_COLUMNS = ("fell", "sim_s")


@dataclass(frozen=True)
class Case:
    """One closed-loop run to score.

    ``scenario``: a YAML path or a shipped name (``"route"``); ``subject``/``seed`` None: the
    scenario's own. ``impedance_k`` (N m/rad) / ``impedance_b`` (N m s/rad): constant gains
    replacing the impedance controller's defaults (None: the defaults).
    """

    scenario: str
    subject: str | None = None
    seed: int | None = None
    forecaster: str = "oracle"
    controller: str = "impedance"
    checkpoint: str | None = None
    phase_estimator: str = DEFAULT_ESTIMATOR
    impedance_k: float | None = None
    impedance_b: float | None = None

    def unit_key(self) -> tuple:
        return (self.scenario, self.subject, self.seed, self.phase_estimator)

    def config_key(self) -> tuple:
        return (self.forecaster, self.controller, self.checkpoint, self.impedance_k,
                self.impedance_b)  # fmt: skip


@dataclass(frozen=True)
class Unit:
    """The cases of one (scenario, subject, seed, phase estimator): one zero-torque walk."""

    cases: tuple[Case, ...]
    save_dir: str | None = None  # write each case's scores.json + loop.npz under it

    @property
    def scenario(self) -> str:
        return self.cases[0].scenario


def expand(
    scenarios: Sequence[str],
    subjects: Sequence[str | None] = (None,),
    seeds: Sequence[int | None] = (None,),
    forecasters: Sequence[str] = ("oracle",),
    controllers: Sequence[str] = ("impedance",),
    **common: Any,
) -> list[Case]:
    """Every combination, scenario-major (the table's row order)."""
    return [
        Case(sc, su, se, f, c, **common)
        for sc in scenarios
        for su in subjects
        for se in seeds
        for f in forecasters
        for c in controllers
    ]


def group_units(cases: Iterable[Case], save_dir: str | None = None) -> list[Unit]:
    """Cases grouped by :meth:`Case.unit_key`, first appearance first; duplicates rejected."""
    groups: dict[tuple, list[Case]] = {}
    seen = set()
    for c in cases:
        if c in seen:
            raise ConfigError(f"sweep: case listed twice: {c}")
        seen.add(c)
        groups.setdefault(c.unit_key(), []).append(c)
    return [Unit(tuple(v), save_dir) for v in groups.values()]


# --- one unit (runs in a worker) ---------------------------------------------------------------
def sha256_file(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def flatten_scores(scores: dict) -> dict[str, Any]:
    """``exosim.scoring.score`` output as ``{"group.metric": value}`` (plus ``faults.*``).

    Groups: ``overall``, each terrain label, ``transitions``; a group without strides gives
    only ``group.strides = 0``. Fault counts become ``faults.<kind>`` (ints).
    """
    out: dict[str, Any] = {}
    groups = [("overall", scores["overall"])]
    groups += [(lab, scores["terrain"].get(lab, {"strides": 0})) for lab in cv.TERRAIN_LABELS]
    groups += [("transitions", scores["transitions"])]
    for name, g in groups:
        for k, v in g.items():
            if k == "faults_handled":
                out.update({f"faults.{f}": int(n) for f, n in sorted(v.items())})
            else:
                out[f"{name}.{k}"] = v
    return out


def loop_config(case: Case):
    """The :class:`exosim.loop.LoopConfig` of a case (impedance gains overridden if asked)."""
    from dataclasses import replace

    from exosim.loop import LoopConfig

    from controllers.impedance import ImpedanceConfig, PhaseSchedule

    imp = ImpedanceConfig()
    if case.impedance_k is not None:
        imp = replace(imp, k=PhaseSchedule.constant(case.impedance_k))
    if case.impedance_b is not None:
        imp = replace(imp, b=PhaseSchedule.constant(case.impedance_b))
    return LoopConfig(forecaster=case.forecaster, checkpoint=case.checkpoint,
                      controller=case.controller, phase_estimator=case.phase_estimator,
                      impedance=imp)  # fmt: skip


def case_id(scenario_name: str, subject: str, seed: int, case: Case) -> str:
    """``name/subject/seedN/forecaster/controller[/k=..][/b=..]``: a row's stable key."""
    parts = [scenario_name, subject, f"seed{seed}", case.forecaster, case.controller]
    if case.checkpoint:
        parts.append(f"ckpt={Path(case.checkpoint).name}")
    if case.impedance_k is not None:
        parts.append(f"k={case.impedance_k:g}")
    if case.impedance_b is not None:
        parts.append(f"b={case.impedance_b:g}")
    if case.phase_estimator != DEFAULT_ESTIMATOR:
        parts.append(f"phase={case.phase_estimator}")
    return "/".join(parts)


def run_unit(unit: Unit) -> list[dict[str, Any]]:
    """Walk the unit's zero-torque baseline and every case; one row per case, in order.

    Each row: the identity columns, ``fell``, ``sim_s``, the flattened scores and
    ``wall_s`` (the only non-deterministic value; the table drops it).
    """
    from dataclasses import replace

    from exosim.commands.run import run_scored
    from exosim.scenario import load_scenario, resolve_scenario_path
    from exosim.subjects import get_subject

    first = unit.cases[0]
    path = resolve_scenario_path(first.scenario)
    sc = load_scenario(first.scenario)
    if first.subject:
        sc = replace(sc, subject=get_subject(first.subject))
    seed = sc.seed if first.seed is None else first.seed
    digest = sha256_file(path)
    t0 = time.perf_counter()
    zero_case = next((c for c in unit.cases if c.controller == ZERO), None)
    zero_cfg = loop_config(zero_case or replace(first, controller=ZERO))
    baseline, zero_scores = run_scored(sc, zero_cfg, seed)
    zero_wall = time.perf_counter() - t0
    rows = []
    for case in unit.cases:
        t1 = time.perf_counter()
        if case.controller == ZERO:
            result, scores = baseline, zero_scores
            wall = zero_wall
        else:
            result, scores = run_scored(sc, loop_config(case), seed, baseline)
            wall = time.perf_counter() - t1
        cid = case_id(sc.name, sc.subject.id, seed, case)
        fell = bool(result.fell or baseline.fell)
        row = {
            "case": cid,
            "scenario": sc.name,
            "scenario_file": str(first.scenario),
            "scenario_sha256": digest,
            "subject": sc.subject.id,
            "seed": int(seed),
            "forecaster": case.forecaster,
            "controller": case.controller,
            "phase_estimator": case.phase_estimator,
            "impedance_k": case.impedance_k,
            "impedance_b": case.impedance_b,
            "fell": fell,
            "sim_s": round(float(result.sim_s), 6),
            **flatten_scores(scores),
            "wall_s": wall,
        }
        rows.append(row)
        if unit.save_dir is not None:
            _save_run(Path(unit.save_dir) / cid.replace("/", "__"), row, scores, result)
    return rows


def _save_run(d: Path, row: dict, scores: dict, result) -> None:
    """The files ``exosim run --out`` writes: scores.json and loop.npz."""
    from exosim.io import write_json, write_npz
    from exosim.report import run_arrays

    keys = ("scenario", "subject", "seed", "forecaster", "controller", "fell")
    write_json(d / "scores.json", {**{k: row[k] for k in keys}, **scores})
    write_npz(d / "loop.npz", **run_arrays(result))


# --- backends ----------------------------------------------------------------------------------
@dataclass
class SweepResult:
    """Rows in case order; ``wall_s``: the whole sweep's wall time (not in any row)."""

    rows: list[dict[str, Any]]
    wall_s: float
    backend: str
    workers: int
    run_wall_s: list[float] = field(default_factory=list)


def run_cases(
    cases: Sequence[Case],
    *,
    backend: str = "process",
    workers: int = 2,
    ray_address: str | None = None,
    save_dir: str | Path | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Run every case; rows come back in the order of ``cases`` whatever finishes first.

    ``progress(done_units, total_units)`` is called as units finish.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"sweep: backend {backend!r} is not one of {BACKENDS}")
    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"sweep: workers must be an integer >= 1, got {workers!r}")
    if not cases:
        raise ConfigError("sweep: no cases to run")
    units = group_units(cases, None if save_dir is None else str(save_dir))
    t0 = time.perf_counter()
    if backend == "serial" or (backend == "process" and (workers == 1 or len(units) == 1)):
        results = _serial(units, progress)
    elif backend == "process":
        results = _process_pool(units, workers, progress)
    else:
        results = _ray(units, workers, ray_address, progress)
    wall = time.perf_counter() - t0
    by_case = {}
    for unit, rows in zip(units, results, strict=True):
        by_case.update(zip(unit.cases, rows, strict=True))
    rows = [by_case[c] for c in cases]
    return SweepResult(rows, wall, backend, workers, [r.pop("wall_s") for r in rows])


def _serial(units, progress):
    out = []
    for i, u in enumerate(units):
        out.append(run_unit(u))
        if progress is not None:
            progress(i + 1, len(units))
    return out


def _process_pool(units, workers, progress):
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from multiprocessing import get_context

    ctx = get_context("spawn")  # fresh processes: one GL context each, no forked state
    out: list = [None] * len(units)
    with ProcessPoolExecutor(max_workers=min(workers, len(units)), mp_context=ctx) as ex:
        futs = {ex.submit(run_unit, u): i for i, u in enumerate(units)}
        for n, f in enumerate(as_completed(futs), 1):
            out[futs[f]] = f.result()
            if progress is not None:
                progress(n, len(units))
    return out


def _ray(units, workers, address, progress):
    try:
        import ray
    except ImportError:
        raise ConfigError(
            "sweep: --backend ray needs Ray: pip install 'exosim[ray]' (ray>=2.9)"
        ) from None
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:  # a local cluster of its own, stopped again below
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_unit)
        refs = [remote.remote(u) for u in units]
        index = {r: i for i, r in enumerate(refs)}
        out: list = [None] * len(units)
        pending, done_n = list(refs), 0
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for r in ready:
                out[index[r]] = ray.get(r)
                done_n += 1
                if progress is not None:
                    progress(done_n, len(units))
        return out
    finally:
        if started:
            ray.shutdown()


# --- the table ---------------------------------------------------------------------------------
def table_columns(rows: Sequence[dict]) -> list[str]:
    """Identity, outcome, then metric columns (group order, then metric name), then faults."""
    keys = {k for r in rows for k in r}
    metric = sorted(
        (k for k in keys if "." in k and not k.startswith("faults.")),
        key=lambda k: (GROUPS.index(k.split(".", 1)[0]), k.split(".", 1)[1]),
    )
    faults = sorted(k for k in keys if k.startswith("faults."))
    return [*ID_COLUMNS, *OUTCOME_COLUMNS, *metric, *faults]


def format_value(v: Any) -> str:
    """A cell: empty for None/NaN, ``repr`` for floats (round-trips exactly)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_csv(path: str | Path, rows: Sequence[dict]) -> list[str]:
    """The results table as CSV, atomically; returns its columns."""
    import csv
    import io

    from exosim.io import write_text

    cols = table_columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([format_value(r.get(c)) for c in cols])
    write_text(path, buf.getvalue())
    return cols


def read_csv(path: str | Path) -> list[dict[str, str]]:
    """The table back, as strings (empty cells as ``""``)."""
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def case_dict(case: Case) -> dict[str, Any]:
    return asdict(case)
