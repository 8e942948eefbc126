"""Obstacle-avoidance planning after Zhao et al. (floor 4): OFCs, shortest-tangent initial path,
minimum snap and the verified end-to-end planner (``plan``)."""

from tractor_gym.planning.minsnap import (
    MinSnapQP,
    MinSnapResult,
    MinSnapSettings,
    build_qp,
    densify,
    minimum_snap,
    snap_cost_matrix,
)
from tractor_gym.planning.ofc import (
    OFC,
    obstacle_feature_circles,
    side_name,
    track_frame,
    with_side,
)
from tractor_gym.planning.planner import Detour, Plan, PlannerConfig, plan
from tractor_gym.planning.tangent import InitialPath, PathSamples, Segment, initial_path
from tractor_gym.planning.verify import verify_path

__all__ = [
    "OFC",
    "Detour",
    "InitialPath",
    "MinSnapQP",
    "MinSnapResult",
    "MinSnapSettings",
    "PathSamples",
    "Plan",
    "PlannerConfig",
    "Segment",
    "build_qp",
    "densify",
    "initial_path",
    "minimum_snap",
    "obstacle_feature_circles",
    "plan",
    "side_name",
    "snap_cost_matrix",
    "track_frame",
    "verify_path",
    "with_side",
]
