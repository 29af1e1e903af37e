"""``exosim regress``: the CI set of closed-loop runs against golden values.

``exosim regress [SCENARIO...] [--baseline FILE] [--update]`` runs the cases of the baseline
file (default ``scenarios/ci/baseline.json``: every ``scenarios/ci/*.yaml`` with the
oracle and last-stride forecasters driving the impedance controller, each against a
zero-torque walk of the same seed), compares every metric with its golden value and
tolerance (:mod:`exosim.regress`), prints what changed and exits 1 on any regression
(naming the case and metric), else 0. ``--update`` runs the set and rewrites the baseline
atomically (only the named scenarios' cases when some are named); tolerances already in the
file are kept. ``--impedance-k`` / ``--impedance-b`` run the same cases with other constant
impedance gains (a what-if against the same golden values; refused with ``--update``).

    exosim regress                      # the gate (.ci/run); about a minute on 2 cores
    exosim regress --impedance-k 10     # a weaker controller: exits 1, names the metrics
    exosim regress --update             # accept the current behaviour as golden
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from exosim.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("regress", help="CI set of closed-loop runs against golden values",
                       description=__doc__.split("\n\n")[1])  # fmt: skip
    p.add_argument("scenarios", nargs="*", help="scenario files (default: scenarios/ci/*.yaml)")
    p.add_argument(
        "--baseline", default=None, help="golden file (default scenarios/ci/baseline.json)"
    )
    p.add_argument("--update", action="store_true", help="rewrite the baseline from this run")
    p.add_argument("--forecasters", default=None,
                   help="with --update: comma list (default oracle,last-stride)")  # fmt: skip
    p.add_argument(
        "--controllers", default=None, help="with --update: comma list (default impedance)"
    )
    p.add_argument("--impedance-k", type=float, default=None, help="constant K, N m/rad (what-if)")
    p.add_argument(
        "--impedance-b", type=float, default=None, help="constant B, N m s/rad (what-if)"
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--all", action="store_true", help="also list changes within tolerance")
    p.set_defaults(func=run)


def _csv(s: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    if s is None:
        return default
    out = tuple(x.strip() for x in s.split(",") if x.strip())
    if not out:
        raise ConfigError(f"expected a comma list, got {s!r}")
    return out


def _same_file(a: str, b: str) -> bool:
    from exosim.regress import resolve_case_path
    from exosim.scenario import resolve_scenario_path

    pa = resolve_scenario_path(resolve_case_path(a))
    pb = resolve_scenario_path(resolve_case_path(b))
    try:
        return pa.resolve() == pb.resolve()
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    from exosim import regress as rg
    from exosim.sweep import expand, run_cases

    path = Path(args.baseline) if args.baseline else rg.DEFAULT_BASELINE
    override = {k: v for k, v in (("impedance_k", args.impedance_k),
                                  ("impedance_b", args.impedance_b)) if v is not None}  # fmt: skip
    problems: list[str] = []
    if args.update:
        if override:
            raise ConfigError("--update with --impedance-k/-b would record a modified "
                              "controller as golden; drop one of them")  # fmt: skip
        scenarios = [rg._portable(s) if Path(s).exists() else s for s in args.scenarios]
        scenarios = scenarios or rg.ci_scenarios()
        cases = expand(scenarios, forecasters=_csv(args.forecasters, rg.DEFAULT_FORECASTERS),
                       controllers=_csv(args.controllers, rg.DEFAULT_CONTROLLERS))  # fmt: skip
        old = rg.Baseline.load(path) if path.exists() else None
    else:
        base = rg.Baseline.load(path)
        cases = base.case_list()
        if args.scenarios:
            cases = [c for c in cases if any(_same_file(c.scenario, s) for s in args.scenarios)]
            for s in args.scenarios:
                if not any(_same_file(c.scenario, s) for c in base.case_list()):
                    problems.append(f"{s}: no golden values in {path} (run --update {s})")
        elif path.resolve() == rg.DEFAULT_BASELINE.resolve():
            for s in rg.ci_scenarios():
                if not any(_same_file(c.scenario, s) for c in cases):
                    problems.append(f"{s}: in the CI set but not in {path} (run --update)")
        if not cases:
            for p in problems:
                print(f"regress: {p}", file=sys.stderr)
            return 1
    ids = None
    if override:  # same cases, other gains; rows keep the golden case ids
        ids = cases
        cases = [replace(c, **override) for c in cases]
    runnable = [replace(c, scenario=rg.resolve_case_path(c.scenario)) for c in cases]
    result = run_cases(runnable, backend="process", workers=args.workers,
                       progress=_progress(len({c.unit_key() for c in runnable})))  # fmt: skip
    rows = result.rows
    for r, c in zip(rows, cases, strict=True):
        r["scenario_file"] = c.scenario  # the portable form the baseline stores
    if ids is not None:
        from exosim.sweep import case_id

        for r, c in zip(rows, ids, strict=True):
            r["case"] = case_id(r["scenario"], r["subject"], r["seed"], c)
    if args.update:
        nb = rg.new_baseline(rows, old, merge=bool(args.scenarios))
        nb.write(path)
        print(f"regress: wrote {len(rows)} cases to {path} ({result.wall_s:.0f} s wall)")
        return 0
    changes, more = rg.check_rows(base, rows)
    problems += more
    _print(changes, problems, rows, args.all, result.wall_s, override)
    failing = [c for c in changes if c.failing]
    return 1 if failing or problems else 0


def _progress(total: int):
    def show(done: int, n: int) -> None:
        print(f"regress: {done}/{n} scenario runs done", file=sys.stderr, flush=True)

    return show


def _print(changes, problems, rows, show_all, wall_s, override) -> None:
    from exosim.regress import format_value

    from rich.console import Console
    from rich.table import Table

    console = Console(width=160)
    shown = [c for c in changes if show_all or c.status != "within"]
    n_within = sum(c.status == "within" for c in changes)
    if shown:
        t = Table(title="exosim regress: metrics that changed")
        for col in ("case", "metric", "golden", "new", "change", "tolerance", "status"):
            t.add_column(col, justify="right" if col in ("golden", "new", "change") else "left")
        style = {"regressed": "bold red", "missing": "bold red", "improved": "green"}
        for c in shown:
            change = ""
            if isinstance(c.golden, int | float) and isinstance(c.new, int | float):
                d = float(c.new) - float(c.golden)
                change = f"{d:+.3g}" + (f" ({100 * d / abs(c.golden):+.0f}%)" if c.golden else "")
            tol = "" if c.limit is None else f"{c.limit:.3g}"
            t.add_row(c.case, c.metric, format_value(c.golden), format_value(c.new), change, tol,
                      f"[{style.get(c.status, '')}]{c.status.upper()}[/]" if c.status in style
                      else c.status)  # fmt: skip
        console.print(t)
    for p in problems:
        console.print(f"[bold red]PROBLEM[/] {p}")
    failing = [c for c in changes if c.failing]
    improved = [c for c in changes if c.status == "improved"]
    what = f" with {override}" if override else ""
    head = f"regress: {len(rows)} cases{what}, {wall_s:.0f} s wall"
    if failing or problems:
        from collections import Counter

        per = Counter(c.metric.split(".", 1)[-1] if not c.metric.startswith("faults.")
                      else c.metric for c in failing)  # fmt: skip
        names = ", ".join(f"{m} ({n})" for m, n in sorted(per.items()))
        n_cases = len({c.case for c in failing})
        console.print(f"{head}: [bold red]FAIL[/]: {len(failing)} regressed metric(s) in "
                      f"{n_cases} case(s): {names}"
                      + (f"; {len(problems)} problem(s)" if problems else ""))  # fmt: skip
    else:
        extra = (
            f"; {len(improved)} improved beyond tolerance (consider --update)" if improved else ""
        )
        console.print(f"{head}: [bold green]OK[/] ({n_within} within tolerance{extra})")
