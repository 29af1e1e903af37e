"""The paper's input normalisation, as pure functions shared by training and inference.

Kinematics: 19 channels of the previous stride (see ``KINEMATIC_CHANNELS``), each linearly
resampled to 100 samples. The thigh angle (deg) maps to ``(sin(radians(a)) + 1) / 2``;
accelerations (g) are divided by 16 and angular velocities (deg/s) by 2000, the IMUs' full
ranges. Depth (m) is clipped to [0, 5], divided by 5 and resized (bilinear) to the model's
image size. The target is the ensuing stride's thigh angle in the same sin-mapped unit range.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from forecaster.errors import InputError

if TYPE_CHECKING:
    import torch

# torch is imported inside the two functions that use it: the dataset writer (through
# forecaster.data) needs only this module's constants, and its worker processes would
# otherwise each pay torch's 1.5-3.5 s import.

STRIDE_SAMPLES = 100  # samples per stride after resampling (the paper's 100 per gait cycle)
IMU_NAMES = ("Left", "Right", "Back")  # thigh IMU left, thigh IMU right, pelvis IMU
AXES = ("X", "Y", "Z")

# The 19 kinematic channels in the released code's order; CSV columns are "Pre_" + name.
KINEMATIC_CHANNELS: tuple[str, ...] = (
    ("Thigh_Angle",)
    + tuple(f"{imu}_ACC_{ax}" for imu in IMU_NAMES for ax in AXES)
    + tuple(f"{imu}_GYRO_{ax}" for imu in IMU_NAMES for ax in AXES)
)
ACC_ROWS = slice(1, 10)
GYRO_ROWS = slice(10, 19)


@dataclass(frozen=True)
class Normalisation:
    """Constants of the input mapping; stored in every checkpoint next to the weights."""

    acc_full_scale_g: float = 16.0  # +-16 g sensor range
    gyro_full_scale_dps: float = 2000.0  # +-2000 deg/s sensor range
    depth_max_m: float = 5.0  # depth clipped to [0, 5] m, then divided by 5
    rgb_scale: float = 255.0  # 8-bit colour to [0, 1]
    samples: int = STRIDE_SAMPLES

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


PAPER_NORMALISATION = Normalisation()


def angle_to_unit(angle_deg: np.ndarray | float) -> np.ndarray:
    """Thigh angle, deg, + = flexion -> the paper's unit range ``(sin(rad(a)) + 1) / 2``."""
    return (np.sin(np.radians(np.asarray(angle_deg, dtype=np.float64))) + 1.0) / 2.0


def unit_to_angle(unit: np.ndarray | float) -> np.ndarray:
    """Inverse of ``angle_to_unit``: ``degrees(arcsin(2y - 1))``, y clipped to [0, 1]."""
    y = np.clip(np.asarray(unit, dtype=np.float64), 0.0, 1.0)
    return np.degrees(np.arcsin(2.0 * y - 1.0))


def unit_to_angle_torch(unit: torch.Tensor) -> torch.Tensor:
    """``unit_to_angle`` on tensors (kept to ops that export to ONNX)."""
    import torch

    return torch.asin(torch.clamp(2.0 * unit - 1.0, -1.0, 1.0)) * (180.0 / np.pi)


def resample(series: np.ndarray, n: int = STRIDE_SAMPLES) -> np.ndarray:
    """Linearly resample each row of ``series`` (..., T) to ``n`` evenly spaced samples.

    The first and last samples are kept; T = 1 is repeated. Time is the stride's phase.
    """
    x = np.asarray(series, dtype=np.float64)
    t = x.shape[-1]
    if t < 1:
        raise InputError("a series has no samples; need at least 1")
    if t == n:
        return x.copy()
    if t == 1:
        return np.repeat(x, n, axis=-1)
    old = np.linspace(0.0, 1.0, t)
    new = np.linspace(0.0, 1.0, n)
    flat = x.reshape(-1, t)
    out = np.stack([np.interp(new, old, row) for row in flat])
    return out.reshape(*x.shape[:-1], n)


def normalise_kinematics(
    kinematics: np.ndarray, norm: Normalisation = PAPER_NORMALISATION
) -> np.ndarray:
    """Raw previous-stride kinematics (19, T) -> model input (19, 100) float32.

    Row 0: thigh angle, deg. Rows 1-9: acc X, Y, Z of left thigh, right thigh, back IMU, g.
    Rows 10-18: gyro X, Y, Z of the same IMUs, deg/s.
    """
    k = np.asarray(kinematics, dtype=np.float64)
    if k.ndim != 2 or k.shape[0] != len(KINEMATIC_CHANNELS):
        raise InputError(f"kinematics must have shape (19, T), got {k.shape}")
    if not np.all(np.isfinite(k)):
        raise InputError("kinematics hold NaN or infinite values")
    r = resample(k, norm.samples)
    out = np.empty_like(r)
    out[0] = angle_to_unit(r[0])
    out[ACC_ROWS] = r[ACC_ROWS] / norm.acc_full_scale_g
    out[GYRO_ROWS] = r[GYRO_ROWS] / norm.gyro_full_scale_dps
    return out.astype(np.float32)


def resize_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Bilinear resize (align_corners=False, no antialias) of (H, W) or (H, W, C) to ``size``.

    Returns float32 (h, w) or (h, w, C). The same function serves the cache and ``predict``.
    """
    a = np.asarray(image, dtype=np.float32)
    if a.ndim not in (2, 3):
        raise InputError(f"an image must be (H, W) or (H, W, C), got shape {a.shape}")
    if tuple(a.shape[:2]) == tuple(size):
        return a.copy()
    import torch
    import torch.nn.functional as F

    t = torch.from_numpy(np.ascontiguousarray(a))
    t = t[None, None] if a.ndim == 2 else t.permute(2, 0, 1)[None]
    r = F.interpolate(t, size=tuple(size), mode="bilinear", align_corners=False)[0]
    return (r[0] if a.ndim == 2 else r.permute(1, 2, 0)).numpy()


def normalise_depth(
    depth_m: np.ndarray, size: tuple[int, int], norm: Normalisation = PAPER_NORMALISATION
) -> np.ndarray:
    """Depth (H, W) in metres -> (h, w) float32 in [0, 1]: clip to [0, 5] m, /5, resize."""
    d = np.asarray(depth_m, dtype=np.float32)
    if d.ndim != 2:
        raise InputError(f"a depth image must be (H, W) metres, got shape {d.shape}")
    d = np.nan_to_num(d, nan=0.0, posinf=norm.depth_max_m, neginf=0.0)
    d = np.clip(d, 0.0, norm.depth_max_m) / norm.depth_max_m
    return resize_image(d, size)


def normalise_color(
    rgb: np.ndarray, size: tuple[int, int], norm: Normalisation = PAPER_NORMALISATION
) -> np.ndarray:
    """Colour (H, W, 3) uint8 -> (3, h, w) float32 in [0, 1], resized."""
    c = np.asarray(rgb)
    if c.ndim != 3 or c.shape[2] != 3:
        raise InputError(f"a colour image must be (H, W, 3), got shape {c.shape}")
    c = c.astype(np.float32) / norm.rgb_scale
    return np.ascontiguousarray(resize_image(c, size).transpose(2, 0, 1))
