"""``exosim view``: open a rerun recording (``--rerun FILE.rrd`` of demo / walk / run).

``exosim view FILE.rrd`` starts the rerun viewer on the file (the ``rerun`` executable that
ships with rerun-sdk). Without a display (a headless Linux box: no ``$DISPLAY`` /
``$WAYLAND_DISPLAY``) it says so in one line and exits 2; ``--list`` works anywhere and
prints every entity of the recording with its row count and rate on the simulation
timeline.

Example::

    exosim demo route --seconds 4 --rerun runs/demo/demo.rrd
    exosim view runs/demo/demo.rrd
    exosim view runs/demo/demo.rrd --list
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view",
        help="open a rerun recording (.rrd) in the rerun viewer",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("file", help="recording written with --rerun FILE.rrd")
    p.add_argument(
        "--list", action="store_true", help="print the recording's entities instead (no display)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from exosim.recordings import RecordingError, has_display

    path = Path(args.file)
    if not path.is_file():
        raise RecordingError(f"no such recording: {path}")
    if args.list:
        return _list(path)
    if not has_display():
        raise RecordingError(
            f"no display to open the viewer on ($DISPLAY unset); copy {path} to a machine with "
            f"one and run `rerun {path.name}`, or list it here with `exosim view {path} --list`"
        )
    return subprocess.call([sys.executable, "-m", "rerun", str(path)])


def _list(path: Path) -> int:
    from exosim.recordings.readback import read_recording

    entities = read_recording(path)
    width = max((len(n) for n in entities), default=6)
    print(f"{'entity':<{width}}  {'static':>6}  {'rows':>6}  {'rate Hz':>8}  span s")
    for name, e in entities.items():
        span = f"{e.times_s[0]:.2f}-{e.times_s[-1]:.2f}" if e.rows else ""
        rate = f"{e.rate_hz:.1f}" if e.rows > 1 else ""
        print(f"{name:<{width}}  {e.static_rows:>6}  {e.rows:>6}  {rate:>8}  {span}")
    return 0
