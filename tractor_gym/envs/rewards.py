"""TractorAvoid-v0 reward terms and episode end (termination, truncation, success)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_gym import step_kernel as sk
from tractor_gym.envs.config import EnvConfig

__all__ = ["REWARD_TERMS", "EpisodeEnd", "EpisodeRules"]

#: names of the reward terms, in the order they are summed
REWARD_TERMS = ("progress", "lateral", "time", "comfort", "collision", "off_path", "success")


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
    Episode End sections). ``step`` arguments are ``EpisodeSimulator`` StepOutcomes. The
    formulas are :func:`tractor_gym.step_kernel.episode_end` and
    :func:`~tractor_gym.step_kernel.reward_terms` with the constants :attr:`params`, which the
    env's compiled step calls itself."""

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
        self.time_limit_s = cfg.time_limit_factor * nominal_duration_s
        r = self.params = np.empty(sk.N_RULES)  # R_* layout
        r[sk.R_W_PROGRESS], r[sk.R_W_LATERAL], r[sk.R_LAT_SCALE] = (
            w.progress, w.lateral, w.lateral_scale_m)
        r[sk.R_LAT_CAP] = max_lateral_error_m / w.lateral_scale_m
        r[sk.R_TIME] = -w.time * control_dt_s / nominal_duration_s
        r[sk.R_W_COMFORT], r[sk.R_W_COLLISION] = w.comfort, w.collision
        r[sk.R_W_OFF_PATH], r[sk.R_W_SUCCESS] = w.off_path, w.success
        r[sk.R_LEN] = reference_length_m
        r[sk.R_MAX_LAT] = max_lateral_error_m
        r[sk.R_END_S] = reference_length_m - cfg.end_tolerance_m
        r[sk.R_COLL_TERMINAL] = 1.0 if cfg.collision_terminal else 0.0
        r[sk.R_MIN_SPEED] = cfg.success_min_speed_ratio * nominal_speed_mps
        r[sk.R_TIME_LIMIT] = self.time_limit_s
        r[sk.R_MAX_STEER] = max_steer_rad

    def end(self, step: Any, collisions: int, path_length_m: float, time_s: float) -> EpisodeEnd:
        """Contact ends the episode (the boundary always, obstacles when collision_terminal),
        then off path, then the end reached; past the time limit it is truncated. Success = end
        reached, no collision this episode (``collisions``), mean speed fast enough."""
        terminated, truncated, code, success, reached_end = sk.episode_end(
            self.params, bool(step.collided), bool(step.boundary_hit), step.s_true_m,
            step.lateral_error_m, float(collisions), path_length_m, time_s,
        )
        return EpisodeEnd(terminated, truncated, TERMINATIONS[code] if code else None, success,
                          reached_end)

    def reward(
        self, step: Any, steer_change_rad: float, end: EpisodeEnd
    ) -> tuple[float, dict[str, float]]:
        """(reward, terms by name) of one step."""
        terms = np.empty(len(REWARD_TERMS))
        code = TERMINATIONS.index(end.termination) if end.termination else 0
        total = sk.reward_terms(
            self.params, step.progress_m, step.lateral_error_m, step.step_length_m,
            steer_change_rad, bool(step.collided), code, bool(end.success), terms,
        )
        return total, dict(zip(REWARD_TERMS, terms.tolist(), strict=True))
