"""``exosim run`` and ``exosim compare``: the closed loop, scored.

``exosim run [SCENARIO]`` walks the scenario (default ``scenarios/route.yaml``) with the gait
engine while the forecaster drives the exo's impedance controller; a zero-torque run with
the same seed is the baseline for the person's own hip torque. It writes ``scores.json``
and ``loop.npz`` (per-tick logs) to ``--out`` and prints a table (``--json``: the scores).

    exosim run scenarios/stairs.yaml --forecaster oracle --subject S08 --seed 3 --json
    exosim compare scenarios/route.yaml --forecasters oracle,last-stride --seed 3
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from exosim import conventions as cv
from exosim.io import write_json, write_npz
from exosim.recordings import add_rerun_arguments

# controllers.phase.ESTIMATORS (a test keeps the two equal)
PHASE_ESTIMATORS = ("aligned", "oscillator", "portrait", "time")

DEFAULT_SCENARIO = "route"


def _bundled() -> Path:
    from forecaster.registry import WEIGHTS_DIR

    return WEIGHTS_DIR / "sftik-small.pt"


def default_forecaster() -> tuple[str, str | None]:
    """The bundled SFTIK checkpoint if there is one, else the gait engine's oracle."""
    bundled = _bundled()
    return ("sftik:small", str(bundled)) if bundled.is_file() else ("oracle", None)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("run", help="closed-loop run of a scenario, scored")
    p.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help="YAML file or name")
    _common(p)
    p.add_argument("--forecaster", default=None, help="forecaster name (default: bundled)")
    p.add_argument("--checkpoint", default=None, help="checkpoint of a learned forecaster")
    p.add_argument("--controller", default="impedance", choices=("impedance", "zero", "spline"))
    p.add_argument("--out", default="runs/run", help="output folder (default runs/run)")
    p.add_argument("--json", action="store_true", help="print scores.json to stdout only")
    add_rerun_arguments(p)
    p.set_defaults(func=run)
    c = sub.add_parser("compare", help="several forecasters on the same seeds, one table")
    c.add_argument("scenario", help="YAML file or name")
    c.add_argument("--forecasters", required=True, help="comma list, e.g. oracle,last-stride")
    _common(c)
    c.add_argument("--metric", default="tracking_rmse_deg", help="score to tabulate")
    c.set_defaults(func=compare)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--subject", default=None, help="override the scenario's subject")
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="override the scenario's seed (a random: terrain is drawn from it)",
    )
    p.add_argument(
        "--phase",
        default="aligned",
        choices=PHASE_ESTIMATORS,
        help="phase estimator (default aligned: the forecast-aligned phase)",
    )


def _scenario(args):
    from exosim.scenario import load_scenario
    from exosim.subjects import get_subject

    sc = load_scenario(args.scenario, seed=getattr(args, "seed", None))  # redraws random terrain
    if args.subject:
        sc = replace(sc, subject=get_subject(args.subject))
    return sc


def run_scored(scenario, loop_config, seed, baseline=None, progress=None, recorder_factory=None):
    """One closed-loop run and its scores against ``baseline`` (a zero-torque LoopRun)."""
    from exosim.loop import run_closed_loop
    from exosim.scoring import score

    faults = scenario.extras.get("faults", ())
    run = run_closed_loop(
        scenario,
        loop_config,
        seed=seed,
        faults=faults,
        progress=progress,
        recorder_factory=recorder_factory,
    )
    return run, score(run, baseline)


def run(args: argparse.Namespace) -> int:
    from exosim.loop import LoopConfig

    sc = _scenario(args)
    name, ckpt = (args.forecaster, args.checkpoint)
    if name is None:
        name, bundled = default_forecaster()
        ckpt = ckpt or bundled
    seed = sc.seed if args.seed is None else args.seed
    cfg = LoopConfig(forecaster=name, checkpoint=ckpt, controller=args.controller,
                     phase_estimator=args.phase)  # fmt: skip
    baseline = None
    if args.controller != "zero":
        baseline, _ = run_scored(
            sc, replace(cfg, controller="zero"), seed, progress=_bar(args, "zero torque")
        )
    from exosim.recordings import recorder_from_args

    result, scores = run_scored(
        sc, cfg, seed, baseline, progress=_bar(args, name),
        recorder_factory=lambda world: recorder_from_args(world, args),
    )  # fmt: skip
    out = {
        "scenario": sc.name,
        "subject": sc.subject.id,
        "seed": seed,
        "forecaster": name,
        "controller": args.controller,
        "fell": result.fell or (baseline is not None and baseline.fell),
        "realtime_factor": result.sim_s / result.wall_s if result.wall_s > 0 else None,
        **scores,
    }
    d = Path(args.out)
    write_json(d / "scores.json", out)
    from exosim.report import run_arrays

    write_npz(d / "loop.npz", **run_arrays(result))  # tick/* and the scored strides stride/*
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        _print_scores(out)
    return 0


def compare(args: argparse.Namespace) -> int:
    from exosim.loop import LoopConfig

    from rich.console import Console
    from rich.table import Table

    sc = _scenario(args)
    seed = sc.seed if args.seed is None else args.seed
    names = [n.strip() for n in args.forecasters.split(",") if n.strip()]
    base_cfg = LoopConfig(controller="zero", phase_estimator=args.phase)
    baseline, _ = run_scored(sc, base_cfg, seed)
    results = {}
    for n in names:
        _, results[n] = run_scored(
            sc, LoopConfig(forecaster=n, phase_estimator=args.phase), seed, baseline
        )
    table = Table(title=f"{sc.name} ({sc.subject.id}, seed {seed}): {args.metric}")
    table.add_column("group")
    for n in names:
        table.add_column(n, justify="right")
    groups = [("overall", lambda s: s["overall"])]
    groups += [(lab, lambda s, lab=lab: s["terrain"][lab]) for lab in cv.TERRAIN_LABELS]
    groups += [("transitions", lambda s: s["transitions"])]
    for g, get in groups:
        vals = [get(results[n]).get(args.metric) for n in names]
        table.add_row(g, *("-" if v is None else f"{v:.3g}" for v in vals))
    Console().print(table)
    return 0


def _bar(args, label):
    if getattr(args, "json", False):
        return None
    from tqdm import tqdm

    bar = tqdm(total=0, desc=label, unit="sim s", leave=False)

    def update(t, t_end):
        # the sim clock can run past the plan's end: the reference clock slows while the
        # body lags it (tqdm warned "clamping frac to range [0, 1]")
        total = max(round(t_end, 1), round(t, 1))
        if bar.total != total:
            bar.total = total
        step = round(t, 1) - bar.n
        if step > 0:  # update(), not refresh(): tqdm then redraws at most every 0.1 s
            bar.update(step)

    return update


def _print_scores(out: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    cols = ("forecast_rmse_deg", "tracking_rmse_deg", "phase_rmse_pct", "assist_fraction",
            "human_hip_torque_rms_change_pct", "peak_torque_nm", "strides")  # fmt: skip
    table = Table(title=f"exosim run: {out['scenario']} ({out['subject']}, seed {out['seed']}), "
                  f"{out['forecaster']} + {out['controller']}")  # fmt: skip
    table.add_column("group")
    for c in cols:
        table.add_column(c.replace("_", " "), justify="right")
    rows = [("overall", out["overall"])] + [(k, v) for k, v in out["terrain"].items()]
    rows.append(("transitions", out["transitions"]))
    for name, g in rows:
        table.add_row(name, *("-" if g.get(c) is None else f"{g[c]:.3g}" for c in cols))
    console = Console()
    console.print(table)
    console.print(f"fell: {out['fell']}; real-time factor {out['realtime_factor']:.1f}; "
                  f"faults handled: {out['overall'].get('faults_handled')}")  # fmt: skip
