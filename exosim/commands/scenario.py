"""``exosim scenario``: check scenario files before running them.

$ exosim scenario check scenarios/*.yaml
ok scenarios/level.yaml (level: S01, 1 segments, 20.0 m, heights +0.00..+0.00 m, ...)

$ exosim scenario check bad.yaml
exosim scenario: error: bad.yaml: terrain[1].stairs_up.rise: 0.4 is out of range;
    allowed: 0 < rise <= 0.25 m (line 7)          [one line per problem; exit code 2]

$ exosim scenario show scenarios/route.yaml       # the route, segment by segment
"""

from __future__ import annotations

import argparse
import sys

from exosim.errors import ScenarioError


def register(subparsers) -> None:
    p = subparsers.add_parser("scenario", help="check or show scenario files")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    sub = p.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND")
    c = sub.add_parser("check", help="validate scenario files (exit 2 on any problem)")
    c.add_argument("files", nargs="+", metavar="FILE")
    c.set_defaults(func=check)
    s = sub.add_parser("show", help="print a scenario's route, segment by segment")
    s.add_argument("file", metavar="FILE")
    s.set_defaults(func=show)


def check(args: argparse.Namespace) -> int:
    """Validate every file; report all problems of all files; 0 if all are fine, else 2."""
    from exosim.scenario import load_scenario

    status = 0
    for f in args.files:
        try:
            sc = load_scenario(f)
        except ScenarioError as exc:
            for line in str(exc).splitlines():
                print(f"exosim scenario: error: {line}", file=sys.stderr)
            status = 2
            continue
        print(f"ok {f} ({sc.summary()})")
    return status


def show(args: argparse.Namespace) -> int:
    from exosim.scenario import load_scenario

    sc = load_scenario(args.file)
    r = sc.route
    print(sc.summary())
    print(f"{'#':>3} {'x0 m':>8} {'x1 m':>8} {'z0 m':>7} {'z1 m':>7}  label  segment")
    for i, (x0, x1, label, seg) in enumerate(r.segment_bounds):
        z0, z1 = r.height_at(x0 - 1e-9), r.height_at(x1 - 1e-9)
        print(f"{i:>3} {x0:8.2f} {x1:8.2f} {z0:7.2f} {z1:7.2f}  {label:5}  {seg}")
    return 0
