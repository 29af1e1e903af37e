"""``exosim dataset``: stride datasets from the simulator, in the released TIHK layout.

Walks each subject over seeded random routes and writes ``OUT/Sxx/rr/meta_left.csv``,
``meta_right.csv``, ``depth/`` (16-bit PNG, mm), ``color/`` (with ``--rgb``) and
``OUT/manifest.json`` (see ``exosim.dataset``). Parallel across processes; an interrupted
job, run again with the same arguments, finishes without losing or duplicating strides.

Example::

    exosim dataset --subjects S01..S10 --runs 3 --workers 2 --seed 0 --out data/sim
    exosim dataset --subjects S01,S02 --runs 1 --strides-per-subject 40 --out /tmp/tiny
"""

from __future__ import annotations

import argparse
import sys

DEFAULT_OUT = "data/sim"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "dataset",
        help="stride dataset from the simulator (released TIHK layout)",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("--subjects", default="S01..S10", help="range S01..S10 or list S01,S03")
    p.add_argument("--runs", type=int, default=3, help="runs (routes) per subject (default 3)")
    p.add_argument(
        "--strides-per-subject",
        type=int,
        default=None,
        help="cap: strides per subject, both sides, split over the runs (default: all)",
    )
    p.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    p.add_argument("--seed", type=int, default=0, help="job seed (default 0)")
    p.add_argument("--driver", choices=("scripted", "gait"), default="scripted")
    p.add_argument("--segments", type=int, default=5, help="route segments per run (default 5)")
    p.add_argument(
        "--terrains",
        default="SA,SD,RA,RD",
        help="non-level kinds to draw, comma list of SA,SD,RA,RD; 'none' = level only",
    )
    p.add_argument(
        "--segmentation",
        choices=("offline", "online", "truth"),
        default="offline",
        help="MHE source: offline zero-phase (default), causal online, or true thigh angle",
    )
    p.add_argument("--rgb", action="store_true", help="also render and write color/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from exosim.dataset import DatasetConfig, export
    from exosim.subjects import parse_subject_list

    terrains = () if args.terrains.strip().lower() == "none" else tuple(
        t.strip().upper() for t in args.terrains.split(",") if t.strip()
    )  # fmt: skip
    config = DatasetConfig(
        subjects=tuple(parse_subject_list(args.subjects)),
        runs=args.runs,
        strides_per_subject=args.strides_per_subject,
        seed=args.seed,
        driver=args.driver,
        segments=args.segments,
        terrains=terrains,
        segmentation=args.segmentation,
        rgb=args.rgb,
    )
    report = export(config, args.out, workers=args.workers, progress=not args.no_progress)
    c = report.manifest["counts"]
    terr = ", ".join(f"{k} {sum(v.values())}" for k, v in c["by_terrain"].items())
    print(f"{args.out}: {c['total']} strides ({terr}; {c['transitions']} transitions)")
    done = [r for r in report.results if not r.skipped]
    print(
        f"this job: {len(done)} runs, {report.new_strides} strides in {report.wall_s:.1f} s "
        f"({report.strides_per_s:.1f} strides/s, {args.workers} workers); "
        f"{len(report.results) - len(done)} runs already there; "
        f"{len(c['runs_fell'])} runs of the dataset fell{_listing(c['runs_fell'])}",
        file=sys.stderr,
    )
    return 0


def _listing(units: list[str], most: int = 8) -> str:
    if not units:
        return ""
    more = f", +{len(units) - most}" if len(units) > most else ""
    return " (" + ", ".join(units[:most]) + more + ")"
