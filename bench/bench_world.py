"""World speed: physics step cost, depth render cost, real-time factor of physics + sensors.

Run pinned to one core for the figures in BENCHMARKS.md::

    taskset -c 0 .venv/bin/python bench/bench_world.py

Prints a markdown table (and ``--json``). Not a test: numbers depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import time

import exosim  # noqa: F401  (MUJOCO_GL=egl before mujoco)
from exosim.scenario import load_scenario
from exosim.scripted import ScriptedDriver
from exosim.world import World

import mujoco


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def best_of(fn, repeats: int = 5) -> float:
    """Smallest wall time of ``repeats`` calls, s (the least disturbed by the other core)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="route")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = load_scenario(args.scenario)
    rows = {}

    world = World(sc, driver=ScriptedDriver())
    world.reset()
    for _ in range(50):  # settle into the scripted motion
        world.step()
    m, d = world.model, world.data
    n = 2000
    rows["mj_step, full model (us)"] = (
        best_of(lambda: [mujoco.mj_step(m, d) for _ in range(n)]) / n * 1e6
    )

    cam = world.camera
    k = 60
    rows["depth frame 224x224 (ms)"] = (
        best_of(lambda: [cam.render_depth(m, d) for _ in range(k)]) / k * 1e3
    )

    def sensors_only():
        world.reset()
        for _ in range(500):  # 5 s
            world.step()

    wall = best_of(sensors_only, repeats=3)
    rows["physics + scripted driver + IMUs + camera, RTF"] = 5.0 / wall
    world.close()

    bare = World(sc)  # no driver: physics + sensors only (the person falls, contacts active)

    def physics_sensors():
        bare.reset()
        for _ in range(500):
            bare.step()

    wall = best_of(physics_sensors, repeats=3)
    rows["physics + IMUs + camera (no driver), RTF"] = 5.0 / wall
    bare.close()
    rows["peak RSS (MiB)"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    meta = {"cpu": cpu_name(), "mujoco": mujoco.__version__, "python": platform.python_version()}
    if args.json:
        print(json.dumps({"machine": meta, "rows": rows}, indent=2))
        return
    print(f"machine: {meta['cpu']}, mujoco {meta['mujoco']}, python {meta['python']}")
    print("| quantity | value |\n|---|---|")
    for key, v in rows.items():
        print(f"| {key} | {v:.2f} |" if isinstance(v, float) else f"| {key} | {v} |")


if __name__ == "__main__":
    main()
