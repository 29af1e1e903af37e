"""``make bench``: the BENCHMARKS.md figures of ``exosim bench`` (same options).

    .venv/bin/python bench/run_all.py            # print the rows
    .venv/bin/python bench/run_all.py --write    # and update BENCHMARKS.md's block

The detailed scripts stay next to this one: ``bench_world.py`` (physics step, depth frame),
``bench_walk_loop.py`` (the walk loop split into camera, IMUs, engine tick, physics) and
``bench_forecaster.py`` (paper config, torch.compile, GPU epoch).
"""

from __future__ import annotations

import sys

import exosim  # noqa: F401  (MUJOCO_GL before mujoco)
from exosim.commands.bench import main

if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
