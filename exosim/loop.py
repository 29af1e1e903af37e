"""The closed loop: IMUs and camera -> stride events -> forecaster -> controller -> exo torque.

:class:`ExoAssist` is the exo's own computer, fed one :class:`~exosim.world.Observation` per
control tick; it sees only the sensors (never the simulator's truth), except for the
``oracle`` forecaster, which is by definition the gait engine's intention:

1. every thigh IMU sample goes to that leg's causal MHE detector
   (:class:`exosim.strides.mhe.OnlineMheDetector`) and its phase estimator
   (:mod:`controllers.phase`, told about each detected MHE);
2. at each detected MHE of a leg the previous stride's 19 channels (MHE to MHE, raw units,
   the order of the paper) are cut from the IMU buffer, the key frames are the last camera
   frames at or before the two MHEs, and the forecaster is called by name; the forecast
   takes effect ``latency_s`` later (until then the previous trajectory holds);
3. each leg's controller turns (phase, thigh angle, rate, sensor freshness) into a torque
   command; the world holds it for the control period.

Faults come from the scenario's ``faults:`` section (:class:`Fault`): an IMU dropout or a
camera blackout removes that sensor's samples in the window, ``forecast_nan`` replaces the
forecast with NaNs, ``forecaster_error`` makes the call raise. None of them stops the run;
``faults_handled`` counts what the safety layer did.

:func:`run_closed_loop` walks a scenario with the gait engine and this stack and returns
the logs that :mod:`exosim.scoring` scores.
"""

from __future__ import annotations

import math
import sys
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field

from exosim import conventions as cv
from exosim.errors import ConfigError
from exosim.faults import IMU_KEYS, Fault
from exosim.gait.dynamics import rate_limit
from exosim.recordings import NullRecorder
from exosim.sensors.imu import ImuSample
from exosim.strides.mhe import OnlineMheDetector

import numpy as np

from controllers.base import ControllerInput, TorqueLimits
from controllers.baselines import SplineTorqueConfig, SplineTorqueController, ZeroTorqueController
from controllers.impedance import ImpedanceConfig, ImpedanceController
from controllers.phase import DEFAULT_ESTIMATOR, ESTIMATORS, PhaseEstimate, ThighSample
from forecaster.data import StrideSignals

CONTROLLERS = ("impedance", "zero", "spline")
ORACLE = "oracle"
# Modelled forecast latency, s, when none is configured: the model's CPU latency at batch 1
# on one thread (BENCHMARKS.md), rounded up; fixed numbers keep runs deterministic.
NOMINAL_LATENCY_S = {"sftik:small": 0.005, "sftik:paper": 0.15, "sftik": 0.005}


@dataclass(frozen=True)
class LoopConfig:
    """What runs on the exo. ``latency_s`` None: the nominal latency of the forecaster."""

    forecaster: str = ORACLE
    checkpoint: str | None = None
    controller: str = "impedance"
    phase_estimator: str = DEFAULT_ESTIMATOR
    latency_s: float | None = None
    impedance: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    spline: SplineTorqueConfig = field(default_factory=SplineTorqueConfig)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ConfigError(f"controller {self.controller!r} is not one of {CONTROLLERS}")
        if self.phase_estimator not in ESTIMATORS:
            raise ConfigError(
                f"phase estimator {self.phase_estimator!r} is not one of {sorted(ESTIMATORS)}"
            )
        if self.latency_s is not None and not (self.latency_s >= 0):
            raise ConfigError(f"latency_s must be >= 0, got {self.latency_s!r}")

    def resolved_latency_s(self) -> float:
        if self.latency_s is not None:
            return float(self.latency_s)
        name = self.forecaster if ":" in self.forecaster else f"{self.forecaster}"
        return NOMINAL_LATENCY_S.get(name, 0.0)


def make_controller(config: LoopConfig, limits: TorqueLimits):
    """One leg's controller of ``config.controller``, limited to the exo's torque and rate."""
    from dataclasses import replace

    if config.controller == "impedance":
        return ImpedanceController(replace(config.impedance, limits=limits))
    if config.controller == "spline":
        return SplineTorqueController(replace(config.spline, limits=limits))
    return ZeroTorqueController()


class ImuBuffer:
    """The IMU samples of a run on the left thigh IMU's clock (all three share it)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.rows: list[np.ndarray] = []  # per tick: (2 thigh deg, back deg, 9 acc, 9 gyro)
        self._pending: dict[str, ImuSample] = {}

    def add(self, s: ImuSample) -> None:
        self._pending[s.sensor] = s
        if len(self._pending) == 3 and len({p.t for p in self._pending.values()}) == 1:
            p = self._pending
            row = np.concatenate(
                [
                    [p["left_thigh"].angle_deg, p["right_thigh"].angle_deg, p["back"].angle_deg],
                    np.concatenate([p[k].acc_g for k in IMU_KEYS]),
                    np.concatenate([p[k].gyro_dps for k in IMU_KEYS]),
                ]
            )
            self.t.append(p["left_thigh"].t)
            self.rows.append(row)
            self._pending = {}

    def stride(self, side: str, t0: float, t1: float) -> np.ndarray | None:
        """(19, T) kinematics of ``side`` between times t0 and t1 (both included), or None."""
        if not self.t:
            return None
        tt = np.asarray(self.t)
        i0 = int(np.searchsorted(tt, t0 - 1e-6))
        i1 = int(np.searchsorted(tt, t1 + 1e-6))
        if i1 - i0 < 10:
            return None
        a = np.asarray(self.rows[i0:i1])  # (T, 21)
        k = 0 if side == "left" else 1
        sig = StrideSignals(
            thigh_deg=a[:, k],
            back_deg=a[:, 2],
            acc_g=a[:, 3:12].T.reshape(3, 3, -1),
            gyro_dps=a[:, 12:21].T.reshape(3, 3, -1),
        )
        return sig.kinematics()


@dataclass
class LegState:
    detector: OnlineMheDetector
    estimator: object
    controller: object
    mhe_t: list[float] = field(default_factory=list)
    pending: deque = field(default_factory=deque)  # (t_effective, forecast deg (100,), t_mhe)
    phase: PhaseEstimate | None = None
    theta_rad: float = 0.0
    omega_rad_s: float = 0.0
    forecasts: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (MHE t, deg)


class ExoAssist:
    """The exo's online stack for both legs (see the module docstring).

    ``forecast_fn(side, kin (19, T), img_prev, img_next, t_mhe) -> (100,) deg``.
    """

    def __init__(
        self,
        config: LoopConfig,
        limits: TorqueLimits,
        forecast_fn: Callable[..., np.ndarray],
        control_dt_s: float,
        faults: tuple[Fault, ...] = (),
    ):
        from controllers.safety import SensorWatchdog

        self.config = config
        self.forecast_fn = forecast_fn
        self.dt = control_dt_s
        self.latency_s = config.resolved_latency_s()
        self.faults = tuple(faults)
        self.imu = ImuBuffer()
        self.frames: deque = deque(maxlen=64)  # (t, depth m)
        self.watchdog = SensorWatchdog()
        est = ESTIMATORS[config.phase_estimator]
        self.legs = {
            s: LegState(OnlineMheDetector(), est(), make_controller(config, limits))
            for s in cv.SIDES
        }
        self.counts: Counter[str] = Counter()
        self.command = np.zeros(2)
        self.desired_rad = np.full(2, np.nan)

    # --- per tick --------------------------------------------------------------------------
    def update(self, obs) -> np.ndarray:
        """One control tick: the torque command [left, right], N m, + = flexion."""
        t = obs.t
        imu = [s for s in obs.imu if not self._dropped(s.sensor, t)]
        depth = () if self._active("camera_blackout", t) else obs.depth
        for s in imu:
            self.imu.add(s)
            self.watchdog.imu(s.sensor, s.t)
            if s.sensor.endswith("_thigh"):
                self._thigh_sample(s.sensor.removesuffix("_thigh"), s)
        for f in depth:
            self.frames.append((f.t, f.depth_m))
            self.watchdog.camera(f.t)
        status = self.watchdog.status(t)
        cmd = np.zeros(2)
        for k, side in enumerate(cv.SIDES):
            leg = self.legs[side]
            while leg.pending and leg.pending[0][0] <= t + 1e-9:
                _, theta_d, t_mhe = leg.pending.popleft()
                if hasattr(leg.controller, "set_forecast"):
                    leg.controller.set_forecast(theta_d, t)
                if hasattr(leg.estimator, "set_reference"):  # the forecast-aligned phase
                    leg.estimator.set_reference(theta_d, t_mhe)
            if leg.phase is None:
                continue
            cin = ControllerInput(
                t, leg.phase, leg.theta_rad, leg.omega_rad_s, status.imu_ok, status.camera_ok
            )
            cmd[k] = leg.controller.step(cin, self.dt)
            ref = getattr(leg.controller, "last_reference", None)
            self.desired_rad[k] = ref[0] if ref is not None else np.nan
        self.command = cmd
        return cmd

    def _thigh_sample(self, side: str, s: ImuSample) -> None:
        leg = self.legs[side]
        ev = leg.detector.step(s.t, s.angle_deg)
        sample = ThighSample.from_imu(s)
        revised = ev is not None and ev.revises and bool(leg.mhe_t)
        if revised:  # the last MHE moved to a deeper minimum: the phase restarts from there
            timer = getattr(leg.estimator, "timer", None)
            if timer is not None:
                timer.move_last(ev.t)
        mhe_event = ev.t if ev is not None and not revised else False
        leg.phase = leg.estimator.update(sample, s.t, mhe_event=mhe_event)
        leg.theta_rad = math.radians(sample.angle_deg)
        leg.omega_rad_s = math.radians(sample.rate_dps)
        if ev is not None:
            if revised:  # forecast again from the revised stride; drop the replaced one's
                old = leg.mhe_t[-1]
                leg.mhe_t[-1] = ev.t
                leg.pending = deque(p for p in leg.pending if p[2] != old)
            else:
                leg.mhe_t.append(ev.t)
            if len(leg.mhe_t) >= 2:
                self._forecast(side, leg, leg.mhe_t[-2], ev.t, s.t)

    def _forecast(self, side: str, leg: LegState, t_prev: float, t_mhe: float, t_now: float):
        kin = self.imu.stride(side, t_prev, t_mhe)
        img_prev, img_next = self._key_frame(t_prev), self._key_frame(t_mhe)
        if kin is None or img_prev is None or img_next is None:
            self.counts["forecast_skipped_no_data"] += 1
            return
        try:
            if self._active("forecaster_error", t_now):
                raise RuntimeError("injected forecaster_error")
            theta_d = np.asarray(self.forecast_fn(side, kin, img_prev, img_next, t_mhe), float)
            if self._active("forecast_nan", t_now):
                theta_d = np.full(100, np.nan)
        except Exception:  # noqa: BLE001  (a forecaster failure must never stop the run)
            self.counts["forecaster_error"] += 1
            return
        if theta_d.shape != (100,):
            self.counts["forecast_bad_shape"] += 1
            return
        leg.forecasts.append((t_mhe, theta_d))  # scored as the forecaster made it
        offered = repair_forecast_steps(theta_d, self.config.impedance.forecast_limits.max_step_deg)
        if offered is not theta_d:
            self.counts["forecast_step_repaired"] += 1
        leg.pending.append((t_now + self.latency_s, offered, t_mhe))

    def _key_frame(self, t: float) -> np.ndarray | None:
        best = None
        for ft, d in self.frames:
            if ft <= t + 1e-9:
                best = d
        return best

    def _active(self, kind: str, t: float) -> bool:
        return any(f.kind == kind and f.active(t) for f in self.faults)

    def _dropped(self, sensor: str, t: float) -> bool:
        return any(
            f.kind == "imu_dropout" and f.active(t) and f.sensor in (sensor, "all")
            for f in self.faults
        )

    def faults_handled(self) -> dict[str, int]:
        out: Counter[str] = Counter(self.counts)
        out.update(self.watchdog.faults_handled)
        for leg in self.legs.values():
            out.update(getattr(leg.controller, "faults_handled", Counter()))
        return dict(sorted(out.items()))


# --- the whole run ---------------------------------------------------------------------------
@dataclass(eq=False)
class LoopRun:
    """Per-tick logs of a closed-loop run (arrays, SI units unless named) and its truth."""

    ticks: dict[str, np.ndarray]
    truth: dict  # side -> exosim.gait.truth.LegTruth
    forecasts: dict[str, list[tuple[float, np.ndarray]]]
    faults_handled: dict[str, int]
    fell: bool
    sim_s: float
    wall_s: float
    peak_torque_limit_nm: float


def build_forecast_fn(
    config: LoopConfig, engine, clock: Callable[[], float] | None = None
) -> Callable[..., np.ndarray]:
    """``forecast_fn`` for :class:`ExoAssist`: the named forecaster, or the oracle
    (``clock()``: simulation time now, s; see :func:`oracle_forecast_fn`)."""
    if config.forecaster == ORACLE:
        return oracle_forecast_fn(engine, clock, config.impedance.forecast_limits.max_step_deg)
    from forecaster import load_forecaster

    fc = load_forecaster(config.forecaster, config.checkpoint)

    def learned(side, kin, img_prev, img_next, t_mhe):
        # terrain-mean is a reference that is told the coming stride's true label
        return fc.predict(kin, img_prev, img_next, terrain=upcoming_label(engine, side))

    return learned


def oracle_stride_window(
    planned_mhe: np.ndarray, tau_mhe: float, t_end: float
) -> tuple[float, float]:
    """(start, duration), s of reference time, of the oracle's stride for an MHE detected at
    reference time ``tau_mhe``: it starts there and lasts as long as the planned stride that
    starts at the planned MHE nearest to it (``planned_mhe``: the leg's planned MHE times,
    increasing). After the last planned MHE it runs to ``t_end`` (at least 0.5 s).

    The person's thigh minimum comes 0.05-0.2 s before the plan's MHE (0.18 s on stairs, the
    thigh's minimum is flat there); a stride cut from the planned MHE is that much out of
    phase with the controller's phase, which starts at the detected MHE.

    >>> oracle_stride_window(np.array([1.0, 2.0, 3.25]), 1.75, 9.0)
    (1.75, 1.25)
    """
    m = np.asarray(planned_mhe, float)
    if m.size == 0:
        return float(tau_mhe), max(float(t_end) - float(tau_mhe), 0.5)
    k = int(np.argmin(np.abs(m - tau_mhe)))
    dur = m[k + 1] - m[k] if k + 1 < m.size else float(t_end) - float(tau_mhe)
    return float(tau_mhe), float(max(dur, 0.5))


ORACLE_STEP_MARGIN = 0.9  # the oracle's steps stay this far inside the forecast guard's limit
ORACLE_SNAP_S = 0.15  # the oracle stride's ends move to the intended thigh's minimum this near
# A forecast whose steepest step is over the guard's limit by at most this factor is rate-
# limited (zero phase) to STEP_REPAIR_MARGIN of the limit before the controller sees it,
# instead of being rejected whole (the guard then holds the previous stride's trajectory).
# SFTIK's stair-ascent forecasts reach 8.2-9.9 deg per 1/100 stride on some subjects (limit
# 8): route.yaml seed 3, 2026-12-22, SFTIK tracking S05 5.72 -> 4.13 deg (SA 8.09 -> 3.60,
# 4 forecasts rejected -> 0), S09 4.79 -> 4.17 (SA 6.24 -> 3.01), S08 unchanged (none over).
# A forecast further over the limit is passed on as it is, and the guard rejects it.
STEP_REPAIR_FACTOR = 1.25
STEP_REPAIR_MARGIN = 0.95


def repair_forecast_steps(forecast: np.ndarray, max_step_deg: float) -> np.ndarray:
    """``forecast`` (100,) deg, or a new array rate-limited (zero phase,
    :func:`exosim.gait.dynamics.rate_limit`) to ``STEP_REPAIR_MARGIN * max_step_deg`` when
    its largest step exceeds ``max_step_deg`` by at most ``STEP_REPAIR_FACTOR`` (finite
    values only; anything else is returned as it is, for the forecast guard to judge).

    >>> f = np.r_[np.zeros(50), np.full(50, 9.0)]
    >>> g = repair_forecast_steps(f, 8.0)
    >>> g is f, float(np.abs(np.diff(g)).max()) <= 7.6 + 1e-9
    (False, True)
    >>> h = 2 * f  # a jump of 18 deg: left to the guard
    >>> repair_forecast_steps(h, 8.0) is h
    True
    """
    a = np.asarray(forecast, float)
    if a.ndim != 1 or a.size < 2 or not np.all(np.isfinite(a)):
        return forecast
    step = float(np.max(np.abs(np.diff(a))))
    if max_step_deg < step <= STEP_REPAIR_FACTOR * max_step_deg:
        return rate_limit(a, 1.0, STEP_REPAIR_MARGIN * max_step_deg)
    return forecast


def _intended_minimum(engine, side: str, t: float) -> float:
    """Reference time (s) of the lowest intended thigh angle within ``ORACLE_SNAP_S`` of t."""
    g = t + np.arange(-ORACLE_SNAP_S, ORACLE_SNAP_S + 1e-9, 0.005)
    return float(g[int(np.argmin(engine.intended_thigh_deg(side, g)))])


def oracle_forecast_fn(
    engine, clock: Callable[[], float] | None = None, max_step_deg: float | None = None
):
    """The oracle ``forecast_fn``: the engine's intended thigh angle (deg, (100,)) for the
    stride that starts at the detected MHE ``t_mhe``, in the thigh IMU's frame.

    - timing: the stride starts at the reference time of the detected MHE (the engine's
      clock now, less the detection delay ``clock() - t_mhe``; the clock runs within 25 %
      of real time) and lasts as long as the planned stride (:func:`oracle_stride_window`),
      sampled at 100 points uniform in time; ``clock`` None: the MHE is taken to be now;
      then both ends move to the intended thigh's minimum within ``ORACLE_SNAP_S`` (when
      the stride stays >= 0.5 s): a stride runs from MHE to MHE, as every forecaster's
      does, so the forecast-aligned phase maps it like theirs (route.yaml, S08 seed 3,
      aligned phase: oracle forecast RMSE 5.5 -> 3.9 deg, tracking 5.7 -> 4.1 deg);
    - angle: the IMU's angle is zero at the standing calibration pose, the reference's is
      the thigh's inclination (about +4 deg while standing), so the reference's thigh angle
      at its start (the pose the world calibrates in) is subtracted;
    - steps: with ``max_step_deg`` (:func:`build_forecast_fn` passes the impedance
      controller's ``ForecastLimits.max_step_deg``) the forecast is rate-limited, zero phase
      (:func:`exosim.gait.dynamics.rate_limit`), to ``ORACLE_STEP_MARGIN`` of it. The set
      point moves 8.5 deg per 1/100 stride (median; up to 10) on stair ascent just after toe
      off and up to 13 on stair descent, where the thigh itself moves at most 6.8 and 9.1
      (route.yaml S01..S10, transparent exo): the guard rejected those forecasts and held the
      previous stride's trajectory for the whole stride (5 of S08 seed 3's, on the first
      ascent and at the ends of the descents; its oracle SA tracking RMSE 3.74 -> 2.84 deg,
      transitions 5.52 -> 4.83 with the limit).

    Measured on route.yaml, S08 seed 3, zero torque, 26 strides in the first 18 s: a
    forecast's RMSE against the stride the thigh IMU then measured was 4-20 deg (median 10,
    16-19 on stairs) cut from planned MHE to MHE without the offset, 1.4-10 (median 3.6) now.
    """
    zero: dict[str, float] = {}

    def oracle(side, kin, img_prev, img_next, t_mhe):
        ref = engine.reference
        if side not in zero:
            zero[side] = float(np.asarray(ref.thigh_deg(side, ref.t0)).reshape(-1)[0])
        delay = max(clock() - float(t_mhe), 0.0) if clock is not None else 0.0
        tau_mhe = max(float(engine.tau) - delay, float(ref.t0))
        a, dur = oracle_stride_window(ref.mhe_times(side), tau_mhe, ref.t_end)
        a2, b2 = (_intended_minimum(engine, side, x) for x in (a, a + dur))
        if b2 - a2 >= 0.5:
            a, dur = a2, b2 - a2
        ts = a + dur * np.arange(100) / 100.0
        out = np.asarray(engine.intended_thigh_deg(side, ts), float) - zero[side]
        if max_step_deg is not None:
            out = rate_limit(out, 1.0, ORACLE_STEP_MARGIN * max_step_deg)
        return out

    return oracle


def _rerun_extras(rows: dict[str, list]) -> dict[str, float]:
    """This tick's loop signals for the rerun recording (degrees, N m, phase)."""
    out = {}
    for k, side in enumerate(cv.SIDES):
        out[f"thigh/{side}/actual_deg"] = float(rows["thigh_deg"][-1][k])
        out[f"thigh/{side}/desired_deg"] = float(rows["desired_deg"][-1][k])
        out[f"gait/{side}/phase"] = float(rows["phase_est"][-1][k])
        out[f"exo/{side}/command_nm"] = float(rows["command_nm"][-1][k])
    return out


def upcoming_label(engine, side: str) -> str:
    """Label of the next footstep ``side`` lands on after the engine's reference time."""
    from exosim.gait.truth import stride_labels

    tau = float(engine.tau)
    return stride_labels(engine.reference.plan, side, np.zeros(2), np.array([tau, tau]))[0]


def run_closed_loop(
    scenario,
    config: LoopConfig,
    *,
    seed: int | None = None,
    faults=(),
    progress=None,
    recorder_factory=None,
) -> LoopRun:
    """Walk ``scenario`` with the gait engine while ``config`` drives the exo; log everything.

    ``recorder_factory(world)`` -> a rerun recorder (``exosim.recordings``) fed every tick
    with the thigh angle (actual, desired), the phase estimate and the exo command, and at
    the end with the truth events, forecasts and per-stride scores
    (:func:`exosim.recordings.timeline.log_closed_loop`).
    """
    from exosim.gait.engine import GaitEngine
    from exosim.gait.truth import TruthRecorder, derive
    from exosim.world import World

    if scenario.exo is None:
        raise ConfigError(f"{scenario.source}: the closed loop needs an exo (exo: none given)")
    engine = GaitEngine(seed=seed)
    world = World(scenario, driver=engine)
    rec = None
    torch_threads = None
    rows: dict[str, list] = {
        k: []
        for k in (
            "t",
            "command_nm",
            "exo_torque_nm",
            "exo_velocity_rad_s",
            "cuff_force_n",
            "thigh_deg",
            "desired_deg",
            "phase_est",
            "human_hip_nm",
        )
    }
    try:
        obs = world.reset(seed=seed)
        limits = TorqueLimits.from_exo(scenario.exo)
        assist = ExoAssist(
            config,
            limits,
            build_forecast_fn(config, engine, clock=lambda: float(world.data.time)),
            world.timing.control_dt_s,
            faults,
        )
        torch_threads = _one_torch_thread()
        truth = TruthRecorder(world, engine)
        rec = recorder_factory(world) if recorder_factory is not None else None
        hip = [cv.human_joint_names().index(cv.sided("hip_flex", s)) for s in cv.SIDES]
        t_max = scenario.duration_s if scenario.duration_s is not None else math.inf
        t_end = min(engine.reference.t_end, t_max)
        wall0 = time.perf_counter()
        cmd = np.zeros(2)
        while not engine.done and obs.t < t_max - 1e-9:
            obs = world.step(cmd)
            truth.record(world, engine)
            cmd = assist.update(obs)
            r = rows
            r["t"].append(obs.t)
            r["command_nm"].append(cmd.copy())
            r["exo_torque_nm"].append(obs.exo.torque_nm.copy())
            r["exo_velocity_rad_s"].append(obs.exo.velocity_rad_s.copy())
            r["cuff_force_n"].append(obs.exo.cuff_force_n.copy())
            r["thigh_deg"].append(np.degrees([assist.legs[s].theta_rad for s in cv.SIDES]))
            r["desired_deg"].append(np.degrees(assist.desired_rad))
            r["phase_est"].append(
                [assist.legs[s].phase.phase if assist.legs[s].phase else np.nan for s in cv.SIDES]
            )
            r["human_hip_nm"].append(world.data.actuator_force[world.handles.human_actuators[hip]])
            if rec is not None:
                rec.log_tick(obs, extras=_rerun_extras(r))
            if progress is not None:
                progress(obs.t, t_end)
        wall = time.perf_counter() - wall0
        tr = truth.arrays()
        ticks = {k: np.asarray(v) for k, v in rows.items()}
        legs = derive(tr, engine.reference)
        # truth is recorded at the same ticks, right after each step
        ticks["phase_true"] = np.stack([legs[s].phase for s in cv.SIDES], axis=1)
        run = LoopRun(
            ticks=ticks,
            truth=legs,
            forecasts={s: assist.legs[s].forecasts for s in cv.SIDES},
            faults_handled=assist.faults_handled(),
            fell=bool(engine.fell),
            sim_s=float(ticks["t"][-1]) if len(ticks["t"]) else 0.0,
            wall_s=wall,
            peak_torque_limit_nm=float(scenario.exo.peak_torque_nm),
        )
        if rec is not None and not isinstance(rec, NullRecorder):
            from exosim.recordings.timeline import log_closed_loop

            log_closed_loop(rec, run, faults)
    finally:
        if torch_threads is not None:
            import torch

            torch.set_num_threads(torch_threads)
        if rec is not None:
            rec.close()
        world.close()
    return run


def _one_torch_thread() -> int | None:
    """Put torch's intra-op pool at one thread while the loop runs (when a forecaster has
    loaded torch); returns the count to restore, or None. A forecast then does not depend on
    how many cores the process may use: two threads sum in another order than one, about
    1e-7 deg apart, and over route.yaml the walk's chaos grew that into 0.1 deg of tracking
    RMSE (S08 seed 3: 4.32 unpinned against 4.44 under ``taskset -c 0``). The latency the
    loop models (``NOMINAL_LATENCY_S``) is the one-thread latency too."""
    if "torch" not in sys.modules:
        return None
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    return n
