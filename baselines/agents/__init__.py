"""Agents (floor 6, the lowest package of ``baselines``): the :class:`Agent` interface, the
classical and model-based trackers, the learned interface and learned-policy loading, and on top
the one registry :func:`make_agent` that knows every agent kind.

Imports: ``tractor_gym`` only (nothing of ``baselines`` above it). Modules, bottom to top (each
imports only those below it; the contract is ``[tool.importlinter]`` in pyproject.toml, checked
by tests/test_architecture.py):

- :mod:`~baselines.agents.base`: the :class:`Agent` interface, what of the env's info an agent
  may see (:func:`strip_info`, :func:`agent_info`), the tuned parameters' YAML files;
- :mod:`~baselines.agents.pursuit` (pure pursuit, RPP, Stanley) and
  :mod:`~baselines.agents.model_based` (``pp-dc``, ``mpc``, ``mpc-truth``), independent of each
  other; :mod:`~baselines.agents.plugins` (``module:Class``), independent of every agent module;
- :mod:`~baselines.agents.interface`: what a learned policy sees and commands, shared by
  training (``baselines.training``) and the learned agents, so it lives below both;
- :mod:`~baselines.agents.sb3_io`: the safe model format, written by training, read by the
  learned agents;
- :mod:`~baselines.agents.learned`: trained run directories as agents;
- :mod:`~baselines.agents.registry`: :func:`make_agent`, the only module that knows every kind.

This package's namespace re-exports the public names below, so ``--agents module:Class``
plugins written against ``baselines.agents.Agent`` keep working. Modules inside the package
import from the defining module, never from the package.
"""

from baselines.agents.base import (
    Agent,
    action_mapper_from,
    agent_config_path,
    agent_info,
    is_privileged,
    load_agent_params,
    strip_info,
)
from baselines.agents.learned import (
    LEARNED_ROWS,
    PPO_MODELS_DIR,
    LearnedAgent,
    SB3Agent,
    load_model_dir,
    ppo_members,
    resolve_models_dir,
)
from baselines.agents.model_based import MODEL_BASED_AGENTS, make_model_based
from baselines.agents.pursuit import (
    PURSUIT_AGENTS,
    AdaptivePursuitAgent,
    ConstantPursuitAgent,
    RegulatedPursuitAgent,
    StanleyAgent,
    build_builtin,
    builtin_defaults,
)
from baselines.agents.registry import BUILTIN_AGENTS, make_agent

__all__ = [
    "BUILTIN_AGENTS",
    "LEARNED_ROWS",
    "MODEL_BASED_AGENTS",
    "PPO_MODELS_DIR",
    "PURSUIT_AGENTS",
    "AdaptivePursuitAgent",
    "Agent",
    "ConstantPursuitAgent",
    "LearnedAgent",
    "RegulatedPursuitAgent",
    "SB3Agent",
    "StanleyAgent",
    "action_mapper_from",
    "agent_config_path",
    "agent_info",
    "build_builtin",
    "builtin_defaults",
    "is_privileged",
    "load_agent_params",
    "load_model_dir",
    "make_agent",
    "make_model_based",
    "ppo_members",
    "resolve_models_dir",
    "strip_info",
]
