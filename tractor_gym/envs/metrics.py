"""TractorAvoid-v0 episode record: the per-step series and the episode metrics.

:class:`EpisodeRecorder` collects the true pose on the verified path every control step and the
event counters; :meth:`EpisodeRecorder.metrics` turns them into ``info["episode_metrics"]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from tractor_gym import step_kernel as sk

__all__ = ["ArrayBundle", "EpisodeRecorder"]

_CM_PER_M = 100.0
_INITIAL_ROWS = 512  # series rows allocated at reset (doubled when an episode is longer)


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
    """Series sampled every control step (true pose on the verified path) and event counters.

    The compiled step (:func:`tractor_gym.step_kernel.end_step`) writes both: the series to
    row ``steps`` of :meth:`series_buffer` (``H_*`` columns), the counters to the env's episode
    array ``state`` (``E_PATH_LEN``, ``E_COLLISIONS``, ``E_MIN_CLEAR``, ``E_FIRST_COLL_T``; the
    rows ``E_ROWS`` and clipped actions ``E_CLIPPED``, counted once the step has succeeded).
    """

    def __init__(
        self,
        pose: tuple[float, float, float],
        lateral_error_m: float,
        heading_error_rad: float,
        steer_rad: float,
        in_detour: bool,
        clearance_m: float,
        state: np.ndarray,
    ) -> None:
        x, y, h = pose
        self._series = np.empty((_INITIAL_ROWS, sk.N_SERIES))
        self._series[0] = (0.0, x, y, h, lateral_error_m, heading_error_rad, steer_rad,
                           1.0 if in_detour else 0.0)
        self._state = state
        state[sk.E_ROWS] = 1.0
        state[sk.E_CLIPPED] = 0.0
        state[sk.E_PATH_LEN] = 0.0
        state[sk.E_COLLISIONS] = 0.0
        state[sk.E_MIN_CLEAR] = clearance_m
        state[sk.E_FIRST_COLL_T] = math.nan

    @property
    def _rows(self) -> int:
        return int(self._state[sk.E_ROWS])

    @property
    def actions_clipped(self) -> int:
        """Actions clipped to [-1, 1] so far."""
        return int(self._state[sk.E_CLIPPED])

    def adopt_state(self, state: np.ndarray) -> None:
        """Read the counters from ``state`` (the env's episode array, moved) from now on."""
        self._state = state

    @property
    def series_array(self) -> np.ndarray:
        """The series buffer as it is now (rows past the count unused)."""
        return self._series

    def series_buffer(self) -> np.ndarray:
        """The series array with room for the next control step's row (its index: the step
        count after it; grown by doubling). The row counts once the compiled step has
        succeeded (``E_ROWS``)."""
        buf = self._series
        if self._state[sk.E_ROWS] + 1.0 > buf.shape[0]:
            grown = np.empty((2 * buf.shape[0], sk.N_SERIES))
            grown[: buf.shape[0]] = buf
            buf = self._series = grown
        return buf

    def column(self, col: int) -> np.ndarray:
        """Series column ``col`` (``H_*``) over the steps so far, a contiguous copy."""
        return np.ascontiguousarray(self._series[: self._rows, col])

    @property
    def collisions(self) -> int:
        """Contacts so far (a contact counts once per control step)."""
        return int(self._state[sk.E_COLLISIONS])

    @property
    def path_length_m(self) -> float:
        """Straight-line distance of the rear axle summed over the control steps, m."""
        return float(self._state[sk.E_PATH_LEN])

    @property
    def min_clearance_m(self) -> float:
        """The least clearance after any step (and at reset), m."""
        return float(self._state[sk.E_MIN_CLEAR])

    @property
    def first_collision_t(self) -> float | None:
        """Time of the first contact, s (None: none yet)."""
        t = float(self._state[sk.E_FIRST_COLL_T])
        return None if math.isnan(t) else t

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
        e = np.abs(self.column(sk.H_LAT))
        he = self.column(sk.H_HEADING_ERR)
        steer = self.column(sk.H_STEER)
        win = self.column(sk.H_IN_DETOUR) != 0.0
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
                    "t": self.column(sk.H_T),
                    "x": self.column(sk.H_X),
                    "y": self.column(sk.H_Y),
                    "heading": self.column(sk.H_HEADING),
                    "lateral_error": self.column(sk.H_LAT),
                    "heading_error": he.copy(),
                    "steer": steer.copy(),
                    "in_detour": win.copy(),
                }
            )
        return out
