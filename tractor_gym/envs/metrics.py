"""TractorAvoid-v0 episode record: the per-step series and the episode metrics.

:class:`EpisodeRecorder` collects the true pose on the verified path every control step and the
event counters; :meth:`EpisodeRecorder.metrics` turns them into ``info["episode_metrics"]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["ArrayBundle", "EpisodeRecorder"]

_CM_PER_M = 100.0


class ArrayBundle(Mapping):
    """A read-only mapping of name -> numpy array (e.g. ``info["reference"]``).

    Not a ``dict`` on purpose: Gymnasium's vector envs stack dict-valued infos key by key, which
    fails for arrays whose length differs between sub-environments; a bundle is batched as one
    object instead. Picklable; equality compares the arrays exactly.
    """

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, np.ndarray]) -> None:
        self._data = dict(data)

    def __getitem__(self, key: str) -> np.ndarray:
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ArrayBundle):
            return NotImplemented
        return self._data.keys() == other._data.keys() and all(
            np.array_equal(self._data[k], other._data[k], equal_nan=True) for k in self._data
        )

    __hash__ = None  # type: ignore[assignment]

    def __getstate__(self) -> dict:
        return self._data

    def __setstate__(self, state: dict) -> None:
        self._data = state

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}: array{v.shape}" for k, v in self._data.items())
        return f"ArrayBundle({{{inner}}})"


def _error_stats(v: np.ndarray, prefix: str) -> dict[str, float]:
    """Mean, RMS, max and 95th percentile of |errors| ``v`` (m) in cm."""
    if len(v) == 0:
        return {f"{prefix}{k}_cm": math.nan for k in ("mean", "rmse", "max", "p95")}
    return {
        f"{prefix}mean_cm": float(np.mean(v) * _CM_PER_M),
        f"{prefix}rmse_cm": float(np.sqrt(np.mean(v * v)) * _CM_PER_M),
        f"{prefix}max_cm": float(np.max(v) * _CM_PER_M),
        f"{prefix}p95_cm": float(np.percentile(v, 95) * _CM_PER_M),
    }


class EpisodeRecorder:
    """Series sampled every control step (true pose on the verified path) and event counters."""

    def __init__(
        self,
        pose: tuple[float, float, float],
        lateral_error_m: float,
        heading_error_rad: float,
        steer_rad: float,
        in_detour: bool,
        clearance_m: float,
    ) -> None:
        x, y, h = pose
        self.t = [0.0]
        self.x = [x]
        self.y = [y]
        self.heading = [h]
        self.lateral_error = [lateral_error_m]
        self.heading_error = [heading_error_rad]
        self.steer = [steer_rad]
        self.in_detour = [in_detour]
        self.collisions = 0
        self.first_collision_t: float | None = None
        self.actions_clipped = 0
        self.path_length_m = 0.0
        self.min_clearance_m = clearance_m

    def record(
        self,
        t: float,
        pose: tuple[float, float, float],
        step: Any,
        in_detour: bool,
    ) -> None:
        """Add control step ``step`` (an ``EpisodeSimulator`` StepOutcome) ending at time ``t``
        (s) at true ``pose``; ``in_detour``: whether it ended inside a detour window."""
        self.path_length_m += step.step_length_m
        if step.collided:
            self.collisions += 1
            if self.first_collision_t is None:
                self.first_collision_t = step.contact_time_s
        if step.clearance_m < self.min_clearance_m:
            self.min_clearance_m = step.clearance_m
        x, y, h = pose
        self.t.append(t)
        self.x.append(x)
        self.y.append(y)
        self.heading.append(h)
        self.lateral_error.append(step.lateral_error_m)
        self.heading_error.append(step.heading_error_rad)
        self.steer.append(step.state.steer_rad)
        self.in_detour.append(in_detour)

    def metrics(
        self,
        *,
        termination: str,
        reached_end: bool,
        success: bool,
        duration_s: float,
        steps: int,
        nominal_speed_mps: float,
        nominal_duration_s: float,
        track_length_m: float,
        reference_length_m: float,
        scenario_id: str,
        trajectory: bool,
    ) -> dict[str, Any]:
        """``info["episode_metrics"]`` (``trajectory``: include the series as an ArrayBundle)."""
        e = np.abs(np.asarray(self.lateral_error))
        he = np.asarray(self.heading_error)
        steer = np.asarray(self.steer)
        win = np.asarray(self.in_detour, dtype=bool)
        dur = duration_s
        out: dict[str, Any] = {}
        out.update(_error_stats(e, "lateral_"))
        out.update(_error_stats(e[win], "detour_lateral_"))
        out.update(
            {
                "heading_rms_rad": float(np.sqrt(np.mean(he * he))),
                "heading_max_rad": float(np.max(np.abs(he))),
                "heading_min_rad": float(np.min(he)),
                "heading_max_signed_rad": float(np.max(he)),
                "collisions": int(self.collisions),
                "collision": self.collisions > 0,
                "first_collision_time_s": (
                    math.nan if self.first_collision_t is None else self.first_collision_t
                ),
                "success": bool(success),
                "reached_end": bool(reached_end),
                "termination": termination,
                "duration_s": float(dur),
                "mean_speed_mps": float(self.path_length_m / dur) if dur > 0 else 0.0,
                "nominal_speed_mps": nominal_speed_mps,
                "nominal_duration_s": nominal_duration_s,
                "min_clearance_m": float(self.min_clearance_m),
                "path_length_m": float(self.path_length_m),
                "track_length_m": track_length_m,
                "reference_length_m": reference_length_m,
                "extra_distance_m": float(self.path_length_m - track_length_m),
                "steering_effort_rps": float(np.sum(np.abs(np.diff(steer))) / dur)
                if dur > 0
                else 0.0,
                "steer_min_rad": float(np.min(steer)),
                "steer_max_rad": float(np.max(steer)),
                "actions_clipped": int(self.actions_clipped),
                "steps": int(steps),
                "scenario_id": scenario_id,
            }
        )
        if trajectory:
            out["trajectory"] = ArrayBundle(
                {
                    "t": np.asarray(self.t),
                    "x": np.asarray(self.x),
                    "y": np.asarray(self.y),
                    "heading": np.asarray(self.heading),
                    "lateral_error": np.asarray(self.lateral_error),
                    "heading_error": he.copy(),
                    "steer": steer.copy(),
                    "in_detour": win.copy(),
                }
            )
        return out
