"""``exosim walk`` and ``exosim plot-gait``: walk a scenario in physics; draw the gait.

``exosim walk SCENARIO [--subject ID] [--seed N] [--out DIR] [--json]`` runs the gait engine
(:mod:`exosim.gait.engine`) over the scenario's route with the exo transparent (zero
command; or absent when the scenario says ``exo: none``) and writes to ``--out``:
``log.npz`` (sensors, depth images and ground truth: :mod:`exosim.recording`,
:mod:`exosim.gait.truth`), ``summary.json`` and ``gait.png``. ``--json`` prints exactly
summary.json to stdout (and nothing else); otherwise a progress bar runs on stderr.

``exosim plot-gait LOG_DIR`` draws ``LOG_DIR/gait.png`` from ``LOG_DIR/log.npz``: the mean +- sd
thigh-angle cycle (thigh IMU on-board angle, strides cut at the true MHEs, both legs) per
terrain, over the peak flexion / extension bands of ``shared/reference/gait.md``.

Example::

    exosim walk scenarios/level.yaml --subject S03 --out runs/walk
    exosim plot-gait runs/walk
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from exosim import conventions as cv
from exosim.recordings import add_rerun_arguments

import numpy as np

THIGH_IMU = {"left": "left_thigh", "right": "right_thigh"}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "walk",
        help="walk a scenario in physics (gait engine), exo transparent; log + summary",
        description=__doc__.split("\n\n")[1],
    )
    p.add_argument("scenario", help="scenario YAML file or name")
    p.add_argument("--subject", default=None, help="override the scenario's subject (S01..S10)")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="override the scenario's seed (a random: terrain is drawn from it)",
    )
    p.add_argument("--out", default="runs/walk", help="output folder (default runs/walk)")
    p.add_argument("--json", action="store_true", help="print summary.json to stdout only")
    add_rerun_arguments(p)
    p.set_defaults(func=run_walk_command)
    q = sub.add_parser(
        "plot-gait",
        help="draw the thigh-angle cycle per terrain of a walk log (PNG)",
        description=__doc__.split("\n\n")[2],
    )
    q.add_argument("log_dir", help="folder with log.npz (from exosim walk --out)")
    q.add_argument("--out", default=None, help="PNG path (default LOG_DIR/gait.png)")
    q.set_defaults(func=run_plot_command)


def run_walk_command(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from exosim.gait.engine import run_walk
    from exosim.recordings import recorder_from_args
    from exosim.scenario import load_scenario
    from exosim.subjects import get_subject

    scenario = load_scenario(args.scenario, seed=args.seed)  # --seed redraws random terrain
    if args.subject:
        scenario = replace(scenario, subject=get_subject(args.subject))
    seed = scenario.seed if args.seed is None else int(args.seed)
    progress, close = _progress(not args.json)
    try:
        run = run_walk(
            scenario,
            seed=seed,
            progress=progress,
            recorder_factory=lambda world: recorder_from_args(world, args),
        )
    finally:
        close()
    summary, arrays = summarise_run(scenario, seed, run)
    out = Path(args.out)
    write_walk(out, scenario, summary, arrays)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_summary(summary, out)
    return 0


def summarise_run(scenario, seed: int, run) -> tuple[dict, dict]:
    """(summary.json, log arrays) of a finished :func:`exosim.gait.engine.run_walk`: the
    sensor log and the ground truth, with the derived events, phases and labels."""
    from exosim.gait.truth import derive, derived_arrays

    arrays = run.log.arrays()
    arrays.update(run.truth.arrays())
    legs = derive(arrays, run.engine.reference)
    arrays.update(derived_arrays(legs))
    return walk_summary(scenario, seed, run, arrays, legs), arrays


def write_walk(out: str | Path, scenario, summary: dict, arrays: dict) -> None:
    """What ``exosim walk --out`` writes: ``log.npz``, ``summary.json`` and ``gait.png``."""
    from exosim.io import write_json, write_npz

    out = Path(out)
    write_npz(out / "log.npz", **arrays)
    write_json(out / "summary.json", summary)
    plot_gait(arrays, out / "gait.png", title=f"{scenario.name} {scenario.subject.id}")


def walk_summary(scenario, seed: int, run, arrays: dict, legs) -> dict:
    """The summary.json of a finished walk (see :mod:`exosim.gait.summary`)."""
    from exosim.gait import summary as sm

    per_side, imu = {}, {}
    for s in cv.SIDES:
        t = arrays.get(f"imu/{THIGH_IMU[s]}/t", np.zeros(0))
        ang = arrays.get(f"imu/{THIGH_IMU[s]}/angle_deg", np.zeros(0))
        per_side[s] = (sm.stride_extrema(t, ang, legs[s].mhe), legs[s].labels)
        imu[s] = (t, ang)
    pel = arrays["truth/pelvis_xyz"]
    slips = np.concatenate([legs[s].slip_m for s in cv.SIDES])
    return sm.summary_dict(
        scenario=scenario.name,
        subject=scenario.subject.id,
        seed=seed,
        sim_seconds=float(arrays["truth/t"][-1]) if len(arrays["truth/t"]) else 0.0,
        wall_seconds=run.wall_s,
        fell=run.engine.fell,
        distance_m=float(pel[-1, 0] - pel[0, 0]) if len(pel) else 0.0,
        strides=sm.stride_counts({s: legs[s].labels for s in cv.SIDES}),
        thigh_deg=sm.thigh_by_terrain(per_side),
        residual_force=arrays["truth/residual_n"],
        residual_torque=arrays["truth/residual_nm"],
        mass_kg=run.engine.mass,
        height_m=scenario.subject.height_m,
        penetration_m=arrays["truth/penetration_m"],
        slip_m=slips,
        mhe_online=sm.online_mhe_score(imu, {s: legs[s].mhe for s in cv.SIDES}),
    )


def _progress(enabled: bool):
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=100, file=sys.stderr, unit="%", desc="walking", leave=False)
    state = {"n": 0}

    def update(t: float, t_end: float) -> None:
        n = int(100 * min(t / max(t_end, 1e-9), 1.0))
        if n > state["n"]:
            bar.update(n - state["n"])
            state["n"] = n

    return update, bar.close


def _print_summary(summary: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"exosim walk: {summary['scenario']} ({summary['subject']})")
    for c in ("terrain", "strides", "peak flexion", "peak extension", "range"):
        table.add_column(c, justify="right")
    for lab in cv.TERRAIN_LABELS:
        th = summary["thigh_deg"].get(lab)
        cells = (
            [f"{th[k]:.1f}" for k in ("peak_flexion", "peak_extension", "range")]
            if th
            else (["-"] * 3)
        )
        table.add_row(lab, str(summary["strides"][lab]), *cells)
    con = Console(stderr=False)
    con.print(table)
    rf, rt = summary["residual_force_bw"], summary["residual_torque_bwh"]
    con.print(
        f"fell {summary['fell']}; {summary['distance_m']:.1f} m in {summary['sim_seconds']:.1f} s "
        f"(real-time factor {summary['realtime_factor']:.1f}); residual force mean "
        f"{rf['mean']:.3f} p95 {rf['p95']:.3f} bw, torque p95 {rt['p95']:.3f} bwh; "
        f"penetration max {summary['foot_penetration_m_max'] * 1000:.1f} mm; slip p95 "
        f"{summary['stance_slip_m_p95'] * 1000:.1f} mm; wrote {out}/log.npz, summary.json, gait.png"
    )
    mh = summary.get("mhe_online")
    if mh:
        con.print(
            f"online MHE (confirmed <= {mh['max_delay_s'] * 1000:.0f} ms after the true one): "
            f"recall {mh['recall']:.3f}, precision {mh['precision']:.3f}, delay median "
            f"{mh['delay_median_s'] * 1000:.0f} ms, max {mh['delay_max_s'] * 1000:.0f} ms"
        )


# --- the picture ------------------------------------------------------------
def gait_cycles(arrays: dict) -> dict[str, np.ndarray]:
    """Per terrain: (K, 100) on-board thigh cycles of every stride with that label (both legs)."""
    from exosim.gait.summary import stride_cycles

    out: dict[str, list] = {}
    for s in cv.SIDES:
        t = arrays.get(f"imu/{THIGH_IMU[s]}/t")
        mhe = arrays.get(f"truth/{s}/mhe")
        labs = arrays.get(f"truth/{s}/stride_label")
        if t is None or mhe is None or labs is None or len(mhe) < 2:
            continue
        cyc = stride_cycles(t, arrays[f"imu/{THIGH_IMU[s]}/angle_deg"], mhe)
        for c, lab in zip(cyc, labs, strict=True):
            out.setdefault(str(lab), []).append(c)
    return {k: np.array(v) for k, v in out.items()}


def plot_gait(arrays: dict, path: Path, title: str = "") -> None:
    """PNG: mean +- sd thigh cycle per terrain over the gait.md bands."""
    import matplotlib

    matplotlib.use("Agg")
    from exosim.gait.templates import THIGH_BANDS
    from exosim.io import save_figure

    import matplotlib.pyplot as plt

    cyc = gait_cycles(arrays)
    labels = [lab for lab in cv.TERRAIN_LABELS if lab in cyc] or ["LW"]
    fig, axes = plt.subplots(1, len(labels), figsize=(3.3 * len(labels), 3.4), squeeze=False)
    ph = np.arange(100)
    for ax, lab in zip(axes[0], labels, strict=True):
        (fl, fh), (el, eh), (rl, rh) = THIGH_BANDS[lab]
        ax.axhspan(fl, fh, color="tab:green", alpha=0.15, label="band: peak flexion")
        ax.axhspan(el, eh, color="tab:blue", alpha=0.15, label="band: peak extension")
        if lab in cyc:
            c = cyc[lab]
            m, sd = c.mean(0), c.std(0)
            ax.fill_between(ph, m - sd, m + sd, color="k", alpha=0.2)
            ax.plot(ph, m, "k", label=f"on-board thigh (n={len(c)})")
            ax.set_title(
                f"{lab}: flex {c.max(1).mean():.0f}, ext {c.min(1).mean():.0f}, "
                f"range {np.ptp(c, axis=1).mean():.0f}\n(band range {rl}-{rh})",
                fontsize=8,
            )
        ax.set_xlabel("stride % from MHE")
        ax.set_ylim(-35, 80)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("thigh angle, deg (+ flexion)")
    axes[0][0].legend(fontsize=6, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=9)
    save_figure(fig, path)


def run_plot_command(args: argparse.Namespace) -> int:
    from exosim.errors import ConfigError

    log = Path(args.log_dir) / "log.npz"
    if not log.is_file():
        raise ConfigError(f"{args.log_dir}: no log.npz here (write one with exosim walk --out)")
    with np.load(log) as z:
        arrays = {k: z[k] for k in z.files}
    out = Path(args.out) if args.out else Path(args.log_dir) / "gait.png"
    plot_gait(arrays, out, title=str(args.log_dir))
    print(out)
    return 0
