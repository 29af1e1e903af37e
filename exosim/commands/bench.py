"""``exosim bench``: speed figures for BENCHMARKS.md, with the machine they came from.

Measures (about a minute by default):

- real-time factor of ``exosim walk`` (gait engine + physics + sensors, exo transparent)
  and of ``exosim run`` (the closed loop: + MHE detection, oracle forecasts, impedance
  control) on ``scenarios/ci/level_short.yaml``: simulated s / wall s of the stepping loop;
- forecaster latency at batch 1 on one CPU thread: torch eager forward, ``predict()`` with
  the interface's preprocessing, and onnxruntime (``bench/bench_forecaster.py``'s timing;
  ``--configs small paper`` adds the paper config, ``--compile`` torch.compile as well);
- dataset export throughput (``exosim.dataset.export``: two subjects, two runs each, two
  workers; ``--dataset-driver gait`` (default, the walking the bundled checkpoint learned
  from) or ``scripted``).

Prints markdown rows; ``--json FILE`` saves them; ``--write`` replaces the block between
``<!-- exosim bench: begin -->`` and ``<!-- exosim bench: end -->`` in BENCHMARKS.md
(appended once if absent), atomically.

    exosim bench                       # print
    exosim bench --write               # and update BENCHMARKS.md
    exosim bench --skip dataset --configs small paper
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib.util
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

from exosim.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
BENCH_DIR = ROOT / "bench"
BENCHMARKS_MD = ROOT / "BENCHMARKS.md"
BEGIN, END = "<!-- exosim bench: begin -->", "<!-- exosim bench: end -->"
PARTS = ("walk", "run", "forecaster", "dataset")
SCENARIO = ROOT / "scenarios" / "ci" / "level_short.yaml"


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> dict[str, str]:
    import mujoco
    import numpy as np

    info = {
        "cpu": cpu_name(),
        "cores": str(os.cpu_count()),
        "load_avg_1min": f"{os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "?",
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "date_utc": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M"),
    }
    for mod in ("torch", "onnxruntime"):
        try:
            info[mod] = __import__(mod).__version__
        except ImportError:
            info[mod] = "not installed"
    return info


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench",
        help="speed figures (real-time factor, forecaster latency, dataset) for BENCHMARKS.md",
        description=__doc__.split("\n\n")[0],
    )
    add_arguments(p)
    p.set_defaults(func=run)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--skip", nargs="*", default=[], choices=PARTS, help="parts to leave out")
    p.add_argument("--scenario", default=str(SCENARIO), help="scenario of walk / run")
    p.add_argument("--configs", nargs="+", default=["small"], help="forecaster configs")
    p.add_argument("--repeats", type=int, default=20, help="forward passes per latency")
    p.add_argument(
        "--dataset-driver",
        choices=("gait", "scripted"),
        default="gait",
        help="who moves the person in the dataset part (default gait)",
    )
    p.add_argument("--compile", action="store_true", help="also time torch.compile (slow)")
    p.add_argument("--json", default=None, help="also save the rows as JSON here")
    p.add_argument("--write", action="store_true", help="update the block in BENCHMARKS.md")
    p.add_argument("--benchmarks", default=str(BENCHMARKS_MD), help="the file --write updates")


# --- measurements ----------------------------------------------------------------------------
def _bench_module(name: str):
    """``bench/<name>.py`` of this checkout, imported by path (bench/ is not a package)."""
    path = BENCH_DIR / f"{name}.py"
    if not path.is_file():
        raise ConfigError(f"bench: {path} not found (exosim bench runs from a source checkout)")
    spec = importlib.util.spec_from_file_location(f"_exosim_bench_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def walk_rtf(scenario: str) -> dict:
    """``run_walk`` of the scenario: simulated s / wall s of its stepping loop."""
    from exosim.gait.engine import run_walk
    from exosim.scenario import load_scenario

    last = [0.0]
    run = run_walk(load_scenario(scenario), progress=lambda t, t_end: last.__setitem__(0, t))
    return {"sim_s": last[0], "wall_s": run.wall_s, "rtf": last[0] / run.wall_s,
            "fell": bool(run.engine.fell)}  # fmt: skip


def run_rtf(scenario: str) -> dict:
    """The closed loop (oracle forecaster, impedance controller) of the scenario."""
    from exosim.loop import LoopConfig, run_closed_loop
    from exosim.scenario import load_scenario

    sc = load_scenario(scenario)
    r = run_closed_loop(sc, LoopConfig(forecaster="oracle"), seed=sc.seed)
    return {"sim_s": r.sim_s, "wall_s": r.wall_s, "rtf": r.sim_s / r.wall_s, "fell": r.fell}


def forecaster_latency(config: str, repeats: int, compile: bool = False) -> dict:
    """Batch-1, one-thread latencies (ms) of one SFTIK config: torch, predict(), onnxruntime."""
    bf = _bench_module("bench_forecaster")
    if compile:
        return bf.cpu_latency(config, repeats)
    import numpy as np
    import torch

    from forecaster.export import example_inputs
    from forecaster.model import CONFIGS, SFTIK
    from forecaster.registry import NeuralForecaster

    if config not in CONFIGS:
        raise ConfigError(f"bench: forecaster config {config!r} is not one of {sorted(CONFIGS)}")
    torch.set_num_threads(1)
    torch.manual_seed(0)
    model = SFTIK(CONFIGS[config]).eval()
    xs = example_inputs(model.config)
    with torch.inference_mode():
        t_torch = bf.median_ms(lambda: model(*xs), repeats)
    f = NeuralForecaster(model, config)
    rng = np.random.default_rng(0)
    k = rng.normal(size=(19, 120))
    a, b = rng.uniform(0.3, 6, (480, 640)), rng.uniform(0.3, 6, (480, 640))
    t_predict = bf.median_ms(lambda: f.predict(k, a, b), repeats)
    t_ort = bf.onnxruntime_ms(model, xs, repeats)
    params = sum(p.numel() for p in model.parameters())
    return {"params": params, "torch_ms": t_torch, "predict_ms": t_predict,
            "onnxruntime_ms": t_ort}  # fmt: skip


def dataset_throughput(driver: str = "gait", workers: int = 2) -> dict:
    """S01 and S02, two runs of a 12-segment route each, ``workers`` processes: strides/s."""
    from exosim.dataset import DatasetConfig, export

    cfg = DatasetConfig(subjects=("S01", "S02"), runs=2, driver=driver, segments=12, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        rep = export(cfg, tmp, workers=workers, progress=False)
    return {"strides": rep.new_strides, "wall_s": rep.wall_s, "strides_per_s": rep.strides_per_s}


def measure(args) -> list[tuple[str, str, str]]:
    """(part, quantity, value) rows."""
    rows: list[tuple[str, str, str]] = []
    name = Path(args.scenario).name

    def note(r):
        return f" (fell at {r['sim_s']:.1f} s)" if r.get("fell") else ""

    if "walk" not in args.skip:
        r = walk_rtf(args.scenario)
        rows.append(("walk", f"real-time factor, exosim walk, {name}, {r['sim_s']:.1f} sim s",
                     f"{r['rtf']:.1f}{note(r)}"))  # fmt: skip
    if "run" not in args.skip:
        r = run_rtf(args.scenario)
        rows.append(("run", f"real-time factor, exosim run (oracle + impedance), {name}, "
                     f"{r['sim_s']:.1f} sim s", f"{r['rtf']:.1f}{note(r)}"))  # fmt: skip
    if "forecaster" not in args.skip:
        for c in args.configs:
            r = forecaster_latency(c, args.repeats, args.compile)
            what = f"SFTIK {c}, batch 1, 1 thread"
            rows.append(("forecaster", f"{what}: torch eager forward", f"{r['torch_ms']:.1f} ms"))
            rows.append(("forecaster", f"{what}: predict() incl. preprocessing",
                         f"{r['predict_ms']:.1f} ms"))  # fmt: skip
            rows.append(("forecaster", f"{what}: onnxruntime", f"{r['onnxruntime_ms']:.1f} ms"))
            if "torch_compiled_ms" in r:
                q = f"{what}: torch.compile (compile {r['compile_s']:.0f} s)"
                rows.append(("forecaster", q, f"{r['torch_compiled_ms']:.1f} ms"))
    if "dataset" not in args.skip:
        r = dataset_throughput(args.dataset_driver)
        rows.append(("dataset", f"dataset export, {args.dataset_driver} driver, 2 subjects x "
                     f"2 runs, 2 workers ({r['strides']} strides, {r['wall_s']:.0f} s incl. "
                     "start-up)", f"{r['strides_per_s']:.1f} strides/s"))  # fmt: skip
    return rows


# --- output ----------------------------------------------------------------------------------
def markdown_block(rows, info: dict) -> str:
    m = info
    lines = [BEGIN, "## exosim bench (latest)", "",
             f"`exosim bench` on {m['cpu']}, {m['cores']} cores (load average {m['load_avg_1min']} "
             f"at the start), Python {m['python']}, MuJoCo {m['mujoco']}, torch {m['torch']}, "
             f"onnxruntime {m['onnxruntime']}; {m['date_utc']} UTC.", "",
             "| part | quantity | value |", "|---|---|---|"]  # fmt: skip
    lines += [f"| {p} | {q} | {v} |" for p, q, v in rows]
    lines.append(END)
    return "\n".join(lines) + "\n"


def update_benchmarks(path: str | Path, block: str) -> None:
    """Replace the marked block in ``path`` (append it once if absent), atomically."""
    from exosim.io import write_text

    p = Path(path)
    text = p.read_text() if p.exists() else "# Benchmarks\n"
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END)
        new = text[:a] + block.rstrip("\n") + text[b:]
    elif BEGIN in text or END in text:
        raise ConfigError(f"{p}: only one of the markers {BEGIN} / {END}; fix the file")
    else:
        new = text.rstrip("\n") + "\n\n" + block
    write_text(p, new)


def run(args: argparse.Namespace) -> int:
    if args.repeats < 1:
        raise ConfigError(f"bench: --repeats must be >= 1, got {args.repeats}")
    info = machine()
    t0 = time.perf_counter()
    rows = measure(args)
    block = markdown_block(rows, info)
    print(block, end="")
    print(f"bench: {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    if args.json:
        from exosim.io import write_json

        write_json(args.json, {"machine": info, "rows": [list(r) for r in rows]})
    if args.write:
        update_benchmarks(args.benchmarks, block)
        print(f"bench: updated {args.benchmarks}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``bench/run_all.py``'s entry point (the same options as ``exosim bench``)."""
    p = argparse.ArgumentParser(prog="bench/run_all.py", description=__doc__.splitlines()[0])
    add_arguments(p)
    try:
        return run(p.parse_args(argv))
    except ConfigError as exc:
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2
