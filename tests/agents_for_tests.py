"""Agents shared by the test modules (not collected: no ``test_`` prefix). Importable as
``agents_for_tests`` because pytest puts ``tests/`` (the conftest's folder, no ``__init__``) on
``sys.path``, as it does for the ``test_faults:Agent`` specs the runs load."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from baselines.agents.base import Agent, action_mapper_from


class StraightAgent(Agent):
    """Straight ahead at the nominal speed (the base of the faulty and misbehaving agents)."""

    name = "straight"
    env_config: ClassVar[dict] = {"action_type": "steering", "max_lateral_error_m": 100.0}

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.v = float(info["nominal_speed_mps"])
        self.steps = 0

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self.steps += 1
        return self.codec.to_action(0.0, self.v)


class TruthGuard(dict):
    """An info dict that fails the test when a true_* key is read."""

    def _check(self, key):
        assert not str(key).startswith("true_"), f"agent read {key!r}"

    def __getitem__(self, key):
        self._check(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self._check(key)
        return super().get(key, default)

    def __contains__(self, key):
        self._check(key)
        return super().__contains__(key)
