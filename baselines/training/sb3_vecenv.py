"""SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (e.g. ``gym.make_vec("TractorAvoid-v0", N)``):
one batched ``step`` per SB3 step, no per-sub-env Python envs.

The Gymnasium env must autoreset in the same step (``AutoresetMode.SAME_STEP``: what SB3
expects, a finished sub-env already holds its next episode's first observation);
:func:`make_sb3_vec_env` builds TractorAvoid-v0 that way. Per SB3's convention, a finished
sub-env's info holds ``terminal_observation`` (its last observation) and
``TimeLimit.truncated`` (truncated and not terminated), and ``reset_infos`` the reset info of
each sub-env. ``info_keys`` (default ``("is_success",)``) are copied from the batched info into
the finished sub-envs' info dicts (SB3's Monitor / EvalCallback read ``is_success`` there), and
``episode_metrics`` too when the env gives them; the other infos are empty dicts (building N
dicts of every key each step would cost more than the env step). ``monitor`` /
``monitor_file``: the adapter records finished episodes as SB3's ``Monitor`` does (``episode`` in
the info, rows of a ``*.monitor.csv``), so that SB3's own wrappers see the same layers as over a
``DummyVecEnv`` of monitored envs (``sync_envs_normalization`` walks both in step).

Imports only tractor_gym, gymnasium, numpy and stable_baselines3.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

import tractor_gym
from tractor_gym.utils import info_row

__all__ = ["Sb3VecEnv", "info_row", "make_sb3_vec_env"]

#: info keys a monitor row records beside r, l, t when the env reports them: success, and a
#: learned interface's training return (what PPO sees) and its paired base's return
_EXTRA_KEYS = ("is_success", "train_return", "base_return")
#: the SAME_STEP info's entries of the episode that ended (not part of the next one's reset info)
_FINAL_KEYS = frozenset(("final_obs", "_final_obs", "final_info", "_final_info"))


class Sb3VecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a Gymnasium ``VectorEnv`` in SAME_STEP autoreset mode."""

    def __init__(
        self,
        env: gym.vector.VectorEnv,
        info_keys: Iterable[str] = ("is_success",),
        monitor: bool = False,
        monitor_file: str | Path | None = None,
    ):
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"Sb3VecEnv needs a vector env with autoreset_mode SAME_STEP (SB3 expects the "
                f"next episode's first observation at the end of an episode), got {mode!r}; "
                "for TractorAvoid-v0 use make_sb3_vec_env or "
                "gym.make_vec(..., autoreset_mode='same_step')"
            )
        self.env = env
        self.info_keys = tuple(info_keys)
        self._actions: np.ndarray | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self.monitor = monitor or monitor_file is not None
        self._ep_return = np.zeros(self.num_envs)
        self._ep_length = np.zeros(self.num_envs, dtype=np.int64)
        self._t_start = time.time()
        self._writer = None
        if monitor_file is not None:
            Path(monitor_file).parent.mkdir(parents=True, exist_ok=True)
            self._writer = ResultsWriter(
                str(monitor_file),
                header={"t_start": self._t_start, "env_id": str(getattr(env, "spec", None))},
                extra_keys=tuple(k for k in self.info_keys if k in _EXTRA_KEYS),
            )

    # ------------------------------------------------------------------------------- reset
    def _reset_options(self) -> None:
        self._options = [{} for _ in range(self.num_envs)]

    def _batched_options(self) -> dict[str, Any] | None:
        """SB3's per-env options as one Gymnasium options dict (``index`` / ``scenario`` may
        differ per sub-env: TractorAvoid-v0's vector env takes them as sequences)."""
        opts = self._options
        if all(o == opts[0] for o in opts):
            return dict(opts[0]) or None
        keys = {k for o in opts for k in o}
        out: dict[str, Any] = {}
        for key in keys:
            vals = [o.get(key) for o in opts]
            if all(v == vals[0] for v in vals):
                out[key] = vals[0]
            elif key in ("index", "scenario"):
                out[key] = vals
            else:
                raise ValueError(f"reset option {key!r} differs between sub-envs: {vals!r}")
        return out

    def reset(self) -> VecEnvObs:
        seeds = self._seeds
        if all(s is None for s in seeds):
            seed = None
        elif all(s == seeds[0] + k for k, s in enumerate(seeds)):  # VecEnv.seed(s): s + k
            seed = seeds[0]  # an int: sub-env k gets seed + k (natively batched envs take ints)
        else:
            seed = list(seeds)
        obs, info = self.env.reset(seed=seed, options=self._batched_options())
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self.reset_infos = [info_row(info, k) for k in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    # ------------------------------------------------------------------------------- step
    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs = info.get("final_obs")
            final_info = info.get("final_info", {})
            reset_info = {key: v for key, v in info.items() if key not in _FINAL_KEYS}
            for k in np.flatnonzero(dones):
                k = int(k)
                row = infos[k]
                row["terminal_observation"] = final_obs[k]
                row["TimeLimit.truncated"] = bool(truncated[k] and not terminated[k])
                for key in self.info_keys:
                    if key in final_info and final_info.get(f"_{key}", np.ones(1, bool))[k]:
                        v = final_info[key][k]
                        row[key] = v.item() if isinstance(v, np.generic) else v
                if "episode_metrics" in final_info:
                    row["episode_metrics"] = info_row(final_info["episode_metrics"], k)
                self.reset_infos[k] = info_row(reset_info, k)
        if self.monitor:
            self._record(rewards, dones, infos)
        return obs, rewards.astype(np.float32), dones, infos

    def _record(self, rewards: np.ndarray, dones: np.ndarray, infos: list[dict[str, Any]]) -> None:
        """SB3 ``Monitor``'s record of each finished episode, in its info (``episode``: return
        ``r`` rounded to 6 digits, length ``l``, time ``t``, ``is_success``) and as a row of
        ``monitor_file``. The return is the vector env's ``env_return`` where it reports one
        (the env's own reward, e.g. before a learned interface's training-only terms, as a
        ``Monitor`` inside the scalar interface wrapper sees it), else the rewards' sum."""
        self._ep_return += rewards
        self._ep_length += 1
        for k in np.flatnonzero(dones):
            row = infos[k]
            ret = row.pop("env_return", self._ep_return[k])
            ep = {"r": round(float(ret), 6), "l": int(self._ep_length[k]),
                  "t": round(time.time() - self._t_start, 6)}
            if "is_success" in row:
                ep["is_success"] = row["is_success"]
            for key in _EXTRA_KEYS[1:]:  # the interface's returns: into the record, not the info
                if key in row:
                    ep[key] = round(float(row.pop(key)), 6)
            row["episode"] = ep
            self._ep_return[k] = 0.0
            self._ep_length[k] = 0
            if self._writer is not None:
                self._writer.write_row(ep)

    # ------------------------------------------------------------------------------- misc
    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
        self.env.close()

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        get = getattr(self.env, "get_attr", None)
        if get is not None:
            vals = list(get(attr_name))
        else:  # a vector env without sub-envs: its own attribute for every index
            vals = [getattr(self.env, attr_name)] * self.num_envs
        return [vals[i] for i in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        if indices is not None or not hasattr(self.env, "set_attr"):
            raise NotImplementedError("set_attr: only for every sub-env of a TractorAvoid vector env")
        self.env.set_attr(attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        call = getattr(self.env, "call", None)
        if call is None:
            raise NotImplementedError(f"env_method: {type(self.env).__name__} has no call()")
        vals = list(call(method_name, *method_args, **method_kwargs))
        return [vals[i] for i in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """As over a ``DummyVecEnv`` of ``Monitor``-wrapped envs when this adapter records the
        episodes (``monitor``): True for ``Monitor`` and the classes it derives from (SB3's
        ``is_wrapped`` is an isinstance test on each wrapper layer), so ``evaluate_policy``
        scores the ``episode`` infos; else, and for any other wrapper, False."""
        wrapped = self.monitor and isinstance(wrapper_class, type) and issubclass(
            Monitor, wrapper_class
        )
        return [bool(wrapped)] * len(self._indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.env.render()
        return list(frames) if frames is not None else [None] * self.num_envs


def make_sb3_vec_env(
    num_envs: int,
    config: Mapping[str, Any] | None = None,
    seed: int | None = None,
    info_keys: Iterable[str] = ("is_success",),
    **kwargs: Any,
) -> Sb3VecEnv:
    """TractorAvoid-v0's batched env (``gym.make_vec``, SAME_STEP autoreset) as an SB3 VecEnv;
    ``seed``: sub-env k's first reset gets ``seed + k``; ``kwargs`` go to the vector env
    (``plan_store=...``)."""
    env = gym.make_vec(
        tractor_gym.ENV_ID, num_envs=num_envs, config=dict(config or {}),
        autoreset_mode="same_step", **kwargs,
    )
    venv = Sb3VecEnv(env, info_keys)
    if seed is not None:
        venv.seed(seed)
    return venv
