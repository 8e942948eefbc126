"""Agents (baselines.agents) and the evaluator (baselines.evaluation)."""

from __future__ import annotations

import pickle
from typing import ClassVar

import numpy as np
import pytest

from baselines import Agent, evaluate, make_agent
from baselines.agents.base import action_mapper_from, strip_info
from baselines.agents.learned import ppo_members
from baselines.agents.pursuit import ConstantPursuitAgent, RegulatedPursuitAgent, build_builtin
from baselines.evaluation.episodes import TIMING_FIELDS
from tractor_gym.utils import git_dirty

CLASSICAL = ("paper", "best-constant", "adaptive-pp", "rpp", "stanley")


class SpyAgent(Agent):
    """Fails the episode if any true_* key or the episode metrics reach it."""

    name = "spy"
    env_config: ClassVar[dict] = {"action_type": "pursuit"}

    def _check(self, info: dict) -> None:
        bad = [k for k in info if k.startswith("true_") or k == "episode_metrics"]
        assert not bad, f"agent saw {bad}"
        for v in info.values():
            if isinstance(v, dict):
                assert not [k for k in v if str(k).startswith("true_")]

    def reset(self, info: dict) -> None:
        self._check(info)
        assert "sensed_pose" in info and "reference" in info and "scenario" in info
        self.codec = action_mapper_from(info)
        self.ld = 1.0 * float(info["wheelbase_m"])
        self.v = float(info["nominal_speed_mps"])
        self.calls = 0

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._check(info)
        self.calls += 1
        if self.calls > 1:
            assert "speed_mps" in info and "sensed_pose" in info  # a step's info
        return self.codec.to_action(self.ld, self.v)


@pytest.mark.parametrize("name", CLASSICAL)
def test_builtin_agents_build_and_pickle(name):
    agent = make_agent(name)
    assert isinstance(agent, Agent) and agent.name == name
    clone = pickle.loads(pickle.dumps(agent))
    assert clone.params() == agent.params()
    assert agent.env_config["action_type"] == ("steering" if name == "stanley" else "pursuit")
    assert agent.uses_map is (name in ("rpp", "stanley"))


def test_make_agent_errors():
    with pytest.raises(ValueError, match="did you mean 'stanley'"):
        make_agent("stanly")
    with pytest.raises(ValueError, match="cannot import"):
        make_agent("no_such_module_xyz:Agent")
    with pytest.raises(ValueError, match=r"model\.zip"):
        make_agent("sb3:/nonexistent/dir")
    with pytest.raises(ValueError, match="every seed"):
        make_agent("ppo")


def test_module_class_spec():
    agent = make_agent("test_agents:SpyAgent")
    assert isinstance(agent, SpyAgent) and agent.name == "spy"


def test_no_ppo_models_is_empty(tmp_path):
    assert ppo_members(tmp_path / "missing") == []


def test_strip_info_removes_truth():
    info = {"true_pose": 1, "sensed_pose": 2, "episode_metrics": {}, "x": {"true_a": 1, "b": 2}}
    assert strip_info(info) == {"sensed_pose": 2, "x": {"b": 2}}


def test_true_keys_never_reach_the_agent():
    recs = evaluate(SpyAgent(), split="test", episodes=1, progress=False)
    assert len(recs) == 1 and recs[0]["steps"] > 10


def test_evaluate_is_deterministic_and_records_fields():
    a = evaluate("rpp", split="val", indices=[3], progress=False)
    b = evaluate(make_agent("rpp"), split="val", indices=[3], progress=False)
    strip = lambda r: {k: v for k, v in r.items() if k not in TIMING_FIELDS}  # noqa: E731
    assert strip(a[0]) == strip(b[0])
    r = a[0]
    for key in (
        "agent",
        "agent_version",
        "git_commit",
        "tractor_gym_version",
        "env_config_hash",
        "split",
        "split_hash",
        "index",
        "scenario_id",
        "strata",
        "metrics",
        "compute_ms_per_step",
        "wall_time_s",
    ):
        assert key in r, key
    assert r["scenario_id"] == "val/3" and r["split"] == "val"
    assert "git_dirty" in r and r["git_dirty"] is git_dirty()  # the checkout's state, recorded
    assert len(r["env_config_hash"]) == 64 and len(r["split_hash"]) == 64
    assert set(r["strata"]) == {"n_obstacles", "placement", "size", "shape", "difficulty"}
    for key in (
        "lateral_rmse_cm",
        "detour_lateral_rmse_cm",
        "collisions",
        "success",
        "mean_speed_mps",
        "min_clearance_m",
    ):
        assert key in r["metrics"], key


def test_paper_agent_commands_its_constants():
    agent = ConstantPursuitAgent(1.0, 1.0, name="paper")
    info = {
        "action_ranges": {"lookahead_m": (1.5, 12.0), "speed_mps": (0.3, 2.0)},
        "wheelbase_m": 3.0,
        "nominal_speed_mps": 1.0,
        "max_steer_rad": 0.5,
    }
    agent.reset(info)
    a = agent.act(np.zeros(3), info)
    assert a[0] == pytest.approx(2 * (3.0 - 1.5) / 10.5 - 1)
    assert a[1] == pytest.approx(2 * (1.0 - 0.3) / 1.7 - 1)


def test_rpp_forward_check_stops_before_an_obstacle():
    """Heading straight at an obstacle 1 m ahead of the bumper: the check predicts a hit."""
    from tractor_gym.scenario import scenario_from_mapping

    agent = build_builtin("rpp", {})
    assert isinstance(agent, RegulatedPursuitAgent)
    scen = scenario_from_mapping(
        {
            "track": {"start": [0, 0], "end": [60, 0]},
            "obstacles": [{"circle": {"center": [30, 0], "radius": 1.0}}],
            "work_width": 3.0,
            "worked_side": "left",
            "vehicle": "df2204",
            "speed": 1.0,
        }
    )
    path_info = {"x": np.linspace(0, 50, 201), "y": np.zeros(201)}
    ref = {
        "x": path_info["x"],
        "y": path_info["y"],
        "s": path_info["x"],
        "heading": np.zeros(201),
        "curvature": np.zeros(201),
    }
    info = {
        "action_ranges": {"lookahead_m": (1.5, 12.0), "speed_mps": (0.3, 2.0)},
        "wheelbase_m": 3.042,
        "nominal_speed_mps": 1.0,
        "max_steer_rad": 0.54,
        "scenario": scen,
        "reference": ref,
        "vehicle": "df2204",
    }
    agent.reset(info)
    c = scen.obstacles[0].enclosing_circle
    front = 5.817 - 1.0  # body front ahead of the rear axle
    x = c.center[0] - c.radius - front - 1.0
    assert agent._predicted_hit_m(x, c.center[1], 0.0, 0.0, 1.0) is not None
    assert agent._predicted_hit_m(x, c.center[1] + 5.0, 0.0, 0.0, 1.0) is None
    assert agent._predicted_hit_m(x - 3.0, c.center[1], 0.0, 0.0, 1.0) is None  # beyond 1 s
