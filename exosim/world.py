"""The world: terrain + subject (+ exo) + sensors, compiled once, stepped on one clock.

``World(scenario)`` composes the arena (``scenario.route``), the person wearing the exo
(``exosim.humanoid.build_subject_model``) and the sensors, compiles the model with the
physics options the gait engine relies on, and resolves every name to ids once
(:class:`Handles`). ``reset(seed=...)`` puts the person in quiet standing at the route's
start, runs the IMUs' standing calibration and returns the first :class:`Observation`;
``step(exo_torque_nm)`` advances one control period and returns what the sensors delivered.

A :class:`HumanDriver` (the gait engine, or :class:`exosim.scripted.ScriptedDriver`) moves
the person: it is called before every physics step and writes the human actuators (and, if
it must, a residual wrench on the pelvis that it reports itself). A driver that needs joint
servos instead of torque motors declares them before the model compiles
(``actuation(subject)``, :func:`driver_actuation`).

Clock: ``timing.physics_dt_s`` is MuJoCo's step; ``timing.control_dt_s`` the control period
(a whole multiple of the physics step: checked). The exo command is held (zero-order hold)
over each control period and reaches the motor after ``exo.command_delay_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import exosim  # noqa: F401  (MUJOCO_GL before mujoco renders)
from exosim import conventions as cv
from exosim.config import ExoConfig, SensorConfig
from exosim.errors import ConfigError
from exosim.exo import CommandHold, cuff_force_by_id
from exosim.humanoid import (
    ServoActuation,
    attach_to_arena,
    build_subject_model,
    qualified,
    segment_lengths,
    standing_pelvis_height,
)
from exosim.scenario import Scenario
from exosim.sensors.camera import DepthCamera, DepthFrame, configure_camera_intrinsics
from exosim.sensors.imu import ImuSample, add_imu_sensors, world_imus

import mujoco
import numpy as np

START_X_M = -1.0  # the person starts standing here (on the level start apron)


@dataclass(frozen=True)
class Timing:
    """Physics step and control period, s. The control period is a whole number of steps."""

    physics_dt_s: float = 0.002  # stable with implicitfast and the model's stiff contacts
    control_dt_s: float = 0.01  # 100 Hz: the IMUs' rate, a common hip-exo high-level rate

    def __post_init__(self) -> None:
        for name in ("physics_dt_s", "control_dt_s"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be a positive number of seconds, got {v!r}")
        ratio = self.control_dt_s / self.physics_dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(
                f"control period {self.control_dt_s} s must be a whole multiple of the physics "
                f"step {self.physics_dt_s} s (ratio {ratio:.6g})"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return round(self.control_dt_s / self.physics_dt_s)


@dataclass(frozen=True)
class Handles:
    """Ids and addresses of everything the loop touches, resolved once after compiling."""

    root_qpos: int  # first qpos address of the pelvis free joint (x y z qw qx qy qz)
    root_dof: int  # first dof address of the free joint
    pelvis: int  # body ids
    thigh: dict[str, int]
    shank: dict[str, int]
    foot: dict[str, int]
    joint_qpos: dict[str, int]  # human hinge name (unqualified) -> qpos address
    joint_dof: dict[str, int]  # human hinge name (unqualified) -> dof address
    human_actuators: np.ndarray  # actuator ids in conventions.human_joint_names() order
    exo_motor: dict[str, int]  # side -> actuator id (empty without exo)
    exo_hip_qpos: dict[str, int]
    exo_hip_dof: dict[str, int]
    cuff_eq: dict[str, int]  # side -> equality id of the cuff
    foot_geoms: dict[str, np.ndarray]  # side -> contact geom ids of that foot
    camera: int

    @classmethod
    def resolve(cls, model: mujoco.MjModel, with_exo: bool) -> Handles:
        def idx(obj: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(model, obj, qualified(name))
            if i < 0:
                raise KeyError(f"compiled model has no {obj.name} named {qualified(name)!r}")
            return int(i)

        J, B = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY
        root = idx(J, cv.ROOT)
        names = cv.human_joint_names()
        jq = {n: int(model.jnt_qposadr[idx(J, n)]) for n in names}
        jd = {n: int(model.jnt_dofadr[idx(J, n)]) for n in names}
        acts = np.array([idx(mujoco.mjtObj.mjOBJ_ACTUATOR, cv.muscle(n)) for n in names])
        per_side = lambda base: {s: idx(B, cv.sided(base, s)) for s in cv.SIDES}  # noqa: E731
        feet = per_side(cv.FOOT)
        foot_geoms = {
            s: np.flatnonzero((model.geom_bodyid == feet[s]) & (model.geom_contype != 0))
            for s in cv.SIDES
        }
        exo_motor, exo_q, exo_d, cuff = {}, {}, {}, {}
        if with_exo:
            for s in cv.SIDES:
                exo_motor[s] = idx(mujoco.mjtObj.mjOBJ_ACTUATOR, cv.sided(cv.EXO_MOTOR, s))
                j = idx(J, cv.sided(cv.EXO_HIP, s))
                exo_q[s], exo_d[s] = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
                cuff[s] = idx(mujoco.mjtObj.mjOBJ_EQUALITY, cv.sided(cv.EXO_CUFF, s))
        return cls(
            root_qpos=int(model.jnt_qposadr[root]),
            root_dof=int(model.jnt_dofadr[root]),
            pelvis=idx(B, cv.PELVIS),
            thigh=per_side(cv.THIGH),
            shank=per_side(cv.SHANK),
            foot=feet,
            joint_qpos=jq,
            joint_dof=jd,
            human_actuators=acts,
            exo_motor=exo_motor,
            exo_hip_qpos=exo_q,
            exo_hip_dof=exo_d,
            cuff_eq=cuff,
            foot_geoms=foot_geoms,
            camera=idx(mujoco.mjtObj.mjOBJ_CAMERA, cv.CHEST_CAMERA),
        )

    # --- typed getters (SI units, conventions' signs) ------------------------------------
    def thigh_angle(self, data: mujoco.MjData, side: str) -> float:
        """True thigh angle, rad, + = flexion (hip->knee inclination from vertical, x-z)."""
        return cv.thigh_angle(data.xpos[self.thigh[side]], data.xpos[self.shank[side]])

    def exo_angle(self, data: mujoco.MjData, side: str) -> float:
        """Exo joint angle, rad, + = flexion."""
        return float(data.qpos[self.exo_hip_qpos[side]])

    def exo_torque(self, data: mujoco.MjData, side: str) -> float:
        """Torque the exo motor applies now, N m, + = flexion."""
        return float(data.actuator_force[self.exo_motor[side]])

    def human_torque(self, data: mujoco.MjData, joint: str) -> float:
        """Torque of the person's own actuator on ``joint`` (unqualified), N m."""
        i = cv.human_joint_names().index(joint)
        return float(data.actuator_force[self.human_actuators[i]])

    def cuff_force(self, data: mujoco.MjData, side: str) -> np.ndarray:
        """Force on the thigh from the cuff, N, world frame (+x pushes the thigh forward)."""
        return cuff_force_by_id(data, self.cuff_eq[side])


@dataclass(frozen=True, eq=False)
class ExoState:
    """Exo encoders and cuff force, read at a control tick (time ``t``, s)."""

    t: float
    angle_rad: np.ndarray  # (2,) [left, right], + = flexion
    velocity_rad_s: np.ndarray  # (2,)
    torque_nm: np.ndarray  # (2,) motor torque acting now
    cuff_force_n: np.ndarray  # (2, 3) world frame, on the thigh


@dataclass(frozen=True, eq=False)
class Observation:
    """What the sensors delivered during one control period, and the time at its end."""

    t: float
    imu: tuple[ImuSample, ...] = ()
    depth: tuple[DepthFrame, ...] = ()
    exo: ExoState | None = None


class HumanDriver(Protocol):
    """Moves the person: the gait engine or a scripted motion."""

    def reset(self, world: World, rng: np.random.Generator) -> None:
        """Set the initial state in ``world.data`` (before the sensors calibrate)."""

    def apply(self, world: World, t: float) -> None:
        """Write human actuator controls (and any residual wrench) for the next physics step."""


def driver_actuation(driver, subject) -> ServoActuation | None:
    """The actuators ``driver`` needs for ``subject``, declared before the model compiles.

    A driver may define ``actuation(subject) -> ServoActuation | None``; without it (e.g.
    :class:`exosim.scripted.ScriptedDriver`) the person has torque motors.
    """
    declare = getattr(driver, "actuation", None)
    return declare(subject) if callable(declare) else None


def build_model(
    scenario: Scenario, timing: Timing, actuation: ServoActuation | None = None
) -> mujoco.MjModel:
    """Compile the scenario's arena + subject (+ exo) + IMU sensors into one MjModel.

    ``actuation``: the person's actuators (:func:`exosim.humanoid.build_humanoid`).
    """
    arena = scenario.route.build_mjcf(scenery=scenario.scenery)
    subject = build_subject_model(scenario.subject, scenario.exo, actuation)
    for site in cv.IMU_SITES.values():
        add_imu_sensors(subject, site)
    cam = subject.find("camera", cv.CHEST_CAMERA)
    configure_camera_intrinsics(cam, size=scenario.sensors.camera_size)
    attach_to_arena(arena, subject)
    opt = arena.option
    opt.timestep = timing.physics_dt_s
    opt.integrator = "implicitfast"
    opt.cone = "elliptic"
    arena.visual.map.znear = 0.01
    arena.visual.map.zfar = 50.0
    arena.size.memory = "64M"
    xml = arena.to_xml_string()
    try:
        return mujoco.MjModel.from_xml_string(xml, arena.get_assets())
    except ValueError as exc:  # a builder bug, not user input: keep the model for inspection
        raise RuntimeError(f"model failed to compile: {exc}") from exc


@dataclass
class World:
    """One simulated world. Not thread-safe; one per process (it owns a renderer)."""

    scenario: Scenario
    timing: Timing = field(default_factory=Timing)
    driver: HumanDriver | None = None
    defer_depth: bool = False  # the camera delivers PendingFrames (see DepthCamera.deferred)

    def __post_init__(self) -> None:
        actuation = driver_actuation(self.driver, self.scenario.subject)
        self.model = build_model(self.scenario, self.timing, actuation)
        self.data = mujoco.MjData(self.model)
        self.exo_config: ExoConfig | None = self.scenario.exo
        self.handles = Handles.resolve(self.model, self.exo_config is not None)
        self.lengths = segment_lengths(self.scenario.subject)
        cfg: SensorConfig = self.scenario.sensors
        self.imus = world_imus(cfg, {k: qualified(v) for k, v in cv.IMU_SITES.items()})
        self.camera = DepthCamera(
            "chest", qualified(cv.CHEST_CAMERA), cfg, deferred=self.defer_depth
        )
        for s in (*self.imus, self.camera):
            s.check_tick(self.timing.control_dt_s)
        delay = self.exo_config.command_delay_s if self.exo_config else 0.0
        self._hold = CommandHold(delay, self.timing.control_dt_s, initial=np.zeros(2))
        self.rng = np.random.default_rng(self.scenario.seed)
        self._exo_ids = np.array(
            [self.handles.exo_motor[s] for s in cv.SIDES if s in self.handles.exo_motor], dtype=int
        )
        if self.exo_config is not None:  # _exo_state's addresses, [left, right]
            h = self.handles
            self._exo_q = np.array([h.exo_hip_qpos[s] for s in cv.SIDES], dtype=int)
            self._exo_v = np.array([h.exo_hip_dof[s] for s in cv.SIDES], dtype=int)
            self._cuff_ids = [h.cuff_eq[s] for s in cv.SIDES]

    # --- lifecycle ----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None) -> Observation:
        """Quiet standing at the route's start; IMUs calibrated. Same seed, same run."""
        seed = self.scenario.seed if seed is None else int(seed)
        self.rng = np.random.default_rng(seed)
        sensor_rng, driver_rng = self.rng.spawn(2)
        m, d, h = self.model, self.data, self.handles
        mujoco.mj_resetData(m, d)
        d.qpos[h.root_qpos : h.root_qpos + 3] = self.standing_pelvis_position(START_X_M)
        d.qpos[h.root_qpos + 3 : h.root_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_forward(m, d)
        if self.driver is not None:
            self.driver.reset(self, driver_rng)
            mujoco.mj_forward(m, d)
        self._hold.reset(np.zeros(2))
        # The standing calibration sees the person standing still: the accelerometers read
        # gravity alone (qacc = 0), not the free fall of an unsupported first instant.
        d.qvel[:] = 0.0
        d.qacc[:] = 0.0
        mujoco.mj_rnePostConstraint(m, d)
        mujoco.mj_sensorAcc(m, d)
        rngs = sensor_rng.spawn(len(self.imus) + 1)
        for s, r in zip((*self.imus, self.camera), rngs, strict=True):
            s.reset(m, d, r)
        mujoco.mj_forward(m, d)
        return Observation(t=float(d.time), exo=self._exo_state())

    def standing_pelvis_position(self, x: float) -> np.ndarray:
        """Pelvis origin, m, of quiet standing at route position ``x`` (feet on the ground)."""
        z = float(self.scenario.route.height_at(x)) + standing_pelvis_height(self.scenario.subject)
        return np.array([x, 0.0, z])

    def step(self, exo_torque_nm: np.ndarray | None = None) -> Observation:
        """Advance one control period with the exo commanded to ``exo_torque_nm`` [left, right].

        N m, + = flexion; clipped at the exo's peak torque (the motor's ctrlrange). Without an
        exo the command must be None or zero.
        """
        m, d = self.model, self.data
        cmd = np.zeros(2) if exo_torque_nm is None else np.asarray(exo_torque_nm, dtype=float)
        if cmd.shape != (2,) or not np.all(np.isfinite(cmd)):
            raise ValueError(f"exo torque command must be 2 finite values, got {cmd!r}")
        if self.exo_config is None and np.any(cmd != 0):
            raise ConfigError("this scenario has no exo (exo: none): cannot command exo torque")
        for _ in range(self.timing.substeps):
            if self.exo_config is not None:
                d.ctrl[self._exo_ids] = self._hold(float(d.time), cmd)
            if self.driver is not None:
                self.driver.apply(self, float(d.time))
            mujoco.mj_step(m, d)
        t = float(d.time)
        imu = [smp for s in self.imus for smp in s.poll(m, d, t)]
        depth = self.camera.poll(m, d, t)
        return Observation(t=t, imu=tuple(imu), depth=tuple(depth), exo=self._exo_state())

    def _exo_state(self) -> ExoState | None:
        if self.exo_config is None:
            return None
        d = self.data
        # addresses resolved at construction (this runs every control tick)
        cuff = np.zeros((2, 3))
        for k, eq in enumerate(self._cuff_ids):
            cuff[k] = cuff_force_by_id(d, eq)
        return ExoState(
            t=float(d.time),
            angle_rad=d.qpos[self._exo_q],
            velocity_rad_s=d.qvel[self._exo_v],
            torque_nm=d.actuator_force[self._exo_ids],
            cuff_force_n=cuff,
        )

    def close(self) -> None:
        """Free the renderer."""
        self.camera.close()
