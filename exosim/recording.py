"""Collect what a run observed into arrays and write it as one ``log.npz``.

Keys (all SI units unless the name says otherwise):
- ``imu/<sensor>/t``, ``.../acc_g`` (N, 3), ``.../gyro_dps`` (N, 3), ``.../angle_deg``,
  ``.../true_angle_deg`` for each IMU (``back``, ``left_thigh``, ``right_thigh``);
- ``depth/t`` (F,), ``depth/mm`` (F, S, S) uint16 (z-depth in millimetres);
- ``exo/t``, ``exo/angle_rad`` (K, 2), ``exo/velocity_rad_s``, ``exo/torque_nm``,
  ``exo/command_nm``, ``exo/cuff_force_n`` (K, 2, 3) — [left, right];
- ``truth/t``, ``truth/thigh_deg`` (K, 2) — true thigh angle, + = flexion.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from exosim.io import write_npz
from exosim.world import Observation

import numpy as np


class RunLog:
    """Append observations during a run; ``arrays()`` / ``save(dir)`` at the end."""

    def __init__(self, keep_depth_every: int = 1):
        if keep_depth_every < 1:
            raise ValueError(f"keep_depth_every must be >= 1, got {keep_depth_every!r}")
        self.keep_depth_every = keep_depth_every
        self._imu: dict[str, list] = defaultdict(list)
        self._depth: list = []
        self._n_depth = 0
        self._exo: list = []
        self._truth: list = []

    def add(self, obs: Observation, *, command_nm=None, thigh_deg=None) -> None:
        """Record one control period's observation (plus the command and ground truth)."""
        for s in obs.imu:
            self._imu[s.sensor].append(s)
        for f in obs.depth:
            if self._n_depth % self.keep_depth_every == 0:
                self._depth.append((f.t, f.to_mm_uint16()))
            self._n_depth += 1
        if obs.exo is not None:
            cmd = np.zeros(2) if command_nm is None else np.asarray(command_nm, float)
            self._exo.append((obs.exo, cmd))
        if thigh_deg is not None:
            self._truth.append((obs.t, np.asarray(thigh_deg, float)))

    def imu_series(self, sensor: str) -> dict[str, np.ndarray]:
        """Arrays of one IMU: t, acc_g, gyro_dps, angle_deg, true_angle_deg."""
        ss = self._imu.get(sensor, [])
        return {
            "t": np.array([s.t for s in ss]),
            "acc_g": np.array([s.acc_g for s in ss]).reshape(-1, 3),
            "gyro_dps": np.array([s.gyro_dps for s in ss]).reshape(-1, 3),
            "angle_deg": np.array([s.angle_deg for s in ss]),
            "true_angle_deg": np.array([s.true_angle_deg for s in ss]),
        }

    def arrays(self) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for name in sorted(self._imu):
            for k, v in self.imu_series(name).items():
                out[f"imu/{name}/{k}"] = v
        if self._depth:
            out["depth/t"] = np.array([t for t, _ in self._depth])
            out["depth/mm"] = np.stack([im for _, im in self._depth])
        if self._exo:
            out["exo/t"] = np.array([e.t for e, _ in self._exo])
            out["exo/angle_rad"] = np.stack([e.angle_rad for e, _ in self._exo])
            out["exo/velocity_rad_s"] = np.stack([e.velocity_rad_s for e, _ in self._exo])
            out["exo/torque_nm"] = np.stack([e.torque_nm for e, _ in self._exo])
            out["exo/command_nm"] = np.stack([c for _, c in self._exo])
            out["exo/cuff_force_n"] = np.stack([e.cuff_force_n for e, _ in self._exo])
        if self._truth:
            out["truth/t"] = np.array([t for t, _ in self._truth])
            out["truth/thigh_deg"] = np.stack([v for _, v in self._truth])
        return out

    def save(self, out_dir: str | Path, name: str = "log.npz") -> Path:
        path = Path(out_dir) / name
        write_npz(path, **self.arrays())
        return path
