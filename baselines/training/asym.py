"""Asymmetric actor-critic for SB3's PPO, without a fork (floor 8): a critic that sees what the
actor cannot.

The training env's observation is a Dict ``{"actor": what every agent sees, "critic": the
privileged inputs}`` (:class:`baselines.agents.interface.InterfaceSpec` with ``truth_input:
critic``: the true conditions). :class:`AsymActorCriticPolicy` is SB3's
``MultiInputActorCriticPolicy`` with ``share_features_extractor=False`` whose two features
extractors read different keys (:class:`KeysExtractor`): the policy's (``pi``) only ``"actor"``,
the value function's (``vf``) ``"actor"`` and ``"critic"`` concatenated; its MLP extractor
(:class:`AsymMlpExtractor`) builds the two MLPs on their own input widths. So the action never
depends on the critic's inputs (tests/test_ppo_asym.py), and :meth:`AsymActorCriticPolicy.
actor_policy` exports the actor alone as a plain ``ActorCriticPolicy`` over the ``"actor"`` Box
(what :mod:`baselines.agents.sb3_io` writes in the safe format: evaluation never has a critic
input to feed).

SB3 2.x specifics relied on (``stable_baselines3/common/policies.py``): ``ActorCriticPolicy.
__init__`` calls ``make_features_extractor()`` twice when the extractor is not shared, first for
the policy (``self.features_extractor`` still None, set by ``BaseModel.__init__``), then for the
value function; ``_build`` calls ``_build_mlp_extractor()``; the non-shared forward paths call
``mlp_extractor.forward_actor`` / ``forward_critic``.

Imports: ``numpy``, ``torch``, ``gymnasium`` and ``stable_baselines3`` at module level (imported
by ``train_ppo`` only when a run's policy is :data:`POLICY_NAME`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy, MultiInputActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, MlpExtractor

__all__ = [
    "ACTOR_KEYS",
    "CRITIC_KEYS",
    "POLICY_NAME",
    "AsymActorCriticPolicy",
    "AsymMlpExtractor",
    "KeysExtractor",
]

#: the name a training config gives the policy (``policy: AsymPolicy``)
POLICY_NAME = "AsymPolicy"
ACTOR_KEYS: tuple[str, ...] = ("actor",)
CRITIC_KEYS: tuple[str, ...] = ("actor", "critic")


class KeysExtractor(BaseFeaturesExtractor):
    """The Dict observation's ``keys`` flattened and concatenated, in that order."""

    def __init__(self, observation_space: spaces.Dict, keys: tuple[str, ...] = ACTOR_KEYS):
        missing = [k for k in keys if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"KeysExtractor: the observation has no key(s) {missing}")
        dim = sum(int(np.prod(observation_space[k].shape)) for k in keys)
        super().__init__(observation_space, features_dim=dim)
        self.keys = tuple(keys)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        return th.cat([th.flatten(observations[k], start_dim=1) for k in self.keys], dim=1)


class AsymMlpExtractor(MlpExtractor):
    """SB3's ``MlpExtractor`` with the policy MLP on ``pi_dim`` inputs and the value MLP on
    ``vf_dim`` (the same layer names, so the actor's weights copy into a plain policy)."""

    def __init__(self, pi_dim: int, vf_dim: int, net_arch: Any, activation_fn: Any, device: Any):
        super().__init__(pi_dim, net_arch, activation_fn, device)
        vf = MlpExtractor(vf_dim, net_arch, activation_fn, device)
        self.value_net = vf.value_net
        self.latent_dim_vf = vf.latent_dim_vf


class AsymActorCriticPolicy(MultiInputActorCriticPolicy):
    """PPO's policy with the actor on ``obs["actor"]`` and the critic on ``obs["actor"]`` +
    ``obs["critic"]`` (see the module docstring). ``share_features_extractor`` is always False."""

    def __init__(self, observation_space: spaces.Dict, action_space: spaces.Space, lr_schedule: Any,
                 **kwargs: Any):
        if not isinstance(observation_space, spaces.Dict) or set(observation_space.spaces) != set(CRITIC_KEYS):
            raise ValueError(
                f"{POLICY_NAME} needs a Dict observation with keys {CRITIC_KEYS} "
                f"(interface.truth_input: critic), got {observation_space!r}"
            )
        if kwargs.get("share_features_extractor"):
            raise ValueError(f"{POLICY_NAME}: the actor and the critic cannot share a features extractor")
        kwargs["share_features_extractor"] = False
        kwargs["features_extractor_class"] = KeysExtractor
        kwargs.pop("features_extractor_kwargs", None)
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def make_features_extractor(self) -> BaseFeaturesExtractor:
        # first call (ActorCriticPolicy.__init__): the policy's; second: the value function's
        keys = ACTOR_KEYS if self.features_extractor is None else CRITIC_KEYS
        return KeysExtractor(self.observation_space, keys)  # type: ignore[arg-type]

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = AsymMlpExtractor(
            self.pi_features_extractor.features_dim,
            self.vf_features_extractor.features_dim,
            self.net_arch,
            self.activation_fn,
            self.device,
        )

    def actor_policy(self) -> ActorCriticPolicy:
        """The actor alone as a plain ``ActorCriticPolicy`` over the ``"actor"`` Box (a flat
        observation; its value head is a zero linear layer, no critic inputs): the same
        deterministic action as this policy for every actor observation."""
        params = self._get_constructor_parameters()
        for k in ("observation_space", "features_extractor_class", "features_extractor_kwargs",
                  "share_features_extractor", "net_arch"):
            params.pop(k, None)
        na = self.net_arch
        pi = list(na.get("pi", [])) if isinstance(na, dict) else list(na)
        out = ActorCriticPolicy(self.observation_space["actor"], net_arch={"pi": pi, "vf": []}, **params)
        out.mlp_extractor.policy_net.load_state_dict(self.mlp_extractor.policy_net.state_dict())
        out.action_net.load_state_dict(self.action_net.state_dict())
        with th.no_grad():
            out.log_std.copy_(self.log_std)
            out.value_net.weight.zero_()
            out.value_net.bias.zero_()
        out.set_training_mode(False)
        return out
