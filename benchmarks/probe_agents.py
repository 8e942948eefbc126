"""Misbehaving agents for benchmarks/probe_reliability.py (``probe_agents:NAME`` specs)."""

from __future__ import annotations

import os
import time

from test_runner_faults import StraightAgent


class ResetSleeper(StraightAgent):
    name = "reset-sleeper"

    def reset(self, info):
        super().reset(info)
        time.sleep(3600)


class GenExit(StraightAgent):
    name = "generator-exit"

    def act(self, obs, info):
        if self.steps >= 2:
            raise GeneratorExit
        return super().act(obs, info)


class BusyC(StraightAgent):
    """Stuck in C code that never checks for signals: only a kill stops it."""

    name = "busy-c"

    def act(self, obs, info):
        if self.steps >= 2:
            sum(range(10**13))
        return super().act(obs, info)


class ExitInReset(StraightAgent):
    name = "exit-in-reset"

    def reset(self, info):
        raise SystemExit(3)


class SlowEpisode(StraightAgent):
    name = "slow-episode"

    def act(self, obs, info):
        time.sleep(0.5)
        return super().act(obs, info)


class OsExit(StraightAgent):
    name = "os-exit"

    def act(self, obs, info):
        if self.steps >= 2:
            os._exit(3)
        return super().act(obs, info)


class _Evil:
    def __array__(self, *a, **k):
        raise SystemExit("from __array__")


class BadAction(StraightAgent):
    name = "bad-action"

    def act(self, obs, info):
        super().act(obs, info)
        return _Evil()


class BytesName(StraightAgent):
    name = b"bytes"  # type: ignore[assignment]


class InitExit(StraightAgent):
    name = "init-exit"

    def __init__(self):
        raise SystemExit(0)


class InitRaise(StraightAgent):
    name = "init-raise"

    def __init__(self):
        raise RuntimeError("no")


class ParamsExit(StraightAgent):
    name = "params-exit"

    def params(self):
        raise SystemExit(0)
