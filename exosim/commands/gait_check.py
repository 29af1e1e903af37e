"""``exosim gait-check``: the gait engine's acceptance checks (issue 3) in one command.

``exosim gait-check [--out DIR] [--subjects S01..S10] [--random-subjects S01,S05,S07]
[--seeds 1..20] [--workers 2] [--fresh] [--logs none|falls|all] [--json]`` walks
route.yaml with every subject and random.yaml with the random subjects and seeds (the exo
transparent, as ``exosim walk``), one walk per worker, each worker pinned to its own core.
It checks each walk against the issue's limits (:mod:`exosim.gait.check`), prints how many
walks hold each check and the random routes' falls with their 95 % interval, and writes
``DIR/gait_check.md``, ``DIR/gait_check.json`` and ``DIR/gait_check.png`` (the figures of
the checks). Exits 0 when every check of every walk holds, else 1.

Every walk's summary is kept in ``DIR/walks/``: a second run walks only what is missing or
was walked by other source (``--fresh`` walks everything again). ``--logs falls`` keeps
what ``exosim walk --out`` writes (log, summary, gait picture) for each walk that falls, in
``DIR/logs/<walk>/``, to look into (``--logs all`` for every walk). The whole batch (70
walks) takes about 6 minutes on 2 cores (AMD EPYC VM).

    exosim gait-check --out runs/gait-check
    exosim gait-check --out runs/gc-s05 --subjects S05 --random-subjects S05 --seeds 1..5
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    from exosim.gait import check as gc

    p = sub.add_parser(
        "gait-check",
        help="the gait engine's acceptance walks (route + random routes), checked",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("--out", default="runs/gait-check", help="output folder")
    p.add_argument("--subjects", default="S01..S10", help="route.yaml subjects (range or list)")
    p.add_argument("--random-subjects", default=",".join(gc.RANDOM_SUBJECTS),
                   help="random.yaml subjects (default S01,S05,S07)")  # fmt: skip
    p.add_argument("--seeds", default="1..20", help="random.yaml seeds (range 1..20 or list)")
    p.add_argument("--route-scenario", default=gc.ROUTE_SCENARIO, help="the fixed route")
    p.add_argument("--random-scenario", default=gc.RANDOM_SCENARIO, help="the random routes")
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--no-pin", action="store_true", help="do not pin workers to cores")
    p.add_argument("--fresh", action="store_true", help="walk everything again")
    p.add_argument("--logs", choices=gc.LOG_CHOICES, default="none",
                   help="keep log.npz and gait.png of the walks that fell, or of all, in "
                        "DIR/logs/ (about 100 MB a route walk)")  # fmt: skip
    p.add_argument("--json", action="store_true", help="print gait_check.json to stdout only")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from exosim.dataset import code_version
    from exosim.gait import check as gc
    from exosim.io import write_json, write_text
    from exosim.subjects import parse_subject_list

    route_subjects = parse_subject_list(args.subjects) if args.subjects.strip() else []
    rand_subjects = parse_subject_list(args.random_subjects) if args.random_subjects.strip() else []
    walks = gc.plan_walks(route_subjects, rand_subjects, gc.parse_seed_list(args.seeds),
                          args.route_scenario, args.random_scenario)  # fmt: skip
    out = Path(args.out)
    results = gc.run_batch(walks, out, workers=args.workers, pin=not args.no_pin,
                           fresh=args.fresh, progress=not args.json, logs=args.logs)  # fmt: skip
    report = gc.assess(results)
    report["code"] = code_version()
    write_json(out / "gait_check.json", report)
    write_text(out / "gait_check.md", gc.report_markdown(report))
    gc.plot_report(report, out / "gait_check.png")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report, out)
    return 0 if report["passed"] else 1


def _print(report: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    table = Table(title="exosim gait-check")
    table.add_column("check")
    table.add_column("walks that hold it", justify="right")
    for k, v in report["checks"].items():
        style = None if v["ok"] == v["n"] else "red"
        table.add_row(k, f"{v['ok']} / {v['n']}", style=style)
    con.print(table)
    rf = report["random_falls"]
    if rf["n_walks"]:
        lo, hi = rf["rate_ci95"]
        falls = ", ".join(f"{f['subject']} s{f['seed']}" for f in rf["falls"]) or "none"
        con.print(f"random routes: {rf['n_falls']} falls in {rf['n_walks']} walks "
                  f"(95 % interval {lo:.3f}-{hi:.3f}): {falls}")  # fmt: skip
    mh = report.get("mhe_online_route")
    if mh:
        con.print(f"online MHE on the route walks: recall {mh['recall']:.3f}, precision "
                  f"{mh['precision']:.3f} (issue 5 asks for 0.99)")  # fmt: skip
    verdict = "all checks hold" if report["passed"] else "some checks fail"
    con.print(f"{verdict}; wrote {out}/gait_check.md, gait_check.json, gait_check.png")
