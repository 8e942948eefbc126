"""The training environments (floor 8): a monitored SB3 VecEnv of TractorAvoid-v0, seen
through the learned-agent interface when the run has one.

``vec_env`` (a run's hyperparameter): ``batched`` (the default) steps the N sub-envs in one
call: TractorAvoid-v0's native vector env (``gym.make_vec``, same-step autoreset) seen through
:class:`~baselines.agents.interface.InterfaceVectorEnv` (the interface on (N, ...) arrays) behind
the SB3 adapter :class:`~baselines.training.sb3_vecenv.Sb3VecEnv`, which records the episodes
as SB3's ``Monitor`` does (``monitor/batched.monitor.csv``: the env's own return, length, time,
``is_success``). Where the interface cannot be batched
(:func:`~baselines.agents.interface.batch_unsupported`: a residual on ``mpc`` / ``pp-dc`` /
``rpp``, ``repeat`` > 1; e.g. ``configs/ppo-residual.yaml``), and for other env ids,
``batched`` falls back to the scalar path, ``dummy``: N scalar envs, each through
:class:`~baselines.agents.interface.InterfaceWrapper` and SB3's ``Monitor``
(``monitor/<k>.monitor.csv``) in a ``DummyVecEnv``. ``subproc``: the same in subprocesses.
Both paths give the same observations, actions and rewards (tests/test_interface_vec.py).

Imports: :mod:`baselines.agents.interface`, :mod:`baselines.training.config`,
:mod:`baselines.training.sb3_vecenv`, ``tractor_gym``; ``stable_baselines3`` inside
:func:`make_env` (an optional heavy dependency).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from baselines.agents.interface import (
    InterfaceSpec,
    InterfaceVectorEnv,
    batch_unsupported,
    residual_action_type,
    wrap_env,
)
from baselines.training.config import ENV_ID, FULL_ENV_ID

__all__ = ["VEC_ENVS", "make_env", "scalar_reason"]

VEC_ENVS = ("batched", "dummy", "subproc")


def _gym_id(env_id: str) -> str:
    return FULL_ENV_ID if env_id == ENV_ID else env_id


def scalar_reason(env_id: str, interface: dict[str, Any] | None) -> str | None:
    """Why ``vec_env: batched`` trains ``env_id`` with ``interface`` on the scalar path (None:
    it runs batched)."""
    if env_id != ENV_ID:
        return f"{env_id} has no batched TractorAvoid env"
    return batch_unsupported(interface) if interface else None


def make_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_config: dict[str, Any] | None,
    vec_env: str = "batched",
    monitor_dir: str | None = None,
    interface: dict[str, Any] | None = None,
):
    """A monitored SB3 VecEnv of ``n_envs`` sub-envs (``vec_env``: see the module docstring),
    each seen through the learned-agent ``interface`` (:mod:`baselines.agents.interface`:
    history, residual, smoothing, decision rate, oscillation and detour terms) when one is
    given. Sub-env k's first reset gets seed ``seed + k`` on every path."""
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {vec_env!r}")
    kwargs = {"config": dict(env_config)} if env_config else {}
    spec = None
    if interface:
        spec = InterfaceSpec.from_config(interface)  # bad keys fail here, not in a worker
        if spec.residual is not None:
            kwargs.setdefault("config", {})["action_type"] = residual_action_type(spec.residual)
    if vec_env == "batched":
        if scalar_reason(env_id, interface) is None:
            return _batched(n_envs, seed, kwargs.get("config"), monitor_dir, spec)
        vec_env = "dummy"  # the documented fallback: the scalar path
    return _scalar(env_id, n_envs, seed, kwargs, vec_env, monitor_dir, interface)


def _batched(
    n_envs: int,
    seed: int,
    config: dict[str, Any] | None,
    monitor_dir: str | None,
    spec: InterfaceSpec | None,
):
    """The native vector env (same-step), through the batched interface, as an SB3 VecEnv."""
    import gymnasium as gym

    # sb3_vecenv imports stable_baselines3 at module level (heavy): here, not at start-up
    from baselines.training.sb3_vecenv import Sb3VecEnv

    env = gym.make_vec(
        FULL_ENV_ID, num_envs=n_envs, config=dict(config or {}), autoreset_mode="same_step"
    )
    if spec is not None and not spec.trivial:
        env = InterfaceVectorEnv(env, spec)
    monitor_file = None if monitor_dir is None else Path(monitor_dir) / "batched"
    keys = ("is_success", "env_return")
    if spec is not None and spec.paired_baseline:  # both returns of each episode in the monitor
        keys += ("train_return", "base_return")
    venv = Sb3VecEnv(env, info_keys=keys, monitor=True, monitor_file=monitor_file)
    venv.seed(seed)
    return venv


def _scalar(
    env_id: str,
    n_envs: int,
    seed: int,
    kwargs: dict[str, Any],
    vec_env: str,
    monitor_dir: str | None,
    interface: dict[str, Any] | None,
):
    """N scalar envs (each through the interface and a Monitor) in a Dummy/SubprocVecEnv
    (``tractor_gym:`` ids import the package in subprocess workers: forkserver works)."""
    from stable_baselines3.common.env_util import make_vec_env  # optional heavy dependency
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = DummyVecEnv if vec_env == "dummy" else SubprocVecEnv
    vkw = {"start_method": "forkserver"} if cls is SubprocVecEnv else None
    monitor_kwargs = {"info_keywords": ("is_success",)} if env_id == ENV_ID else None
    wrapper = wrap_env if interface else None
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
        wrapper_kwargs={"spec": dict(interface)} if interface else None,
    )
