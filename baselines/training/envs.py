"""The training environments (floor 8): a monitored SB3 VecEnv of TractorAvoid-v0, seen
through the learned-agent interface when the run has one.

Imports: :mod:`baselines.agents.interface`, :mod:`baselines.training.config`, ``tractor_gym``;
``stable_baselines3`` inside :func:`make_env` (an optional heavy dependency).
"""

from __future__ import annotations

from typing import Any

from baselines.agents.interface import InterfaceSpec, residual_action_type, wrap_env
from baselines.training.config import ENV_ID, FULL_ENV_ID

__all__ = ["make_env"]


def _gym_id(env_id: str) -> str:
    return FULL_ENV_ID if env_id == ENV_ID else env_id


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_config: dict[str, Any] | None,
    vec_env: str = "dummy",
    monitor_dir: str | None = None,
    interface: dict[str, Any] | None = None,
):
    """A monitored SB3 VecEnv of ``n_envs`` copies (``tractor_gym:`` ids import the package in
    subprocess workers, so ``SubprocVecEnv`` with forkserver/spawn works), each seen through the
    learned-agent ``interface`` (:mod:`baselines.agents.interface`: history, residual, smoothing, decision
    rate, oscillation penalty) when one is given."""
    from stable_baselines3.common.env_util import make_vec_env  # optional heavy dependency
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    kwargs = {"config": dict(env_config)} if env_config else {}
    cls = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}.get(vec_env)
    if cls is None:
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {vec_env!r}")
    vkw = {"start_method": "forkserver"} if cls is SubprocVecEnv else None
    monitor_kwargs = {"info_keywords": ("is_success",)} if env_id == ENV_ID else None
    wrapper = None
    if interface:
        spec = InterfaceSpec.from_config(interface)  # bad keys fail here, not in a worker
        if spec.residual is not None:
            kwargs.setdefault("config", {})["action_type"] = residual_action_type(spec.residual)
        wrapper, wrapper_kwargs = wrap_env, {"spec": dict(interface)}
    return make_vec_env(
        _gym_id(env_id),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=kwargs,
        vec_env_cls=cls,
        vec_env_kwargs=vkw,
        monitor_dir=monitor_dir,
        monitor_kwargs=monitor_kwargs,
        wrapper_class=wrapper,
        wrapper_kwargs=wrapper_kwargs if wrapper else None,
    )
