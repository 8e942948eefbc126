"""Path-tracking controllers (floor 3): pure pursuit (paper eq. 22-23) and Stanley.

Both steer the rear-axle kinematic bicycle of :mod:`tractor_gym.vehicle` and take the *sensed* pose
(what the GNSS/IMU reports), never the truth. They are pure functions of their inputs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tractor_gym import kernels
from tractor_gym.geometry import ReferencePath, wrap_angle

__all__ = ["PursuitCommand", "pure_pursuit", "pure_pursuit_steer", "stanley"]

@dataclass(frozen=True)
class PursuitCommand:
    """Output of :func:`pure_pursuit`: steering angle (rad, left positive, clamped), the goal point
    (m), the look-ahead chord actually used (m), alpha (rad) and the projection's arc length (m)."""

    steer_rad: float
    goal_x: float
    goal_y: float
    chord_m: float
    alpha_rad: float
    s: float
    lateral_error_m: float


def pure_pursuit_steer(
    x: float,
    y: float,
    heading: float,
    goal_x: float,
    goal_y: float,
    wheelbase_m: float,
    max_steer_rad: float,
) -> tuple[float, float, float]:
    """Steering angle that puts the rear axle on the circle through the goal point.

    Eq. 22: in triangle OAC, L_d / sin(2 alpha) = R / sin(pi/2 - alpha), so R = L_d / (2 sin alpha);
    eq. 23: delta = atan(2 L sin(alpha) / L_d), with L_d the *actual* chord from the rear axle to the
    goal point (not the nominal look-ahead). alpha is the goal's bearing relative to the heading.
    A goal behind the vehicle (|alpha| > pi/2) gives full lock towards it. Returns
    (delta, chord, alpha); compiled: :func:`tractor_gym.kernels.pure_pursuit_steer`.
    """
    return kernels.pure_pursuit_steer(
        float(x), float(y), float(heading), float(goal_x), float(goal_y), float(wheelbase_m),
        float(max_steer_rad),
    )


def pure_pursuit(
    path: ReferencePath,
    x: float,
    y: float,
    heading: float,
    lookahead_m: float,
    wheelbase_m: float,
    max_steer_rad: float,
    s_hint: float | None = None,
    mode: str = "euclidean",
) -> PursuitCommand:
    """Pure pursuit from the rear-axle point (x, y) with heading (rad).

    The goal point lies ``lookahead_m`` ahead of the rear axle's projection on ``path`` (Euclidean
    distance by default, the classic definition; ``mode="arc"`` measures along the path). Past the
    end of the path the goal moves along the path's straight extension; when the vehicle is farther
    than ``lookahead_m`` from the path the goal falls back to the arc-length point, so it still
    steers back. The steering angle is clamped to +-``max_steer_rad``.
    """
    if not (math.isfinite(lookahead_m) and lookahead_m > 0):
        raise ValueError(f"lookahead_m must be finite and > 0, got {lookahead_m}")
    proj = path.project(x, y, s_hint)
    gx, gy, _ = path.goal_point(proj.s, lookahead_m, mode=mode, from_xy=(x, y))
    delta, chord, alpha = pure_pursuit_steer(x, y, heading, gx, gy, wheelbase_m, max_steer_rad)
    return PursuitCommand(delta, gx, gy, chord, alpha, proj.s, proj.lateral_error)


def stanley(
    path: ReferencePath,
    x: float,
    y: float,
    heading: float,
    speed_mps: float,
    wheelbase_m: float,
    max_steer_rad: float,
    gain: float = 1.0,
    softening_mps: float = 0.5,
    s_hint: float | None = None,
) -> tuple[float, float]:
    """Stanley controller (Hoffmann et al. 2007) on the front axle of a rear-axle-referenced vehicle.

    delta = heading_error + atan(k e / (v + v_soft)), with e the cross-track error of the front axle
    (positive when the front axle is right of the path, so the vehicle steers left) and the heading
    error = path heading - vehicle heading. Returns (delta clamped, s of the front-axle projection).
    """
    fx = x + wheelbase_m * math.cos(heading)
    fy = y + wheelbase_m * math.sin(heading)
    hint = None if s_hint is None else s_hint + wheelbase_m
    proj = path.project(fx, fy, hint)
    heading_err = float(wrap_angle(proj.path_heading - heading))
    e = -proj.lateral_error
    delta = heading_err + math.atan2(gain * e, abs(speed_mps) + softening_mps)
    return max(-max_steer_rad, min(max_steer_rad, delta)), proj.s - wheelbase_m
