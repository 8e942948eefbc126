"""Asymmetric actor-critic (issue 22, item 2): the value function reads the true conditions, the
actor never does, and evaluation never feeds privileged values to the actor."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

import torch as th
from gymnasium import spaces

from baselines.agents.base import agent_info, is_privileged
from baselines.agents.interface import TRUTH_FIELDS, InterfaceWrapper
from baselines.training.asym import AsymActorCriticPolicy
from tractor_gym import config_dir
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

SPACE = spaces.Dict({
    "actor": spaces.Box(-1.0, 1.0, (5,), np.float32),
    "critic": spaces.Box(-np.inf, np.inf, (3,), np.float32),
})
ACT = spaces.Box(-1.0, 1.0, (2,), np.float32)


def _policy(**kw) -> AsymActorCriticPolicy:
    th.manual_seed(0)
    return AsymActorCriticPolicy(SPACE, ACT, lambda _p: 3e-4, net_arch={"pi": [16, 16], "vf": [16, 16]}, **kw)


def _obs(rng: np.random.Generator, n: int, critic_scale: float = 1.0) -> dict[str, th.Tensor]:
    return {"actor": th.as_tensor(rng.uniform(-1, 1, (n, 5)), dtype=th.float32),
            "critic": th.as_tensor(critic_scale * rng.normal(size=(n, 3)), dtype=th.float32)}


@pytest.mark.parametrize("sde", [False, True])
def test_the_actor_reads_only_the_actor_key_and_the_critic_reads_both(sde: bool) -> None:
    pol = _policy(use_sde=sde, log_std_init=-2.0)
    assert pol.pi_features_extractor.keys == ("actor",)
    assert pol.vf_features_extractor.keys == ("actor", "critic")
    assert pol.mlp_extractor.policy_net[0].in_features == 5
    assert pol.mlp_extractor.value_net[0].in_features == 8
    rng = np.random.default_rng(0)
    obs = _obs(rng, 32)
    moved = {"actor": obs["actor"], "critic": obs["critic"] + 5.0}
    with th.no_grad():
        a1 = pol.get_distribution(obs).distribution.mean
        a2 = pol.get_distribution(moved).distribution.mean
        v1, v2 = pol.predict_values(obs), pol.predict_values(moved)
        _, lp1, _ = pol.evaluate_actions(obs, a1)
        _, lp2, _ = pol.evaluate_actions(moved, a1)
    assert th.equal(a1, a2) and th.equal(lp1, lp2)  # the actor ignores the critic's inputs
    assert not th.allclose(v1, v2)  # the critic reads them
    # the exported actor acts as the policy on obs["actor"] alone
    exp = pol.actor_policy()
    assert isinstance(exp.observation_space, spaces.Box) and exp.observation_space.shape == (5,)
    with th.no_grad():
        a3 = exp.get_distribution(obs["actor"]).distribution.mean
    assert th.equal(a1, a3)


def test_the_policy_refuses_a_shared_extractor_and_a_plain_observation() -> None:
    with pytest.raises(ValueError, match="share"):
        _policy(share_features_extractor=True)
    with pytest.raises(ValueError, match="Dict observation"):
        AsymActorCriticPolicy(SPACE["actor"], ACT, lambda _p: 3e-4)


def _asym_run(tmp_path: Path) -> Path:
    from baselines.training.train_ppo import train

    small = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "eval": None, "checkpoint_freq": 0,
             "n_envs": 2}
    return train(seed=0, out=tmp_path / "asym", timesteps=256, progress_bar=False,
                 config_path=config_dir() / "ppo-asym.yaml", overrides=small, argv=["--t"])


def test_an_asymmetric_run_exports_the_actor_and_evaluates_without_privileged_inputs(tmp_path: Path) -> None:
    """configs/ppo-asym.yaml (shortened): the Dict observation trains under VecNormalize; the safe
    files hold the actor alone (the actor's observation space and statistics); the convert check
    finds no action that the critic's inputs move; the leaderboard's LearnedAgent is not
    privileged, never receives true_* keys and acts exactly as the trained model does on any
    critic input."""
    from baselines.agents import sb3_io
    from baselines.agents.learned import LearnedAgent
    from baselines.evaluation.episodes import run_episode

    run = _asym_run(tmp_path)
    meta = json.loads((run / "agent.json").read_text())
    legacy = sb3_io.load_legacy(run)
    n_actor = legacy.model.observation_space["actor"].shape[0]
    assert meta["observation_space"]["shape"] == [n_actor] and "actor" in meta["source"]["exported"]
    with np.load(run / "vecnormalize.npz") as f:
        assert f["obs_mean"].shape == (n_actor,)
        assert np.array_equal(f["obs_mean"], legacy.vecnorm.obs_rms["actor"].mean)
    res = sb3_io.convert_legacy(run, n_check=60)
    assert res["n_actions_differing"] == 0 and res["n_actions_moved_by_critic_inputs"] == 0

    agent = LearnedAgent(run)
    assert not is_privileged(agent) and agent.spec.asymmetric
    seen = []
    act = agent.act

    def spy(obs, info):
        seen.append(set(info))
        return act(obs, info)

    agent.act = spy
    env = TractorAvoidEnv(config={**agent.env_config, "split": "val"})
    res, _ = run_episode(env, agent, 2)
    assert res["steps"] > 50
    assert not any(k.startswith("true_") or k == "true_conditions" for keys in seen for k in keys)

    # the same episode through the training interface (Dict observations): the trained model's
    # action with the true critic input, with a wrong one and the agent's are the same
    hp = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]
    w = InterfaceWrapper(TractorAvoidEnv(config={**agent.env_config, "split": "val"}), hp["interface"])
    o, _ = w.reset(seed=2, options={"index": 2})
    agent2 = LearnedAgent(run)
    plain = TractorAvoidEnv(config={**agent.env_config, "split": "val"})
    o2, i2 = plain.reset(seed=2, options={"index": 2})
    i2 = agent_info(i2, agent2, plain)  # what the evaluator gives an unprivileged agent
    assert not any(k.startswith("true_") for k in i2)
    agent2.reset(i2)
    rng = np.random.default_rng(0)
    for _ in range(40):
        a_true = legacy.predict(o)
        a_wrong = legacy.predict({"actor": o["actor"], "critic": rng.normal(size=len(TRUTH_FIELDS)) * 3})
        assert np.array_equal(a_true, a_wrong)
        env_a = agent2.act(o2, i2)
        want = w.iface.env_action(a_true)
        assert np.array_equal(env_a, want)
        o, _r, te, tr, _ = w.step(a_true)
        o2, _r2, _te2, _tr2, i2 = plain.step(env_a)
        i2 = agent_info(i2, agent2)
        assert np.array_equal(o["actor"][: len(o2)], o2)
        if te or tr:
            break


def test_an_asymmetric_interface_needs_the_asymmetric_policy(tmp_path: Path) -> None:
    from baselines.training.train_ppo import train

    with pytest.raises(ValueError, match="AsymPolicy"):
        train(seed=0, out=tmp_path / "bad", timesteps=64, progress_bar=False,
              config_path=config_dir() / "ppo-asym.yaml",
              overrides={"policy": "MultiInputPolicy", "n_envs": 1, "n_steps": 64, "batch_size": 64,
                         "eval": None, "checkpoint_freq": 0}, argv=["--t"])
