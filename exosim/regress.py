"""Regression gate: a short CI set of closed-loop runs against golden values.

The baseline file (``scenarios/ci/baseline.json``) holds, per case (scenario x forecaster x
controller, see :mod:`exosim.sweep`), the golden value of every metric of
:func:`exosim.sweep.flatten_scores` plus ``fell`` and ``sim_s``; the seeds, subjects and
sha256 of the scenario files that produced them; the code version (``exosim.__version__``,
git commit, whether the tree was dirty); and the per-metric :class:`Tolerance` rules.

Tolerances are direction-aware (``better``):

- ``lower`` (errors: tracking/forecast RMSE, phase error, saturation, interaction force):
  a regression when ``new > golden + tol``; an improvement when ``new < golden - tol``;
- ``higher`` (``forecast_pcc``, ``assist_fraction``): the mirror image;
- ``either`` (exo work, peak torque, stride count, fault counts: no side is better): any
  change beyond ``tol`` is a regression (the behaviour changed; accept it with ``--update``);
- ``false`` (``fell``): golden false and new true is always a regression.

``tol = max(abs, rel * |golden|)``. A golden number that became None (e.g. no forecast was
made) is a regression; a None that became a number is new (not a failure). The defaults
(:data:`DEFAULT_TOLERANCES`) are about one to two seed-to-seed standard deviations of a
6 m level walk (seeds 11-14: tracking RMSE sd 0.4 deg, forecast RMSE 0.4 deg, phase 0.5 %,
assist fraction 0.001, peak torque 1.5 N m), so a benign change of numerics rarely trips
the gate while a real change of the controller does (assist fraction of k 30 -> 20 N m/rad:
0.028 -> 0.020). ``--update`` keeps the tolerances already in the file.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import exosim
from exosim.errors import ConfigError
from exosim.io import write_json
from exosim.sweep import Case

from controllers.phase import DEFAULT_ESTIMATOR

CI_DIR = Path(__file__).resolve().parents[1] / "scenarios" / "ci"
DEFAULT_BASELINE = CI_DIR / "baseline.json"
DEFAULT_FORECASTERS = ("oracle", "last-stride")
DEFAULT_CONTROLLERS = ("impedance",)
FORMAT = 1
BETTER = ("lower", "higher", "either", "false")


@dataclass(frozen=True)
class Tolerance:
    """How far a metric may move from its golden value, and which way is worse."""

    better: str
    abs: float = 0.0
    rel: float = 0.0

    def __post_init__(self) -> None:
        if self.better not in BETTER:
            raise ConfigError(f"tolerance: better={self.better!r} is not one of {BETTER}")
        for name in ("abs", "rel"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ConfigError(f"tolerance: {name} must be a number >= 0, got {v!r}")

    def limit(self, golden: float) -> float:
        return max(self.abs, self.rel * abs(golden))


DEFAULT_TOLERANCES: dict[str, Tolerance] = {
    # keyed by metric name (the part after "group."), or a key prefix ending in "*"
    "fell": Tolerance("false"),
    "sim_s": Tolerance("either", abs=0.5),
    "strides": Tolerance("either", abs=1),
    "forecast_rmse_deg": Tolerance("lower", abs=0.75, rel=0.05),
    "forecast_pcc": Tolerance("higher", abs=0.02),
    "tracking_rmse_deg": Tolerance("lower", abs=0.75, rel=0.05),
    "phase_rmse_pct": Tolerance("lower", abs=1.0, rel=0.08),
    "exo_positive_work_j_per_stride": Tolerance("either", abs=0.5, rel=0.2),
    "exo_negative_work_j_per_stride": Tolerance("either", abs=0.5, rel=0.2),
    "assist_fraction": Tolerance("higher", abs=0.003, rel=0.1),
    "human_hip_torque_rms_nm": Tolerance("lower", abs=1.0, rel=0.03),
    "human_hip_torque_rms_change_pct": Tolerance("lower", abs=5.0),
    "interaction_force_rms_n": Tolerance("lower", abs=1.0, rel=0.1),
    "peak_torque_nm": Tolerance("either", abs=2.5, rel=0.1),
    "saturation_fraction": Tolerance("lower", abs=0.02),
    "faults.*": Tolerance("either", abs=2),
}


def tolerance_for(key: str, table: Mapping[str, Tolerance]) -> Tolerance:
    """The rule of ``key`` (``"LW.tracking_rmse_deg"``): exact key, metric name, prefix."""
    if key in table:
        return table[key]
    name = key.split(".", 1)[1] if "." in key and not key.startswith("faults.") else key
    if name in table:
        return table[name]
    for pat, tol in table.items():
        if pat.endswith("*") and key.startswith(pat[:-1]):
            return tol
    raise ConfigError(f"regress: no tolerance for metric {key!r}; add it to the baseline file")


# --- comparing -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Change:
    """One metric of one case that differs from its golden value."""

    case: str
    metric: str
    golden: Any
    new: Any
    status: str  # "regressed" | "improved" | "within" | "new" | "missing"
    limit: float | None = None

    @property
    def failing(self) -> bool:
        return self.status in ("regressed", "missing")


def compare_value(golden: Any, new: Any, tol: Tolerance) -> tuple[str, float | None] | None:
    """(status, tol) of one metric, or None when it did not change at all."""
    g_none = golden is None or (isinstance(golden, float) and math.isnan(golden))
    n_none = new is None or (isinstance(new, float) and math.isnan(new))
    if g_none and n_none:
        return None
    if tol.better == "false":
        if bool(golden) == bool(new):
            return None
        return ("regressed" if new else "improved"), None
    if g_none:
        return "new", None
    if n_none:
        return "regressed", None
    golden, new = float(golden), float(new)
    if new == golden:
        return None
    lim = tol.limit(golden)
    d = new - golden
    if abs(d) <= lim:
        return "within", lim
    if tol.better == "either":
        return "regressed", lim
    worse = d > 0 if tol.better == "lower" else d < 0
    return ("regressed" if worse else "improved"), lim


def compare_case(
    case: str, golden: Mapping[str, Any], new: Mapping[str, Any], table: Mapping[str, Tolerance]
) -> list[Change]:
    """Every metric of one case that changed (keys of either side; missing ones as None)."""
    out = []
    for key in sorted(set(golden) | set(new), key=_metric_order):
        g, n = golden.get(key), new.get(key)
        if key.startswith("faults."):  # an absent fault counter is a zero count
            g, n = g or 0, n or 0
        got = compare_value(g, n, tolerance_for(key, table))
        if got is not None:
            out.append(Change(case, key, g, n, got[0], got[1]))
    return out


def _metric_order(key: str) -> tuple:
    from exosim.sweep import GROUPS

    head = key.split(".", 1)[0]
    return (GROUPS.index(head) if head in GROUPS else -1 if "." not in key else 99, key)


# --- the baseline file -----------------------------------------------------------------------
METRIC_SKIP = frozenset(("case", "scenario", "scenario_file", "scenario_sha256", "subject",
                         "seed", "forecaster", "controller", "phase_estimator", "impedance_k",
                         "impedance_b", "checkpoint"))  # fmt: skip


def metrics_of(row: Mapping[str, Any]) -> dict[str, Any]:
    """The comparable values of a results row (identity columns dropped)."""
    return {k: v for k, v in row.items() if k not in METRIC_SKIP}


def code_version() -> dict[str, Any]:
    """exosim's version, the git commit of the tree and whether it had local changes."""
    root = Path(__file__).resolve().parents[1]

    def git(*a):
        try:
            r = subprocess.run(["git", *a], cwd=root, capture_output=True, text=True,
                               timeout=10, check=True)  # fmt: skip
            return r.stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return None

    commit = git("rev-parse", "HEAD")
    dirty = git("status", "--porcelain", "--untracked-files=no")
    return {"exosim": exosim.__version__, "git_commit": commit,
            "git_dirty": None if dirty is None else bool(dirty)}  # fmt: skip


@dataclass
class Baseline:
    """The golden file in memory: cases (id -> entry) and tolerance rules."""

    cases: dict[str, dict[str, Any]]
    tolerances: dict[str, Tolerance]
    meta: dict[str, Any]

    @classmethod
    def load(cls, path: str | Path) -> Baseline:
        p = Path(path)
        try:
            d = json.loads(p.read_text())
        except FileNotFoundError:
            raise ConfigError(
                f"{p}: no baseline file; make one with exosim regress --update"
            ) from None
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{p}: cannot read the baseline: {exc}") from None
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            got = d.get("format") if isinstance(d, dict) else d
            raise ConfigError(
                f"{p}: format {got!r} is not {FORMAT}; regenerate with exosim regress --update"
            )
        try:
            tols = {k: Tolerance(**v) for k, v in d.get("tolerances", {}).items()}
        except TypeError as exc:
            raise ConfigError(f"{p}: tolerances: {exc}") from None
        meta = {k: v for k, v in d.items() if k not in ("cases", "tolerances")}
        return cls(dict(d.get("cases", {})), tols, meta)

    def case_list(self) -> list[Case]:
        return [case_from_entry(e) for e in self.cases.values()]

    def write(self, path: str | Path) -> None:
        """Atomically (a temporary file renamed over the old one)."""
        d = {"format": FORMAT, **{k: v for k, v in self.meta.items() if k != "format"}}
        d["tolerances"] = {k: asdict(v) for k, v in self.tolerances.items()}
        d["cases"] = self.cases
        write_json(path, d)


def entry_from_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A baseline case entry from a results row (identity + golden metrics)."""
    keys = ("scenario_file", "scenario_sha256", "subject", "seed", "forecaster", "controller",
            "phase_estimator", "impedance_k", "impedance_b")  # fmt: skip
    e = {k: row[k] for k in keys}
    e["metrics"] = metrics_of(row)
    return e


def case_from_entry(e: Mapping[str, Any]) -> Case:
    return Case(scenario=e["scenario_file"], subject=e["subject"], seed=e["seed"],
                forecaster=e["forecaster"], controller=e["controller"],
                phase_estimator=e.get("phase_estimator", DEFAULT_ESTIMATOR),
                impedance_k=e.get("impedance_k"), impedance_b=e.get("impedance_b"))  # fmt: skip


def ci_scenarios(directory: str | Path = CI_DIR) -> list[str]:
    """The CI set: every ``*.yaml`` in ``directory``, sorted, as paths relative to the repo."""
    d = Path(directory)
    files = sorted(d.glob("*.yaml"))
    if not files:
        raise ConfigError(f"{d}: no scenario files (*.yaml) for the CI set")
    return [_portable(f) for f in files]


def _portable(path: str | Path) -> str:
    """A path relative to the repository root when it is inside it (the baseline's form)."""
    p = Path(path).resolve()
    root = CI_DIR.parents[1]
    try:
        return str(p.relative_to(root))
    except ValueError:
        return str(p)


def resolve_case_path(path: str) -> str:
    """A baseline's scenario path as a file to open (repo-relative paths from the root)."""
    p = Path(path)
    if not p.is_absolute() and not p.exists() and (CI_DIR.parents[1] / p).exists():
        return str(CI_DIR.parents[1] / p)
    return path


def machine() -> dict[str, str]:
    from exosim.commands.bench import cpu_name

    return {"cpu": cpu_name(), "python": platform.python_version(), "os": platform.platform()}


def new_baseline(rows: Sequence[Mapping[str, Any]], old: Baseline | None, merge: bool) -> Baseline:
    """The baseline of ``rows`` (keeping ``old``'s tolerances; ``merge``: and its other cases)."""
    tols = dict(DEFAULT_TOLERANCES)
    if old is not None:
        tols.update(old.tolerances)
    cases = dict(old.cases) if (old is not None and merge) else {}
    for r in rows:
        cases[r["case"]] = entry_from_row(r)
    meta = {
        "created_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "code": code_version(),
        "machine": machine(),
        "note": "golden values of exosim regress; regenerate with exosim regress --update",
    }
    return Baseline(cases, tols, meta)


def check_rows(
    baseline: Baseline, rows: Sequence[Mapping[str, Any]]
) -> tuple[list[Change], list[str]]:
    """(changes, problems) of ``rows`` against the baseline; problems are failures too."""
    changes, problems = [], []
    for r in rows:
        entry = baseline.cases.get(r["case"])
        if entry is None:
            problems.append(f"{r['case']}: no golden values (run exosim regress --update)")
            continue
        if entry.get("scenario_sha256") != r["scenario_sha256"]:
            problems.append(f"{r['case']}: scenario file {r['scenario_file']} changed since the "
                            "baseline (sha256 differs); run exosim regress --update")  # fmt: skip
        changes += compare_case(r["case"], entry["metrics"], metrics_of(r), baseline.tolerances)
    return changes, problems


def format_value(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
