"""Field conditions in leaderboard records: each episode's condition levels for the
per-condition breakdown, and the spread of every condition over a run's scenarios (floor 7).

A record's ``true_conditions`` (written by :mod:`baselines.evaluation` from the env's reset info)
holds the scenario's drawn :class:`tractor_gym.conditions.FieldConditions`; the levels are
:meth:`FieldConditions.levels` (bins in :data:`tractor_gym.conditions.LEVELS`). Records without
conditions (``realistic`` / ``ideal`` runs) have no levels and add nothing here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from tractor_gym.conditions import LEVELS, FieldConditions

__all__ = [
    "CONDITION_KEYS",
    "CONDITION_UNITS",
    "LEVEL_ORDER",
    "condition_levels",
    "condition_spread",
]

#: The conditions of the breakdown, in :data:`tractor_gym.conditions.LEVELS` order.
CONDITION_KEYS: tuple[str, ...] = tuple(LEVELS)
#: Per condition: its levels in order (low to high value).
LEVEL_ORDER: dict[str, tuple[str, ...]] = {k: tuple(lab for lab, _ in b) for k, b in LEVELS.items()}
#: Display unit and scale per condition (the records store SI: rad, s, m, m/s).
CONDITION_UNITS: dict[str, tuple[str, float]] = {
    "slip_bias_rad": ("deg", 180.0 / math.pi),
    "slip_walk_sigma_rad": ("deg/sqrt(s)", 180.0 / math.pi),
    "dead_time_s": ("s", 1.0),
    "steer_tau_s": ("s", 1.0),
    "steer_rate_max_rps": ("rad/s", 1.0),
    "gnss_sigma_m": ("cm", 100.0),
    "gnss_tau_s": ("s", 1.0),
    "nominal_speed_mps": ("m/s", 1.0),
}


def condition_levels(rec: Mapping[str, Any]) -> dict[str, str] | None:
    """The level of each condition of the record's scenario, or None when the record carries no
    ``true_conditions``."""
    tc = rec.get("true_conditions")
    if not isinstance(tc, Mapping):
        return None
    return FieldConditions.from_mapping(tc).levels()


def condition_spread(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The spread of every condition over the distinct scenarios (split, index) of ``records``:
    per condition its unit, min / quartiles / median / max / mean in that unit, and the number of
    scenarios per level (the slip bias also as its magnitude, which is what is binned). Empty
    when no record carries conditions."""
    by_scenario: dict[tuple[str, int], Mapping[str, Any]] = {}
    for r in records:
        tc = r.get("true_conditions")
        if isinstance(tc, Mapping):
            by_scenario.setdefault((str(r.get("split")), int(r["index"])), tc)
    if not by_scenario:
        return {}
    conds = [FieldConditions.from_mapping(tc) for _, tc in sorted(by_scenario.items())]
    out: dict[str, Any] = {"n_scenarios": len(conds), "conditions": {}}
    for key in CONDITION_KEYS:
        unit, scale = CONDITION_UNITS[key]
        v = np.array([getattr(c, key) for c in conds], dtype=float) * scale
        q = np.quantile(v, [0.0, 0.25, 0.5, 0.75, 1.0])
        entry: dict[str, Any] = {
            "unit": unit,
            "min": float(q[0]),
            "p25": float(q[1]),
            "median": float(q[2]),
            "p75": float(q[3]),
            "max": float(q[4]),
            "mean": float(v.mean()),
        }
        if key == "slip_bias_rad":
            a = np.abs(v)
            entry["abs_median"] = float(np.median(a))
            entry["abs_max"] = float(a.max())
            entry["negative"] = int((v < 0).sum())
        labels = [c.levels()[key] for c in conds]
        entry["levels"] = {lab: labels.count(lab) for lab in LEVEL_ORDER[key]}
        out["conditions"][key] = entry
    return out
