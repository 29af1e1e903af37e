"""Figures and a markdown summary of closed-loop runs (``exosim run --out`` folders).

A run folder holds ``scores.json`` and ``loop.npz``. :func:`run_arrays` is what
``loop.npz`` stores: the per-tick logs (``tick/*``, see :mod:`exosim.loop`) and the true
strides the scores were computed on (:func:`exosim.scoring.stride_table`):

- ``stride/side`` (N,) 0 = left, 1 = right; ``stride/t0``, ``stride/t1`` (N,) the true MHE
  times that bound it, s; ``stride/i0``, ``stride/i1`` (N,) its tick slice ``[i0, i1)``;
- ``stride/label`` (N,) terrain label; ``stride/transition`` (N,) label differs from the
  leg's previous stride; ``stride/forecast_deg`` (N, 100) the forecast matched to the
  stride (NaN rows where none was).

:func:`make_report` draws, for one or several runs side by side (one colour per run):

- ``thigh.png``: thigh angle over the gait cycle per terrain, mean +- sd over strides, of the
  on-board angle (actual), the forecast and the controller's desired angle, deg (+ = flexion);
- ``rmse_box.png``: per-stride forecast RMSE and tracking RMSE box plots per terrain and run
  (the paper's figure layout), deg;
- ``torque_power.png``: exo torque (N m, + = flexion) and power (W, torque x joint velocity:
  + = the exo does positive work) over the gait cycle per terrain, mean +- sd;
- ``transition.png``: a close look at the first transition stride: thigh actual / desired /
  forecast, exo torque and gait phase (estimated vs true) around it;
- ``report.md``: the runs, a score table per terrain and the figures.

A folder whose ``loop.npz`` lacks ``stride/*`` (written before they were added) is cut into
strides at the true phase's wrap-around, all labelled ``all``, without forecasts.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from exosim import conventions as cv
from exosim.errors import ConfigError

import numpy as np

N_CYCLE = 100  # samples over a stride (the paper's resampling)
COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
SUMMARY_METRICS = (
    "forecast_rmse_deg",
    "tracking_rmse_deg",
    "phase_rmse_pct",
    "assist_fraction",
    "exo_positive_work_j_per_stride",
    "peak_torque_nm",
    "strides",
)


def run_arrays(run) -> dict[str, np.ndarray]:
    """What ``loop.npz`` holds for a :class:`exosim.loop.LoopRun` (see the module docstring)."""
    from exosim.scoring import stride_table

    out = {f"tick/{k}": np.asarray(v) for k, v in run.ticks.items()}
    rows = stride_table(run)
    t0, t1 = [r["t0"] for r in rows], [r["t1"] for r in rows]
    nan = np.full(N_CYCLE, np.nan)
    out.update(
        {
            "stride/side": np.array([r["k"] for r in rows], dtype=np.int64),
            "stride/t0": np.array(t0, float),
            "stride/t1": np.array(t1, float),
            "stride/i0": np.array([r["ticks"].start for r in rows], dtype=np.int64),
            "stride/i1": np.array([r["ticks"].stop for r in rows], dtype=np.int64),
            "stride/label": np.array([r["label"] for r in rows], dtype="U8"),
            "stride/transition": np.array([r["transition"] for r in rows], dtype=bool),
            "stride/forecast_deg": np.array(
                [nan if r["forecast"] is None else np.asarray(r["forecast"], float) for r in rows]
            ).reshape(len(rows), N_CYCLE),
        }
    )
    return out


# --- reading runs ----------------------------------------------------------------------------
@dataclass(frozen=True)
class Stride:
    """One true stride of one leg: tick slice [i0, i1), times, label, matched forecast (deg)."""

    k: int
    i0: int
    i1: int
    t0: float
    t1: float
    label: str
    transition: bool
    forecast: np.ndarray | None


@dataclass
class RunData:
    path: Path
    name: str
    scores: dict
    ticks: dict[str, np.ndarray]
    strides: list[Stride]

    def terrains(self) -> list[str]:
        return sorted({s.label for s in self.strides}, key=_label_order)


def _label_order(lab: str) -> tuple:
    labels = (*cv.TERRAIN_LABELS, "all")
    return (labels.index(lab) if lab in labels else len(labels), lab)


def load_run(path: str | Path) -> RunData:
    """A run folder (scores.json + loop.npz); errors name the folder and the missing file."""
    d = Path(path)
    for f in ("scores.json", "loop.npz"):
        if not (d / f).is_file():
            raise ConfigError(f"{d}: no {f} (expected an exosim run --out folder)")
    try:
        scores = json.loads((d / "scores.json").read_text())
        with np.load(d / "loop.npz", allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{d}: cannot read the run: {exc}") from None
    ticks = {k.removeprefix("tick/"): v for k, v in arrays.items() if k.startswith("tick/")}
    for need in ("t", "thigh_deg", "desired_deg", "exo_torque_nm", "exo_velocity_rad_s"):
        if need not in ticks:
            raise ConfigError(f"{d}: loop.npz has no tick/{need}")
    strides = _strides(arrays, ticks)
    name = f"{scores.get('forecaster', '?')}+{scores.get('controller', '?')}"
    return RunData(d, name, scores, ticks, strides)


def _strides(arrays: dict, ticks: dict) -> list[Stride]:
    if "stride/side" in arrays:
        fc = arrays["stride/forecast_deg"]
        return [
            Stride(
                int(k),
                int(i0),
                int(i1),
                float(t0),
                float(t1),
                str(lab),
                bool(tr),
                None if not np.all(np.isfinite(f)) else f,
            )
            for k, i0, i1, t0, t1, lab, tr, f in zip(
                arrays["stride/side"],
                arrays["stride/i0"],
                arrays["stride/i1"],
                arrays["stride/t0"],
                arrays["stride/t1"],
                arrays["stride/label"],
                arrays["stride/transition"],
                fc,
                strict=True,
            )
        ]
    out = []  # older folders: strides from the true phase's wrap-arounds
    t, ph = ticks["t"], ticks.get("phase_true")
    if ph is None:
        return out
    for k in range(ph.shape[1]):
        p = ph[:, k]
        starts = [
            i
            for i in range(1, len(p))
            if np.isfinite(p[i]) and np.isfinite(p[i - 1]) and p[i] < p[i - 1] - 0.5
        ]
        for a, b in zip(starts[:-1], starts[1:], strict=False):
            out.append(Stride(k, a, b, float(t[a]), float(t[b]), "all", False, None))
    return out


def unique_names(runs: Sequence[RunData]) -> None:
    """Give runs that share ``forecaster+controller`` their folder name as well."""
    names = [r.name for r in runs]
    for r in runs:
        if names.count(r.name) > 1:
            r.name = f"{r.name} ({r.path.name})"


# --- per-stride series -----------------------------------------------------------------------
def resample(x: np.ndarray, n: int = N_CYCLE) -> np.ndarray:
    """Linear resampling over the full span (NaNs stay NaN where they fall)."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return np.full(n, np.nan)
    return np.interp(np.linspace(0, len(x) - 1, n), np.arange(len(x)), x)


def cycles(run: RunData, label: str, series: str) -> np.ndarray:
    """(strides, 100) of ``series`` over each stride of ``label`` (each leg its own column).

    ``series``: a tick key with a (T, 2) array, ``"forecast"`` (the matched forecasts) or
    ``"power"`` (exo torque x exo velocity, W).
    """
    rows = []
    for s in run.strides:
        if s.label != label or s.i1 - s.i0 < 3:
            continue
        if series == "forecast":
            if s.forecast is not None:
                rows.append(np.asarray(s.forecast, float))
            continue
        sl = slice(s.i0, min(s.i1, len(run.ticks["t"])))
        if series == "power":
            x = run.ticks["exo_torque_nm"][sl, s.k] * run.ticks["exo_velocity_rad_s"][sl, s.k]
        else:
            x = run.ticks[series][sl, s.k]
        rows.append(resample(x))
    return np.array(rows).reshape(len(rows), N_CYCLE)


def stride_rmse(run: RunData, label: str) -> dict[str, list[float]]:
    """Per stride of ``label``: forecast RMSE (forecast vs actual, 100 samples) and tracking
    RMSE (actual vs desired over the stride's ticks where a desired angle exists), deg."""
    out = {"forecast": [], "tracking": []}
    for s in run.strides:
        if s.label != label or s.i1 - s.i0 < 3:
            continue
        sl = slice(s.i0, min(s.i1, len(run.ticks["t"])))
        act = run.ticks["thigh_deg"][sl, s.k]
        des = run.ticks["desired_deg"][sl, s.k]
        if s.forecast is not None:
            out["forecast"].append(float(np.sqrt(np.mean((s.forecast - resample(act)) ** 2))))
        ok = np.isfinite(des)
        if ok.sum() >= 3:
            out["tracking"].append(float(np.sqrt(np.mean((act[ok] - des[ok]) ** 2))))
    return out


# --- figures ---------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _band(ax, y: np.ndarray, color: str, label: str, ls: str = "-") -> None:
    if len(y) == 0:
        return
    x = np.linspace(0, 100, N_CYCLE)
    with np.errstate(all="ignore"), _quiet():
        m, sd = np.nanmean(y, axis=0), np.nanstd(y, axis=0)
    ax.plot(x, m, color=color, ls=ls, lw=1.6, label=f"{label} (n={len(y)})")
    ax.fill_between(x, m - sd, m + sd, color=color, alpha=0.15, lw=0)


class _quiet:
    def __enter__(self):
        import warnings

        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *a):
        self._w.__exit__(*a)


def _terrains(runs: Sequence[RunData]) -> list[str]:
    return sorted({lab for r in runs for lab in r.terrains()}, key=_label_order)


def figure_thigh(runs: Sequence[RunData]):
    """Rows: runs; columns: terrains; actual (black), forecast (colour), desired (dashed)."""
    plt = _plt()
    labs = _terrains(runs)
    fig, axes = plt.subplots(
        len(runs),
        len(labs),
        figsize=(3.4 * len(labs), 2.8 * len(runs)),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for i, r in enumerate(runs):
        c = COLORS[i % len(COLORS)]
        for j, lab in enumerate(labs):
            ax = axes[i, j]
            _band(ax, cycles(r, lab, "thigh_deg"), "black", "actual")
            _band(ax, cycles(r, lab, "forecast"), c, "forecast")
            _band(ax, cycles(r, lab, "desired_deg"), "tab:gray", "desired", ls="--")
            ax.set_title(f"{lab}: {r.name}", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="lower center")
            if j == 0:
                ax.set_ylabel("thigh angle (deg, + flexion)")
            if i == len(runs) - 1:
                ax.set_xlabel("gait cycle (% from MHE)")
    fig.suptitle("Thigh angle over the stride, mean +- sd over strides (both legs)")
    fig.tight_layout()
    return fig


def figure_rmse_box(runs: Sequence[RunData]):
    """Per-stride forecast and tracking RMSE box plots, grouped by terrain, one box per run."""
    plt = _plt()
    labs = _terrains(runs)
    fig, axes = plt.subplots(1, 2, figsize=(max(6.0, 1.2 * len(labs) * len(runs) + 3), 3.8))
    width = 0.8 / len(runs)
    for ax, what in zip(axes, ("forecast", "tracking"), strict=True):
        for i, r in enumerate(runs):
            data = [stride_rmse(r, lab)[what] for lab in labs]
            pos = [j + (i - (len(runs) - 1) / 2) * width for j in range(len(labs))]
            keep = [(p, d) for p, d in zip(pos, data, strict=True) if d]
            if not keep:
                continue
            bp = ax.boxplot(
                [d for _, d in keep],
                positions=[p for p, _ in keep],
                widths=width * 0.9,
                patch_artist=True,
                showfliers=True,
            )
            for med in bp["medians"]:
                med.set_color("black")
            for b in bp["boxes"]:
                b.set_facecolor(COLORS[i % len(COLORS)])
                b.set_alpha(0.6)
            ax.plot([], [], "s", color=COLORS[i % len(COLORS)], label=r.name)
        ax.set_xticks(range(len(labs)), labs)
        ax.set_xlim(-0.6, len(labs) - 0.4)
        ax.set_ylabel(f"{what} RMSE per stride (deg)")
        ax.set_title(
            {
                "forecast": "forecast vs actual thigh angle",
                "tracking": "actual vs desired thigh angle",
            }[what]
        )
        ax.grid(axis="y", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:  # e.g. runs too short for a forecast (it needs a whole stride before it)
            ax.text(0.5, 0.5, f"no stride with a {what} score", transform=ax.transAxes,
                    ha="center", va="center", fontsize=8)  # fmt: skip
    fig.tight_layout()
    return fig


def figure_torque_power(runs: Sequence[RunData]):
    """Rows: exo torque, exo power; columns: terrains; one band per run."""
    plt = _plt()
    labs = _terrains(runs)
    fig, axes = plt.subplots(
        2, len(labs), figsize=(3.4 * len(labs), 5.6), squeeze=False, sharex=True, sharey="row"
    )
    for j, lab in enumerate(labs):
        for i, r in enumerate(runs):
            c = COLORS[i % len(COLORS)]
            _band(axes[0, j], cycles(r, lab, "exo_torque_nm"), c, r.name)
            _band(axes[1, j], cycles(r, lab, "power"), c, r.name)
        axes[0, j].set_title(lab)
        axes[1, j].set_xlabel("gait cycle (% from MHE)")
        for ax in axes[:, j]:
            ax.axhline(0, color="k", lw=0.6)
            ax.grid(alpha=0.3)
        axes[0, j].legend(fontsize=6)
    axes[0, 0].set_ylabel("exo torque (N m, + flexion)")
    axes[1, 0].set_ylabel("exo power (W, + positive work)")
    fig.suptitle("Exo torque and power over the stride, mean +- sd over strides")
    fig.tight_layout()
    return fig


def first_transition(run: RunData) -> Stride | None:
    """The first transition stride of the run (the earliest start time), else None."""
    tr = [s for s in run.strides if s.transition]
    return min(tr, key=lambda s: s.t0) if tr else None


def figure_transition(runs: Sequence[RunData]):
    """Columns: runs. Around the first transition stride of the first run's leg: thigh
    actual / desired / forecast, exo torque, gait phase estimated vs true."""
    plt = _plt()
    ref = next((first_transition(r) for r in runs if first_transition(r)), None)
    if ref is None:
        return None
    fig, axes = plt.subplots(
        3, len(runs), figsize=(5.2 * len(runs), 7.0), squeeze=False, sharex="col"
    )
    for i, r in enumerate(runs):
        k = ref.k
        same = [s for s in r.strides if s.k == k]
        near = [s for s in same if s.t1 >= ref.t0 - 1.3 and s.t0 <= ref.t1 + 1.3]
        if not near:
            continue
        ta, tb = near[0].t0, near[-1].t1
        t = r.ticks["t"]
        m = (t >= ta) & (t <= tb)
        ax, ax_t, ax_p = axes[:, i]
        ax.plot(t[m], r.ticks["thigh_deg"][m, k], "k", lw=1.5, label="actual (IMU)")
        ax.plot(t[m], r.ticks["desired_deg"][m, k], color="tab:gray", ls="--", label="desired")
        for n, s in enumerate(near):
            if s.forecast is not None:
                ts = np.linspace(s.t0, s.t1, N_CYCLE)
                ax.plot(
                    ts,
                    s.forecast,
                    color=COLORS[i % len(COLORS)],
                    lw=1.2,
                    label="forecast" if n == 0 else None,
                )
            for a in (ax, ax_t, ax_p):
                a.axvline(s.t0, color="k", lw=0.5, alpha=0.4)
                if s.transition:
                    a.axvspan(s.t0, s.t1, color="gold", alpha=0.15)
            ax.text(
                (s.t0 + s.t1) / 2,
                1.01,
                s.label,
                transform=ax.get_xaxis_transform(),
                ha="center",
                fontsize=8,
            )
        ax.set_ylabel("thigh angle (deg)")
        ax.set_title(f"{r.name}: {cv.SIDES[k]} leg, transition (shaded)", fontsize=9, pad=14)
        ax.legend(fontsize=7)
        ax_t.plot(t[m], r.ticks["command_nm"][m, k], color="tab:gray", lw=1, label="command")
        ax_t.plot(
            t[m], r.ticks["exo_torque_nm"][m, k], color=COLORS[i % len(COLORS)], label="exo torque"
        )
        ax_t.set_ylabel("exo torque (N m, + flexion)")
        ax_t.legend(fontsize=7)
        if "phase_est" in r.ticks:
            ax_p.plot(
                t[m], r.ticks["phase_est"][m, k], color=COLORS[i % len(COLORS)], label="estimated"
            )
        if "phase_true" in r.ticks:
            ax_p.plot(t[m], r.ticks["phase_true"][m, k], "k", ls=":", label="true")
        ax_p.set_ylabel("gait phase (0-1)")
        ax_p.set_xlabel("time (s)")
        ax_p.legend(fontsize=7)
        for a in (ax, ax_t, ax_p):
            a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


# --- the report ------------------------------------------------------------------------------
def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def summary_markdown(runs: Sequence[RunData], figures: Sequence[str]) -> str:
    lines = [
        "# exosim report",
        "",
        "| run | folder | scenario | subject | seed | fell |",
        "|---|---|---|---|---|---|",
    ]
    for r in runs:
        s = r.scores
        cells = [r.name, f"`{r.path}`"] + [
            str(s.get(k, "?")) for k in ("scenario", "subject", "seed", "fell")
        ]
        lines.append("| " + " | ".join(cells) + " |")
    groups = ["overall", *_terrains(runs), "transitions"]
    lines += [
        "",
        "## Scores",
        "",
        "| group | run | " + " | ".join(SUMMARY_METRICS) + " |",
        "|---|---|" + "---|" * len(SUMMARY_METRICS),
    ]
    for g in groups:
        for r in runs:
            sc = (
                r.scores.get(g)
                if g in ("overall", "transitions")
                else r.scores.get("terrain", {}).get(g)
            )
            if not sc or not sc.get("strides"):
                continue
            cells = [g, r.name] + [_fmt(sc.get(m)) for m in SUMMARY_METRICS]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""]
    captions = {
        "thigh.png": "Thigh angle over the stride per terrain: actual (black), forecast "
        "(colour), desired (dashed); mean +- sd over strides of both legs.",
        "rmse_box.png": "Per-stride forecast and tracking RMSE per terrain and run.",
        "torque_power.png": "Exo torque and power over the stride per terrain.",
        "transition.png": "Around the first transition stride (shaded).",
    }
    for f in figures:
        lines += [f"![{f}]({f})", "", captions.get(f, ""), ""]
    return "\n".join(lines) + "\n"


def make_report(run_dirs: Sequence[str | Path], out: str | Path) -> list[Path]:
    """Load the runs, write the figures and ``report.md`` to ``out``; the paths written."""
    from exosim.io import save_figure, write_text

    if not run_dirs:
        raise ConfigError("report: no run folders given")
    runs = [load_run(d) for d in run_dirs]
    unique_names(runs)
    out = Path(out)
    written, figs = [], []
    makers = (
        ("thigh.png", figure_thigh),
        ("rmse_box.png", figure_rmse_box),
        ("torque_power.png", figure_torque_power),
        ("transition.png", figure_transition),
    )
    if not any(r.strides for r in runs):
        makers = ()
    for name, make in makers:
        fig = make(runs)
        if fig is None:
            continue
        save_figure(fig, out / name)
        written.append(out / name)
        figs.append(name)
    write_text(out / "report.md", summary_markdown(runs, figs))
    written.append(out / "report.md")
    return written


# --- sweeps ----------------------------------------------------------------------------------
SWEEP_METRICS = ("forecast_rmse_deg", "tracking_rmse_deg", "phase_rmse_pct", "assist_fraction",
                 "human_hip_torque_rms_change_pct", "peak_torque_nm")  # fmt: skip


def _num(v) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return math.nan
    return x


def sweep_groups(rows: Sequence[dict]) -> list[str]:
    """Score groups with strides in any row: overall, terrains, transitions."""

    def some(g: str) -> bool:
        return any(_num(r.get(f"{g}.strides")) > 0 for r in rows)

    return ["overall", *[g for g in (*cv.TERRAIN_LABELS, "transitions") if some(g)]]


def _method(r: dict) -> str:
    return f"{r['forecaster']}+{r['controller']}"


def sweep_markdown(rows: Sequence[dict]) -> str:
    """Mean +- sd over the sweep's runs, per method and score group; the runs that fell."""
    methods = list(dict.fromkeys(_method(r) for r in rows))
    subjects = sorted({str(r["subject"]) for r in rows})
    scen = sorted({str(r["scenario"]) for r in rows})
    lines = ["# exosim sweep", "",
             f"{len(rows)} runs: scenarios {', '.join(scen)}; subjects {', '.join(subjects)}; "
             f"methods {', '.join(methods)}. Mean +- sd over runs (one run = one scenario, "
             "subject and seed). Every value per run is in results.csv.", "",
             "| group | method | runs | fell | " + " | ".join(SWEEP_METRICS) + " |",
             "|---|---|---|---|" + "---|" * len(SWEEP_METRICS)]  # fmt: skip
    for g in sweep_groups(rows):
        for m in methods:
            rs = [r for r in rows if _method(r) == m and _num(r.get(f"{g}.strides")) > 0]
            if not rs:
                continue
            cells = [g, m, str(len(rs)), str(sum(str(r["fell"]).lower() == "true" for r in rs))]
            for k in SWEEP_METRICS:
                v = np.array([_num(r.get(f"{g}.{k}")) for r in rs])
                v = v[np.isfinite(v)]
                cells.append("-" if not len(v) else f"{v.mean():.3g} +- {v.std():.2g}")
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "![rmse_box.png](rmse_box.png)", "",
              "Forecast and tracking RMSE per run (subject x scenario x seed), per group and "
              "method.", ""]  # fmt: skip
    return "\n".join(lines)


def figure_sweep_box(rows: Sequence[dict]):
    """Box plots over runs of forecast and tracking RMSE per score group, one box per method."""
    plt = _plt()
    groups = sweep_groups(rows)
    methods = list(dict.fromkeys(_method(r) for r in rows))
    width = 0.8 / len(methods)
    fig, axes = plt.subplots(1, 2, figsize=(max(7.0, 1.1 * len(groups) * len(methods) + 3), 3.8))
    for ax, what in zip(axes, ("forecast_rmse_deg", "tracking_rmse_deg"), strict=True):
        for i, m in enumerate(methods):
            data = []
            for g in groups:
                v = np.array([_num(r.get(f"{g}.{what}")) for r in rows if _method(r) == m])
                data.append(v[np.isfinite(v)])
            pos = [j + (i - (len(methods) - 1) / 2) * width for j in range(len(groups))]
            keep = [(p, d) for p, d in zip(pos, data, strict=True) if len(d)]
            if keep:
                bp = ax.boxplot([d for _, d in keep], positions=[p for p, _ in keep],
                                widths=width * 0.9, patch_artist=True)  # fmt: skip
                for med in bp["medians"]:
                    med.set_color("black")
                for b in bp["boxes"]:
                    b.set_facecolor(COLORS[i % len(COLORS)])
                    b.set_alpha(0.6)
            ax.plot([], [], "s", color=COLORS[i % len(COLORS)], label=m)
        ax.set_xticks(range(len(groups)), groups)
        ax.set_xlim(-0.6, len(groups) - 0.4)
        ax.set_ylabel(what.replace("_deg", " (deg)").replace("_", " "))
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"sweep: {len(rows)} runs")
    fig.tight_layout()
    return fig


def sweep_report(rows: Sequence[dict], out: str | Path) -> list[Path]:
    """``report.md`` and ``rmse_box.png`` of a sweep's rows (dicts or the CSV's strings)."""
    from exosim.io import save_figure, write_text

    out = Path(out)
    save_figure(figure_sweep_box(rows), out / "rmse_box.png")
    write_text(out / "report.md", sweep_markdown(rows))
    return [out / "rmse_box.png", out / "report.md"]
