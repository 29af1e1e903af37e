"""The powered hip exoskeleton: pelvis belt, two thigh links, soft cuffs, one motor per side.

``attach_exo(humanoid, config)`` adds it to a person built by ``exosim.humanoid``:

- ``exo_belt`` (child of the pelvis, no joint): belt ring + two motor housings, mass
  ``config.belt_mass_kg`` (each housing ``HOUSING_SHARE`` of it), composite inertia.
- per side ``exo_link_l/_r`` (``config.link_mass_kg``: a lateral bar + an anterior cuff
  plate), a child of the belt with its origin AT the hip joint centre and two hinges there:
  ``exo_hip_<s>`` (actuated, axis ``conventions.axis("exo_hip")`` = the human hip_flex axis,
  so the two are coaxial in every pose), then ``exo_abd_<s>`` (passive, small stiffness and
  damping, follows the thigh's ab/adduction). With both axes through the hip centre, the
  exo flexion angle equals the hip flexion angle whenever the cuff is unloaded and the hip
  is not rotated. (The exo_hip hinge comes first, like hip_flex in the thigh, so that the
  coaxiality is exact; a belt-side abduction hinge would tilt the flexion axis.)
- the cuff: a MuJoCo ``connect`` equality ``exo_cuff_<s>`` between the link's site
  ``exo_cuff_<s>`` (body1) and the thigh's site ``thigh_cuff_<s>`` (body2), coincident at
  qpos0, soft with ``solref = (cuff_timeconst_s, cuff_dampratio)``: interaction force is a
  real, finite constraint force (``cuff_force``).
- the motor ``exo_motor_<s>``: a ``general`` actuator on ``exo_hip_<s>``, gear 1,
  ``dyntype="filterexact"`` with ``dynprm = time_constant_s``: the joint torque (N m,
  + = flexion) follows the command through an exactly discretised first-order lag;
  ctrlrange = forcerange = +-peak_torque_nm. Viscous friction = the joint's damping,
  Coulomb friction = its frictionloss, rotor inertia = its armature
  (``ROTOR_INERTIA_KGM2``).
- encoders: sensors ``exo_hip_<s>_pos`` (jointpos, rad) and ``exo_hip_<s>_vel``
  (jointvel, rad/s), + = flexion; ``exo_motor_<s>_torque`` (actuatorfrc, N m).

Every exo geom is visual (contype/conaffinity 0, group ``EXO_GEOM_GROUP``). A zero command
gives zero motor torque: the exo is then transparent except for its mass, rotor inertia and
friction. The zero-order hold of the command at the control rate and the command delay
belong to the control loop: ``CommandHold``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.config import ExoConfig
from exosim.errors import ConfigError
from exosim.humanoid import box_inertia, composite_inertia, full_inertia

import mujoco
import numpy as np
from dm_control import mjcf

HOUSING_SHARE = 0.30  # each motor housing's share of the belt mass (the ring gets the rest)
HOUSING_RADIUS_M = 0.045  # motor housing: cylinder on the flexion axis, lateral to the hip
HOUSING_LENGTH_M = 0.05
HOUSING_CLEARANCE_M = 0.025  # gap between the thigh's skin and the housing
BAR_SHARE = 0.6  # the lateral bar's share of a link's mass (the cuff plate gets the rest)
ROTOR_INERTIA_KGM2 = 0.005  # reflected motor inertia at the joint (e.g. 6e-5 kg m^2 x 9^2)
ABD_STIFFNESS_NM_PER_RAD = 2.0  # passive abduction hinge: keeps the link aligned when unloaded
ABD_DAMPING_NM_S_PER_RAD = 0.1
ABD_RANGE_DEG = 25.0


def encoder_pos_sensor(side: str) -> str:
    """Name of the exo joint angle sensor (rad, + = flexion): ``exo_hip_l_pos``."""
    return f"{cv.sided(cv.EXO_HIP, side)}_pos"


def encoder_vel_sensor(side: str) -> str:
    """Name of the exo joint velocity sensor (rad/s, + = flexion): ``exo_hip_l_vel``."""
    return f"{cv.sided(cv.EXO_HIP, side)}_vel"


def motor_torque_sensor(side: str) -> str:
    """Name of the motor output torque sensor (N m, + = flexion): ``exo_motor_l_torque``."""
    return f"{cv.sided(cv.EXO_MOTOR, side)}_torque"


def validate_exo_config(config: ExoConfig) -> None:
    """Raise ConfigError (quoting the value) unless every ExoConfig field is physical."""
    checks = {
        "peak_torque_nm": (config.peak_torque_nm, 0.0, 200.0),
        "time_constant_s": (config.time_constant_s, 0.0, 1.0),
        "viscous_nm_s_per_rad": (config.viscous_nm_s_per_rad, 0.0, 50.0),
        "coulomb_nm": (config.coulomb_nm, 0.0, 50.0),
        "command_delay_s": (config.command_delay_s, 0.0, 1.0),
        "belt_mass_kg": (config.belt_mass_kg, 1e-3, 30.0),
        "link_mass_kg": (config.link_mass_kg, 1e-3, 10.0),
        "cuff_timeconst_s": (config.cuff_timeconst_s, 1e-4, 1.0),
        "cuff_dampratio": (config.cuff_dampratio, 1e-3, 10.0),
    }
    for name, (value, lo, hi) in checks.items():
        if not (lo <= value <= hi) or not math.isfinite(value):
            raise ConfigError(f"exo.{name} = {value!r} is outside {lo}..{hi}")


def _find(model, kind: str, name: str):
    el = model.find(kind, name)
    if el is None:
        raise KeyError(f"model has no {kind} named {name!r}: build it with exosim.humanoid")
    return el


def _rod_inertia(mass: float, length: float, radius: float):
    """Solid cylinder along z: principal inertias about its CoM, kg m^2."""
    perp = mass * (3 * radius**2 + length**2) / 12
    return (perp, perp, mass * radius**2 / 2)


def attach_exo(humanoid: mjcf.RootElement, config: ExoConfig) -> None:
    """Mount the exoskeleton on ``humanoid`` (mutates it). Masses and inertias are real."""
    validate_exo_config(config)
    if humanoid.find("body", cv.EXO_BELT) is not None:
        raise ConfigError("the model already wears an exoskeleton")
    pelvis = _find(humanoid, "body", cv.PELVIS)
    pgeom = _find(humanoid, "geom", "pelvis_geom")
    p_centre, p_half = np.asarray(pgeom.pos, float), np.asarray(pgeom.size, float)
    hip_y = abs(float(_find(humanoid, "body", cv.sided(cv.THIGH, "left")).pos[1]))
    r_thigh = float(_find(humanoid, "geom", f"{cv.sided(cv.THIGH, 'left')}_geom").size[0])
    y_housing = hip_y + r_thigh + HOUSING_CLEARANCE_M + HOUSING_LENGTH_M / 2

    # belt: thin elliptical ring round the top of the pelvis + two housings on the hip axis
    m_house = HOUSING_SHARE * config.belt_mass_kg
    m_ring = config.belt_mass_kg - 2 * m_house
    a, b = p_half[0] + 0.01, max(p_half[1], y_housing) + 0.01  # ring semi-axes x, y
    ring_c = (p_centre[0], 0.0, p_centre[2] + p_half[2] - 0.03)
    ring_w = 0.05
    ring_i = (
        m_ring * (b * b / 2 + ring_w**2 / 12),
        m_ring * (a * a / 2 + ring_w**2 / 12),
        m_ring * (a * a + b * b) / 2,
    )
    rh, lh = HOUSING_RADIUS_M, HOUSING_LENGTH_M
    house_i = (
        m_house * (3 * rh * rh + lh * lh) / 12,
        m_house * rh * rh / 2,
        m_house * (3 * rh * rh + lh * lh) / 12,
    )
    m_belt, c_belt, i_belt = composite_inertia(
        [
            (m_ring, ring_c, ring_i),
            (m_house, (0, y_housing, 0), house_i),
            (m_house, (0, -y_housing, 0), house_i),
        ]
    )
    belt = pelvis.add("body", name=cv.EXO_BELT, pos=[0, 0, 0])
    belt.add(
        "inertial",
        mass=m_belt,
        pos=list(c_belt),
        fullinertia=full_inertia(i_belt),
    )
    visual = dict(contype=0, conaffinity=0, group=cv.EXO_GEOM_GROUP)
    belt.add(
        "geom",
        name="exo_belt_geom",
        type="box",
        pos=list(ring_c),
        size=[a, b, ring_w / 2],
        material="exo_strap",
        rgba=[0.05, 0.35, 0.3, 0.5],
        **visual,
    )

    for side in cv.SIDES:
        s = cv.side_sign(side)
        belt.add(
            "geom",
            name=f"{cv.sided('exo_housing', side)}_geom",
            type="cylinder",
            pos=[0, s * y_housing, 0],
            euler=[math.pi / 2, 0, 0],
            size=[rh, lh / 2],
            material="exo_motor",
            **visual,
        )
        belt.add(
            "geom",
            name=f"{cv.sided('exo_strut', side)}_geom",
            type="capsule",
            fromto=[0, s * y_housing, 0, 0, s * y_housing, ring_c[2]],
            size=[0.012],
            material="exo_frame",
            **visual,
        )
        _add_link(humanoid, belt, config, side, hip_y, y_housing, r_thigh)


def _add_link(humanoid, belt, config: ExoConfig, side: str, hip_y, y_housing, r_thigh) -> None:
    s = cv.side_sign(side)
    cuff_site = _find(humanoid, "site", cv.sided(cv.THIGH_CUFF, side))
    cuff = np.asarray(cuff_site.pos, float)  # thigh frame = link frame at qpos0 (both at hip)
    y_bar = s * (y_housing - hip_y)  # lateral bar, relative to the hip centre
    z_top, z_bot = -HOUSING_RADIUS_M, cuff[2]
    m_bar = BAR_SHARE * config.link_mass_kg
    m_plate = config.link_mass_kg - m_bar
    plate_size = (0.01, 1.6 * r_thigh, 0.06)
    plate_c = (cuff[0] + plate_size[0] / 2, 0.0, cuff[2])
    m_link, c_link, i_link = composite_inertia(
        [
            (m_bar, (0, y_bar, (z_top + z_bot) / 2), _rod_inertia(m_bar, z_top - z_bot, 0.012)),
            (m_plate, plate_c, box_inertia(m_plate, plate_size)),
        ]
    )
    link = belt.add("body", name=cv.sided(cv.EXO_LINK, side), pos=[0, s * hip_y, 0])
    link.add(
        "inertial",
        mass=m_link,
        pos=list(c_link),
        fullinertia=full_inertia(i_link),
    )
    link.add(
        "joint",
        name=cv.sided(cv.EXO_HIP, side),
        type="hinge",
        pos=[0, 0, 0],
        axis=list(cv.axis(cv.EXO_HIP, side)),
        damping=config.viscous_nm_s_per_rad,
        frictionloss=config.coulomb_nm,
        armature=ROTOR_INERTIA_KGM2,
        limited=False,
    )
    abd = math.radians(ABD_RANGE_DEG)
    link.add(
        "joint",
        name=cv.sided(cv.EXO_ABD, side),
        type="hinge",
        pos=[0, 0, 0],
        axis=list(cv.axis(cv.EXO_ABD, side)),
        stiffness=ABD_STIFFNESS_NM_PER_RAD,
        damping=ABD_DAMPING_NM_S_PER_RAD,
        armature=1e-3,
        limited=True,
        range=[-abd, abd],
    )
    visual = dict(contype=0, conaffinity=0, group=cv.EXO_GEOM_GROUP)
    link.add(
        "geom",
        name=f"{cv.sided(cv.EXO_LINK, side)}_bar",
        type="capsule",
        fromto=[0, y_bar, z_top, 0, y_bar, z_bot],
        size=[0.012],
        material="exo_frame",
        **visual,
    )
    link.add(
        "geom",
        name=f"{cv.sided(cv.EXO_LINK, side)}_arm",
        type="capsule",
        fromto=[0, y_bar, z_bot, plate_c[0], 0, z_bot],
        size=[0.008],
        material="exo_frame",
        **visual,
    )
    link.add(
        "geom",
        name=f"{cv.sided(cv.EXO_LINK, side)}_plate",
        type="box",
        pos=list(plate_c),
        size=[p / 2 for p in plate_size],
        material="exo_strap",
        **visual,
    )
    link.add("site", name=cv.sided(cv.EXO_CUFF, side), pos=list(cuff), size=[0.01], group=4)

    humanoid.equality.add(
        "connect",
        name=cv.sided(cv.EXO_CUFF, side),
        site1=cv.sided(cv.EXO_CUFF, side),
        site2=cv.sided(cv.THIGH_CUFF, side),
        solref=[config.cuff_timeconst_s, config.cuff_dampratio],
    )
    peak = config.peak_torque_nm
    motor = dict(
        name=cv.sided(cv.EXO_MOTOR, side),
        joint=cv.sided(cv.EXO_HIP, side),
        gear=[1.0],
        gainprm=[1.0],
        biastype="none",
        ctrllimited=True,
        ctrlrange=[-peak, peak],
        forcelimited=True,
        forcerange=[-peak, peak],
    )
    if config.time_constant_s > 0:
        motor.update(dyntype="filterexact", dynprm=[config.time_constant_s])
    humanoid.actuator.add("general", **motor)
    joint = cv.sided(cv.EXO_HIP, side)
    humanoid.sensor.add("jointpos", name=encoder_pos_sensor(side), joint=joint)
    humanoid.sensor.add("jointvel", name=encoder_vel_sensor(side), joint=joint)
    humanoid.sensor.add(
        "actuatorfrc", name=motor_torque_sensor(side), actuator=cv.sided(cv.EXO_MOTOR, side)
    )


# --- reading the cuff -----------------------------------------------------------------------
def cuff_force_by_id(data: mujoco.MjData, eq_id: int) -> np.ndarray:
    """Force (N, world frame) ON the thigh FROM the cuff of equality ``eq_id``; zeros if inactive.

    The connect constraint's residual is site1 (link) - site2 (thigh) and its Jacobian
    J_link - J_thigh, so its 3 world-frame rows of ``efc_force`` act +f on the link and -f
    on the thigh. Valid after ``mj_forward`` / ``mj_step`` (the forces of that step).
    """
    # MuJoCo lays out equality rows first (data.ne of them): search only those.
    ne = data.ne
    rows = np.flatnonzero(data.efc_id[:ne] == eq_id)
    if rows.size == 0:
        return np.zeros(3)
    return -np.asarray(data.efc_force[rows], float)


def cuff_force(
    model: mujoco.MjModel, data: mujoco.MjData, side: str, prefix: str = ""
) -> np.ndarray:
    """Force (N, world frame) ON the ``side`` thigh FROM its exo cuff; + x pushes the thigh forward.

    ``prefix`` is the attachment prefix of the names (``"subject/"`` after
    ``exosim.humanoid.attach_to_arena``; ``""`` for a bare subject model).
    """
    name = prefix + cv.sided(cv.EXO_CUFF, side)
    eq_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, name)
    if eq_id < 0:
        raise KeyError(f"model has no cuff equality named {name!r}")
    return cuff_force_by_id(data, eq_id)


# --- command hold ---------------------------------------------------------------------------
@dataclass
class CommandHold:
    """Zero-order hold of a command at the control rate, then a transport delay.

    ``__call__(t, command)`` may be called at any rate (e.g. every physics step, t in s on the
    simulation clock): it latches ``command`` at each control tick t_k = k * control_period_s
    (the first call at or after t_k) and returns the value latched at the latest tick with
    t_k + delay_s <= t (``initial`` before any). Commands are copied (scalars or arrays).
    """

    delay_s: float = 0.0
    control_period_s: float = 0.01
    initial: float | np.ndarray = 0.0

    _EPS = 1e-9

    def __post_init__(self) -> None:
        if not (math.isfinite(self.control_period_s) and self.control_period_s > 0):
            raise ConfigError(f"control_period_s must be > 0, got {self.control_period_s!r}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise ConfigError(f"delay_s must be >= 0, got {self.delay_s!r}")
        self.reset()

    def reset(self, initial: float | np.ndarray | None = None) -> None:
        """Forget every latched command; output ``initial`` until the first latch arrives."""
        if initial is not None:
            self.initial = initial
        self._next_tick = 0  # index k of the next control tick to latch
        self._queue: list[tuple[float, object]] = []  # (release time s, value), in order
        self._out = np.copy(self.initial)

    def __call__(self, t: float, command: float | np.ndarray) -> float | np.ndarray:
        """Latch at a due control tick, then return the command acting at time ``t`` (s)."""
        tick_t = self._next_tick * self.control_period_s
        if t + self._EPS >= tick_t:
            self._queue.append((tick_t + self.delay_s, np.copy(command)))
            self._next_tick = int(math.floor((t + self._EPS) / self.control_period_s)) + 1
        while self._queue and self._queue[0][0] <= t + self._EPS:
            self._out = self._queue.pop(0)[1]
        return self._out.item() if self._out.ndim == 0 else self._out
