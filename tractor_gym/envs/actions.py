"""TractorAvoid-v0 actions: the normalised action in [-1, 1]^2 and the physical commands."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_gym.envs.config import default_action_config, range_pair
from tractor_gym.vehicle import VehicleParams

__all__ = ["ActionMapper", "parse_action", "to_unit"]


def to_unit(value: Any, low: Any, high: Any) -> Any:
    """``value`` in ``[low, high]`` mapped linearly to ``[-1, 1]`` (floats or arrays; not
    clipped): the inverse of one component of :meth:`ActionMapper.map_unit`."""
    return 2.0 * (value - low) / (high - low) - 1.0


def _clip_unit(a: float) -> float:
    return -1.0 if a < -1.0 else (1.0 if a > 1.0 else a)


def parse_action(action: Any) -> tuple[float, float, bool]:
    """(a0, a1, clipped): the two components of ``action`` clipped to [-1, 1] and whether any was
    outside. A ValueError if it is not two finite numbers."""
    if isinstance(action, np.ndarray) and action.shape == (2,):
        a0, a1 = action.tolist()
    else:
        try:
            arr = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"action must be 2 numbers, got {action!r}") from None
        if arr.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {np.shape(action)}")
        a0, a1 = arr.tolist()
    a0, a1 = float(a0), float(a1)
    if not (math.isfinite(a0) and math.isfinite(a1)):
        raise ValueError(f"action must be finite, got [{a0}, {a1}]")
    c0 = -1.0 if a0 < -1.0 else (1.0 if a0 > 1.0 else a0)
    c1 = -1.0 if a1 < -1.0 else (1.0 if a1 > 1.0 else a1)
    return c0, c1, (c0 != a0 or c1 != a1)


@dataclass(frozen=True)
class ActionMapper:
    """Maps the normalised action in [-1, 1]^2 to physical commands and back (picklable).

    ``kind="pursuit"``: (look-ahead distance m, target speed m/s);
    ``kind="steering"``: (steering-angle command rad, target speed m/s). Each component maps
    linearly: ``-1 -> low``, ``+1 -> high``.
    """

    kind: str
    first_low: float
    first_high: float
    speed_low_mps: float
    speed_high_mps: float

    @classmethod
    def from_vehicle(
        cls,
        params: VehicleParams,
        nominal_speed_mps: float,
        action_type: str = "pursuit",
        action_config: Mapping[str, Any] | None = None,
    ) -> ActionMapper:
        """The mapper the environment uses for ``params`` at ``nominal_speed_mps``.

        ``action_config`` is the env's ``config["action"]`` (defaults if None): look-ahead in
        ``lookahead_wheelbases x wheelbase``, speed in ``speed_nominal_ratio x nominal``,
        clipped to the vehicle's [min, max] speed; steering in +-max_steer.
        """
        ac = default_action_config()
        if action_config is not None:
            ac.update(action_config)
        la = range_pair(ac, "lookahead_wheelbases", "action.", 0.0)
        sp = range_pair(ac, "speed_nominal_ratio", "action.", 0.0)
        if action_type == "pursuit":
            lo, hi = la[0] * params.wheelbase_m, la[1] * params.wheelbase_m
        elif action_type == "steering":
            lo, hi = -params.max_steer_rad, params.max_steer_rad
        else:
            raise ValueError(f"action_type must be 'pursuit' or 'steering', got {action_type!r}")
        vlo = min(max(sp[0] * nominal_speed_mps, params.min_speed_mps), params.max_speed_mps)
        vhi = min(max(sp[1] * nominal_speed_mps, params.min_speed_mps), params.max_speed_mps)
        if not vhi > vlo:
            raise ValueError(
                f"action speed range is empty for nominal speed {nominal_speed_mps} m/s and "
                f"vehicle speed limits [{params.min_speed_mps}, {params.max_speed_mps}]"
            )
        return cls(action_type, float(lo), float(hi), float(vlo), float(vhi))

    @classmethod
    def from_ranges(cls, ranges: Mapping[str, Any]) -> ActionMapper:
        """The mapper whose :attr:`ranges` are ``ranges`` (e.g. ``info["action_ranges"]``)."""
        if "lookahead_m" in ranges:
            kind, first = "pursuit", ranges["lookahead_m"]
        elif "steer_rad" in ranges:
            kind, first = "steering", ranges["steer_rad"]
        else:
            raise ValueError(f"action ranges need 'lookahead_m' or 'steer_rad', got {dict(ranges)}")
        if "speed_mps" not in ranges:
            raise ValueError(f"action ranges need 'speed_mps', got {dict(ranges)}")
        speed = ranges["speed_mps"]
        return cls(kind, float(first[0]), float(first[1]), float(speed[0]), float(speed[1]))

    @property
    def ranges(self) -> dict[str, tuple[float, float]]:
        first = "lookahead_m" if self.kind == "pursuit" else "steer_rad"
        return {
            first: (self.first_low, self.first_high),
            "speed_mps": (self.speed_low_mps, self.speed_high_mps),
        }

    def map_unit(self, a0: float, a1: float) -> tuple[float, float]:
        """(look-ahead m or steering rad, speed m/s) of components already in [-1, 1]."""
        return (
            self.first_low + 0.5 * (a0 + 1.0) * (self.first_high - self.first_low),
            self.speed_low_mps + 0.5 * (a1 + 1.0) * (self.speed_high_mps - self.speed_low_mps),
        )

    def to_physical(self, action: Any) -> tuple[float, float]:
        """(look-ahead m or steering rad, speed m/s) for an action (clipped to [-1, 1])."""
        a0, a1 = (float(x) for x in np.asarray(action, dtype=float).reshape(2))
        return self.map_unit(_clip_unit(a0), _clip_unit(a1))

    def to_action(self, first: float, speed_mps: float) -> np.ndarray:
        """The action (float32, clipped to [-1, 1]) that maps to ``(first, speed_mps)``."""
        a0 = to_unit(float(first), self.first_low, self.first_high)
        a1 = to_unit(float(speed_mps), self.speed_low_mps, self.speed_high_mps)
        return np.clip(np.array([a0, a1], dtype=np.float32), -1.0, 1.0)
