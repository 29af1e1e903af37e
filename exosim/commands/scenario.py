"""``exosim scenario``: check scenario files before running them.

$ exosim scenario check scenarios/*.yaml
ok scenarios/level.yaml (level: S01, 1 segments, 20.0 m, heights +0.00..+0.00 m, ...)

$ exosim scenario check bad.yaml
exosim scenario: error: bad.yaml: terrain[1].stairs_up.rise: 0.4 is out of range;
    allowed: 0 < rise <= 0.25 m (line 7)          [one line per problem; exit code 2]

$ exosim scenario show scenarios/route.yaml       # the route, segment by segment

$ exosim scenario reference scenarios/route.yaml --subject S05   # the planned walk, no physics
reference of route (S05, seed 7): 118 MHEs, online detector recall 0.720 ...
    [thigh statistics per terrain against the gait.md bands; misses by stance terrain]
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
    r = sub.add_parser(
        "reference",
        help="check the planned walk without physics: thigh bands and MHE troughs",
        description="Build the gait engine's reference kinematics for a scenario (seconds, "
        "no physics) and print its thigh statistics per terrain against the gait.md bands, "
        "and how many of its MHEs the online detector finds (exosim.gait.diagnose).",
    )
    r.add_argument("file", metavar="FILE")
    r.add_argument("--subject", default=None, help="override the scenario's subject")
    r.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    r.set_defaults(func=reference)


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


def reference(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from exosim.gait.diagnose import check_reference
    from exosim.gait.reference import reference_for_route
    from exosim.gait.templates import THIGH_BANDS
    from exosim.scenario import load_scenario
    from exosim.subjects import get_subject

    sc = load_scenario(args.file, seed=args.seed)  # --seed replaces the file's seed
    if args.subject:
        sc = replace(sc, subject=get_subject(args.subject))
    chk = check_reference(reference_for_route(sc.route, sc.subject, sc.seed))
    print(
        f"reference of {sc.name} ({sc.subject.id}, seed {sc.seed}): {chk.n_true} MHEs, online "
        f"detector recall {chk.recall:.3f}, precision {chk.precision:.3f} (confirmed <= 60 ms "
        "after the stance's thigh minimum)"
    )
    miss = ", ".join(f"{k} {v}" for k, v in chk.missed.items()) or "none"
    print(f"missed (a flat or double trough), by stance terrain: {miss}")
    print(f"{'terrain':8} {'peak flexion':>20} {'peak extension':>20} {'range':>16}")
    for lab, st in chk.thigh.items():
        (fl, fh), (el, eh), (rl, rh) = THIGH_BANDS[lab]
        print(
            f"{lab:8} {st['peak_flexion']:7.1f} ({fl:+4.0f}..{fh:+4.0f})   "
            f"{st['peak_extension']:7.1f} ({el:+4.0f}..{eh:+4.0f})   "
            f"{st['range']:6.1f} ({rl:3.0f}..{rh:3.0f})"
        )
    return 0
