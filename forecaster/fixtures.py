"""Synthetic datasets in the released layout, for tests and demos (no simulator needed).

Each stride's thigh angle follows ``offset[terrain] + amp[subject] * cos(2 pi phase)``
(deg, + = flexion); its depth image (written at the start of the stride) shows a
terrain-specific pattern, so the ensuing stride is predictable from ``image_next`` (the
offset) plus the previous stride's swing (the amplitude): a model can learn it, and
neither a constant nor the last stride can.
"""

from __future__ import annotations

from pathlib import Path

from exosim.conventions import TERRAIN_LABELS

import numpy as np

from forecaster.data import SIDES, StrideRecord, StrideSignals, write_run

OFFSET_DEG = {"LW": 10.0, "SA": 25.0, "SD": 0.0, "RA": 17.0, "RD": 5.0}  # mean thigh angle


def _signals(terrain: str, amp: float, n: int, rng: np.random.Generator) -> StrideSignals:
    phase = np.linspace(0.0, 1.0, n)
    a = amp
    thigh = OFFSET_DEG[terrain] + a * np.cos(2 * np.pi * phase)  # starts at an extremum
    dthigh = -a * 2 * np.pi * np.sin(2 * np.pi * phase) / (n / 100.0)  # deg/s at 100 Hz
    acc = rng.normal(0.0, 0.02, (3, 3, n))
    acc[:, 2] += 1.0  # gravity on the IMUs' z axes, g
    acc[0, 0] += 0.3 * np.sin(np.radians(thigh))
    gyro = rng.normal(0.0, 2.0, (3, 3, n))
    gyro[0, 1] += dthigh
    back = 5.0 + rng.normal(0.0, 0.3, n)
    return StrideSignals(thigh_deg=thigh, back_deg=back, acc_g=acc, gyro_dps=gyro)


def depth_pattern(terrain: str, hw: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A (H, W) depth frame in metres whose vertical profile encodes the terrain label."""
    h, w = hw
    rows = np.linspace(0.0, 1.0, h)[:, None]
    k = TERRAIN_LABELS.index(terrain)
    base = 1.0 + 3.0 * (1.0 - rows)  # ground plane: far at the top of the frame
    steps = 0.4 * np.sign(np.sin(2 * np.pi * (k + 1) * rows))  # label-specific banding
    img = base + steps * (k > 0) + 0.15 * k + rng.normal(0.0, 0.01, (h, w))
    return np.broadcast_to(img, (h, w)).astype(np.float32)


def write_fixture(
    root: Path | str,
    subjects: tuple[str, ...] = ("S01", "S02", "S03"),
    runs: tuple[str, ...] = ("01",),
    strides: int = 12,
    image_hw: tuple[int, int] = (48, 64),
    seed: int = 0,
    color: bool = False,
) -> dict[tuple[str, str, str], list[StrideRecord]]:
    """Write a fixture dataset; returns the records per (subject, run, side)."""
    rng = np.random.default_rng(seed)
    out: dict[tuple[str, str, str], list[StrideRecord]] = {}
    for si, subject in enumerate(subjects):
        amp = 20.0 + 4.0 * si
        for run in runs:
            labels = [
                TERRAIN_LABELS[(j // 3 + si) % len(TERRAIN_LABELS)] for j in range(strides + 1)
            ]
            depth: dict[str, np.ndarray] = {}
            colors: dict[str, np.ndarray] = {}
            for side_i, side in enumerate(SIDES):
                frames = [f"{1000 * side_i + j:06d}.png" for j in range(strides + 1)]
                for name, lab in zip(frames, labels, strict=True):
                    depth[name] = depth_pattern(lab, image_hw, rng)
                    if color:
                        colors[name] = (
                            np.clip(depth[name][..., None] / 5.0, 0, 1) * [255, 128, 64]
                        ).astype(np.uint8)
                sig = [_signals(lab, amp, int(rng.integers(90, 130)), rng) for lab in labels]
                rows = [
                    StrideRecord(frames[j], frames[j + 1], labels[j + 1], sig[j], sig[j + 1])
                    for j in range(strides)
                ]
                out[(subject, run, side)] = rows
                last = side == SIDES[-1]  # by now ``depth`` holds both sides' frames
                write_run(
                    Path(root) / subject / run,
                    side,
                    rows,
                    depth if last else None,
                    (colors or None) if last else None,
                )
    return out
