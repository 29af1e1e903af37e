"""Rerun recordings of a run, on the simulation timeline.

A world command adds recording in three lines::

    from exosim.recordings import add_rerun_arguments, recorder_from_args
    add_rerun_arguments(parser)                  # --rerun FILE.rrd, --spawn
    recorder = recorder_from_args(world, args)   # after world.reset(); a no-op without flags
    ...
    recorder.log_tick(obs, extras={"thigh/left/actual_deg": a, "gait/left/phase": p})
    recorder.log_stride(t, {"rmse_deg": 3.1}, side="left")
    recorder.log_event(t, "transition", "LW -> SA")
    recorder.log_series("torque/left/exo_nm", ts, values)   # a whole series at once
    recorder.close()                             # flush, write, rename into place

Everything is stamped on the ``sim_time`` timeline (simulation seconds; never the wall
clock). ``exosim view FILE.rrd`` opens a recording; ``exosim.recordings.readback`` reads one
with rerun's own reader. This package's ``__init__`` does not import rerun (0.4 s): the
recorder (:mod:`exosim.recordings.recorder`) loads it when a recording is asked for.

Entity paths (``ENTITIES``; ``<s>`` = back, left_thigh, right_thigh; ``<side>`` = left,
right): see the constants below.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from exosim.errors import ExosimError

if TYPE_CHECKING:
    from exosim.world import Observation, World

TIMELINE = "sim_time"  # simulation seconds (a rerun duration timeline)

TERRAIN = "world/terrain"  # static: /boxes, /planes, /capsules (rails), ... per geom kind
BODY = "world/body"  # /human/<kind>, /exo/<kind>: poses at body_hz
EXO_ARROWS = "world/exo/torque"  # Arrows3D at the hips along the flexion axis, at body_hz
CAMERA = "world/camera"  # Transform3D of the chest camera at each depth frame
PINHOLE = "world/camera/image"  # static Pinhole (intrinsics of the compiled camera)
DEPTH = "world/camera/image/depth"  # DepthImage, uint16 mm (meter = 1000), camera rate
IMU = "imu"  # /<s>/acc_g (x,y,z), /<s>/gyro_dps (x,y,z), /<s>/angle_deg/{onboard,true}
EXO = "exo"  # /torque_nm (left,right), /angle_deg (left,right), /cuff_force_n/<side> (x,y,z)
EVENTS = "events"  # /<name>: TextLog
STRIDE = "stride"  # /<side>/<score>: one point per stride (log_stride)


class RecordingError(ExosimError):
    """A recording that cannot be read or opened (missing file, not an .rrd, no display)."""


def has_display() -> bool:
    """True where a native window can open (not a headless Linux box)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def add_rerun_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--rerun FILE.rrd`` and ``--spawn`` to a world command's parser."""
    parser.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        default=None,
        help="write a rerun recording of the run (open it with `exosim view FILE.rrd`)",
    )
    parser.add_argument(
        "--spawn",
        action="store_true",
        help="also stream the recording live to a rerun viewer (needs a display)",
    )


class NullRecorder:
    """The recorder's interface doing nothing: what a run gets without ``--rerun``."""

    path: Path | None = None

    def log_tick(self, obs: Observation, extras: dict[str, Any] | None = None) -> None:
        pass

    def log_body(self, t: float | None = None) -> None:
        pass

    def log_scalars(self, t: float, values: dict[str, Any]) -> None:
        pass

    def log_series(self, path: str, t, values) -> None:
        pass

    def log_event(self, t: float, name: str, text: str, level: str = "INFO") -> None:
        pass

    def log_stride(self, t: float, scores: dict[str, float], *, side: str | None = None) -> None:
        pass

    def close(self) -> Path | None:
        return None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def recorder_from_args(world: World, args: argparse.Namespace, **kwargs):
    """A :class:`~exosim.recordings.recorder.RerunRecorder` for ``--rerun`` / ``--spawn``.

    Returns a :class:`NullRecorder` when neither was given. ``kwargs`` go to the recorder
    (``body_hz``, ``depth_every``, ...). ``--spawn`` without a display: ConfigError.
    """
    path = getattr(args, "rerun", None)
    spawn = bool(getattr(args, "spawn", False))
    if path is None and not spawn:
        return NullRecorder()
    from exosim.recordings.recorder import RerunRecorder

    return RerunRecorder(world, path, spawn=spawn, **kwargs)


__all__ = [
    "BODY",
    "CAMERA",
    "DEPTH",
    "EVENTS",
    "EXO",
    "EXO_ARROWS",
    "IMU",
    "PINHOLE",
    "STRIDE",
    "TERRAIN",
    "TIMELINE",
    "NullRecorder",
    "RecordingError",
    "add_rerun_arguments",
    "has_display",
    "recorder_from_args",
]
