"""Gymnasium environments of tractor-gym (``TractorAvoid-v0``).

``import tractor_gym`` registers the ids; the classes load lazily from here:
``from tractor_gym.envs import TractorAvoidEnv, ActionMapper``.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "TERMINATIONS",
    "ActionMapper",
    "ArrayBundle",
    "EnvConfig",
    "TractorAvoidEnv",
    "TractorAvoidVectorEnv",
    "default_config",
]


def __getattr__(name: str) -> Any:
    if name == "TractorAvoidVectorEnv":
        from tractor_gym.envs import vector

        return vector.TractorAvoidVectorEnv
    if name in __all__:
        from tractor_gym.envs import tractor_avoid

        return getattr(tractor_avoid, name)
    raise AttributeError(f"module 'tractor_gym.envs' has no attribute {name!r}")
