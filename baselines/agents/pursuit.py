"""The classical trackers (floor 6): pure pursuit in three variants and Stanley.

- ``paper``: the paper's pipeline: min-snap reference, pure pursuit with a fixed look-ahead, the
  scenario's nominal speed (look-ahead: the fixed value best on ``val`` under ``realistic``).
- ``best-constant``: the best constant (look-ahead, speed) on ``val`` under ``realistic``.
- ``adaptive-pp``: velocity-scaled look-ahead ``L_d = clamp(v t_la, L_min, L_max)``.
- ``rpp``: regulated pure pursuit (Macenski et al. 2023, Nav2).
- ``stanley``: the Stanley controller through the ``steering`` action mode.

Parameters in ``configs/agents/<name>.yaml`` (written by ``baselines.tune``). Lengths in the YAML
files are multiples of the wheelbase (``*_wb``) or of the minimum turning radius (``*_rmin``) and
speeds multiples of the nominal speed (``*_ratio``), so the parameters carry over to the other
vehicle preset; time constants are in seconds.

Imports: :mod:`baselines.agents.base` and ``tractor_gym``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from baselines.agents.base import Agent, action_mapper_from
from tractor_gym.control import pure_pursuit, stanley
from tractor_gym.geometry import ReferencePath
from tractor_gym.vehicle import load_vehicle

__all__ = [
    "PURSUIT_AGENTS",
    "PURSUIT_DEFAULTS",
    "AdaptivePursuitAgent",
    "ConstantPursuitAgent",
    "RegulatedPursuitAgent",
    "StanleyAgent",
    "adaptive_lookahead_m",
    "build_builtin",
    "builtin_defaults",
]


def _pose(info: Mapping[str, Any]) -> tuple[float, float, float]:
    p = info["sensed_pose"]
    return float(p[0]), float(p[1]), float(p[2])


def _reference(info: Mapping[str, Any]) -> ReferencePath:
    ref = info["reference"]
    if isinstance(ref, ReferencePath):
        return ref
    return ReferencePath.from_dict(ref)


class _PursuitBase(Agent):
    """Shared state of the agents that drive the ``pursuit`` action mode."""

    env_config: ClassVar[dict[str, Any]] = {"action_type": "pursuit"}

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.wheelbase = float(info["wheelbase_m"])
        self.nominal = float(info["nominal_speed_mps"])
        self.max_steer = float(info["max_steer_rad"])


class ConstantPursuitAgent(_PursuitBase):
    """Pure pursuit with a constant look-ahead ``lookahead_wb`` x wheelbase and a constant target
    speed ``speed_ratio`` x the scenario's nominal speed (``paper``, ``best-constant``)."""

    def __init__(self, lookahead_wb: float = 1.5, speed_ratio: float = 1.0, name: str = "constant"):
        self.lookahead_wb = float(lookahead_wb)
        self.speed_ratio = float(speed_ratio)
        self.name = name
        if not (self.lookahead_wb > 0 and self.speed_ratio > 0):
            raise ValueError(
                f"lookahead_wb and speed_ratio must be > 0, got {lookahead_wb}, {speed_ratio}"
            )

    def reset(self, info: dict) -> None:
        super().reset(info)
        self._action = self.codec.to_action(
            self.lookahead_wb * self.wheelbase, self.speed_ratio * self.nominal
        )

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self._action.copy()

    def params(self) -> dict[str, Any]:
        return {"lookahead_wb": self.lookahead_wb, "speed_ratio": self.speed_ratio}


def adaptive_lookahead_m(speed_mps: Any, t_la_s: Any, lo_m: Any, hi_m: Any) -> Any:
    """adaptive-pp's look-ahead ``L_d = clamp(v t_la, L_min, L_max)`` in m (floats or arrays:
    the learned interface's batched residual base applies it to N sub-envs at once)."""
    return np.minimum(np.maximum(speed_mps * t_la_s, lo_m), hi_m)


class AdaptivePursuitAgent(_PursuitBase):
    """Velocity-scaled look-ahead: ``L_d = clamp(v t_la, L_min, L_max)`` with ``v`` the sensed
    speed; constant target speed ``speed_ratio`` x nominal."""

    name = "adaptive-pp"

    def __init__(
        self,
        t_la_s: float = 2.0,
        l_min_wb: float = 1.0,
        l_max_wb: float = 3.0,
        speed_ratio: float = 1.0,
    ):
        self.t_la_s = float(t_la_s)
        self.l_min_wb = float(l_min_wb)
        self.l_max_wb = float(l_max_wb)
        self.speed_ratio = float(speed_ratio)
        if not 0 < self.l_min_wb <= self.l_max_wb:
            raise ValueError(f"need 0 < l_min_wb <= l_max_wb, got {l_min_wb}, {l_max_wb}")

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        v = float(info.get("speed_mps", 0.0) or 0.0)
        lo, hi = self.l_min_wb * self.wheelbase, self.l_max_wb * self.wheelbase
        ld = float(adaptive_lookahead_m(v, self.t_la_s, lo, hi))
        return self.codec.to_action(ld, self.speed_ratio * self.nominal)

    def params(self) -> dict[str, Any]:
        return {
            "t_la_s": self.t_la_s,
            "l_min_wb": self.l_min_wb,
            "l_max_wb": self.l_max_wb,
            "speed_ratio": self.speed_ratio,
        }


class RegulatedPursuitAgent(_PursuitBase):
    """Regulated pure pursuit (Macenski, Singh, Martin, Gines 2023; Nav2's controller).

    Look-ahead: velocity-scaled, ``clamp(v t_la, L_min, L_max)``. Speed (target ``v_max =
    speed_ratio`` x nominal) is the minimum of:

    - curvature regulation ``v_max min(1, R / R_reg)``, ``R = 1 / max |kappa|`` of the reference
      over ``[s, s + L_d + preview]`` (around and just beyond the look-ahead point);
    - obstacle proximity: ``v_max (a + (1 - a) min(1, d / d_prox))``, ``d`` the clearance of the
      body and implement rectangles from the nearest obstacle's enclosing (inner OFC) circle;
    - goal approach: ``v_max min(1, remaining / d_goal)``;

    floored at ``min_speed_ratio`` x nominal, and finally a forward collision check: the arc at
    the commanded pure-pursuit curvature is rolled out for ``horizon_s`` (at least ``min_check_m``)
    and the footprint checked against the enclosing circles; on a predicted hit within the
    horizon the speed drops to ``creep_ratio`` x nominal, and to 0 if the hit is closer than
    ``stop_m``.
    """

    name = "rpp"
    uses_map = True

    def __init__(
        self,
        speed_ratio: float = 1.1,
        t_la_s: float = 2.0,
        l_min_wb: float = 1.0,
        l_max_wb: float = 3.0,
        r_reg_rmin: float = 2.0,
        preview_s: float = 1.0,
        obstacle_dist_wb: float = 1.0,
        obstacle_min_ratio: float = 0.8,
        goal_dist_wb: float = 1.0,
        min_speed_ratio: float = 0.85,
        horizon_s: float = 1.0,
        min_check_m: float = 2.0,
        creep_ratio: float = 0.5,
        stop_m: float = 0.5,
    ):
        self.speed_ratio = float(speed_ratio)
        self.t_la_s = float(t_la_s)
        self.l_min_wb = float(l_min_wb)
        self.l_max_wb = float(l_max_wb)
        self.r_reg_rmin = float(r_reg_rmin)
        self.preview_s = float(preview_s)
        self.obstacle_dist_wb = float(obstacle_dist_wb)
        self.obstacle_min_ratio = float(obstacle_min_ratio)
        self.goal_dist_wb = float(goal_dist_wb)
        self.min_speed_ratio = float(min_speed_ratio)
        self.horizon_s = float(horizon_s)
        self.min_check_m = float(min_check_m)
        self.creep_ratio = float(creep_ratio)
        self.stop_m = float(stop_m)

    def params(self) -> dict[str, Any]:
        keys = (
            "speed_ratio",
            "t_la_s",
            "l_min_wb",
            "l_max_wb",
            "r_reg_rmin",
            "preview_s",
            "obstacle_dist_wb",
            "obstacle_min_ratio",
            "goal_dist_wb",
            "min_speed_ratio",
            "horizon_s",
            "min_check_m",
            "creep_ratio",
            "stop_m",
        )
        return {k: getattr(self, k) for k in keys}

    def reset(self, info: dict) -> None:
        super().reset(info)
        self.path = _reference(info)
        self.r_min = self.wheelbase / math.tan(self.max_steer)
        scen = info["scenario"]
        params = load_vehicle(scen.vehicle)[0]
        body = params.body.polygon()
        impl = params.implement.polygon(float(scen.work_width))
        # footprint rectangles in the rear-axle frame: (x0, x1, half_width)
        self.rects = np.array(
            [
                [body[:, 0].min(), body[:, 0].max(), body[:, 1].max()],
                [impl[:, 0].min(), impl[:, 0].max(), impl[:, 1].max()],
            ]
        )
        circles = [o.enclosing_circle for o in scen.obstacles]
        self.centres = np.array([c.center for c in circles], dtype=float).reshape(-1, 2)
        self.radii = np.array([c.radius for c in circles], dtype=float)
        self._s_hint: float | None = None
        self._k_abs = np.abs(self.path.curvature)

    # --- geometry helpers
    def _clearance(self, px: np.ndarray, py: np.ndarray, ph: np.ndarray) -> np.ndarray:
        """Clearance (m) of the footprint at poses (P,) from every circle: (P, n_obs)."""
        if self.radii.size == 0:
            return np.full((px.size, 0), np.inf)
        dx = self.centres[None, :, 0] - px[:, None]
        dy = self.centres[None, :, 1] - py[:, None]
        c, s = np.cos(ph)[:, None], np.sin(ph)[:, None]
        lx = c * dx + s * dy
        ly = -s * dx + c * dy
        best = np.full(lx.shape, np.inf)
        for x0, x1, hw in self.rects:
            ex = np.maximum(np.maximum(x0 - lx, lx - x1), 0.0)
            ey = np.maximum(np.abs(ly) - hw, 0.0)
            best = np.minimum(best, np.hypot(ex, ey))
        return best - self.radii[None, :]

    def _max_curvature(self, s0: float, s1: float) -> float:
        i0 = int(np.searchsorted(self.path.s, s0))
        i1 = int(np.searchsorted(self.path.s, s1, side="right"))
        if i1 <= i0:
            return float(self._k_abs[min(i0, len(self._k_abs) - 1)])
        return float(self._k_abs[i0:i1].max())

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        x, y, h = _pose(info)
        v_now = float(info.get("speed_mps", 0.0) or 0.0)
        wb = self.wheelbase
        ld = min(max(v_now * self.t_la_s, self.l_min_wb * wb), self.l_max_wb * wb)
        cmd = pure_pursuit(self.path, x, y, h, ld, wb, self.max_steer, s_hint=self._s_hint)
        self._s_hint = cmd.s
        v_max = self.speed_ratio * self.nominal
        v_floor = self.min_speed_ratio * self.nominal
        # curvature regulation
        k = self._max_curvature(cmd.s, cmd.s + ld + self.preview_s * v_max)
        v_curv = (
            v_max if k <= 1e-9 else v_max * min(1.0, (1.0 / k) / (self.r_reg_rmin * self.r_min))
        )
        # obstacle proximity
        v_obs = v_max
        if self.radii.size:
            d = float(self._clearance(np.array([x]), np.array([y]), np.array([h])).min())
            d_prox = self.obstacle_dist_wb * wb
            a = self.obstacle_min_ratio
            v_obs = v_max * (a + (1.0 - a) * min(1.0, max(d, 0.0) / d_prox))
        # goal approach
        remaining = self.path.length - cmd.s
        d_goal = self.goal_dist_wb * wb
        v_goal = v_max * min(1.0, max(remaining, 0.0) / d_goal) if d_goal > 0 else v_max
        v = max(min(v_curv, v_obs, v_goal), v_floor)
        # forward collision check along the commanded arc
        if self.radii.size:
            hit = self._predicted_hit_m(x, y, h, cmd.steer_rad, v)
            if hit is not None:
                v = 0.0 if hit < self.stop_m else min(v, self.creep_ratio * self.nominal)
        return self.codec.to_action(ld, v)

    def _predicted_hit_m(
        self, x: float, y: float, h: float, steer: float, v: float
    ) -> float | None:
        """Distance along the commanded arc to the first pose whose footprint overlaps an
        obstacle circle (None if clear over the horizon)."""
        dist = max(v * self.horizon_s, self.min_check_m)
        n = max(2, math.ceil(dist / 0.25))
        sarc = np.linspace(0.0, dist, n + 1)[1:]
        kappa = math.tan(steer) / self.wheelbase
        if abs(kappa) < 1e-9:
            px = x + sarc * math.cos(h)
            py = y + sarc * math.sin(h)
            ph = np.full(sarc.shape, h)
        else:
            ph = h + kappa * sarc
            px = x + (np.sin(ph) - math.sin(h)) / kappa
            py = y - (np.cos(ph) - math.cos(h)) / kappa
        clear = self._clearance(px, py, ph).min(axis=1)
        bad = np.flatnonzero(clear < 0.0)
        return float(sarc[bad[0]]) if bad.size else None


class StanleyAgent(Agent):
    """Stanley (Hoffmann et al. 2007) on the reference, through the ``steering`` action mode:
    ``delta = heading error + atan(k e / (v + v_soft))`` (``tractor_gym.control.stanley``), at the
    scenario's nominal speed x ``speed_ratio``."""

    name = "stanley"
    uses_map = True
    env_config: ClassVar[dict[str, Any]] = {"action_type": "steering"}

    def __init__(self, gain: float = 1.0, softening_mps: float = 0.5, speed_ratio: float = 1.0):
        self.gain = float(gain)
        self.softening_mps = float(softening_mps)
        self.speed_ratio = float(speed_ratio)

    def params(self) -> dict[str, Any]:
        return {
            "gain": self.gain,
            "softening_mps": self.softening_mps,
            "speed_ratio": self.speed_ratio,
        }

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.path = _reference(info)
        self.wheelbase = float(info["wheelbase_m"])
        self.max_steer = float(info["max_steer_rad"])
        self.speed = self.speed_ratio * float(info["nominal_speed_mps"])
        self._s_hint: float | None = None

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        x, y, h = _pose(info)
        v = float(info.get("speed_mps", 0.0) or 0.0)
        delta, s = stanley(
            self.path,
            x,
            y,
            h,
            v,
            self.wheelbase,
            self.max_steer,
            gain=self.gain,
            softening_mps=self.softening_mps,
            s_hint=self._s_hint,
        )
        self._s_hint = s
        return self.codec.to_action(delta, self.speed)


PURSUIT_DEFAULTS: dict[str, dict[str, Any]] = {
    "paper": {"lookahead_wb": 1.5, "speed_ratio": 1.0},
    "best-constant": {"lookahead_wb": 1.5, "speed_ratio": 1.0},
    "adaptive-pp": {"t_la_s": 2.0, "l_min_wb": 1.0, "l_max_wb": 3.0, "speed_ratio": 1.0},
    "rpp": {
        "speed_ratio": 1.1,
        "t_la_s": 2.0,
        "l_min_wb": 1.0,
        "l_max_wb": 3.0,
        "r_reg_rmin": 2.0,
        "preview_s": 1.0,
        "obstacle_dist_wb": 1.0,
        "obstacle_min_ratio": 0.8,
        "goal_dist_wb": 1.0,
        "min_speed_ratio": 0.85,
        "horizon_s": 1.0,
        "min_check_m": 2.0,
        "creep_ratio": 0.5,
        "stop_m": 0.5,
    },
    "stanley": {"gain": 1.0, "softening_mps": 0.5, "speed_ratio": 1.0},
}
PURSUIT_AGENTS = tuple(PURSUIT_DEFAULTS)


def builtin_defaults(name: str) -> dict[str, Any]:
    return copy.deepcopy(PURSUIT_DEFAULTS[name])


def build_builtin(name: str, params: Mapping[str, Any]) -> Agent:
    """A built-in classical agent with explicit parameters (used by the tuner)."""
    p = {**PURSUIT_DEFAULTS[name], **params}
    if name in ("paper", "best-constant"):
        agent: Agent = ConstantPursuitAgent(p["lookahead_wb"], p["speed_ratio"], name=name)
    elif name == "adaptive-pp":
        agent = AdaptivePursuitAgent(**p)
    elif name == "rpp":
        agent = RegulatedPursuitAgent(**p)
    elif name == "stanley":
        agent = StanleyAgent(**p)
    else:
        raise ValueError(f"no built-in classical agent {name!r}")
    return agent
