"""Faults injected into a closed-loop run (the scenario's ``faults:`` section).

```yaml
faults:
  - {kind: imu_dropout, sensor: left_thigh, start_s: 12, duration_s: 0.3}
  - {kind: camera_blackout, start_s: 20, duration_s: 1.0}
  - {kind: forecast_nan, start_s: 30, duration_s: 2.0}
  - {kind: forecaster_error, start_s: 40, duration_s: 2.0}
```
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim.errors import ConfigError

FAULT_KINDS = ("imu_dropout", "camera_blackout", "forecast_nan", "forecaster_error")
IMU_KEYS = ("left_thigh", "right_thigh", "back")


@dataclass(frozen=True)
class Fault:
    """One injected fault: ``kind`` in FAULT_KINDS, active for [start_s, start_s + duration_s).

    ``sensor``: for ``imu_dropout`` one of ``back``, ``left_thigh``, ``right_thigh`` or
    ``all``; ignored otherwise.
    """

    kind: str
    start_s: float
    duration_s: float
    sensor: str = "all"

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ConfigError(f"fault kind {self.kind!r} is not one of {', '.join(FAULT_KINDS)}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ConfigError(f"fault start_s must be >= 0 s, got {self.start_s!r}")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ConfigError(f"fault duration_s must be > 0 s, got {self.duration_s!r}")
        if self.sensor not in (*IMU_KEYS, "all"):
            raise ConfigError(f"fault sensor {self.sensor!r} is not one of {IMU_KEYS} or 'all'")

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.duration_s
