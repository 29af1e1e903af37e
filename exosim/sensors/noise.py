"""Sensor corruption: white noise, bias random walk, saturation, quantisation.

The math is in pure functions (``saturate``, ``quantise``); :class:`VectorCorruptor` holds
the bias state of one 3-axis channel and draws from one explicit ``np.random.Generator``.
Order per sample, like a MEMS sensor: true value + bias + white noise -> saturate to the
range -> quantise to the LSB.
"""

from __future__ import annotations

import math

import numpy as np

from exosim.config import ImuNoiseConfig


def saturate(value: np.ndarray, limit: float) -> np.ndarray:
    """Clip ``value`` element-wise to [-limit, +limit] (same units). ``limit <= 0``: no clip."""
    if limit <= 0:
        return np.asarray(value, dtype=float)
    return np.clip(value, -limit, limit)


def quantise(value: np.ndarray, lsb: float) -> np.ndarray:
    """Round ``value`` to the nearest multiple of ``lsb`` (half to even). ``lsb <= 0``: none."""
    if lsb <= 0:
        return np.asarray(value, dtype=float)
    return np.round(np.asarray(value, dtype=float) / lsb) * lsb


class VectorCorruptor:
    """Corrupts a 3-axis signal sampled every ``dt_s`` seconds.

    Parameters, in the signal's units: ``white_sd`` (per-sample standard deviation),
    ``bias_walk_per_sqrt_s`` (bias random walk: the bias changes by N(0, w^2 dt) per sample),
    ``range_`` (saturation, +-), ``lsb`` (quantisation step). The bias starts at zero.
    """

    def __init__(
        self, white_sd: float, bias_walk_per_sqrt_s: float, range_: float, lsb: float, dt_s: float
    ):
        for label, v in (
            ("white noise", white_sd),
            ("bias walk", bias_walk_per_sqrt_s),
            ("range", range_),
            ("lsb", lsb),
        ):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{label} must be a finite value >= 0, got {v!r}")
        if not dt_s > 0:
            raise ValueError(f"sample period must be > 0 s, got {dt_s!r}")
        self.white_sd = float(white_sd)
        self.bias_step_sd = float(bias_walk_per_sqrt_s) * math.sqrt(dt_s)
        self.range_ = float(range_)
        self.lsb = float(lsb)
        self.bias = np.zeros(3)
        self.noisy = self.white_sd > 0 or self.bias_step_sd > 0

    def reset(self) -> None:
        self.bias = np.zeros(3)

    def __call__(self, true_value: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One corrupted sample of the (3,) ``true_value``; advances the bias walk."""
        v = np.asarray(true_value, dtype=float)
        if self.noisy:
            z = rng.standard_normal(6)
            self.bias = self.bias + self.bias_step_sd * z[:3]
            v = v + self.bias + self.white_sd * z[3:]
        return quantise(saturate(v, self.range_), self.lsb)


def imu_corruptors(cfg: ImuNoiseConfig, dt_s: float) -> tuple[VectorCorruptor, VectorCorruptor]:
    """(accelerometer in g, gyro in deg/s) corruptors of an IMU sampled every ``dt_s``."""
    acc = VectorCorruptor(
        cfg.acc_white_g, cfg.acc_bias_walk_g_per_sqrt_s, cfg.acc_range_g, cfg.acc_lsb_g, dt_s
    )
    gyro = VectorCorruptor(
        cfg.gyro_white_dps,
        cfg.gyro_bias_walk_dps_per_sqrt_s,
        cfg.gyro_range_dps,
        cfg.gyro_lsb_dps,
        dt_s,
    )
    return acc, gyro
