"""Sensor scheduling on the simulation clock: rate, delay, and the uniform ``poll`` interface.

Every sensor of the world is a :class:`Sensor`. The world loop treats them all alike::

    for s in sensors:
        s.check_tick(control_dt)            # once: does the rate fit the loop?
        s.reset(model, data, rng)           # once per episode, data forward-computed
    while running:
        ...step physics to time t...
        for s in sensors:
            for sample in s.poll(model, data, t):
                ...route by type(sample)...

Timing
------
After ``reset`` at simulation time ``t0`` (``data.time``), the nominal sample times are
``t_k = t0 + k * period_s`` (k = 1, 2, ...: the first sample comes one period after the
reset; a period of 0 means a sample at every poll). ``poll(model, data, t)`` measures at the first
poll with ``t >= t_k - TIME_EPS_S`` (so rounding in an accumulated clock never loses a
sample) and skips any other nominal times that fell into the same poll interval (which
``check_tick`` rules out for sensors whose period must be a whole number of ticks).

``Sample.t`` is the **measurement time**: the poll time ``t`` at which the sensor read the
physics state. With a delay, that sample is handed out by the first poll with
``t >= t_meas + delay_s - TIME_EPS_S`` (delivery is quantised to the poll ticks; a delay that
is a whole number of ticks is exact). Values are what ``data`` holds at the poll: after
``mj_step`` MuJoCo's derived quantities (``sensordata``, site poses) describe the state at the
start of the last physics step, a lag of one physics step that all sensors share.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from typing import Any

import mujoco
import numpy as np

TIME_EPS_S = 1e-9  # tolerance on clock comparisons, s
_RATIO_TOL = 1e-6  # relative tolerance on "period is a whole number of ticks"


def period_from_rate(rate_hz: float | None) -> float:
    """Sample period, s, of a rate in Hz; ``None`` (every poll) gives 0.0.

    Raises ValueError for a rate that is not a positive finite number.
    """
    if rate_hz is None:
        return 0.0
    if not (isinstance(rate_hz, int | float) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"sensor rate must be a positive number of Hz, got {rate_hz!r}")
    return 1.0 / float(rate_hz)


def check_period_fits_tick(period_s: float, tick_s: float, *, jitter_ok: bool = False) -> None:
    """Check that a sensor with ``period_s`` can be sampled by a loop ticking every ``tick_s``.

    ``period_s == 0`` (every poll) always fits. A period shorter than the tick never fits.
    Otherwise the period must be a whole number of ticks (relative tolerance 1e-6) unless
    ``jitter_ok``: then samples land on the first tick at or after each nominal time (jitter
    below one tick, mean rate exact). Raises ValueError quoting both periods.
    """
    if not (math.isfinite(tick_s) and tick_s > 0):
        raise ValueError(f"loop tick must be a positive number of seconds, got {tick_s!r}")
    if period_s == 0.0:
        return
    ratio = period_s / tick_s
    if ratio < 1.0 - _RATIO_TOL:
        raise ValueError(
            f"sensor period {period_s:.6g} s is shorter than the loop tick {tick_s:.6g} s: "
            "the loop cannot sample it"
        )
    if not jitter_ok and abs(ratio - round(ratio)) > _RATIO_TOL * ratio:
        raise ValueError(
            f"sensor period {period_s:.6g} s is not a whole multiple of the loop tick "
            f"{tick_s:.6g} s (ratio {ratio:.6g})"
        )


class Sensor(ABC):
    """A sensor sampled on the simulation clock with its own rate and delay.

    Subclasses implement ``_reset`` (resolve names to ids, draw initial noise state) and
    ``_measure`` (read ``data`` now and return one frozen sample with ``t`` = the given
    time). ``jitter_ok`` says whether a period that is not a whole number of loop ticks is
    acceptable (see :func:`check_period_fits_tick`).
    """

    jitter_ok: bool = False

    def __init__(self, name: str, rate_hz: float | None, delay_s: float = 0.0):
        if not (math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"sensor delay must be >= 0 s, got {delay_s!r}")
        self.name = name
        self.rate_hz = rate_hz
        self.delay_s = float(delay_s)
        self._period_s = period_from_rate(rate_hz)
        self._t0: float | None = None
        self._k = 1
        self._pending: deque[tuple[float, Any]] = deque()

    @property
    def period_s(self) -> float:
        """Sample period, s (0.0 = a sample at every poll)."""
        return self._period_s

    def check_tick(self, tick_s: float) -> None:
        """Raise ValueError if this sensor's period does not fit a loop ticking every tick_s."""
        check_period_fits_tick(self._period_s, tick_s, jitter_ok=self.jitter_ok)

    def next_sample_time(self) -> float:
        """Nominal time, s, of the next measurement (after reset)."""
        self._require_reset()
        return self._t0 + self._k * self._period_s

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        """Start the clock at ``data.time``, drop pending samples, reset the sensor's state.

        ``data`` must be forward-computed (``mj_forward``) at the initial state.
        """
        self._t0 = float(data.time)
        self._k = 1
        self._pending.clear()
        self._reset(model, data, rng)

    def poll(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> list[Any]:
        """Measure if a sample is due at ``t`` and return the samples delivered by ``t``.

        ``t`` is the simulation time, s, of this loop tick (normally ``data.time``).
        """
        self._require_reset()
        if t >= self._t0 + self._k * self._period_s - TIME_EPS_S:
            sample = self._measure(model, data, t)
            if self._period_s > 0:
                # next nominal time strictly after this tick
                self._k = max(self._k + 1, math.floor((t - self._t0) / self._period_s) + 1)
                while self._t0 + self._k * self._period_s <= t + TIME_EPS_S:
                    self._k += 1
            if self.delay_s == 0.0:
                if not self._pending:
                    return [sample]
            self._pending.append((t + self.delay_s, sample))
        out = []
        while self._pending and self._pending[0][0] <= t + TIME_EPS_S:
            out.append(self._pending.popleft()[1])
        return out

    def _require_reset(self) -> None:
        if self._t0 is None:
            raise RuntimeError(f"sensor {self.name!r} used before reset(model, data, rng)")

    @abstractmethod
    def _reset(
        self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator
    ) -> None: ...

    @abstractmethod
    def _measure(self, model: mujoco.MjModel, data: mujoco.MjData, t: float) -> Any: ...


def resolve_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, what: str) -> int:
    """Id of the named MuJoCo object; KeyError naming ``what`` and ``name`` if absent."""
    i = mujoco.mj_name2id(model, obj, name)
    if i < 0:
        raise KeyError(f"model has no {what} named {name!r}")
    return int(i)
