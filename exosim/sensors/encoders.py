"""Exoskeleton joint encoders and cuff force sensing, sampled at the control rate.

Angle and velocity are the exo hip joint's ``qpos``/``qvel`` (joint ``exo_hip_<s>`` from
``exosim.conventions``, id resolved once in ``reset``), rad and rad/s, + = flexion; an
optional encoder resolution quantises the angle. The cuff force comes from a callable
``cuff_force_fn(model, data, side) -> (3,)`` (e.g. ``exosim.exo.cuff_force``) so this module
does not depend on how the exo measures it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from exosim import conventions
from exosim.sensors.base import Sensor, resolve_id
from exosim.sensors.noise import quantise

import mujoco
import numpy as np

CuffForceFn = Callable[[mujoco.MjModel, mujoco.MjData, str], np.ndarray]


@dataclass(frozen=True, eq=False)
class ExoEncoderSample:
    """Exo joint state of one side measured at simulation time ``t``, s."""

    t: float
    side: str
    angle_rad: float  # exo hip angle, rad, + = flexion
    velocity_rad_s: float  # exo hip velocity, rad/s, + = flexion
    cuff_force_n: np.ndarray  # (3,) force on the thigh from the cuff, N (frame: cuff_force_fn's)


class ExoEncoders(Sensor):
    """Encoder + cuff force of the exo's ``side`` hip.

    ``rate_hz=None`` samples at every poll (the control rate). ``prefix`` is the attachment
    prefix of the compiled names (e.g. ``"subject/"``). ``resolution_rad`` > 0 quantises the
    angle (e.g. ``2 * pi / 2**14`` for a 14-bit magnetic encoder); velocity stays ideal.
    """

    def __init__(
        self,
        side: str,
        cuff_force_fn: CuffForceFn | None = None,
        *,
        rate_hz: float | None = None,
        delay_s: float = 0.0,
        prefix: str = "",
        resolution_rad: float = 0.0,
    ):
        self.joint_name = prefix + conventions.sided(conventions.EXO_HIP, side)  # validates
        super().__init__(f"encoder_{side}", rate_hz, delay_s)
        if not resolution_rad >= 0:
            raise ValueError(f"encoder resolution must be >= 0 rad, got {resolution_rad!r}")
        self.side = side
        self.cuff_force_fn = cuff_force_fn
        self.resolution_rad = float(resolution_rad)

    def _reset(self, model, data, rng) -> None:
        j = resolve_id(model, mujoco.mjtObj.mjOBJ_JOINT, self.joint_name, "joint")
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint {self.joint_name!r} is not a hinge")
        self._qadr = int(model.jnt_qposadr[j])
        self._vadr = int(model.jnt_dofadr[j])

    def _measure(self, model, data, t: float) -> ExoEncoderSample:
        angle = float(quantise(data.qpos[self._qadr], self.resolution_rad))
        vel = float(data.qvel[self._vadr])
        if self.cuff_force_fn is None:
            force = np.zeros(3)
        else:
            force = np.array(self.cuff_force_fn(model, data, self.side), dtype=float)
            if force.shape != (3,):
                raise ValueError(f"cuff_force_fn must return shape (3,), got {force.shape}")
        force.setflags(write=False)
        return ExoEncoderSample(float(t), self.side, angle, vel, force)
