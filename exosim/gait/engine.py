"""The gait engine: a world driver that makes the person walk the scenario's route in physics.

``GaitEngine()`` plans the footsteps and the reference motion from ``world.scenario``
(:func:`exosim.gait.reference.reference_for_route` with the subject and the run's seed), and
computes once, before the run, the inverse dynamics of that motion with the contact forces
distributed over the stance feet (:func:`exosim.gait.dynamics.feedforward`). During the run:

- every human joint is a servo with torque feed-forward: MuJoCo ``general`` actuators with
  an affine bias, ``force = kp (ctrl - q) - kd qd`` clamped at the muscle's force range,
  with ``ctrl = q_ref + (tau_ff + kd qd_ref) / kp``, so the force is
  ``tau_ff + kp (q_ref - q) + kd (qd_ref - qd)``. MuJoCo's ``implicitfast`` integrates the
  damping implicitly, so the gains are stable at 2 ms and no Python runs per physics step
  beyond writing the interpolated control vector;
- the hip flexion servo of a swinging leg may be softer than in stance: the scenario's
  ``person: {swing_hip_stiffness}`` (:class:`~exosim.config.PersonConfig`, default 1 =
  stance-stiff) scales it inside each planned swing, ramped over ``swing_hip_ramp_s`` after
  toe off and before contact (:func:`hip_flex_stiffness`). A soft swing hip moves mostly on
  its feed-forward, as a human swing leg does, and gives way to the exo: a 5 N m push moves
  the swinging thigh less than 0.5 deg at 1 and about 1.8 deg at 0.05 (docs/closed_loop.md);
- balance: a pelvis pose error (position and orientation against the reference) asks for a
  corrective root wrench; the stance legs supply it through their contacts (the stance
  Jacobian map of :class:`~exosim.gait.dynamics.FeedForward`, ``gain``), and a residual
  wrench on the pelvis supplies what the plan could not plus a weak PD, clipped at
  ``EngineConfig.residual_max_bw`` / ``residual_torque_max_bwh``. It is reported every
  control tick (:attr:`GaitEngine.residual`);
- the engine never reads the exo's torque: the exo acts on the thigh through its cuff and
  the servos respond to the motion that results (a helpful exo lowers the human torque).

A fall (pelvis below ``fall_height_fraction`` of standing height above the surface, or the
trunk tilted more than ``fall_tilt_deg``) sets :attr:`GaitEngine.fell`; :attr:`done` is set
at the end of the reference (or a fall). :func:`run_walk` runs the whole loop.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from exosim import conventions as cv
from exosim.errors import ConfigError
from exosim.gait import balance as bal
from exosim.gait import dynamics as dyn
from exosim.gait.footsteps import STAIRS
from exosim.gait.reference import reference_for_route
from exosim.humanoid import ServoActuation, qualified, standing_pelvis_height
from exosim.recordings import NullRecorder

import mujoco
import numpy as np

# Servo stiffness per kg of body mass, N m/rad/kg, per joint family; damping kd = kp * ratio.
KP_PER_KG = dict(lumbar=12.0, hip=10.0, knee=10.0, ankle=10.0, shoulder=0.6, elbow=0.4)
KD_RATIO_S = 0.04
LEG_JOINTS = ("hip_flex", "hip_add", "hip_rot", "knee", "ankle_flex", "ankle_inv")
QD_MAX_RAD_S = 30.0  # reference joint rates beyond this are a defect of the reference: clipped
PLAN_F_MAX_BW = 3.0  # planned root force / body weight beyond this is a reference defect: clipped
PLAN_T_MAX_BWH = 0.3  # ... and planned root torque / (weight x height)


@dataclass(frozen=True)
class EngineConfig:
    """Gains and limits of the gait engine (SI units; bw = body weight, bwh = weight x height)."""

    kp_scale: float = 2.5  # multiplies KP_PER_KG
    kd_ratio_s: float = KD_RATIO_S
    balance_omega: float = 3.0  # rad/s: pelvis position feedback bandwidth
    balance_zeta: float = 1.0
    balance_rot_omega: float = 5.0  # rad/s: pelvis orientation feedback bandwidth
    balance_rot_axes: tuple[float, float, float] = (1.0, 1.0, 0.2)  # gain share about world
    # x (roll), y (pitch), z (yaw): the stance hip's rotation servo and foot friction hold yaw
    balance: str = "plan"  # "plan": precomputed stance map; "online": live contact NNLS
    leg_share: float = 0.5  # "plan": fraction of the balance wrench the stance legs supply
    residual_pd_share: float = 1.0  # "plan": fraction of the balance wrench on the residual
    residual_max_bw: float = 0.30  # clip |F| of the residual, fraction of body weight
    # clip |T|, fraction of body weight x height. At 0.05 (issue 3's p95 target) route.yaml
    # S01..S10 walked 7/10 and random.yaml (seeds 1-20 x S01, S05, S07) 38/60, against 9/10
    # and 52/60 at 0.08 (2026-12-14): the torque residual is still needed, not just clipped
    residual_torque_max_bwh: float = 0.08
    contact_gap_m: float = 0.004  # a planned-stance sphere this close to the surface may push
    force_reg: float = 1e-3  # weight of the contact-force norm against the residual
    placement_gain: float = 1.0  # landing shift per m of capture-point error
    placement_fore_aft: float = 0.0  # share of the fore-aft CoM velocity error stepped for
    # (0: measured better on level: a lagging body then steps short and falls forward)
    placement_max_m: tuple[float, float] = (0.10, 0.12)  # |shift| limit (fore-aft, outward)
    placement_inward_m: float = 0.04  # limit of a shift toward the other foot
    placement_stairs_m: float = 0.03  # fore-aft limit on stairs: the foot stays on its tread
    placement_freeze: float = 0.8  # fraction of the swing after which the target is held
    joint_rate_max_rad_s: float = dyn.JOINT_RATE_MAX_RAD_S  # reference rates limited here
    filter_iterations: int = dyn.FILTER_ITERATIONS  # dynamic filter passes (0: off)
    # the swing hip's flexion stiffness, fraction of the stance one (KP_PER_KG x kp_scale);
    # None: the scenario's person.swing_hip_stiffness. (A hip soft in stance too, 0.1-0.2 of
    # this everywhere, fell within 6 m of level ground: the stance hip holds the trunk.)
    swing_hip_kp_scale: float | None = None
    swing_hip_ramp_s: float = 0.05  # the stiffness ramps (smoothstep) over this, s
    swing_lift_deg: float = 4.0  # extra hip/knee/ankle flexion (1:2:1) at mid-swing: clearance
    warp_time_s: float = 1.0  # the reference clock catches up a pelvis lag over about this
    warp_limit: float = 0.25  # the reference clock runs at 1 +- this
    reference_method: str = "geometric"  # reference_for_route's method: "geometric" | "nlp"
    fall_height_fraction: float = 0.6
    fall_tilt_deg: float = 60.0


def hip_flex_stiffness(t, swings, kp_stance, scale: float, ramp_s: float) -> np.ndarray:
    """(N, 2) hip flexion servo stiffness (N m/rad) per side at times ``t`` (s): ``kp_stance``
    (per side) in stance, ``scale`` x that inside each swing ``(toe_off, contact)`` of
    ``swings[side]``, with smoothstep ramps of ``ramp_s`` after toe off and before contact
    (a swing shorter than two ramps dips only partly).

    >>> k = hip_flex_stiffness(np.array([0.0, 0.5, 1.0]), [[(0.2, 0.8)], []], (100.0, 100.0),
    ...                        0.1, 0.05)
    >>> k.round(9)[:, 0].tolist(), k[:, 1].tolist()
    ([100.0, 10.0, 100.0], [100.0, 100.0, 100.0])
    """
    if not (scale > 0 and math.isfinite(scale)) or not (ramp_s >= 0 and math.isfinite(ramp_s)):
        raise ConfigError(
            f"swing hip stiffness: scale must be > 0 and ramp_s >= 0, got {scale!r}, {ramp_s!r}"
        )
    t = np.asarray(t, float)
    out = np.empty((len(t), len(swings)))
    for k, spans in enumerate(swings):
        w = np.zeros(len(t))
        for a, b in spans:
            u = np.clip(np.minimum(t - a, b - t) / max(ramp_s, 1e-9), 0.0, 1.0)
            w = np.maximum(w, u * u * (3.0 - 2.0 * u))
        out[:, k] = kp_stance[k] * (1.0 - (1.0 - scale) * w)
    return out


def _family(joint: str) -> str:
    return joint.split("_")[0]


def servo_gains(mass_kg: float, config: EngineConfig) -> tuple[np.ndarray, np.ndarray]:
    """(kp N m/rad, kd N m s/rad) per human joint (conventions order) for a person of mass_kg."""
    names = cv.human_joint_names()
    kp = np.array([KP_PER_KG[_family(j)] for j in names]) * config.kp_scale * mass_kg
    return kp, kp * config.kd_ratio_s


class GaitEngine:
    """:class:`exosim.world.HumanDriver` that walks the scenario's route (see module doc).

    ``reference``: a prebuilt :class:`~exosim.gait.reference.ReferenceTrajectory`; None builds
    it in :meth:`reset` from the world's scenario and ``seed`` (default: the scenario's).
    """

    def __init__(self, reference=None, config: EngineConfig | None = None, seed: int | None = None):
        self.config = config or EngineConfig()
        self._given_ref = reference
        self.seed = seed
        self.reference = reference
        self.fell = False
        self.done = False
        self.residual = np.zeros(6)  # last applied [F (N, world), T (N m, world)] on the pelvis
        self.placement = np.zeros((2, 3))  # landing shift per leg [left, right], m, world

    def actuation(self, subject) -> ServoActuation:
        """The joint servos this engine drives (declared to the world before it compiles)."""
        kp, kd = servo_gains(subject.mass_kg, self.config)
        return ServoActuation(tuple(map(float, kp)), tuple(map(float, kd)))

    # --- setup ------------------------------------------------------------------------------
    def reset(self, world, rng: np.random.Generator) -> None:
        sc = world.scenario
        seed = sc.seed if self.seed is None else self.seed
        if self._given_ref is None:
            method = self.config.reference_method
            self.reference = reference_for_route(sc.route, sc.subject, seed, method=method)
        ref = self.reference
        m, d, h = world.model, world.data, world.handles
        self._check_servos(m, h.human_actuators, sc.subject)
        self.adr = dyn.Addresses.resolve(m, h)
        self.dt_c = world.timing.control_dt_s
        self.substeps = world.timing.substeps
        n = int(math.ceil(ref.t_end / self.dt_c)) + 2
        self.t_grid = np.arange(n) * self.dt_c
        self.mass = float(m.body_mass.sum())
        self.weight = self.mass * 9.81
        self.height = sc.subject.height_m
        cfg = self.config
        rmax = cfg.joint_rate_max_rad_s
        states = dyn.reference_states(self.adr, m, ref, self.t_grid, rate_max=rmax)
        n_pass = cfg.filter_iterations
        ff = dyn.feedforward(m, self.adr, ref, sc.route, self.t_grid, body_height_m=self.height,
                             states=states, residual_only=n_pass > 0)  # fmt: skip
        self.pelvis_shift = np.zeros((len(self.t_grid), 3))
        for it in range(n_pass):  # the dynamic filter (see module doc)
            *states, shift = dyn.dynamic_filter(m, self.adr, states, ff, self.dt_c,
                                                self.pelvis_shift)  # fmt: skip
            self.pelvis_shift += shift
            ff = dyn.feedforward(m, self.adr, ref, sc.route, self.t_grid,
                                 body_height_m=self.height, states=states,
                                 residual_only=it < n_pass - 1)  # fmt: skip
        self.ff = ff
        qpos, qvel, _, S = states
        self.kp, self.kd = servo_gains(sc.subject.mass_kg, cfg)
        self._acts = h.human_actuators
        self._tlim = m.actuator_forcerange[self._acts, 1].copy()
        q_ref = qpos[:, self.adr.joint_qpos] + swing_lift(ref, self.t_grid, cfg.swing_lift_deg)
        # guard against reference rate spikes (no muscle follows 30 rad/s): bounded damping ref
        qd_ref = np.clip(qvel[:, self.adr.joint_dof], -QD_MAX_RAD_S, QD_MAX_RAD_S)
        self._ctrl_pos = q_ref + self.kd * qd_ref / self.kp  # (N, J) servo set point, no torque
        self._q_ref = q_ref
        # what the servos are asked for differs from the reference's thigh by the joint-rate
        # limit and the swing lift; the thigh inclination moves one for one with the hip
        # flexion set point (the pelvis is the same), so keep that difference per leg, deg
        raw_q = S.q  # the reference sampled on t_grid (reference_states' samples)
        names = cv.human_joint_names()
        self._thigh_delta = {}
        for s in cv.SIDES:
            j = names.index(cv.sided("hip_flex", s))
            self._thigh_delta[s] = np.degrees(q_ref[:, j] - raw_q[:, j])
        self._com, self._com_vel = reference_com(m, qpos, h.pelvis, self.dt_c)
        self._contact = S.contact.astype(bool)
        self._pel_pos = qpos[:, h.root_qpos : h.root_qpos + 3]
        self._pel_quat = S.pelvis_quat
        self._pel_vel = qvel[:, h.root_dof : h.root_dof + 3]
        self._pel_angvel = S.pelvis_angvel  # world frame
        self._route = sc.route
        self._stand_h = standing_pelvis_height(sc.subject)
        self._torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, qualified(cv.TORSO))
        self._frac = np.arange(self.substeps) / self.substeps
        self._row_w = np.array([1.0, 1.0, 1.0, *(3 * [2.0 / self.height])])
        self._jac = np.zeros((8, 3, m.nv))
        names = cv.human_joint_names()
        self._leg_j = [
            np.array([names.index(cv.sided(j, s)) for j in LEG_JOINTS]) for s in cv.SIDES
        ]
        self._leg_dof = [self.adr.joint_dof[jj] for jj in self._leg_j]
        self._leg_jac = (np.zeros((3, m.nv)), np.zeros((3, m.nv)))  # leg_offset's buffers
        self._swings = [_swing_table(ref.plan, s) for s in cv.SIDES]
        self._hf = np.array([names.index(cv.sided("hip_flex", s)) for s in cv.SIDES])
        self._hf_act = np.asarray(self._acts)[self._hf]
        spans = [list(zip(st, en, strict=True)) for st, en, _ in self._swings]
        self.swing_hip_scale = self._swing_scale(sc)
        self._kp_hf = hip_flex_stiffness(self.t_grid, spans, self.kp[self._hf],
                                         self.swing_hip_scale, cfg.swing_hip_ramp_s)  # fmt: skip
        self._kp_now = self.kp.copy()
        self._set_hip_gains(m, self._kp_hf[0])
        self._omega0 = bal.lipm_omega(self._stand_h)
        # balance gains (per unit mass / inertia)
        w, z = cfg.balance_omega, cfg.balance_zeta
        self._k_lin, self._d_lin = self.mass * w * w, self.mass * 2 * z * w
        inertia = self.mass * (0.25 * self.height) ** 2  # whole body about the pelvis, rough
        wr = cfg.balance_rot_omega
        self._k_rot, self._d_rot = inertia * wr * wr, inertia * 2 * z * wr
        self._rot_axes = np.asarray(cfg.balance_rot_axes, float)
        self._fmax = cfg.residual_max_bw * self.weight
        self._tmax = cfg.residual_torque_max_bwh * self.weight * self.height
        # initial state: the reference's quiet standing
        d.qpos[:] = qpos[0]
        d.qvel[:] = 0.0
        self.fell = False
        self.done = False
        self.residual = np.zeros(6)
        self.placement = np.zeros((2, 3))
        self._held = np.zeros((2, 3))  # the shift each leg landed with (held through stance)
        self._from = np.zeros((2, 3))  # the shift a swing started from
        self._target = np.zeros((2, 3))  # the shift a swing is heading for
        self._swing_of = [-1, -1]  # index of the swing each leg is in
        self._k = -1
        self.tau = 0.0  # reference time, s (warped: follows the person's progress)
        self._sub = 0
        c0 = self._ctrl_pos[0] + ff.tau[0] / self._kp_now
        self._ctrl_steps = np.tile(c0, (self.substeps, 1))
        d.ctrl[self._acts] = c0
        d.xfrc_applied[h.pelvis] = 0.0

    def intended_thigh_deg(self, side: str, ts) -> np.ndarray:
        """The thigh angle (deg, + = flexion) the engine asks leg ``side`` for at reference
        times ``ts`` (s): the reference's thigh with the servo set point's joint-rate limit
        (``EngineConfig.joint_rate_max_rad_s``) and swing lift applied.

        On stair ascent the reference thigh flexes at 600-890 deg/s just after toe off;
        the set point (and so the person) follows at most the joint-rate limit.
        """
        ts = np.asarray(ts, float).reshape(-1)
        ref = self.reference.thigh_deg(side, ts)
        return ref + np.interp(ts, self.t_grid, self._thigh_delta[side])

    def _set_hip_gains(self, model, kp_hip: np.ndarray) -> None:
        """Write the hip flexion servos' stiffness (and damping, kd = kp x kd_ratio_s, so the
        set points' kd/kp terms stay valid) into the model, and into :attr:`_kp_now`."""
        self._kp_now[self._hf] = kp_hip
        model.actuator_gainprm[self._hf_act, 0] = kp_hip
        model.actuator_biasprm[self._hf_act, 1] = -kp_hip
        model.actuator_biasprm[self._hf_act, 2] = -kp_hip * self.config.kd_ratio_s

    def _swing_scale(self, scenario) -> float:
        s = self.config.swing_hip_kp_scale
        return float(scenario.person.swing_hip_stiffness if s is None else s)

    def _check_servos(self, model, acts, subject) -> None:
        kp, kd = servo_gains(subject.mass_kg, self.config)
        ok = np.all(model.actuator_biastype[acts] == int(mujoco.mjtBias.mjBIAS_AFFINE))
        gain = model.actuator_gainprm[acts, 0]
        # the hip flexion servos may hold a swing value from an earlier run of this model
        hf = [cv.human_joint_names().index(cv.sided("hip_flex", s)) for s in cv.SIDES]
        lo = kp.copy()
        lo[hf] = 0.0  # the swing hip's stiffness is rewritten every tick (reset: stance)
        if not ok or not np.all((gain >= lo * (1 - 1e-9)) & (gain <= kp * (1 + 1e-9))):
            raise ConfigError(
                "GaitEngine drives joint servos: build the World with driver=GaitEngine(...) "
                "(it declares them through actuation()), not with torque motors"
            )

    # --- per physics step -------------------------------------------------------------------
    def apply(self, world, t: float) -> None:
        k = int(t / self.dt_c + 1e-6)
        if k != self._k:
            self._k = k
            self._tick(world, k)
            self._sub = 0
        d = world.data
        d.ctrl[self._acts] = self._ctrl_steps[min(self._sub, self.substeps - 1)]
        self._sub += 1

    def _at(self, table: np.ndarray, tau: float) -> np.ndarray:
        """Linear interpolation of a per-tick ``table`` at reference time ``tau`` (s)."""
        x = min(max(tau / self.dt_c, 0.0), len(self.t_grid) - 1.0)
        i = min(int(x), len(self.t_grid) - 2)
        f = x - i
        return table[i] + f * (table[i + 1] - table[i])

    def _tick(self, world, k: int) -> None:
        """Control tick ``k`` (time k dt_c): reference clock, balance, residual, servo targets."""
        m, d, h = world.model, world.data, world.handles
        cfg = self.config
        tau = self.tau
        i = min(int(round(tau / self.dt_c)), len(self.t_grid) - 1)
        rq, rd = h.root_qpos, h.root_dof
        p = d.qpos[rq : rq + 3]
        v = d.qvel[rd : rd + 3]
        quat = d.qpos[rq + 3 : rq + 7]
        R = d.xmat[h.pelvis].reshape(3, 3)
        omega_w = R @ d.qvel[rd + 3 : rd + 6]
        # pelvis pose error (world frame): the balance wrench that would remove it
        p_ref = self._at(self._pel_pos, tau)
        v_ref = self._at(self._pel_vel, tau)
        e_p = p_ref - p
        e_v = v_ref - v
        err = np.zeros(3)
        mujoco.mju_subQuat(err, self._pel_quat[i], quat)  # rotation from actual to ref, body
        e_r = R @ err
        e_w = self._pel_angvel[i] - omega_w
        F = self._k_lin * e_p + self._d_lin * e_v
        T = self._rot_axes * (self._k_rot * e_r + self._d_rot * e_w)
        if cfg.balance == "online":
            Fr, Tr, tau_ff = self._online_balance(m, d, tau, i, F, T, R)
        else:  # the planned stance map and the plan's residual (precomputed)
            W_body = np.concatenate([F, R.T @ T])
            tau_ff = self._at(self.ff.tau, tau) + cfg.leg_share * (self.ff.gain[i] @ W_body)
            plan = self.ff.residual[i]
            Fr = plan[:3] + cfg.residual_pd_share * F
            Tr = R @ plan[3:] + cfg.residual_pd_share * T
        Fr = bal.clip_norm(Fr, self._fmax)
        Tr = bal.clip_norm(Tr, self._tmax)
        # xfrc acts at the pelvis CoM: move the torque's reference point from the origin
        com_off = d.xipos[h.pelvis] - d.xpos[h.pelvis]
        d.xfrc_applied[h.pelvis, :3] = Fr
        d.xfrc_applied[h.pelvis, 3:] = Tr - bal.cross3(com_off, Fr)
        self.residual = np.concatenate([Fr, Tr])
        # foot placement: swing feet land beyond the plan by the CoM's capture-point error
        c_err = d.subtree_com[h.pelvis] - self._at(self._com, tau)
        cv_err = self._com_vel_now(m, d, h.pelvis) - self._at(self._com_vel, tau)
        cp = bal.capture_point_error(c_err, cv_err, self._omega0)
        cp[0] = cfg.placement_fore_aft * cv_err[0] / self._omega0  # x lag: the clock's job
        dq = np.zeros(len(self.kp))
        for k_side in range(2):
            shift = self._placement(k_side, tau, cp)
            if shift[0] != 0.0 or shift[1] != 0.0 or shift[2] != 0.0:  # np.any: 10x the cost
                off = bal.leg_offset(m, d, self.adr.foot_body[k_side], self._leg_dof[k_side],
                                     shift, jac_buf=self._leg_jac)  # fmt: skip
                dq[self._leg_j[k_side]] = off
        # reference clock: runs slower while the pelvis lags the reference, faster if ahead
        speed = max(float(v_ref[0]), 0.5)
        rate = 1.0 - float(e_p[0]) / speed / cfg.warp_time_s if abs(v_ref[0]) > 0.2 else 1.0
        rate = min(max(rate, 1.0 - cfg.warp_limit), 1.0 + cfg.warp_limit)
        self.tau = tau + rate * self.dt_c
        if self.swing_hip_scale != 1.0:  # the default person's gains never change
            self._set_hip_gains(m, self._kp_hf[i])
        extra = tau_ff / self._kp_now + dq
        c0 = self._at(self._ctrl_pos, tau) + extra
        c1 = self._at(self._ctrl_pos, self.tau) + extra
        self._ctrl_steps = c0 + self._frac[:, None] * (c1 - c0)
        # fall and end
        ground = float(self._route.height_at(float(p[0])))
        tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(d.xmat[self._torso][8])))))
        if p[2] - ground < self.config.fall_height_fraction * self._stand_h or (
            tilt > self.config.fall_tilt_deg
        ):
            self.fell = True
            self.done = True
        if self.tau >= self.reference.t_end:
            self.done = True

    def _online_balance(self, m, d, tau, i, F, T, R):
        """Contacts now supply the plan's root wrench plus the balance wrench where they can
        (:func:`~exosim.gait.balance.distribute_root_wrench`); returns (residual force N
        world, residual torque N m world, joint feed-forward N m)."""
        cfg = self.config
        plan = self._at(self.ff.qfrc_root, tau)
        plan = np.concatenate(
            [
                bal.clip_norm(plan[:3], PLAN_F_MAX_BW * self.weight),
                bal.clip_norm(plan[3:], PLAN_T_MAX_BWH * self.weight * self.height),
            ]
        )
        wanted = plan + np.concatenate([F, R.T @ T])
        share = self._at(self.ff.share, tau)
        con = bal.touching_spheres(m, d, self.adr, self._route, self._contact[i], cfg.contact_gap_m)
        dist = bal.distribute_root_wrench(
            m, d, self.adr, con, wanted, np.maximum(share, 0.02), self._row_w, dyn.MU,
            self.weight / 8, cfg.force_reg, self._jac,
        )  # fmt: skip
        tau_ff = np.clip(self._at(self.ff.qfrc_joints, tau) + dist.joint_torque, -self._tlim,
                         self._tlim)  # fmt: skip
        return dist.residual[:3], R @ dist.residual[3:], tau_ff

    @staticmethod
    def _com_vel_now(model, data, root_body: int) -> np.ndarray:
        """Whole-body CoM velocity, m/s world (of the last step's state)."""
        mujoco.mj_subtreeVel(model, data)
        return data.subtree_linvel[root_body].copy()

    def _placement(self, k: int, tau: float, cp: np.ndarray) -> np.ndarray:
        """Landing shift of leg ``k`` now, m world: during a planned swing it blends from the
        shift the leg stood on to ``placement_gain`` x the capture-point error ``cp`` (held
        after ``placement_freeze`` of the swing); in stance the landed shift is held."""
        cfg = self.config
        starts, ends, labels = self._swings[k]
        j = bisect.bisect_right(starts, tau) - 1
        if j < 0 or tau >= ends[j]:
            self.placement[k] = self._held[k]
            return self._held[k]
        if self._swing_of[k] != j:  # a new swing starts from the shift it stood on
            self._swing_of[k] = j
            self._from[k] = self._held[k]
        u = (tau - starts[j]) / (ends[j] - starts[j])
        if u <= cfg.placement_freeze:
            side = 1.0 if k == 0 else -1.0  # + y is outward for the left leg
            lim_x = cfg.placement_stairs_m if labels[j] in STAIRS else cfg.placement_max_m[0]
            tx = min(max(float(cfg.placement_gain * cp[0]), -lim_x), lim_x)
            out = min(max(float(side * cfg.placement_gain * cp[1]), -cfg.placement_inward_m),
                      cfg.placement_max_m[1])  # fmt: skip
            self._target[k] = (tx, side * out, 0.0)
        s = _smooth(u / cfg.placement_freeze)
        shift = (1 - s) * self._from[k] + s * self._target[k]
        self.placement[k] = shift
        self._held[k] = shift  # what the leg lands with when the swing ends
        return shift


def reference_com(model, qpos: np.ndarray, root_body: int, dt: float):
    """(N, 3) whole-body CoM (m, world) of the reference states ``qpos`` and its velocity
    (m/s, central differences over ``dt``, Gaussian-smoothed like the reference rates)."""
    from scipy.ndimage import gaussian_filter1d

    d = mujoco.MjData(model)
    com = np.zeros((len(qpos), 3))
    for i, q in enumerate(qpos):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        com[i] = d.subtree_com[root_body]
    vel = np.gradient(com, dt, axis=0)
    return com, gaussian_filter1d(vel, dyn.SMOOTH_S / dt, axis=0, mode="nearest")


def _smooth(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3 - 2 * u)


def _swing_table(plan, side: str):
    """(toe-off times, next contact times, landing labels) of every planned swing of ``side``."""
    steps = plan.of_side(side)
    starts, ends, labels = [], [], []
    for f0, f1 in zip(steps[:-1], steps[1:], strict=True):
        if math.isfinite(f0.t_toe_off):
            starts.append(f0.t_toe_off)
            ends.append(f1.t_contact)
            labels.append(f1.label)
    return starts, ends, labels


def swing_lift(ref, ts: np.ndarray, lift_deg: float) -> np.ndarray:
    """(N, J) joint offsets, rad: flexion of hip, knee, ankle in the ratio 1:2:1 (the foot's
    pitch unchanged) growing as sin^2 over each planned swing, peak ``lift_deg`` mid-swing.
    Raises the swing foot by about 0.4 m/rad x lift: margin against the foot's tracking error.
    """
    names = cv.human_joint_names()
    out = np.zeros((len(ts), len(names)))
    a = math.radians(lift_deg)
    for s in cv.SIDES:
        steps = ref.plan.of_side(s)
        bump = np.zeros(len(ts))
        for f0, f1 in zip(steps[:-1], steps[1:], strict=True):
            if not math.isfinite(f0.t_toe_off):
                continue
            u = (ts - f0.t_toe_off) / (f1.t_contact - f0.t_toe_off)
            m = (u > 0) & (u < 1)
            bump[m] = np.sin(np.pi * u[m]) ** 2
        for joint, ratio in (("hip_flex", 1.0), ("knee", 2.0), ("ankle_flex", 1.0)):
            out[:, names.index(cv.sided(joint, s))] = ratio * a * bump
    return out


# --- the whole walk ------------------------------------------------------------
@dataclass(eq=False)
class WalkRun:
    """What :func:`run_walk` leaves: the world (closed), engine, sensor log, truth, wall time."""

    world: object
    engine: GaitEngine
    log: object
    truth: object
    wall_s: float


def run_walk(scenario, seed: int | None = None, config: EngineConfig | None = None,
             exo_command=None, progress=None, recorder_factory=None) -> WalkRun:  # fmt: skip
    """Walk ``scenario`` (to the end of the route, ``duration_s``, or a fall) and record it.

    ``seed`` overrides the scenario's (reference, sensors). ``exo_command(engine, t)`` -> (2,)
    N m, + = flexion, gives the exo's command each control tick (default: zero, transparent;
    None is sent without exo). ``progress(sim_t, t_end)`` is called each tick (e.g. a bar).
    ``wall_s`` covers the stepping loop (not the reference and inverse-dynamics setup).
    ``recorder_factory(world)`` -> a rerun recorder (``exosim.recordings``) fed each tick,
    and at the end with the truth events and per-stride values
    (:func:`exosim.recordings.timeline.log_walk`).
    """
    import time

    from exosim.gait.truth import TruthRecorder
    from exosim.recording import RunLog
    from exosim.world import World

    engine = GaitEngine(config=config, seed=seed)
    world = World(scenario, driver=engine)
    rec = None
    try:
        obs = world.reset(seed=seed)
        truth = TruthRecorder(world, engine)
        log = RunLog()
        rec = recorder_factory(world) if recorder_factory is not None else None
        t_max = scenario.duration_s if scenario.duration_s is not None else math.inf
        has_exo = world.exo_config is not None
        t_end = min(engine.reference.t_end, t_max)
        wall0 = time.perf_counter()
        while not engine.done and obs.t < t_max - 1e-9:
            cmd = None
            if has_exo:
                cmd = np.zeros(2) if exo_command is None else np.asarray(exo_command(engine, obs.t))
            obs = world.step(cmd)
            truth.record(world, engine)
            log.add(obs, command_nm=cmd)
            if rec is not None:
                rec.log_tick(obs, extras=_rerun_extras(world, engine))
            if progress is not None:
                progress(obs.t, t_end)
        wall = time.perf_counter() - wall0
        if rec is not None and not isinstance(rec, NullRecorder):
            from exosim.gait.truth import derive
            from exosim.recordings.timeline import log_walk

            arrays = truth.arrays()
            log_walk(rec, arrays, derive(arrays, engine.reference))
    finally:
        if rec is not None:
            rec.close()
        world.close()
    return WalkRun(world, engine, log, truth, wall)


def _rerun_extras(world, engine) -> dict[str, float]:
    """This tick's walk signals for a rerun recording: true thigh angles, residual wrench."""
    d, h = world.data, world.handles
    out = {f"thigh/{s}/true_deg": math.degrees(h.thigh_angle(d, s)) for s in cv.SIDES}
    out["residual/force_n"] = float(np.linalg.norm(engine.residual[:3]))
    out["residual/torque_nm"] = float(np.linalg.norm(engine.residual[3:]))
    return out
