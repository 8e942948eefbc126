"""TractorAvoid-v0 reward terms and episode end (termination, truncation, success)."""

from __future__ import annotations

from typing import NamedTuple

from tractor_gym.envs.config import RewardWeights

__all__ = ["REWARD_TERMS", "EpisodeEnd", "RewardFunction", "episode_end"]

#: names of the reward terms, in the order they are summed
REWARD_TERMS = ("progress", "lateral", "time", "comfort", "collision", "off_path", "success")
# a step ends past the time limit only if it is later by more than float drift of k * dt (s)
_TIME_EPS_S = 1e-9


class EpisodeEnd(NamedTuple):
    terminated: bool
    truncated: bool
    termination: str | None  # success, end_failed, collision, boundary, off_path, time_limit
    success: bool
    reached_end: bool


def episode_end(
    *,
    collided: bool,
    boundary_hit: bool,
    collision_terminal: bool,
    off_path: bool,
    reached_end: bool,
    no_collisions: bool,
    fast_enough: bool,
    time_s: float,
    time_limit_s: float,
) -> EpisodeEnd:
    """Termination rule of the env: contact (boundary always, obstacles when
    ``collision_terminal``), off path, end reached; truncation past the time limit. Success =
    end reached, no collision this episode, mean speed fast enough."""
    terminated = False
    termination = None
    if collided and (boundary_hit or collision_terminal):
        terminated = True
        termination = "boundary" if boundary_hit else "collision"
    elif off_path:
        terminated = True
        termination = "off_path"
    elif reached_end:
        terminated = True
    success = bool(reached_end and termination is None and no_collisions and fast_enough)
    if reached_end and termination is None:
        termination = "success" if success else "end_failed"
    truncated = bool(time_s > time_limit_s + _TIME_EPS_S and not terminated)
    if truncated:
        termination = "time_limit"
    return EpisodeEnd(terminated, truncated, termination, success, reached_end)


class RewardFunction:
    """The named reward terms of one episode (see the env's Rewards section)."""

    def __init__(
        self,
        weights: RewardWeights,
        reference_length_m: float,
        max_lateral_error_m: float,
        control_dt_s: float,
        nominal_duration_s: float,
        max_steer_rad: float,
    ) -> None:
        self.w = weights
        self._len = reference_length_m
        self._lat_cap = max_lateral_error_m / weights.lateral_scale_m
        self._time = -weights.time * control_dt_s / nominal_duration_s
        self._max_steer = max_steer_rad

    def __call__(
        self,
        progress_m: float,
        lateral_error_m: float,
        step_length_m: float,
        steer_change_rad: float,
        collided: bool,
        termination: str | None,
        success: bool,
    ) -> tuple[float, dict[str, float]]:
        """(reward, terms by name) of one step."""
        w = self.w
        r_prog = w.progress * progress_m / self._len
        lat = abs(lateral_error_m) / w.lateral_scale_m
        cap = self._lat_cap
        r_lat = -w.lateral * (lat if lat < cap else cap) * step_length_m / self._len
        r_time = self._time
        r_comf = -w.comfort * abs(steer_change_rad) / self._max_steer
        r_coll = -w.collision if collided else 0.0
        r_off = -w.off_path if termination == "off_path" else 0.0
        r_succ = w.success if success else 0.0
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
