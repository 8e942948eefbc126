"""tractor-gym: autonomous-tractor obstacle avoidance as a Gymnasium benchmark.

``import tractor_gym`` registers ``TractorAvoid-v0`` (idempotent); ``gym.make("tractor_gym:TractorAvoid-v0")``
does the import itself, which is what spawn/forkserver subprocess workers need.
"""

from __future__ import annotations

from tractor_gym._resources import config_dir as config_dir  # public: the shipped configs/

__version__ = "0.1.0"

ENV_ID = "TractorAvoid-v0"


def register_envs() -> None:
    """Register the tractor-gym environments with Gymnasium (safe to call repeatedly).

    No ``max_episode_steps``: the env's own time limit (``time_limit_factor`` x the scenario's
    nominal duration) ends every episode, with ``info["episode_metrics"]``; an external
    ``TimeLimit`` would cut long tracks without them. ``gym.make_vec(ENV_ID, num_envs=N)`` gives
    the natively batched :class:`tractor_gym.envs.vector.TractorAvoidVectorEnv`."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(
            id=ENV_ID,
            entry_point="tractor_gym.envs.tractor_avoid:TractorAvoidEnv",
            # gym.make_vec(ENV_ID, num_envs=N) (vectorization_mode "sync"/"async": the old path)
            vector_entry_point="tractor_gym.envs.vector:TractorAvoidVectorEnv",
        )


register_envs()

__all__ = ["ENV_ID", "__version__", "register_envs"]
