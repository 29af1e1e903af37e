"""The gait engine's acceptance checks (issue 3) as one batch: ``exosim gait-check``.

The batch (:func:`plan_walks`) is what the issue asks to be walked:

- ``scenarios/route.yaml`` by each of ``subjects`` (default S01..S10);
- ``scenarios/random.yaml`` by each of ``random_subjects`` (default S01, S05, S07) with each
  of ``seeds`` (default 1..20).

Each walk is ``exosim walk SCENARIO --subject ID [--seed N] --json`` (exo transparent), the
same code and the same summary (:func:`exosim.commands.walk.summarise_run`), without the
log and the picture. A worker pins itself to one CPU core, so two workers on two cores give
what ``taskset -c 0`` / ``taskset -c 1`` give.

Checks per route walk (:func:`route_checks`): no fall; at least 4 strides on every
terrain; peak flexion, peak extension and range per terrain within gait.md's bands
(:data:`exosim.gait.templates.THIGH_BANDS`) and its orderings (peak flexion SA > RA > LW >
RD, range SA > LW > SD); residual force mean <= 0.10 and p95 <= 0.25 of body weight;
residual torque p95 <= 0.05 of weight x height; foot penetration <= 0.01 m; stance slip p95
<= 0.02 m; real-time factor >= 10 (the only check that depends on the machine: run it on
otherwise idle cores). Per random walk (:func:`random_checks`): no fall. Reported beside
them, not gated here: the online MHE detector's recall and precision on the route walks,
pooled (issue 5 asks for 0.99 on three subjects).

The random walks' fall rate comes with its Wilson 95 % interval (:func:`wilson_interval`).
It is what a change to the engine has to be judged by: on 60 walks, 8 falls (0.13) has the
interval 0.07-0.24, so 5 or 12 falls are the same engine within the noise, and a variant
that moves the falls to other walks without lowering their number has not been shown to
be better.

Resume: each walk's summary is written to ``OUT/walks/<name>.json`` (atomically) with a
digest of the source tree (the ``exosim`` and ``controllers`` packages and ``models/mjcf``,
less this batch's own code) and of the scenario file. A later run reuses every file whose digest
matches and walks the rest; ``fresh=True`` walks everything again. The same seeds give the
same summaries, the wall-clock figures aside.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from exosim import conventions as cv
from exosim.errors import ConfigError
from exosim.gait.templates import THIGH_BANDS

ROOT = Path(__file__).resolve().parents[2]
ROUTE_SCENARIO = "scenarios/route.yaml"
RANDOM_SCENARIO = "scenarios/random.yaml"
ROUTE_SUBJECTS = tuple(f"S{i:02d}" for i in range(1, 11))
RANDOM_SUBJECTS = ("S01", "S05", "S07")
RANDOM_SEEDS = tuple(range(1, 21))

# issue 3's limits
MIN_STRIDES = 4
RESIDUAL_FORCE_MEAN_BW = 0.10
RESIDUAL_FORCE_P95_BW = 0.25
RESIDUAL_TORQUE_P95_BWH = 0.05
PENETRATION_MAX_M = 0.01
SLIP_P95_M = 0.02
REALTIME_FACTOR_MIN = 10.0
MHE_RECALL_MIN = 0.99  # issue 5, reported only
# gait.md: "peak flexion SA > RA > LW > RD; range SA > LW > SD"
ORDERINGS = (("peak_flexion", ("SA", "RA", "LW", "RD")), ("range", ("SA", "LW", "SD")))
_STAT_NAMES = {"peak_flexion": "peak flexion", "peak_extension": "peak extension",
               "range": "range"}  # fmt: skip
# the source the summaries depend on (resume is keyed on it)
_SOURCE_DIRS = ("exosim", "controllers", "models/mjcf")
_SOURCE_SUFFIXES = (".py", ".xml", ".npz", ".json", ".yaml", ".csv")
# this batch's own code: it reads the summaries, and its edits leave them as they are
_NOT_SOURCE = ("exosim/gait/check.py", "exosim/commands/gait_check.py")


@dataclass(frozen=True)
class Walk:
    """One walk of the batch. ``kind``: ``"route"`` or ``"random"``; ``seed`` None: the
    scenario's own."""

    kind: str
    scenario: str
    subject: str
    seed: int | None = None

    @property
    def name(self) -> str:
        return f"{self.kind}-{self.subject}" + ("" if self.seed is None else f"-s{self.seed}")


@dataclass(frozen=True)
class Check:
    """One check of one walk: ``value`` measured against ``limit`` (as text)."""

    name: str
    ok: bool
    value: float | str | None
    limit: str


def parse_seed_list(text: str) -> list[int]:
    """``"1..20"`` or ``"1,4,9"`` -> list of seeds (integers >= 0)."""
    text = text.strip()
    try:
        if ".." in text:
            a, b = (int(v) for v in text.split("..", 1))
            if b < a:
                raise ConfigError(f"seed range {text!r} runs backwards")
            seeds = list(range(a, b + 1))
        else:
            seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ConfigError(f"seeds: expected a range 1..20 or a list 1,4,9, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"seeds: expected integers >= 0, got {text!r}")
    return seeds


def plan_walks(
    subjects: Sequence[str] = ROUTE_SUBJECTS,
    random_subjects: Sequence[str] = RANDOM_SUBJECTS,
    seeds: Sequence[int] = RANDOM_SEEDS,
    route_scenario: str = ROUTE_SCENARIO,
    random_scenario: str = RANDOM_SCENARIO,
) -> list[Walk]:
    """The batch: route walks first, then the random ones (subject by subject)."""
    from exosim.scenario import resolve_scenario_path

    rp = str(resolve_scenario_path(route_scenario))
    qp = str(resolve_scenario_path(random_scenario))
    walks = [Walk("route", rp, s) for s in subjects]
    walks += [Walk("random", qp, s, int(k)) for s in random_subjects for k in seeds]
    if not walks:
        raise ConfigError("gait-check: nothing to walk (no subjects, or no seeds)")
    names = [w.name for w in walks]
    if len(set(names)) != len(names):
        raise ConfigError("gait-check: a subject or seed is listed twice")
    return walks


# --- the checks ---------------------------------------------------------------------------
def _at_most(name: str, value, limit: float, unit: str = "") -> Check:
    ok = value is not None and math.isfinite(value) and value <= limit
    return Check(name, ok, value, f"<= {limit:g}{unit}")


def route_checks(summary: dict) -> list[Check]:
    """Issue 3's checks of one route walk's ``summary.json`` (see the module docstring)."""
    out = [Check("no fall", not summary["fell"], "fell" if summary["fell"] else "walked", "")]
    for lab in cv.TERRAIN_LABELS:
        n = int(summary["strides"].get(lab, 0))
        out.append(Check(f"{lab} strides", n >= MIN_STRIDES, n, f">= {MIN_STRIDES}"))
    thigh = summary["thigh_deg"]
    for lab in cv.TERRAIN_LABELS:
        st = thigh.get(lab)
        for k, (lo, hi) in zip(_STAT_NAMES, THIGH_BANDS[lab], strict=True):
            v = None if not st else st.get(k)
            ok = v is not None and lo <= v <= hi
            out.append(Check(f"{lab} {_STAT_NAMES[k]}", ok, v, f"{lo:g}..{hi:g} deg"))
    for k, order in ORDERINGS:
        vals = [None if not thigh.get(lab) else thigh[lab].get(k) for lab in order]
        ok = all(v is not None for v in vals) and all(
            a > b for a, b in zip(vals[:-1], vals[1:], strict=True)
        )
        shown = " > ".join("-" if v is None else f"{v:.1f}" for v in vals)
        out.append(Check(f"{_STAT_NAMES[k]} {' > '.join(order)}", ok, shown, "holds"))
    rf, rt = summary["residual_force_bw"], summary["residual_torque_bwh"]
    out += [
        _at_most("residual force mean", rf["mean"], RESIDUAL_FORCE_MEAN_BW, " bw"),
        _at_most("residual force p95", rf["p95"], RESIDUAL_FORCE_P95_BW, " bw"),
        _at_most("residual torque p95", rt["p95"], RESIDUAL_TORQUE_P95_BWH, " bwh"),
        _at_most(
            "foot penetration max", summary["foot_penetration_m_max"], PENETRATION_MAX_M, " m"
        ),  # fmt: skip
        _at_most("stance slip p95", summary["stance_slip_m_p95"], SLIP_P95_M, " m"),
    ]
    rtf = summary.get("realtime_factor")
    ok = rtf is not None and rtf >= REALTIME_FACTOR_MIN
    out.append(Check("real-time factor", ok, rtf, f">= {REALTIME_FACTOR_MIN:g}"))
    return out


def random_checks(summary: dict) -> list[Check]:
    """The random routes' check: no fall."""
    return [Check("no fall", not summary["fell"], "fell" if summary["fell"] else "walked", "")]


def checks_of(walk: Walk, summary: dict) -> list[Check]:
    return route_checks(summary) if walk.kind == "route" else random_checks(summary)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion of ``k`` in ``n`` (scipy's ``binomtest``);
    (0, 1) when nothing was counted."""
    if n <= 0:
        return (0.0, 1.0)
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def pooled_mhe(summaries: Sequence[dict]) -> dict | None:
    """The online MHE detector's recall and precision over several walks' summaries, both
    legs pooled (from the per-side counts of each summary's ``mhe_online``)."""
    n_true = n_det = n_match = 0
    for s in summaries:
        mh = s.get("mhe_online")
        if not mh:
            continue
        for side in mh["per_side"].values():
            n_true += side["n_true"]
            n_det += side["n_detected"]
            n_match += round(side["recall"] * side["n_true"])
    if n_true == 0:
        return None
    return {"recall": n_match / n_true, "precision": n_match / n_det if n_det else 1.0,
            "n_true": n_true, "n_detected": n_det, "n_matched": n_match}  # fmt: skip


def assess(results: Sequence[tuple[Walk, dict]]) -> dict:
    """The whole batch's report (JSON-ready): every walk's checks, each check's count over
    the walks, the random walks' falls with their interval, the pooled MHE detection, and
    ``passed`` (every check of every walk holds)."""
    walks, counts = [], {}
    for w, s in results:
        cks = checks_of(w, s)
        walks.append({"walk": asdict(w), "name": w.name, "passed": all(c.ok for c in cks),
                      "checks": [asdict(c) for c in cks], "summary": s})  # fmt: skip
        for c in cks:
            key = f"{w.kind}: {c.name}"
            n_ok, n = counts.get(key, (0, 0))
            counts[key] = (n_ok + int(c.ok), n + 1)
    rand = [(w, s) for w, s in results if w.kind == "random"]
    falls = [{"subject": w.subject, "seed": w.seed, "distance_m": s["distance_m"],
              "sim_seconds": s["sim_seconds"]} for w, s in rand if s["fell"]]  # fmt: skip
    lo, hi = wilson_interval(len(falls), len(rand))
    route = [s for w, s in results if w.kind == "route"]
    rtf = sorted(s["realtime_factor"] for s in route if s.get("realtime_factor"))
    return {
        "passed": all(w["passed"] for w in walks),
        "checks": {k: {"ok": a, "n": n} for k, (a, n) in counts.items()},
        "random_falls": {
            "n_falls": len(falls),
            "n_walks": len(rand),
            "rate_ci95": [lo, hi],
            "falls": falls,
        },  # fmt: skip
        "route_realtime_factor": {"min": rtf[0], "median": rtf[len(rtf) // 2], "max": rtf[-1]}
        if rtf
        else None,  # fmt: skip
        "mhe_online_route": pooled_mhe(route),
        "walks": walks,
    }


# --- running the batch --------------------------------------------------------------------
def source_digest(*extra: str | Path) -> str:
    """sha256 over the source the walks depend on (``_SOURCE_DIRS``, less this batch's own
    code) and ``extra`` files (the scenario): file names and contents, in a fixed order."""
    h = hashlib.sha256()
    files = []
    for d in _SOURCE_DIRS:
        base = ROOT / d
        if base.is_dir():
            files += [p for p in base.rglob("*") if p.is_file() and "__pycache__" not in p.parts
                      and (d.startswith("models") or p.suffix in _SOURCE_SUFFIXES)
                      and p.relative_to(ROOT).as_posix() not in _NOT_SOURCE]  # fmt: skip
    for p in sorted(files) + [Path(e) for e in extra]:
        h.update(str(p.relative_to(ROOT) if p.is_relative_to(ROOT) else p.name).encode())
        h.update(p.read_bytes())
    return h.hexdigest()


LOG_CHOICES = ("none", "falls", "all")


def walk_summary(walk: Walk, log_dir: str | Path | None = None, logs: str = "none") -> dict:
    """Walk ``walk`` as ``exosim walk --json`` does and return its summary. ``logs``
    ``"all"`` (or ``"falls"``, for a walk that fell) also writes what ``exosim walk --out``
    writes (``log.npz``, ``summary.json``, ``gait.png``) to ``log_dir``."""
    from dataclasses import replace

    from exosim.commands.walk import summarise_run, write_walk
    from exosim.gait.engine import run_walk
    from exosim.scenario import load_scenario
    from exosim.subjects import get_subject

    sc = load_scenario(walk.scenario, seed=walk.seed)
    sc = replace(sc, subject=get_subject(walk.subject))
    seed = sc.seed if walk.seed is None else int(walk.seed)
    run = run_walk(sc, seed=seed)
    summary, arrays = summarise_run(sc, seed, run)
    if log_dir is not None and (logs == "all" or (logs == "falls" and summary["fell"])):
        write_walk(log_dir, sc, summary, arrays)
    return summary


def _stored(path: Path, digest: str) -> dict | None:
    import json

    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return rec["summary"] if rec.get("digest") == digest and "summary" in rec else None


def _pin_worker(cores) -> None:
    """Process-pool initializer: pin this worker to the next free core of ``cores``."""
    if cores is not None:
        os.sched_setaffinity(0, {cores.get()})


def _one(walk: Walk, digest: str, path: str, walk_fn, logs: str, log_dir: str):
    from exosim.io import write_json

    summary = walk_fn(walk) if logs == "none" else walk_fn(walk, log_dir=log_dir, logs=logs)
    write_json(path, {"walk": asdict(walk), "digest": digest, "summary": summary})
    return walk, summary


def run_batch(
    walks: Sequence[Walk],
    out: str | Path,
    *,
    workers: int = 2,
    pin: bool = True,
    fresh: bool = False,
    progress: bool = True,
    logs: str = "none",
    walk_fn: Callable[..., dict] = walk_summary,
) -> list[tuple[Walk, dict]]:
    """Walk what ``out/walks`` does not hold yet (see the module docstring); returns
    ``(walk, summary)`` in the order of ``walks``. ``logs``: keep the logs of the walks
    walked now in ``out/logs/<name>/`` (``"falls"``: of those that fell; ``"all"``; a
    reused walk has none). ``walk_fn`` (a picklable function for ``workers`` > 1) replaces
    the physics, for tests."""
    if not (isinstance(workers, int) and workers >= 1):
        raise ConfigError(f"gait-check: --workers must be an integer >= 1, got {workers!r}")
    if logs not in LOG_CHOICES:
        raise ConfigError(f"gait-check: --logs must be one of {LOG_CHOICES}, got {logs!r}")
    wdir = Path(out) / "walks"
    wdir.mkdir(parents=True, exist_ok=True)
    digests = {s: source_digest(s) for s in {w.scenario for w in walks}}
    done: dict[str, dict] = {}
    if not fresh:
        for w in walks:
            s = _stored(wdir / f"{w.name}.json", digests[w.scenario])
            if s is not None:
                done[w.name] = s
    todo = [w for w in walks if w.name not in done]
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    pin = pin and 0 < min(workers, len(todo)) <= len(cores)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(walks), initial=len(done), unit="walk", desc="gait-check",
                   dynamic_ncols=True)  # fmt: skip

    def finished(w: Walk, s: dict) -> None:
        done[w.name] = s
        if bar is not None:
            bar.set_postfix_str(f"{w.name}: {'fell' if s['fell'] else 'walked'}")
            bar.update(1)

    try:
        args = [(w, digests[w.scenario], str(wdir / f"{w.name}.json"), walk_fn, logs,
                 str(Path(out) / "logs" / w.name)) for w in todo]  # fmt: skip
        if workers == 1 or len(todo) <= 1:
            before = os.sched_getaffinity(0) if pin else None
            try:
                if pin:
                    os.sched_setaffinity(0, {cores[0]})
                for a in args:
                    finished(*_one(*a))
            finally:
                if before is not None:
                    os.sched_setaffinity(0, before)
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed
            from multiprocessing import get_context

            ctx = get_context("spawn")  # fresh processes: one GL context each, no fork state
            n = min(workers, len(todo))
            queue = None
            if pin:
                queue = ctx.Queue()
                for c in cores[:n]:
                    queue.put(c)
            with ProcessPoolExecutor(max_workers=n, mp_context=ctx, initializer=_pin_worker,
                                     initargs=(queue,)) as ex:  # fmt: skip
                futs = [ex.submit(_one, *a) for a in args]
                for f in as_completed(futs):
                    finished(*f.result())
    finally:
        if bar is not None:
            bar.close()
    return [(w, done[w.name]) for w in walks]


def report_markdown(report: dict) -> str:
    """The batch's report as markdown: the checks' counts, the route walks' table, the
    random falls."""
    lines = ["# Gait engine checks (issue 3)", ""]
    lines.append(f"**{'All checks hold.' if report['passed'] else 'Some checks fail.'}**")
    lines += ["", "| check | walks that hold it |", "|---|---|"]
    for k, v in report["checks"].items():
        mark = "" if v["ok"] == v["n"] else " **x**"
        lines.append(f"| {k} | {v['ok']} / {v['n']}{mark} |")
    route = [w for w in report["walks"] if w["walk"]["kind"] == "route"]
    if route:
        lines += ["", "## Route walks", "",
                  "| subject | fell | residual force mean / p95 (bw) | torque p95 (bwh) "
                  "| penetration (mm) | slip p95 (mm) | real-time factor | MHE recall / precision "
                  "| checks failed |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for w in route:
            s = w["summary"]
            rf, rt, mh = s["residual_force_bw"], s["residual_torque_bwh"], s.get("mhe_online")
            failed = ", ".join(c["name"] for c in w["checks"] if not c["ok"]) or "-"
            mhe = f"{mh['recall']:.3f} / {mh['precision']:.3f}" if mh else "-"
            lines.append(
                f"| {w['walk']['subject']} | {s['fell']} | {rf['mean']:.3f} / {rf['p95']:.3f} "
                f"| {rt['p95']:.3f} | {1e3 * s['foot_penetration_m_max']:.1f} "
                f"| {1e3 * s['stance_slip_m_p95']:.1f} | {s['realtime_factor']:.1f} | {mhe} "
                f"| {failed} |"
            )
    rfall = report["random_falls"]
    if rfall["n_walks"]:
        lo, hi = rfall["rate_ci95"]
        lines += ["", "## Random routes", "",
                  f"{rfall['n_falls']} falls in {rfall['n_walks']} walks (rate "
                  f"{rfall['n_falls'] / rfall['n_walks']:.3f}, Wilson 95 % interval "
                  f"{lo:.3f}-{hi:.3f})."]  # fmt: skip
        if rfall["falls"]:
            lines += ["", "| subject | seed | fell after (m) | at (s) |", "|---|---|---|---|"]
            for f in rfall["falls"]:
                lines.append(f"| {f['subject']} | {f['seed']} | {f['distance_m']:.1f} "
                             f"| {f['sim_seconds']:.1f} |")  # fmt: skip
    mh = report.get("mhe_online_route")
    if mh:
        lines += [
            "",
            f"Online MHE detection on the route walks (issue 5 asks for {MHE_RECALL_MIN}): "
            f"recall {mh['recall']:.3f}, precision {mh['precision']:.3f} ({mh['n_matched']} "
            f"of {mh['n_true']} true MHEs).",
        ]
    rtf = report.get("route_realtime_factor")
    if rtf:
        lines += [
            "",
            f"Real-time factor of the route walks: {rtf['min']:.1f}-{rtf['max']:.1f} (median "
            f"{rtf['median']:.1f}); meaningful only on otherwise idle cores.",
        ]
    return "\n".join(lines) + "\n"


def plot_report(report: dict, path: str | Path) -> None:
    """PNG of the batch: the route walks' thigh peaks and ranges per terrain over gait.md's
    bands (one dot per subject), each other limit as measured / limit (<= 1 holds), and the
    random routes' falls per subject with their Wilson 95 % intervals."""
    import matplotlib

    matplotlib.use("Agg")
    from exosim.io import save_figure

    import matplotlib.pyplot as plt
    import numpy as np

    route = [w["summary"] for w in report["walks"] if w["walk"]["kind"] == "route"]
    rand = [w for w in report["walks"] if w["walk"]["kind"] == "random"]
    fig, axes = plt.subplots(
        1, 5, figsize=(19, 3.6), gridspec_kw={"width_ratios": [1, 1, 1, 1.3, 1]}
    )
    labs = cv.TERRAIN_LABELS
    for j, (ax, key) in enumerate(zip(axes[:3], _STAT_NAMES, strict=True)):
        for i, lab in enumerate(labs):
            lo, hi = THIGH_BANDS[lab][j]
            ax.add_patch(plt.Rectangle((i - 0.4, lo), 0.8, hi - lo, color="tab:green", alpha=0.2))
            vals = [s["thigh_deg"][lab][key] for s in route if s["thigh_deg"].get(lab)]
            x = i + np.linspace(-0.25, 0.25, len(vals)) if len(vals) > 1 else [i] * len(vals)
            ok = [lo <= v <= hi for v in vals]
            ax.scatter(x, vals, s=14, c=["k" if o else "tab:red" for o in ok], zorder=3)
        ax.set_xticks(range(len(labs)), labs)
        ax.set_title(f"thigh {_STAT_NAMES[key]}, deg (band green)", fontsize=9)
        ax.autoscale_view()
        ax.grid(alpha=0.3)
    ax = axes[3]
    limits = [
        ("force mean", lambda s: s["residual_force_bw"]["mean"] / RESIDUAL_FORCE_MEAN_BW),
        ("force p95", lambda s: s["residual_force_bw"]["p95"] / RESIDUAL_FORCE_P95_BW),
        ("torque p95", lambda s: s["residual_torque_bwh"]["p95"] / RESIDUAL_TORQUE_P95_BWH),
        ("penetration", lambda s: s["foot_penetration_m_max"] / PENETRATION_MAX_M),
        ("slip p95", lambda s: s["stance_slip_m_p95"] / SLIP_P95_M),
        ("1 / real-time", lambda s: REALTIME_FACTOR_MIN / s["realtime_factor"]),
    ]
    for i, (_name, f) in enumerate(limits):
        vals = [f(s) for s in route]
        x = i + np.linspace(-0.25, 0.25, len(vals)) if len(vals) > 1 else [i] * len(vals)
        ax.scatter(x, vals, s=14, c=["k" if v <= 1 else "tab:red" for v in vals], zorder=3)
    ax.axhline(1.0, color="tab:red", lw=1)
    ax.set_xticks(range(len(limits)), [n for n, _ in limits], fontsize=8, rotation=20)
    ax.set_title("route walks: measured / limit (<= 1 holds)", fontsize=9)
    ax.grid(alpha=0.3)
    ax = axes[4]
    per = {}  # subject -> (falls, walks)
    for w in rand:
        k, n = per.get(w["walk"]["subject"], (0, 0))
        per[w["walk"]["subject"]] = (k + int(w["summary"]["fell"]), n + 1)
    top = 0.1
    for i, (k, n) in enumerate(v for _, v in sorted(per.items())):
        lo, hi = wilson_interval(k, n)
        ax.bar(i, k / n, color="tab:red", alpha=0.6)
        ax.errorbar(i, k / n, yerr=[[k / n - lo], [hi - k / n]], color="k", capsize=4)
        ax.text(i, hi + 0.01, f"{k}/{n}", ha="center", fontsize=8)
        top = max(top, hi + 0.08)
    ax.set_xticks(range(len(per)), sorted(per))
    ax.set_ylim(0, min(1.0, top))
    ax.set_title("random routes: fall rate (95 % interval)", fontsize=9)
    ax.grid(alpha=0.3)
    verdict = "all checks hold" if report["passed"] else "some checks fail"
    fig.suptitle(f"exosim gait-check: {verdict}", fontsize=10, y=1.03)
    save_figure(fig, path)
