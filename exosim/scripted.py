"""A scripted motion that exercises the world before (and beside) the gait engine.

The person is carried along the route (a PD wrench on the pelvis, like a harness on a
trolley, ``lift_m`` above standing height so the feet swing clear) while PD torques on the
human actuators swing the legs and arms through a walking-like sinusoid. It is not walking:
use it to check sensors, the camera and the exo, not gait.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exosim import conventions as cv

import mujoco
import numpy as np


@dataclass(frozen=True)
class ScriptedMotion:
    """Carried-along leg swing. Angles deg (conventions' signs), speeds m/s, frequency Hz."""

    speed_mps: float = 0.8
    lift_m: float = 0.35  # pelvis height above quiet standing
    stride_hz: float = 0.9
    hip_mean_deg: float = 5.0
    hip_amp_deg: float = 22.0
    knee_mean_deg: float = 30.0
    knee_amp_deg: float = 28.0
    shoulder_amp_deg: float = 15.0
    kp_nm_per_rad_kg: float = 4.0  # joint PD stiffness per kg of body mass
    kd_ratio_s: float = 0.05  # joint damping = kp * kd_ratio_s
    ramp_s: float = 1.0  # the swing amplitude ramps in over this time

    def joint_targets_rad(self, t: float) -> dict[str, float]:
        """Target angle, rad, of every human joint at time ``t`` (s); phase 0.5 between legs."""
        ramp = min(1.0, t / self.ramp_s) if self.ramp_s > 0 else 1.0
        w = 2 * math.pi * self.stride_hz * t
        out = {n: 0.0 for n in cv.human_joint_names()}
        for side, phase in (("left", 0.0), ("right", math.pi)):
            s = math.sin(w + phase)
            c = math.cos(w + phase)
            out[cv.sided("hip_flex", side)] = math.radians(
                self.hip_mean_deg + ramp * self.hip_amp_deg * s
            )
            out[cv.sided("knee", side)] = math.radians(
                self.knee_mean_deg + ramp * self.knee_amp_deg * c
            )
            out[cv.sided("shoulder_flex", side)] = math.radians(-ramp * self.shoulder_amp_deg * s)
            out[cv.sided("elbow", side)] = math.radians(20.0)
        return out


class ScriptedDriver:
    """:class:`exosim.world.HumanDriver` for :class:`ScriptedMotion` (PD, every physics step)."""

    def __init__(self, motion: ScriptedMotion | None = None):
        self.motion = motion or ScriptedMotion()

    def reset(self, world, rng: np.random.Generator) -> None:
        m = self.motion
        mass = world.scenario.subject.mass_kg
        self._kp = m.kp_nm_per_rad_kg * mass
        self._kd = self._kp * m.kd_ratio_s
        self._names = cv.human_joint_names()
        h = world.handles
        self._qadr = np.array([h.joint_qpos[n] for n in self._names])
        self._dadr = np.array([h.joint_dof[n] for n in self._names])
        # explicit PD is stable only while gain * dt stays small against each joint's inertia
        mujoco.mj_forward(world.model, world.data)
        nv = world.model.nv
        mass_matrix = np.zeros((nv, nv))
        mujoco.mj_fullM(world.model, world.data, mass_matrix)  # armature included
        inertia = np.diag(mass_matrix)[self._dadr]
        dt = world.timing.physics_dt_s
        self._kp = np.minimum(self._kp, 0.2 * inertia / dt**2)
        self._kd = np.minimum(self._kd, 0.5 * inertia / dt)
        self._lo = world.model.actuator_ctrlrange[h.human_actuators, 0]
        self._hi = world.model.actuator_ctrlrange[h.human_actuators, 1]
        self._x0 = float(world.data.qpos[h.root_qpos])
        # carried pelvis: stiff enough to hold the whole body, critically damped
        self._k_lin = 40.0 * mass * 9.81  # N/m
        self._d_lin = 2.0 * math.sqrt(self._k_lin * mass)
        i_rot = float(np.min(np.diag(mass_matrix)[h.root_dof + 3 : h.root_dof + 6]))
        self._k_rot = min(40.0 * mass, 0.1 * i_rot / dt**2)  # N m/rad
        self._d_rot = min(2.0 * math.sqrt(self._k_rot * i_rot), 0.5 * i_rot / dt)
        self._weight_n = float(world.model.body_mass.sum()) * 9.81
        world.data.qpos[h.root_qpos + 2] += m.lift_m

    def apply(self, world, t: float) -> None:
        m, d, h = self.motion, world.data, world.handles
        targets = m.joint_targets_rad(t)
        q_ref = np.array([targets[n] for n in self._names])
        tau = self._kp * (q_ref - d.qpos[self._qadr]) - self._kd * d.qvel[self._dadr]
        d.ctrl[h.human_actuators] = np.clip(tau, self._lo, self._hi)
        # pelvis carried along the route (the harness wrench: clearly non-physical support)
        x_ref = self._x0 + m.speed_mps * t
        p_ref = world.standing_pelvis_position(x_ref) + (0.0, 0.0, m.lift_m)
        v_ref = np.array([m.speed_mps, 0.0, 0.0])
        p = d.qpos[h.root_qpos : h.root_qpos + 3]
        v = d.qvel[h.root_dof : h.root_dof + 3]
        force = self._k_lin * (p_ref - p) + self._d_lin * (v_ref - v)
        force[2] += self._weight_n  # feed-forward: the harness carries the weight
        quat = d.qpos[h.root_qpos + 3 : h.root_qpos + 7]
        err = np.zeros(3)
        mujoco.mju_subQuat(err, np.array([1.0, 0.0, 0.0, 0.0]), quat)  # body-frame error
        rot = d.xmat[h.pelvis].reshape(3, 3)
        omega = d.qvel[h.root_dof + 3 : h.root_dof + 6]  # free joint: local frame
        torque = rot @ (self._k_rot * err - self._d_rot * omega)
        d.xfrc_applied[h.pelvis, :3] = force
        d.xfrc_applied[h.pelvis, 3:] = torque
