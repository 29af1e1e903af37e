"""``exosim report RUN_DIR...``: PNG figures and a markdown summary of closed-loop runs.

Each RUN_DIR is an ``exosim run --out`` folder (scores.json + loop.npz; or one of
``exosim sweep --save-runs``). Several folders are compared side by side, one colour per
run. Writes to ``--out`` (default ``RUN_DIR/report`` for one folder, ``runs/report`` for
several): thigh.png, rmse_box.png, torque_power.png, transition.png and report.md
(:mod:`exosim.report`).

    exosim run scenarios/ramps.yaml --forecaster oracle --out runs/oracle
    exosim run scenarios/ramps.yaml --forecaster last-stride --out runs/last
    exosim report runs/oracle runs/last --out runs/report
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="figures + markdown summary of exosim run folders",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("run_dirs", nargs="+", help="exosim run --out folders")
    p.add_argument("--out", default=None, help="output folder (see above)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from exosim.report import make_report

    out = args.out
    if out is None:
        out = Path(args.run_dirs[0]) / "report" if len(args.run_dirs) == 1 else Path("runs/report")
    for p in make_report(args.run_dirs, out):
        print(p)
    return 0
