"""The agent registry (floor 6, the top of :mod:`baselines.agents`): the one place that knows
every agent kind and builds an agent from its spec (:func:`make_agent`).

Specs:

- a built-in classical agent (:mod:`baselines.agents.pursuit`): ``paper``, ``best-constant``,
  ``adaptive-pp``, ``rpp``, ``stanley``;
- a model-based agent (:mod:`baselines.agents.model_based`): ``pp-dc``, ``mpc``, and the
  privileged bound ``mpc-truth``;
- the look-ahead regressed on the identified steering chain (:mod:`baselines.agents.chain`, in the default set):
  ``chain-pp`` and its privileged bound ``chain-pp-truth``;
- a learned row (``ppo``, ``ppo-mpc-residual``: several agents, one per seed,
  :func:`baselines.agents.learned.ppo_members`) or one model, ``sb3:DIR``
  (:mod:`baselines.agents.learned`);
- ``module:Class``: an importable class (not any callable) with ``name``, ``reset(info)`` and
  ``act(obs, info)``, built without arguments (importing the module runs its code: the plugin
  interface, :mod:`baselines.agents.plugins`).

Imports: every module of :mod:`baselines.agents` and ``tractor_gym``.
"""

from __future__ import annotations

from baselines.agents.base import Agent, load_agent_params
from baselines.agents.chain import CHAIN_AGENTS, build_chain
from baselines.agents.learned import LEARNED_ROWS, load_model_dir
from baselines.agents.model_based import MODEL_BASED_AGENTS, make_model_based
from baselines.agents.plugins import load_plugin_agent
from baselines.agents.pursuit import PURSUIT_DEFAULTS, build_builtin
from tractor_gym.utils import did_you_mean

__all__ = ["BUILTIN_AGENTS", "make_agent"]

BUILTIN_AGENTS = (
    "paper",
    "best-constant",
    "adaptive-pp",
    "rpp",
    "stanley",
    "pp-dc",
    "mpc",
    "mpc-truth",  # privileged: the bound row, shown below the ranked agents, never ranked
    "chain-pp",
    "chain-pp-truth",  # privileged: chain-pp's rule fed the true chain (a bound, never ranked)
    "ppo",
    "ppo-mpc-residual",
)


def make_agent(spec: str | Agent, trust_pickles: bool = False) -> Agent:
    """An agent from a spec: a built-in name (``paper``, ``best-constant``, ``adaptive-pp``,
    ``rpp``, ``stanley``), ``sb3:DIR`` (pickled legacy files only with ``trust_pickles``) or
    ``module:Class`` (an agent class, see :mod:`baselines.agents.plugins`). An :class:`Agent` instance
    is returned as is. ``ppo`` is several agents (one per seed): use :func:`ppo_members`."""
    if isinstance(spec, Agent):
        return spec
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"agent spec must be a non-empty string, got {spec!r}")
    if spec in PURSUIT_DEFAULTS:
        return build_builtin(spec, load_agent_params(spec, PURSUIT_DEFAULTS[spec]))
    if spec in MODEL_BASED_AGENTS:
        return make_model_based(spec)
    if spec in CHAIN_AGENTS:
        return build_chain(spec)
    if spec in LEARNED_ROWS:
        raise ValueError(
            f"{spec!r} stands for every seed in {LEARNED_ROWS[spec]}: use "
            "baselines.agents.ppo_members() or 'sb3:DIR' for one model"
        )
    if spec.startswith("sb3:"):
        return load_model_dir(spec[4:], trust_pickles=trust_pickles)
    if ":" in spec:
        return load_plugin_agent(spec)
    hint = did_you_mean(spec, BUILTIN_AGENTS)
    raise ValueError(
        f"unknown agent {spec!r}{hint}; valid: {', '.join(BUILTIN_AGENTS)}, 'sb3:DIR' or "
        "'module:Class'"
    )
