"""Obstacle-avoidance planning after Zhao et al. (floor 3): OFCs (``ofc``), shortest-tangent
initial path (``tangent``), minimum snap (``minsnap``), the path verification (``verify``), the
room around the obstacles (``room``), refusal certificates (``certificate``), lateral / stepped
shifts (``shifts``), the QP corridor (``corridor``), tangent detours on the track (``detours``),
the planner's settings and results (``plan``: ``PlannerConfig``, ``Plan``) and the verified
end-to-end planner (``planner.plan``); the modules' order is the
``tractor-gym-planning`` import contract."""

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
from tractor_gym.planning.plan import Detour, Plan, PlannerConfig
from tractor_gym.planning.planner import plan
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
