"""The gait engine's kinematic half: footstep plan, per-terrain templates, reference motion."""

from exosim.gait.footsteps import (
    Footstep,
    FootstepPlan,
    GaitEvent,
    LegGeometry,
    plan_footsteps,
)

__all__ = ["Footstep", "FootstepPlan", "GaitEvent", "LegGeometry", "plan_footsteps"]
