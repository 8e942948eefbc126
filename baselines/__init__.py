"""Baselines of tractor-gym (floors 6-9): agents, evaluation, statistics, the leaderboard, tuning
and PPO training. Nothing in ``tractor_gym`` imports this package."""

from baselines.agents.base import Agent
from baselines.agents.registry import make_agent
from baselines.evaluation.workers import evaluate

__all__ = ["Agent", "evaluate", "make_agent"]
