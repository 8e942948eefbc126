"""TractorAvoid-v0 observation: the field layout and the encoder of one episode.

Every field is computed from sensed data (the true pose is never observed), normalised and
clipped to its bound; see the table in :class:`~tractor_gym.envs.tractor_avoid.TractorAvoidEnv`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tractor_gym.envs.config import default_config
from tractor_gym.geometry import ReferencePath, wrap_angle
from tractor_gym.vehicle import Measurement, VehicleParams

__all__ = ["CURVATURE_GRID_M", "OBSERVATION_FIELDS", "ObservationEncoder", "observation_fields"]

_HALF_PI = 0.5 * math.pi
CURVATURE_GRID_M = 0.05  # spacing (m) of the curvature look-up table of the agent's reference
_GRID = CURVATURE_GRID_M
_ABSENT = (0.0, 0.0, 0.0, 0.0)  # dx, dy, radius, present of an obstacle slot left empty


def observation_fields(obs_cfg: Mapping[str, Any] | Any) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(names, low, high) of the observation vector for ``config["observation"]``."""
    if not isinstance(obs_cfg, Mapping):
        obs_cfg = dataclasses.asdict(obs_cfg)
    names = [
        "lateral_error",  # sensed lateral error / max_lateral_error_m       [-1, 1]
        "heading_error",  # sensed heading error / (pi/2)                    [-1, 1]
        "speed",  # speed / vehicle max speed                                [0, 1]
        "steer",  # steering angle / max_steer                               [-1, 1]
        "steer_cmd",  # last steering command / max_steer                    [-1, 1]
        "last_action_0",  # previous action (clipped)                        [-1, 1]
        "last_action_1",
    ]
    names += [f"curvature_{d:g}L" for d in obs_cfg["curvature_lookahead_wheelbases"]]
    for i in range(obs_cfg["n_obstacles"]):
        names += [
            f"obstacle{i}_dx",
            f"obstacle{i}_dy",
            f"obstacle{i}_radius",
            f"obstacle{i}_present",
        ]
    names += ["detour_start", "detour_end", "progress"]
    low = np.full(len(names), -1.0, dtype=np.float32)
    high = np.ones(len(names), dtype=np.float32)
    for i, nm in enumerate(names):
        if nm in ("speed", "detour_start", "detour_end", "progress") or nm.endswith(
            ("_radius", "_present")
        ):
            low[i] = 0.0
    return names, low, high


@functools.lru_cache(maxsize=64)
def _bounds(curvature_lookahead: tuple[float, ...], n_obstacles: int) -> tuple[np.ndarray, ...]:
    """(low, high) of :func:`observation_fields`, read-only, computed once per layout (the
    encoder of every episode needs them)."""
    _, low, high = observation_fields(
        {"curvature_lookahead_wheelbases": curvature_lookahead, "n_obstacles": n_obstacles}
    )
    low.setflags(write=False)
    high.setflags(write=False)
    return low, high


#: Observation field names of the default configuration (index = position in the vector).
OBSERVATION_FIELDS: tuple[str, ...] = tuple(observation_fields(default_config()["observation"])[0])


class ObservationEncoder:
    """Builds the observation vector of one episode (picklable).

    ``agent_ref`` is the agent's reference extended past its end, ``agent_length_m`` the length
    of the unextended one; ``windows`` the detour windows in its arc length; ``obstacles`` the
    (cx, cy, r) enclosing circles of the map's obstacles.
    """

    def __init__(
        self,
        obs_cfg: Any,
        params: VehicleParams,
        max_lateral_error_m: float,
        agent_ref: ReferencePath,
        agent_length_m: float,
        windows: Sequence[tuple[float, float]],
        obstacles: Sequence[tuple[float, float, float]],
    ) -> None:
        self._low, self._high = _bounds(
            tuple(obs_cfg.curvature_lookahead_wheelbases), int(obs_cfg.n_obstacles)
        )
        L = params.wheelbase_m
        self._max_lat = max_lateral_error_m
        self._v_max = params.max_speed_mps
        self._max_steer = params.max_steer_rad
        self._agent_len = agent_length_m
        # curvature look-up table (x R_min, clipped) on a uniform grid of the extended path
        n_grid = int(agent_ref.length / CURVATURE_GRID_M) + 2
        grid_s = np.arange(n_grid) * CURVATURE_GRID_M
        kap = agent_ref.curvature_at(grid_s) * params.min_turning_radius_m
        self._curv_grid = np.clip(kap, -1.0, 1.0).tolist()
        self._curv_offsets = [d * L for d in obs_cfg.curvature_lookahead_wheelbases]
        self._windows = tuple(windows)
        self._obstacles = list(obstacles)
        self._n_obs = obs_cfg.n_obstacles
        self._obs_range = obs_cfg.obstacle_range_wheelbases * L
        self._detour_range = obs_cfg.detour_range_wheelbases * L

    def encode(
        self,
        meas: Measurement,
        sensed: tuple[float, ...],
        steer_cmd_rad: float,
        last_action: Sequence[float],
    ) -> np.ndarray:
        """The observation for sensed state ``meas`` whose projection on the agent's reference is
        ``sensed`` = (s, lateral error, path heading, ...), after command ``steer_cmd_rad`` and
        (clipped) action ``last_action``."""
        s, lat, path_h = sensed[0], sensed[1], sensed[2]
        hd = meas.heading_rad
        max_steer = self._max_steer
        vals = [
            lat / self._max_lat,
            wrap_angle(hd - path_h) / _HALF_PI,
            meas.speed_mps / self._v_max,
            meas.steer_rad / max_steer,
            steer_cmd_rad / max_steer,
            last_action[0],
            last_action[1],
        ]
        append = vals.append
        grid = self._curv_grid
        ng = len(grid) - 1
        length = self._agent_len
        for d in self._curv_offsets:
            sd = s + d
            i = int(sd / _GRID + 0.5)
            append(grid[0 if i < 0 else (ng if i > ng else i)] if sd <= length else 0.0)
        n_obs = self._n_obs
        if n_obs:
            x, y = meas.x_m, meas.y_m
            c, sn = math.cos(hd), math.sin(hd)
            rng = self._obs_range
            near = []
            for cx, cy, r in self._obstacles:
                dx, dy = cx - x, cy - y
                gap = math.hypot(dx, dy) - r
                if gap <= rng:
                    near.append((gap, c * dx + sn * dy, c * dy - sn * dx, r))
            if len(near) > 1:
                near.sort()
            for i in range(n_obs):
                if i < len(near):
                    _, lx, ly, r = near[i]
                    vals += (lx / rng, ly / rng, r / rng, 1.0)
                else:
                    vals += _ABSENT
        d0, d1 = 1.0, 1.0
        for a, b in self._windows:
            if b > s:
                d0 = max(a - s, 0.0) / self._detour_range
                d1 = (b - s) / self._detour_range
                break
        vals += (d0, d1, s / length)
        # clipping after the float32 cast equals casting the clipped value (the bounds are exact
        # in float32 and rounding is monotonic)
        out = np.array(vals, dtype=np.float32)
        np.maximum(out, self._low, out=out)
        return np.minimum(out, self._high, out=out)
