"""The classical leaderboard rows through the batched env: each sub-env, driven by its own agent
as ``baselines.evaluation.episodes.run_episode`` drives the scalar env, gives the scalar path's records."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.agents import agent_info, make_agent
from baselines.evaluation.episodes import effective_config, make_env, run_episode
from baselines.training.sb3_vecenv import info_row
from tractor_gym.envs.vector import TractorAvoidVectorEnv

INDICES = (0, 1, 2)


@pytest.mark.parametrize("name", ["paper", "stanley", "best-constant"])
def test_classical_agents_on_the_batched_env_give_the_scalar_records(name):
    probe = make_agent(name)
    cfg = effective_config(probe, "test", "df2204", "field")
    scalar = make_env(cfg)
    want = [run_episode(scalar, make_agent(name), i)[0]["metrics"] for i in INDICES]

    n = len(INDICES)
    envs = TractorAvoidVectorEnv(num_envs=n, config=cfg, autoreset_mode="disabled")
    agents = [make_agent(name) for _ in range(n)]
    obs, info = envs.reset(seed=list(INDICES), options={"index": list(INDICES)})
    a_infos = []
    for k, agent in enumerate(agents):
        a = agent_info(info_row(info, k), agent, envs.envs[k])
        agent.reset(a)
        a_infos.append(a)
    got: list[dict | None] = [None] * n
    act = np.zeros((n, 2), np.float32)
    while any(g is None for g in got):
        for k, agent in enumerate(agents):
            if got[k] is None:
                act[k] = agent.act(obs[k], a_infos[k])
        obs, _, term, trunc, info = envs.step(act)
        for k in range(n):
            if got[k] is not None:
                continue
            if term[k] or trunc[k]:
                got[k] = info_row(info["episode_metrics"], k)
            else:
                a_infos[k] = agent_info(info_row(info, k), agents[k])
        done = term | trunc
        if done.any() and any(g is None for g in got):
            # keep the finished sub-envs parked on their scenario (their rows are ignored)
            envs.reset(seed=[int(i) for i in INDICES], options={
                "reset_mask": done, "index": list(INDICES)})
    for k in range(n):
        assert got[k].keys() == want[k].keys()
        for key, v in want[k].items():
            assert got[k][key] == v or (v != v and got[k][key] != got[k][key]), (name, k, key)
