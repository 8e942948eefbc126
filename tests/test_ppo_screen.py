"""``python -m baselines.learned screen``: an episode that failed (an agent that raised or ran
over its time budget) is a clear error, never a KeyError deep in the summary."""

from __future__ import annotations

import pytest
from agents_for_tests import StraightAgent

from baselines.training.screen import screen


class RaisingAgent(StraightAgent):
    name = "raising"

    def act(self, obs, info):
        raise RuntimeError("broken on purpose")


def test_a_failed_episode_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match=r"1 of 1 episodes failed, e.g. index 0: act: .*broken on purpose"):
        screen({"raising": RaisingAgent()}, [0])
