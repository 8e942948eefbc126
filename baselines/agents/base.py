"""The agent interface (floor 6, the bottom of ``baselines``): what every agent is and sees.

:class:`Agent` is the contract every leaderboard agent meets (the classical, model-based and
learned agents of this package, and ``module:Class`` plugins); :func:`strip_info` /
:func:`agent_info` are the one definition of what of the env's ``info`` an agent may see (used
by the evaluator and by the learned interface's training wrapper alike); the tuned parameters of
the built-in agents live in ``configs/agents/<name>.yaml`` (:func:`load_agent_params`).

Imports: ``tractor_gym`` only.

Interface (:class:`Agent`)::

    name: str            # row name on the leaderboard
    version: str         # bump when the behaviour changes
    uses_map: bool       # reads the scenario or the reference from info
    env_config: dict     # environment overrides it needs, e.g. {"action_type": "steering"}
    reset(info) -> None  # reset info (true_* stripped)
    act(obs, info) -> np.ndarray   # info: last step's info (at the first step the reset info)

An agent sees what a tractor's controller would see: the observation and the ``info`` dict of
the environment with every ``true_*`` key (and ``episode_metrics``) removed by the evaluator.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from tractor_gym import config_dir
from tractor_gym.conditions import REALISM_FIELDS
from tractor_gym.envs.actions import ActionMapper
from tractor_gym.limits import read_yaml_file
from tractor_gym.utils import did_you_mean

__all__ = [
    "Agent",
    "action_mapper_from",
    "agent_config_path",
    "agent_info",
    "is_privileged",
    "load_agent_params",
    "strip_info",
]

HIDDEN_KEYS = ("episode_metrics",)


def action_mapper_from(info: Mapping[str, Any]) -> ActionMapper:
    """The env's action mapping, rebuilt from the reset info's ``action_ranges``."""
    if "action_ranges" not in info:
        raise ValueError("reset info has no 'action_ranges'")
    return ActionMapper.from_ranges(info["action_ranges"])


def agent_config_path(name: str) -> Path:
    return config_dir() / "agents" / f"{name}.yaml"


def load_agent_params(name: str, defaults: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` of ``configs/agents/<name>.yaml`` over ``defaults`` (unknown keys raise)."""
    out = dict(defaults)
    path = agent_config_path(name)
    if path.is_file():
        data = read_yaml_file(path, "agent config", mapping=True)
        params = data.get("params") or {}
        for key, val in params.items():
            if key not in defaults:
                hint = did_you_mean(key, defaults)
                raise ValueError(f"{path}: unknown parameter {key!r}{hint}")
            out[key] = val
    return out


def strip_info(info: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``info`` without ``true_*`` keys and ``episode_metrics`` (also inside nested
    mappings): what an agent may see."""
    out: dict[str, Any] = {}
    for key, val in info.items():
        if str(key).startswith("true_") or key in HIDDEN_KEYS:
            continue
        if isinstance(val, Mapping) and any(str(k).startswith("true_") for k in val):
            val = strip_info(val)
        out[key] = val
    return out


def is_privileged(agent: Any) -> bool:
    """Whether ``agent`` is a privileged bound: its class (or instance) sets ``privileged = True``
    explicitly (a truthy non-bool does not count)."""
    return getattr(agent, "privileged", False) is True


def agent_info(info: Mapping[str, Any], agent: Agent, env: Any = None) -> dict[str, Any]:
    """What ``agent`` receives of ``info``: :func:`strip_info` for a normal agent; the whole info
    but ``episode_metrics`` plus ``true_conditions`` (a mapping of the flat ``true_<condition>``
    keys) for an agent whose class says ``privileged = True`` (:func:`is_privileged`; a bound
    such as ``mpc-truth``, labelled as such).

    With ``env`` (at reset) the env's rich objects are added as agents have always received
    them: ``scenario``, ``reference``, ``detour_windows``, ``action_ranges``, ``strata``
    (``env.unwrapped.rich_info()``; the env's info itself holds only batchable values)."""
    if env is not None:
        rich = getattr(getattr(env, "unwrapped", env), "rich_info", None)
        if callable(rich):
            info = {**info, **rich()}
    if not is_privileged(agent):
        return strip_info(info)
    out = {k: v for k, v in info.items() if k not in HIDDEN_KEYS}
    true = {k: float(info[f"true_{k}"]) for k in REALISM_FIELDS if f"true_{k}" in info}
    if true:
        out["true_conditions"] = true
    return out


class Agent:
    """Base class of leaderboard agents (see the module docstring for the contract).

    Subclasses set ``name``, ``version``, ``uses_map`` and ``env_config`` and implement ``act``.
    Agents must be picklable (the evaluator ships them to worker processes).
    """

    name: str = "agent"
    version: str = "1"
    uses_map: bool = False
    env_config: ClassVar[dict[str, Any]] = {}
    member: str = ""  # e.g. "seed0" for one training seed of a learned agent's row
    #: ``True`` only for a bound fed the truth (``mpc-truth``): the evaluator then passes the
    #: ``true_*`` info keys, and the leaderboard shows the row below the ranked agents, unranked.
    privileged: ClassVar[bool] = False

    def prepare(self) -> None:
        """One-time set-up in the process that runs the agent (e.g. loading a model and torch),
        called before each episode's first ``reset``; it must be cheap when already done. The
        evaluator times it against the episode budget only (``--episode-budget``), not the
        per-call step budget, so a slow first load on a busy machine is not a timeout."""

    def reset(self, info: dict) -> None:  # pragma: no cover - trivial
        """Called with the reset info (``true_*`` stripped unless ``privileged``) before the
        first ``act``."""

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        raise NotImplementedError

    def params(self) -> dict[str, Any]:
        """The agent's parameters (recorded with every episode)."""
        return {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, params={self.params()})"
