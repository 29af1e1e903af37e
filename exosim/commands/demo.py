"""``exosim demo``: a short sensor demo of the world (scripted motion, not walking).

The person is carried along the scenario's route while the legs swing (``exosim.scripted``);
the exo assists the swing with a small sinusoidal torque; every sensor runs at its default
rate. Writes ``log.npz``, ``summary.json`` and ``demo.png`` (IMU angles on-board vs true,
gyro, exo torque and cuff force, depth frames) to ``--out`` and prints a summary table.
``--rerun FILE.rrd`` also records the run for the rerun viewer (``exosim view FILE.rrd``):
terrain, body, exo torque, depth, IMUs, true thigh angle and exo command on ``sim_time``.

Example::

    exosim demo scenarios/stairs.yaml --seconds 6 --out runs/demo --rerun runs/demo/demo.rrd
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from exosim import conventions as cv
from exosim.io import save_figure, write_json
from exosim.recordings import add_rerun_arguments

import numpy as np

DEFAULT_SCENARIO = "route"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="short sensor demo: scripted motion through a scenario's world",
        description=__doc__.split("\n\n")[0],
    )
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="YAML file or name")
    p.add_argument("--seconds", type=float, default=8.0, help="simulated seconds (default 8)")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.add_argument("--subject", default=None, help="override the scenario's subject (S01..S10)")
    p.add_argument("--out", default="runs/demo", help="output folder (default runs/demo)")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout only")
    add_rerun_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from exosim.errors import ConfigError
    from exosim.recording import RunLog
    from exosim.recordings import recorder_from_args
    from exosim.scenario import load_scenario
    from exosim.scripted import ScriptedDriver
    from exosim.subjects import get_subject
    from exosim.world import World

    if not (math.isfinite(args.seconds) and 0 < args.seconds <= 600):
        raise ConfigError(f"--seconds must be in (0, 600], got {args.seconds}")
    scenario = load_scenario(args.scenario)
    if args.subject:
        scenario = replace(scenario, subject=get_subject(args.subject))
    world = World(scenario, driver=ScriptedDriver())
    obs = world.reset(seed=args.seed)
    recorder = recorder_from_args(world, args)
    recorder.log_tick(obs)
    log = RunLog()
    h = world.handles
    n_ticks = round(args.seconds / world.timing.control_dt_s)
    wall0 = time.perf_counter()
    for _ in range(n_ticks):
        t = obs.t
        # assist the swing: flexion torque in phase with the scripted hip velocity
        w = 2 * math.pi * world.driver.motion.stride_hz
        cmd = np.zeros(2)
        if world.exo_config is not None:
            cmd = 5.0 * np.array([math.cos(w * t), math.cos(w * t + math.pi)])
        obs = world.step(cmd)
        thigh = [math.degrees(h.thigh_angle(world.data, s)) for s in cv.SIDES]
        log.add(obs, command_nm=cmd, thigh_deg=thigh)
        extras = {f"thigh/{s}/actual_deg": a for s, a in zip(cv.SIDES, thigh, strict=True)}
        recorder.log_tick(obs, extras={**extras, "exo/command_nm": cmd})
        for smp in obs.imu:  # the thigh IMUs' on-board estimate beside the truth
            if smp.sensor.endswith("_thigh"):
                side = smp.sensor.removesuffix("_thigh")
                recorder.log_scalars(smp.t, {f"thigh/{side}/onboard_deg": smp.angle_deg})
    recorder.close()
    wall = time.perf_counter() - wall0
    world.close()
    out = Path(args.out)
    log.save(out)
    arrays = log.arrays()
    summary = _summary(scenario, args, world, arrays, wall)
    write_json(out / "summary.json", summary)
    _plot(arrays, out / "demo.png", scenario.name)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_table(summary, out)
    return 0


def _summary(scenario, args, world, arrays, wall: float) -> dict:
    sim = float(world.data.time)
    imu = {}
    for name in cv.IMU_SITES:
        a = arrays.get(f"imu/{name}/angle_deg")
        b = arrays.get(f"imu/{name}/true_angle_deg")
        if a is None or a.size == 0:
            continue
        imu[name] = {
            "samples": int(a.size),
            "angle_rms_error_deg": float(np.sqrt(np.mean((a - b) ** 2))),
            "true_range_deg": [float(b.min()), float(b.max())],
        }
    return {
        "scenario": scenario.name,
        "subject": scenario.subject.id,
        "seed": scenario.seed if args.seed is None else args.seed,
        "sim_seconds": sim,
        "wall_seconds": wall,
        "realtime_factor": sim / wall if wall > 0 else None,
        "imu": imu,
        "depth_frames": int(arrays["depth/t"].size) if "depth/t" in arrays else 0,
        "exo_peak_torque_nm": float(np.abs(arrays["exo/torque_nm"]).max())
        if "exo/torque_nm" in arrays
        else None,
    }


def _print_table(summary: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"exosim demo: {summary['scenario']} ({summary['subject']})")
    table.add_column("sensor")
    table.add_column("samples", justify="right")
    table.add_column("on-board angle RMS error (deg)", justify="right")
    table.add_column("true range (deg)", justify="right")
    for name, s in summary["imu"].items():
        lo, hi = s["true_range_deg"]
        table.add_row(
            name, str(s["samples"]), f"{s['angle_rms_error_deg']:.2f}", f"{lo:.1f} .. {hi:.1f}"
        )
    table.add_row("chest depth", str(summary["depth_frames"]), "", "")
    console = Console()
    console.print(table)
    console.print(
        f"{summary['sim_seconds']:.1f} s simulated in {summary['wall_seconds']:.1f} s "
        f"(real-time factor {summary['realtime_factor']:.1f}); wrote {out}/log.npz, "
        f"summary.json, demo.png"
    )


def _plot(arrays: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 8))
    gs = fig.add_gridspec(3, 3)
    ax = fig.add_subplot(gs[0, :2])
    for name, c in (("left_thigh", "C0"), ("right_thigh", "C1"), ("back", "C2")):
        if f"imu/{name}/t" in arrays:
            t = arrays[f"imu/{name}/t"]
            ax.plot(t, arrays[f"imu/{name}/true_angle_deg"], c, lw=1, label=f"{name} true")
            ax.plot(t, arrays[f"imu/{name}/angle_deg"], c + "--", lw=1, label=f"{name} on-board")
    ax.set_ylabel("angle (deg, + flexion)")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title(f"{title}: IMU on-board angle vs ground truth")
    ax = fig.add_subplot(gs[1, :2])
    if "imu/left_thigh/t" in arrays:
        t = arrays["imu/left_thigh/t"]
        for i, axis_name in enumerate("xyz"):
            ax.plot(t, arrays["imu/left_thigh/gyro_dps"][:, i], lw=1, label=f"gyro {axis_name}")
    ax.set_ylabel("left thigh gyro (deg/s)")
    ax.legend(fontsize=7)
    ax = fig.add_subplot(gs[2, :2])
    if "exo/t" in arrays:
        t = arrays["exo/t"]
        ax.plot(t, arrays["exo/command_nm"][:, 0], "C0:", lw=1, label="command L")
        ax.plot(t, arrays["exo/torque_nm"][:, 0], "C0", lw=1, label="motor torque L")
        ax.plot(t, arrays["exo/cuff_force_n"][:, 0, 0] / 10, "C3", lw=1, label="cuff Fx L / 10 (N)")
        ax.legend(fontsize=7)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("N m")
    if "depth/mm" in arrays:
        frames = arrays["depth/mm"]
        for k, i in enumerate(np.linspace(0, len(frames) - 1, 3).astype(int)):
            ax = fig.add_subplot(gs[k, 2])
            im = ax.imshow(frames[i] / 1000.0, cmap="viridis", vmin=0, vmax=5)
            ax.set_title(f"depth t={arrays['depth/t'][i]:.2f} s", fontsize=8)
            ax.axis("off")
        fig.colorbar(im, ax=fig.axes[-3:], shrink=0.6, label="z-depth (m)")
    save_figure(fig, path)
