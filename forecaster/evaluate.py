"""Evaluation as the paper reports it.

RMSE (deg) and Pearson's r are computed per stride (over its 100 samples), averaged per
(subject, terrain) group, and reported as mean +- sd (population sd, ddof = 0) over those
groups: overall, per terrain (groups = subjects), and for transition strides alone (the
label differs from the previous stride's in the same file). A stride whose forecast or
truth is constant has no Pearson's r and is left out of the r means. ``n`` counts strides.
"""

from __future__ import annotations

from pathlib import Path

from exosim.conventions import TERRAIN_LABELS

import numpy as np


def stride_rmse(pred_deg: np.ndarray, true_deg: np.ndarray) -> np.ndarray:
    """(N, 100) x 2 -> (N,) root-mean-square error per stride, deg."""
    d = np.asarray(pred_deg, float) - np.asarray(true_deg, float)
    return np.sqrt(np.mean(d * d, axis=-1))


def stride_pcc(pred_deg: np.ndarray, true_deg: np.ndarray) -> np.ndarray:
    """(N, 100) x 2 -> (N,) Pearson's r per stride; NaN where either side is constant."""
    p = np.asarray(pred_deg, float)
    t = np.asarray(true_deg, float)
    p = p - p.mean(axis=-1, keepdims=True)
    t = t - t.mean(axis=-1, keepdims=True)
    den = np.sqrt((p * p).sum(-1) * (t * t).sum(-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, (p * t).sum(-1) / np.where(den > 0, den, 1.0), np.nan)


def grouped_summary(
    rmse: np.ndarray, pcc: np.ndarray, subject: np.ndarray, terrain: np.ndarray
) -> dict[str, float]:
    """Means per (subject, terrain) group, then mean and sd over the groups."""
    keys = sorted(set(zip(subject.tolist(), terrain.tolist(), strict=True)))
    g_rmse, g_pcc = [], []
    for s, t in keys:
        m = (subject == s) & (terrain == t)
        g_rmse.append(rmse[m].mean())
        if np.any(np.isfinite(pcc[m])):
            g_pcc.append(np.nanmean(pcc[m]))
    nan = float("nan")
    return {
        "rmse_deg": float(np.mean(g_rmse)) if g_rmse else nan,
        "rmse_sd_deg": float(np.std(g_rmse)) if g_rmse else nan,
        "pcc": float(np.mean(g_pcc)) if g_pcc else nan,
        "pcc_sd": float(np.std(g_pcc)) if g_pcc else nan,
        "n": int(len(rmse)),
        "groups": len(keys),
    }


def summarise(
    pred_deg: np.ndarray,
    true_deg: np.ndarray,
    subject: np.ndarray,
    terrain: np.ndarray,
    transition: np.ndarray,
) -> dict:
    """The report: {"overall": {...}, "terrain": {"LW": {...}, ...}, "transitions": {...}}."""
    rmse, pcc = stride_rmse(pred_deg, true_deg), stride_pcc(pred_deg, true_deg)
    subject, terrain = np.asarray(subject).astype(str), np.asarray(terrain).astype(str)
    transition = np.asarray(transition, bool)

    def part(m):
        return grouped_summary(rmse[m], pcc[m], subject[m], terrain[m])

    return {
        "overall": part(np.ones(len(rmse), bool)),
        "terrain": {t: part(terrain == t) for t in TERRAIN_LABELS if np.any(terrain == t)},
        "transitions": part(transition),
    }


def format_report(report: dict) -> str:
    """A small text table of a ``summarise`` report."""
    lines = [f"{'part':<12} {'RMSE deg':>16} {'PCC':>16} {'strides':>8}"]

    def row(name, r):
        lines.append(
            f"{name:<12} {r['rmse_deg']:>8.3f} +- {r['rmse_sd_deg']:<5.3f} "
            f"{r['pcc']:>8.3f} +- {r['pcc_sd']:<5.3f} {r['n']:>8d}"
        )

    row("overall", report["overall"])
    for t, r in report["terrain"].items():
        row(t, r)
    if report["transitions"]["n"]:
        row("transitions", report["transitions"])
    return "\n".join(lines)


def plot_terrains(
    pred_deg: np.ndarray, true_deg: np.ndarray, terrain: np.ndarray, out_dir: Path | str
) -> list[Path]:
    """Forecast vs actual, mean +- sd per terrain: one PNG with a panel per label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = [t for t in TERRAIN_LABELS if np.any(terrain == t)]
    phase = np.linspace(0, 100, np.shape(true_deg)[1])
    fig, axes = plt.subplots(
        1, max(len(labels), 1), figsize=(3.2 * max(len(labels), 1), 3), sharey=True, squeeze=False
    )
    paths = []
    for ax, t in zip(axes[0], labels, strict=False):
        m = terrain == t
        for arr, name, colour in ((true_deg, "actual", "k"), (pred_deg, "forecast", "C1")):
            mu, sd = arr[m].mean(0), arr[m].std(0)
            ax.plot(phase, mu, color=colour, label=name)
            ax.fill_between(phase, mu - sd, mu + sd, color=colour, alpha=0.2)
        ax.set_title(f"{t} (n={int(m.sum())})")
        ax.set_xlabel("gait cycle, %")
    axes[0][0].set_ylabel("thigh angle, deg (+ = flexion)")
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "forecast_vs_actual.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths
