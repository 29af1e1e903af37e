"""Gait forecasters: SFTIK (Zhao, Yang, Fan, RA-L 2024), its ablations and baselines.

Needs only data in the released TIHK layout (``forecaster.data``), never the simulator.

>>> from forecaster import load_forecaster
>>> f = load_forecaster("sftik", "runs/sftik/best.pt")            # doctest: +SKIP
>>> f.predict(kinematics_19xT, depth_prev_m, depth_next_m)        # doctest: +SKIP
array([...100 thigh angles, deg...])
"""

from forecaster.registry import (
    Forecaster,
    available_forecasters,
    load_forecaster,
    register_forecaster,
)

__all__ = ["Forecaster", "available_forecasters", "load_forecaster", "register_forecaster"]
