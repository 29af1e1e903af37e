"""``exosim sweep``: closed-loop runs over subjects x scenarios x seeds x forecasters x controllers.

Every combination is one row of ``--out``/results.csv (identity columns, ``fell``,
``sim_s`` and every score as ``group.metric``; :mod:`exosim.sweep`); ``report.md`` and
``rmse_box.png`` summarise it per method and terrain; ``sweep.json`` records the cases, the
backend, the code version and the wall time (which the table never holds, so the same
cases give the same table whichever backend ran them). ``--backend process`` (default) is a
local spawn-context pool of ``--workers``; ``--backend ray`` runs the same work as Ray tasks
(``pip install 'exosim[ray]'``): on a local cluster the command starts itself with
``--workers`` CPUs, or on the cluster at ``--ray-address``. ``--save-runs`` also writes each
run's scores.json + loop.npz under ``--out``/runs/ for ``exosim report``.

    exosim sweep --subjects S01..S03 --forecasters oracle,last-stride --out runs/sweep
    exosim sweep --subjects S01..S03 --forecasters oracle,last-stride --backend ray
    exosim sweep --scenarios scenarios/ci/ramp_up_short.yaml,scenarios/ci/level_short.yaml \\
        --controllers impedance,spline,zero --seeds 1,2
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from exosim.commands.run import PHASE_ESTIMATORS

DEFAULT_SCENARIO = "scenarios/ci/level_short.yaml"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="closed-loop runs over subjects x scenarios x forecasters x controllers",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("--scenarios", default=DEFAULT_SCENARIO, help="comma list of YAML files")
    p.add_argument("--subjects", default=None, help="S01..S03 or S01,S04 (default: scenario's)")
    p.add_argument("--seeds", default=None, help="comma list (default: each scenario's seed)")
    p.add_argument("--forecasters", default="oracle", help="comma list (default oracle)")
    p.add_argument("--controllers", default="impedance", help="impedance,spline,zero")
    p.add_argument("--checkpoint", default=None, help="checkpoint of a learned forecaster")
    p.add_argument(
        "--phase",
        default="aligned",
        choices=PHASE_ESTIMATORS,
        help="phase estimator (default aligned)",
    )
    p.add_argument("--backend", default="process", choices=("process", "ray", "serial"))
    p.add_argument("--workers", type=int, default=2, help="processes / Ray CPUs (default 2)")
    p.add_argument("--ray-address", default=None, help="an existing Ray cluster (ray://...)")
    p.add_argument("--out", default="runs/sweep", help="output folder (default runs/sweep)")
    p.add_argument("--save-runs", action="store_true", help="also write each run's folder")
    p.set_defaults(func=run)


def _list(text: str, what: str) -> list[str]:
    from exosim.errors import ConfigError

    out = [t.strip() for t in text.split(",") if t.strip()]
    if not out:
        raise ConfigError(f"--{what}: expected a comma list, got {text!r}")
    return out


def run(args: argparse.Namespace) -> int:
    from exosim import sweep as sw
    from exosim.errors import ConfigError
    from exosim.io import write_json
    from exosim.regress import code_version, machine
    from exosim.report import sweep_report
    from exosim.scenario import load_scenario
    from exosim.subjects import parse_subject_list

    scenarios = _list(args.scenarios, "scenarios")
    for s in scenarios:
        load_scenario(s)  # a bad file fails here, in one line, not in a worker
    subjects = parse_subject_list(args.subjects) if args.subjects else [None]
    seeds: list[int | None] = [None]
    if args.seeds:
        try:
            seeds = [int(s) for s in _list(args.seeds, "seeds")]
        except ValueError:
            raise ConfigError(f"--seeds: expected integers, got {args.seeds!r}") from None
    cases = sw.expand(
        scenarios,
        subjects,
        seeds,
        _list(args.forecasters, "forecasters"),
        _list(args.controllers, "controllers"),
        checkpoint=args.checkpoint,
        phase_estimator=args.phase,
    )
    for c in cases:
        sw.loop_config(c)  # a bad controller / estimator name fails here
    out = Path(args.out)
    n_units = len(sw.group_units(cases))
    print(f"sweep: {len(cases)} runs in {n_units} units, backend {args.backend}, "
          f"{args.workers} workers", file=sys.stderr)  # fmt: skip

    def progress(done: int, total: int) -> None:
        print(f"sweep: {done}/{total} units done", file=sys.stderr, flush=True)

    res = sw.run_cases(cases, backend=args.backend, workers=args.workers,
                       ray_address=args.ray_address, progress=progress,
                       save_dir=out / "runs" if args.save_runs else None)  # fmt: skip
    sw.write_csv(out / "results.csv", res.rows)
    written = sweep_report(res.rows, out)
    write_json(out / "sweep.json", {
        "cases": [sw.case_dict(c) for c in cases],
        "backend": args.backend, "workers": args.workers, "wall_s": res.wall_s,
        "run_wall_s": res.run_wall_s, "code": code_version(), "machine": machine(),
    })  # fmt: skip
    fell = sum(bool(r["fell"]) for r in res.rows)
    print(f"sweep: {len(res.rows)} rows -> {out / 'results.csv'} ({res.wall_s:.0f} s wall"
          f"{f', {fell} fell' if fell else ''})")  # fmt: skip
    for p in written:
        print(p)
    return 0
