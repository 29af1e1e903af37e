"""Gait forecasters: SFTIK (Zhao, Yang, Fan, RA-L 2024), its ablations and baselines.

Needs only data in the released TIHK layout (``forecaster.data``), never the simulator.

>>> from forecaster import load_forecaster
>>> f = load_forecaster("sftik", "runs/sftik/best.pt")            # doctest: +SKIP
>>> f.predict(kinematics_19xT, depth_prev_m, depth_next_m)        # doctest: +SKIP
array([...100 thigh angles, deg...])

The names below are imported on first use (PEP 562): ``import forecaster.errors`` (as every
``exosim`` command's parser does) then costs no torch import, 2-3.5 s on a 2-core machine.
"""

from __future__ import annotations

import importlib

__all__ = ["Forecaster", "available_forecasters", "load_forecaster", "register_forecaster"]


def __getattr__(name: str):
    if name in __all__:
        return getattr(importlib.import_module("forecaster.registry"), name)
    raise AttributeError(f"module 'forecaster' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
