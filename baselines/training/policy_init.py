"""Where a new policy's mean starts (floor 8, the bottom of :mod:`baselines.training`): at a
given (look-ahead, speed) for every observation (``init_action``), or at the middle of the action
box (``init_zero``: a residual starts as its base agent). Used by ``train_ppo`` and by the rl-zoo3
route's callback (:mod:`baselines.training.zoo`).

Imports: ``tractor_gym``; ``torch`` inside the functions (an optional heavy dependency).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

__all__ = ["init_policy_mean", "policy_head"]


def init_policy_mean(
    model: Any, init: dict[str, float] | str, env_config: dict[str, Any]
) -> None:
    """Start the Gaussian policy's mean at a given (look-ahead, speed) for every observation.

    ``init`` = ``{"lookahead_wb": L_d / wheelbase, "speed_ratio": v / nominal}`` is mapped into
    the normalised action with the env's action ranges (``env_config["action"]`` over the env's
    defaults); the policy head's weights are scaled down 100x and its bias set to that action, so
    training starts from that constant tracker (e.g. the tuned best-constant) and learns to adapt
    from there instead of from the middle of the action box.
    """
    import torch  # optional heavy dependency (the rl extra)

    head = policy_head(model)
    if init == "zero":  # the middle of the action box: a residual's "add nothing"
        with torch.no_grad():
            head.weight.mul_(0.01)
            head.bias.zero_()
        return
    acfg = dict(TractorAvoidEnv.default_config()["action"])
    acfg.update((env_config or {}).get("action") or {})
    lo_l, hi_l = acfg["lookahead_wheelbases"]
    lo_v, hi_v = acfg["speed_nominal_ratio"]
    target = []
    for name, (lo, hi) in (("lookahead_wb", (lo_l, hi_l)), ("speed_ratio", (lo_v, hi_v))):
        v = float(init[name])
        if not lo <= v <= hi:
            raise ValueError(f"init_action.{name} = {v} lies outside the action range [{lo}, {hi}]")
        target.append(2.0 * (v - lo) / (hi - lo) - 1.0)
    if getattr(model, "actor", None) is not None and hasattr(model.actor, "mu"):
        target = [float(np.arctanh(np.clip(t, -0.999, 0.999))) for t in target]  # SAC/TD3 squash
    with torch.no_grad():
        head.weight.mul_(0.01)
        head.bias.copy_(torch.as_tensor(target, dtype=head.bias.dtype))
    if getattr(model, "actor_target", None) is not None:
        model.actor_target.load_state_dict(model.actor.state_dict())


def policy_head(model: Any) -> Any:
    """The last linear layer of the policy's mean: PPO's ``action_net``, SAC's ``actor.mu``,
    TD3's last layer of ``actor.mu``."""
    import torch  # optional heavy dependency (the rl extra)

    if hasattr(model.policy, "action_net"):
        return model.policy.action_net
    mu = model.actor.mu
    if isinstance(mu, torch.nn.Linear):
        return mu
    return [m for m in mu if isinstance(m, torch.nn.Linear)][-1]
