"""TractorAvoid-v0 reward terms and episode end (termination, truncation, success)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from tractor_gym.envs.config import EnvConfig

__all__ = ["REWARD_TERMS", "EpisodeEnd", "EpisodeRules"]

#: names of the reward terms, in the order they are summed
REWARD_TERMS = ("progress", "lateral", "time", "comfort", "collision", "off_path", "success")
# a step ends past the time limit only if it is later by more than float drift of k * dt (s)
_TIME_EPS_S = 1e-9


#: ``info["termination_code"]``: index into this tuple (0 = the episode goes on).
TERMINATIONS: tuple[str, ...] = (
    "", "success", "end_failed", "collision", "boundary", "off_path", "time_limit"
)


@dataclass(slots=True)
class EpisodeEnd:
    """How a step ends the episode (read-only by convention; built every step)."""

    terminated: bool
    truncated: bool
    termination: str | None  # success, end_failed, collision, boundary, off_path, time_limit
    success: bool
    reached_end: bool


class EpisodeRules:
    """The episode-end rule and the named reward terms of one episode (see the env's Rewards and
    Episode End sections). ``step`` arguments are ``EpisodeSimulator`` StepOutcomes."""

    def __init__(
        self,
        cfg: EnvConfig,
        reference_length_m: float,
        max_lateral_error_m: float,
        control_dt_s: float,
        nominal_speed_mps: float,
        nominal_duration_s: float,
        max_steer_rad: float,
    ) -> None:
        w = cfg.reward
        self.w = w
        self._len = reference_length_m
        self._max_lat = max_lateral_error_m
        self._end_s = reference_length_m - cfg.end_tolerance_m
        self._collision_terminal = cfg.collision_terminal
        self._min_speed = cfg.success_min_speed_ratio * nominal_speed_mps
        self.time_limit_s = cfg.time_limit_factor * nominal_duration_s
        self._lat_cap = max_lateral_error_m / w.lateral_scale_m
        self._time = -w.time * control_dt_s / nominal_duration_s
        self._max_steer = max_steer_rad

    def end(self, step: Any, collisions: int, path_length_m: float, time_s: float) -> EpisodeEnd:
        """Contact ends the episode (the boundary always, obstacles when collision_terminal),
        then off path, then the end reached; past the time limit it is truncated. Success = end
        reached, no collision this episode (``collisions``), mean speed fast enough."""
        terminated = False
        termination = None
        reached_end = step.s_true_m >= self._end_s
        if step.collided and (step.boundary_hit or self._collision_terminal):
            terminated = True
            termination = "boundary" if step.boundary_hit else "collision"
        elif abs(step.lateral_error_m) > self._max_lat:
            terminated = True
            termination = "off_path"
        elif reached_end:
            terminated = True
        success = bool(
            reached_end
            and termination is None
            and collisions == 0
            and path_length_m / time_s >= self._min_speed
        )
        if reached_end and termination is None:
            termination = "success" if success else "end_failed"
        truncated = bool(time_s > self.time_limit_s + _TIME_EPS_S and not terminated)
        if truncated:
            termination = "time_limit"
        return EpisodeEnd(terminated, truncated, termination, success, reached_end)

    def reward(
        self, step: Any, steer_change_rad: float, end: EpisodeEnd
    ) -> tuple[float, dict[str, float]]:
        """(reward, terms by name) of one step."""
        w = self.w
        r_prog = w.progress * step.progress_m / self._len
        lat = abs(step.lateral_error_m) / w.lateral_scale_m
        cap = self._lat_cap
        r_lat = -w.lateral * (lat if lat < cap else cap) * step.step_length_m / self._len
        r_time = self._time
        r_comf = -w.comfort * abs(steer_change_rad) / self._max_steer
        r_coll = -w.collision if step.collided else 0.0
        r_off = -w.off_path if end.termination == "off_path" else 0.0
        r_succ = w.success if end.success else 0.0
        rewards = {
            "progress": r_prog,
            "lateral": r_lat,
            "time": r_time,
            "comfort": r_comf,
            "collision": r_coll,
            "off_path": r_off,
            "success": r_succ,
        }
        return r_prog + r_lat + r_time + r_comf + r_coll + r_off + r_succ, rewards
