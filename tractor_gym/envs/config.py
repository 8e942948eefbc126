"""TractorAvoid-v0 configuration: the public ``default_config()`` dict and its typed form.

``default_config()`` is the public API (highway-env style): a plain, nested dict that users copy,
edit and pass as ``config=``. :meth:`EnvConfig.from_dict` merges overrides into it (unknown keys
raise with the nearest valid key), validates every type and range (a ValueError names the key
and value) and returns a frozen, picklable :class:`EnvConfig` the env's parts read.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_gym import generator
from tractor_gym.utils import did_you_mean
from tractor_gym.vehicle import Realism

__all__ = [
    "SPACE_KEYS",
    "ActionConfig",
    "EnvConfig",
    "ObservationConfig",
    "RewardWeights",
    "default_action_config",
    "default_config",
    "merge_config",
    "validate_config",
]

_DEFAULT_CONFIG: dict[str, Any] = {
    "vehicle": "df2204",
    "realism": "field",
    "action_type": "pursuit",
    "reference": "minsnap",
    "split": "train",
    "train_pool_size": None,  # None: unbounded train indices; N: indices drawn from [0, N)
    "physics_hz": 100,
    "control_hz": 10,
    "collision_terminal": True,
    "max_lateral_error_m": None,  # None: 1.0 x wheelbase (3.04 m for the DF2204)
    "time_limit_factor": 3.0,
    "success_min_speed_ratio": 0.95,
    "end_tolerance_m": 0.05,
    "record_trajectory": False,
    "plan_cache_size": 256,
    "planner": {},
    "reward": {
        "progress": 1.0,  # total over the whole track (per metre: progress / length)
        "lateral": 1.0,  # x mean(|e| / lateral_scale_m) per metre travelled, over the track
        "lateral_scale_m": 0.1,
        "time": 0.5,  # per nominal duration (per second: time / nominal duration)
        "comfort": 0.05,  # per step: |change of steering command| / max_steer
        "collision": 10.0,  # once, at the first contact with an obstacle or the boundary
        "off_path": 10.0,  # once, when |true lateral error| > max_lateral_error_m
        "success": 2.0,  # once, at the end, if the success rule holds
    },
    "observation": {
        "curvature_lookahead_wheelbases": [0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0],
        "n_obstacles": 3,
        "obstacle_range_wheelbases": 10.0,
        "detour_range_wheelbases": 10.0,
    },
    "action": {
        "lookahead_wheelbases": [0.2, 4.0],
        "speed_nominal_ratio": [0.3, 2.0],
    },
}

#: keys whose change would alter the spaces: rejected after construction
SPACE_KEYS = ("action_type", "observation")

# did-you-mean cutoffs (difflib ratio): unknown keys get a hint from 0.4 up; a bad choice always
# gets the nearest option
_KEY_HINT_CUTOFF = 0.4
_CHOICE_HINT_CUTOFF = 0.0


def default_config() -> dict[str, Any]:
    """A fresh deep copy of the default configuration."""
    return copy.deepcopy(_DEFAULT_CONFIG)


def default_action_config() -> dict[str, Any]:
    """A copy of the default ``config["action"]`` (the ranges of :class:`ActionMapper`)."""
    return {k: list(v) for k, v in _DEFAULT_CONFIG["action"].items()}


def unknown_key(key: str, valid: Any, where: str) -> ValueError:
    """The ValueError for an unknown config key ``where + key``, with the nearest valid key."""
    hint = did_you_mean(key, list(valid), cutoff=_KEY_HINT_CUTOFF)
    return ValueError(f"unknown config key {where}{key!r}{hint} (valid: {sorted(valid)})")


def merge_config(base: dict, over: Mapping, where: str = "", free: tuple[str, ...] = ()) -> dict:
    """Merge ``over`` into a copy of ``base``; unknown keys raise with the nearest valid key.
    Keys listed in ``free`` hold free-form mappings (replaced/merged without key checks)."""
    if not isinstance(over, Mapping):
        raise ValueError(f"config{(' ' + where) if where else ''} must be a mapping, got {over!r}")
    out = copy.deepcopy(base)
    for key, val in over.items():
        if key not in base:
            raise unknown_key(key, base, where)
        full = f"{where}{key}"
        if key in free:
            if isinstance(base[key], dict) and isinstance(val, Mapping):
                merged = copy.deepcopy(base[key])
                merged.update(copy.deepcopy(dict(val)))
                out[key] = merged
            else:
                out[key] = copy.deepcopy(val)
        elif isinstance(base[key], dict) and key not in ("planner",):
            out[key] = merge_config(base[key], val, f"{full}.")
        elif key == "planner":
            if not isinstance(val, Mapping):
                raise ValueError(f"config planner must be a mapping, got {val!r}")
            merged = copy.deepcopy(base[key])
            merged.update(copy.deepcopy(dict(val)))
            out[key] = merged
        else:
            out[key] = copy.deepcopy(val)
    return out


# ------------------------------------------------------------------------------------ checks
def _num(
    cfg: Mapping,
    key: str,
    where: str,
    lo: float | None = None,
    hi: float | None = None,
    strict_lo: bool = False,
) -> float:
    v = cfg[key]
    name = f"{where}{key}"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ValueError(f"config {name} must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise ValueError(f"config {name} must be finite, got {v!r}")
    if lo is not None and (f <= lo if strict_lo else f < lo):
        raise ValueError(f"config {name} must be {'>' if strict_lo else '>='} {lo}, got {v!r}")
    if hi is not None and f > hi:
        raise ValueError(f"config {name} must be <= {hi}, got {v!r}")
    return f


def _int(cfg: Mapping, key: str, lo: int, hi: int) -> int:
    v = cfg[key]
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
        raise ValueError(f"config {key} must be an integer, got {v!r}")
    if not lo <= int(v) <= hi:
        raise ValueError(f"config {key} must be in [{lo}, {hi}], got {v!r}")
    return int(v)


def _choice(cfg: Mapping, key: str, options: tuple[str, ...]) -> str:
    v = cfg[key]
    if v not in options:
        hint = did_you_mean(v, options, cutoff=_CHOICE_HINT_CUTOFF)
        raise ValueError(f"config {key} must be one of {list(options)}, got {v!r}{hint}")
    return v


def range_pair(cfg: Mapping, key: str, where: str, lo: float) -> tuple[float, float]:
    """``cfg[key]`` as a (low, high) pair of finite floats with ``lo < low < high``."""
    v = cfg[key]
    name = f"{where}{key}"
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise ValueError(f"config {name} must be a pair [low, high], got {v!r}")
    a, b = v
    for x in (a, b):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ValueError(f"config {name} must hold finite numbers, got {v!r}")
    if not lo < float(a) < float(b):
        raise ValueError(f"config {name} must satisfy {lo} < low < high, got {v!r}")
    return float(a), float(b)


def validate_config(cfg: Mapping[str, Any]) -> None:
    """Check types and ranges of a full (merged) config; ValueError names the key and value."""
    v = cfg["vehicle"]
    if not isinstance(v, (str, Mapping)):
        raise ValueError(f"config vehicle must be a preset name or a mapping, got {v!r}")
    r = cfg["realism"]
    if not isinstance(r, (str, Mapping, Realism)):
        raise ValueError(
            f"config realism must be 'field', 'ideal', 'realistic' or a mapping, got {r!r}"
        )
    _choice(cfg, "action_type", ("pursuit", "steering"))
    _choice(cfg, "reference", ("minsnap", "initial", "track"))
    _choice(cfg, "split", tuple(generator.SPLITS))
    phz = _int(cfg, "physics_hz", 10, 10000)
    chz = _int(cfg, "control_hz", 1, 1000)
    if phz % chz:
        raise ValueError(
            f"config physics_hz ({phz}) must be an integer multiple of control_hz, got {chz}"
        )
    for key in ("collision_terminal", "record_trajectory"):
        if not isinstance(cfg[key], bool):
            raise ValueError(f"config {key} must be a bool, got {cfg[key]!r}")
    if cfg["max_lateral_error_m"] is not None:
        _num(cfg, "max_lateral_error_m", "", 0.0, 100.0, strict_lo=True)
    _num(cfg, "time_limit_factor", "", 1.0, 100.0, strict_lo=True)
    _num(cfg, "success_min_speed_ratio", "", 0.0, 10.0)
    _num(cfg, "end_tolerance_m", "", 0.0, 10.0)
    _int(cfg, "plan_cache_size", 1, 100000)
    if cfg["train_pool_size"] is not None:
        _int(cfg, "train_pool_size", 1, 2**31 - 1)
    if not isinstance(cfg["planner"], Mapping):
        raise ValueError(f"config planner must be a mapping, got {cfg['planner']!r}")
    rw = cfg["reward"]
    for key in rw:
        _num(rw, key, "reward.", 0.0, 1e6, strict_lo=(key == "lateral_scale_m"))
    ob = cfg["observation"]
    d = ob["curvature_lookahead_wheelbases"]
    if not isinstance(d, (list, tuple)) or not 1 <= len(d) <= 32:
        raise ValueError(
            f"config observation.curvature_lookahead_wheelbases must be a list of 1-32 "
            f"numbers, got {d!r}"
        )
    for x in d:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0 <= x <= 100:
            raise ValueError(
                f"config observation.curvature_lookahead_wheelbases must hold numbers in "
                f"[0, 100], got {d!r}"
            )
    n = ob["n_obstacles"]
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 16:
        raise ValueError(f"config observation.n_obstacles must be an integer in [0, 16], got {n!r}")
    _num(ob, "obstacle_range_wheelbases", "observation.", 0.0, 1000.0, strict_lo=True)
    _num(ob, "detour_range_wheelbases", "observation.", 0.0, 1000.0, strict_lo=True)
    ac = cfg["action"]
    range_pair(ac, "lookahead_wheelbases", "action.", 0.0)
    range_pair(ac, "speed_nominal_ratio", "action.", 0.0)
    _check_presets(v, r, 1.0 / phz)


def _check_presets(vehicle: Any, realism: Any, physics_dt_s: float) -> None:
    """The vehicle and realism presets exist (misspelt names get did-you-mean) and a realism
    mapping's fields are valid, at construction rather than at the first reset."""
    from tractor_gym.envs.scenarios import check_realism
    from tractor_gym.vehicle import load_vehicle

    try:
        presets = load_vehicle(vehicle)[1]
    except ValueError as exc:
        msg = str(exc)
        raise ValueError(msg if msg.startswith("config ") else f"config {msg}") from None
    check_realism(realism, presets, physics_dt_s)


# ------------------------------------------------------------------------------------ typed form
@dataclass(frozen=True)
class RewardWeights:
    """``config["reward"]``: magnitudes of the reward terms (see the env's Rewards section)."""

    progress: float
    lateral: float
    lateral_scale_m: float
    time: float
    comfort: float
    collision: float
    off_path: float
    success: float


@dataclass(frozen=True)
class ObservationConfig:
    """``config["observation"]``: curvature look-aheads and the obstacle / detour ranges, in
    wheelbases."""

    curvature_lookahead_wheelbases: tuple[float, ...]
    n_obstacles: int
    obstacle_range_wheelbases: float
    detour_range_wheelbases: float


@dataclass(frozen=True)
class ActionConfig:
    """``config["action"]``: look-ahead (wheelbases) and speed (x nominal) ranges."""

    lookahead_wheelbases: tuple[float, float]
    speed_nominal_ratio: tuple[float, float]


@dataclass(frozen=True)
class EnvConfig:
    """The validated configuration (frozen, picklable); see :func:`default_config` for the keys."""

    vehicle: str | Mapping[str, Any]
    realism: str | Mapping[str, Any] | Realism
    action_type: str
    reference: str
    split: str
    train_pool_size: int | None
    physics_hz: int
    control_hz: int
    collision_terminal: bool
    max_lateral_error_m: float | None
    time_limit_factor: float
    success_min_speed_ratio: float
    end_tolerance_m: float
    record_trajectory: bool
    plan_cache_size: int
    planner: Mapping[str, Any]
    reward: RewardWeights
    observation: ObservationConfig
    action: ActionConfig

    @classmethod
    def from_dict(
        cls, over: Mapping[str, Any] | None = None, base: Mapping[str, Any] | None = None
    ) -> EnvConfig:
        """Merge ``over`` into ``base`` (default: :func:`default_config`), validate, and type."""
        cfg = merge_config(dict(base) if base is not None else default_config(), over or {})
        validate_config(cfg)
        return cls.from_valid(cfg)

    @classmethod
    def from_valid(cls, cfg: Mapping[str, Any]) -> EnvConfig:
        """The typed form of a full config that passed :func:`validate_config`."""
        sub = {"observation": ObservationConfig, "action": ActionConfig}
        values: dict[str, Any] = {}
        for f in dataclasses.fields(cls):
            v = cfg[f.name]
            if f.name == "reward":
                v = RewardWeights(**{k: float(x) for k, x in v.items()})
            elif f.name in sub:
                v = sub[f.name](**{
                    k: tuple(x) if isinstance(x, (list, tuple)) else x for k, x in v.items()
                })
            values[f.name] = v
        return cls(**values)

    def planner_config(self) -> Any:
        """``config["planner"]`` as a ``PlannerConfig`` (unknown keys raise with a hint)."""
        from tractor_gym.planning.planner import PlannerConfig

        over = dict(self.planner)
        if not over:
            return PlannerConfig()
        valid = [f.name for f in dataclasses.fields(PlannerConfig)]
        for key in over:
            if key not in valid:
                raise unknown_key(key, valid, "planner.")
        try:
            return PlannerConfig.from_dict(over)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"config planner: {exc}") from None

    def max_lateral_error(self, wheelbase_m: float) -> float:
        """``max_lateral_error_m``, or one wheelbase when it is None."""
        if self.max_lateral_error_m is None:
            return wheelbase_m
        return float(self.max_lateral_error_m)
