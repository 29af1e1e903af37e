"""Sensor corruption: white noise, bias random walk, saturation, quantisation.

The math is in pure functions (``saturate``, ``quantise``); :class:`VectorCorruptor` holds
the bias state of one 3-axis channel and draws from one explicit ``np.random.Generator``.
Order per sample, like a MEMS sensor: true value + bias + white noise -> saturate to the
range -> quantise to the LSB.
"""

from __future__ import annotations

import math

from exosim.config import ImuNoiseConfig

import numpy as np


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
    """Corrupts an n-channel signal sampled every ``dt_s`` seconds.

    Parameters, per channel (a scalar applies to all ``size`` channels), in the signal's
    units: ``white_sd`` (per-sample standard deviation), ``bias_walk_per_sqrt_s`` (bias random
    walk: each sample the bias changes by N(0, w^2 dt)), ``range_`` (saturation, +-; 0 = none),
    ``lsb`` (quantisation step; 0 = none). The bias starts at zero. Each noisy sample draws
    2 n standard normals from the generator: n bias steps, then n white-noise values.
    """

    def __init__(self, white_sd, bias_walk_per_sqrt_s, range_, lsb, dt_s: float, size: int = 3):
        params = {}
        for label, v in (
            ("white noise", white_sd),
            ("bias walk", bias_walk_per_sqrt_s),
            ("range", range_),
            ("lsb", lsb),
        ):
            a = np.broadcast_to(np.asarray(v, dtype=float), (size,)).copy()
            if not (np.all(np.isfinite(a)) and np.all(a >= 0)):
                raise ValueError(f"{label} must be finite values >= 0, got {v!r}")
            params[label] = a
        if not dt_s > 0:
            raise ValueError(f"sample period must be > 0 s, got {dt_s!r}")
        self.size = size
        self.white_sd = params["white noise"]
        self.bias_step_sd = params["bias walk"] * math.sqrt(dt_s)
        self.noisy = bool(np.any(self.white_sd > 0) or np.any(self.bias_step_sd > 0))
        r = params["range"]
        self._limit = np.where(r > 0, r, np.inf)
        self._saturates = bool(np.any(r > 0))
        q = params["lsb"]
        self._lsb = np.where(q > 0, q, 1.0)
        self._inv_lsb = 1.0 / self._lsb
        self._quantised = q > 0
        self._quantises = bool(np.any(self._quantised))
        self._all_quantised = bool(np.all(self._quantised))
        self.bias = np.zeros(size)

    def reset(self) -> None:
        self.bias = np.zeros(self.size)

    def __call__(self, true_value: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One corrupted sample (a new array) of ``true_value``; advances the bias walk."""
        v = np.array(true_value, dtype=float)
        n = self.size
        if self.noisy:
            z = rng.standard_normal(2 * n)
            self.bias += self.bias_step_sd * z[:n]
            v += self.bias
            v += self.white_sd * z[n:]
        if self._saturates:
            np.minimum(v, self._limit, out=v)
            np.maximum(v, -self._limit, out=v)
        if self._quantises:
            q = np.rint(v * self._inv_lsb) * self._lsb
            v = q if self._all_quantised else np.where(self._quantised, q, v)
        return v


def imu_corruptor(cfg: ImuNoiseConfig, dt_s: float) -> VectorCorruptor:
    """6-channel corruptor of an IMU sampled every ``dt_s``: [acc x y z (g), gyro x y z (deg/s)]."""

    def both(acc: float, gyro: float) -> np.ndarray:
        return np.array([acc] * 3 + [gyro] * 3)

    return VectorCorruptor(
        both(cfg.acc_white_g, cfg.gyro_white_dps),
        both(cfg.acc_bias_walk_g_per_sqrt_s, cfg.gyro_bias_walk_dps_per_sqrt_s),
        both(cfg.acc_range_g, cfg.gyro_range_dps),
        both(cfg.acc_lsb_g, cfg.gyro_lsb_dps),
        dt_s,
        size=6,
    )
