"""Where the walk loop's time goes: the gait engine's stepping loop split into its parts.

Run pinned to one core, the other one idle, for the figures in BENCHMARKS.md::

    taskset -c 0 .venv/bin/python bench/bench_walk_loop.py --seconds 30

Walks ``--scenario`` (default route.yaml, S01) for ``--seconds`` simulated seconds with the
exo transparent, as ``exosim walk`` does, and times each part of every control tick with
wrapped ``time.perf_counter`` timers: the depth camera's frames, the three IMUs, the gait
engine's control tick, ``mj_step``, the exo state, the ground truth and the log, and the
rest of ``World.step`` and of the loop. Prints ms per simulated second and each part's
share of the loop (markdown, or ``--json``). The timers cost a few us a tick (2-4 % of the
loop); the real-time factor printed is the unwrapped loop's, from a first walk without
timers. Not a test: the numbers depend on the machine and move by 10-25 % on a shared VM
from one run to the next.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections import defaultdict
from pathlib import Path

import exosim  # noqa: F401  (MUJOCO_GL=egl before mujoco)
from exosim.gait import engine as engine_mod
from exosim.gait.truth import TruthRecorder
from exosim.recording import RunLog
from exosim.scenario import load_scenario
from exosim.sensors.camera import DepthCamera
from exosim.sensors.imu import Imu
from exosim.subjects import get_subject
from exosim.world import World

import mujoco

ROOT = Path(__file__).resolve().parents[1]


def _wrap(owner, name: str, key: str, acc: dict) -> None:
    """Replace ``owner.name`` by a timed call adding its seconds to ``acc[key]``."""
    fn = getattr(owner, name)

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[key] += time.perf_counter() - t0

    setattr(owner, name, timed)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "route.yaml"))
    p.add_argument("--subject", default="S01")
    p.add_argument("--seconds", type=float, default=30.0, help="simulated seconds walked")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if not args.seconds > 0:
        p.error(f"--seconds must be > 0, got {args.seconds}")
    sc = load_scenario(args.scenario)
    sc = dataclasses.replace(sc, subject=get_subject(args.subject), duration_s=args.seconds)

    plain = engine_mod.run_walk(sc)  # the loop as it runs, without timers
    sim_s = float(plain.truth.arrays()["truth/t"][-1])
    rtf = sim_s / plain.wall_s

    acc: dict[str, float] = defaultdict(float)
    _wrap(World, "step", "World.step", acc)
    _wrap(DepthCamera, "_measure", "depth camera frames", acc)
    _wrap(Imu, "_measure", "IMUs (3)", acc)
    _wrap(engine_mod.GaitEngine, "_tick", "gait engine tick", acc)
    _wrap(World, "_exo_state", "exo state", acc)
    _wrap(mujoco, "mj_step", "mj_step", acc)
    _wrap(TruthRecorder, "record", "ground truth", acc)
    _wrap(RunLog, "add", "log", acc)
    timed = engine_mod.run_walk(sc)
    loop = timed.wall_s
    inner = ("depth camera frames", "IMUs (3)", "gait engine tick", "mj_step", "exo state")
    rows = {k: acc[k] for k in inner}
    rows["rest of World.step"] = acc["World.step"] - sum(rows.values())
    rows["ground truth"] = acc["ground truth"]
    rows["log"] = acc["log"]
    rows["rest of the loop"] = loop - acc["World.step"] - acc["ground truth"] - acc["log"]
    out = {
        "scenario": Path(args.scenario).name,
        "subject": args.subject,
        "sim_seconds": sim_s,
        "realtime_factor": rtf,
        "ms_per_sim_s": {k: 1e3 * v / sim_s for k, v in rows.items()},
        "share": {k: v / loop for k, v in rows.items()},
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{out['scenario']} {args.subject}, {sim_s:.1f} sim s, real-time factor {rtf:.2f}")
    print("| part | ms per sim s | share of the loop |")
    print("|---|---|---|")
    for k in rows:
        print(f"| {k} | {out['ms_per_sim_s'][k]:.1f} | {100 * out['share'][k]:.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
