"""TractorAvoid-v0 observation: the field layout and the encoder of one episode.

Every field is computed from sensed data (the true pose is never observed), normalised and
clipped to its bound; see the table in :class:`~tractor_gym.envs.tractor_avoid.TractorAvoidEnv`.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tractor_gym import kernels
from tractor_gym.envs.config import default_config
from tractor_gym.geometry import ReferencePath
from tractor_gym.vehicle import Measurement, VehicleParams

__all__ = ["CURVATURE_GRID_M", "OBSERVATION_FIELDS", "ObservationEncoder", "observation_fields"]

CURVATURE_GRID_M = 0.05  # spacing (m) of the curvature look-up table of the agent's reference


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
        low, high = _bounds(
            tuple(obs_cfg.curvature_lookahead_wheelbases), int(obs_cfg.n_obstacles)
        )
        # writable float32 copies: the kernel is compiled for one array type
        self._low, self._high = np.array(low), np.array(high)
        L = params.wheelbase_m
        # curvature look-up table (x R_min, clipped) on a uniform grid of the extended path
        n_grid = int(agent_ref.length / CURVATURE_GRID_M) + 2
        grid_s = np.arange(n_grid) * CURVATURE_GRID_M
        kap = agent_ref.curvature_at(grid_s) * params.min_turning_radius_m
        self._curv_grid = np.clip(kap, -1.0, 1.0)
        self._curv_offsets = np.array(
            [d * L for d in obs_cfg.curvature_lookahead_wheelbases], dtype=np.float64
        )
        self._windows = np.array(windows, dtype=np.float64).reshape(-1, 2)
        self._obstacles = np.array(obstacles, dtype=np.float64).reshape(-1, 3)
        kp = np.empty(kernels.N_OBS_PARAMS)  # the constants of kernels.encode_observation
        kp[kernels.O_MAX_LAT] = max_lateral_error_m
        kp[kernels.O_V_MAX] = params.max_speed_mps
        kp[kernels.O_MAX_STEER] = params.max_steer_rad
        kp[kernels.O_AGENT_LEN] = agent_length_m
        kp[kernels.O_OBS_RANGE] = obs_cfg.obstacle_range_wheelbases * L
        kp[kernels.O_DETOUR_RANGE] = obs_cfg.detour_range_wheelbases * L
        kp[kernels.O_N_OBS] = obs_cfg.n_obstacles
        kp[kernels.O_GRID] = CURVATURE_GRID_M
        self._kparams = kp

    def step_arrays(self) -> list[np.ndarray]:
        """The arrays of :func:`~tractor_gym.kernels.encode_observation` for the compiled step
        (``step_kernel.F_OBS_GRID``.. order; the bounds as float64, exact): grid, offsets,
        obstacles, windows, low, high."""
        return [self._curv_grid, self._curv_offsets, self._obstacles, self._windows,
                self._low.astype(np.float64), self._high.astype(np.float64)]

    @property
    def params(self) -> np.ndarray:
        """The constants of :func:`~tractor_gym.kernels.encode_observation` (``O_*`` layout)."""
        return self._kparams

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
        return kernels.encode_observation(
            sensed[0], sensed[1], sensed[2], meas.x_m, meas.y_m, meas.heading_rad,
            meas.speed_mps, meas.steer_rad, steer_cmd_rad, last_action[0], last_action[1],
            self._kparams, self._curv_grid, self._curv_offsets, self._obstacles, self._windows,
            self._low, self._high,
        )
