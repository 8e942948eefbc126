"""`chain-pp` as the base of a PPO residual (configs/ppo-chain.yaml): the interface's base is
the fitted leaderboard agent; the scalar and the batched interface give it the same steps (bit-equal
base actions); a zero residual, through training's vector env and through the evaluator's
learned agent, drives exactly as `chain-pp` does; the paired baseline of a zero residual earns
exactly 0; the untrained policy (init_zero) is chain-pp up to its shrunken head."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.agents.base import agent_info, strip_info
from baselines.agents.chain import ChainPursuitAgent
from baselines.agents.interface import (
    BATCHED_BASES,
    InterfaceSpec,
    InterfaceVectorEnv,
    InterfaceWrapper,
    batch_unsupported,
    residual_base,
)
from baselines.agents.interface_spec import env_actions
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import run_episode
from baselines.training.config import ENV_ID
from tractor_gym import config_dir
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.envs.vector import TractorAvoidVectorEnv

RECIPE = yaml.safe_load((config_dir() / "ppo-chain.yaml").read_text())[ENV_ID]
CFG = {**RECIPE["env_config"], "action_type": "pursuit", "split": "val"}


class _Record(gym.Wrapper):
    """Records every env action (a scalar env)."""

    def reset(self, **kw):
        self.sent: list[np.ndarray] = []
        return self.env.reset(**kw)

    def step(self, action):
        self.sent.append(np.array(action, copy=True))
        return self.env.step(action)


class _RecordVec(gym.vector.VectorWrapper):
    """Records every env action (a vector env)."""

    def step(self, actions):
        self.sent = np.array(actions, copy=True)
        return self.env.step(actions)


def _chain_pp_actions(index: int) -> tuple[list[np.ndarray], dict]:
    """chain-pp (the leaderboard agent) driving val scenario ``index`` as the evaluator runs it."""
    env = _Record(TractorAvoidEnv(config=CFG))
    res, _ = run_episode(env, make_agent("chain-pp"), index)
    return env.sent, res


def test_the_residual_base_is_the_fitted_chain_pp_and_runs_batched() -> None:
    spec = InterfaceSpec.from_config(RECIPE["interface"])
    assert spec.residual == "chain-pp" and spec.estimates and spec.paired_baseline
    assert "chain-pp" in BATCHED_BASES and batch_unsupported(spec) is None
    base = residual_base("chain-pp")
    assert isinstance(base, ChainPursuitAgent)
    fitted = make_agent("chain-pp").params()
    assert base.params() == fitted and fitted["coef"]["dead_time_s"] > 1.0  # the YAML's fit
    again = residual_base("chain-pp", fitted)  # what a run records
    assert again.params() == fitted
    with pytest.raises(ValueError, match="residual"):
        InterfaceSpec.from_config({"residual": "chain-pp-truth"})  # a bound is no base


def test_batched_zero_residual_is_chain_pp_step_for_step() -> None:
    """InterfaceVectorEnv (training's path: one estimator with a row per sub-env, stepped on the
    step's info columns) with a zero residual sends exactly chain-pp's actions, the agent driving the scalar env
    as the evaluator runs it, for whole episodes; and those actions change within the episode."""
    indices = [3, 8]
    vec = TractorAvoidVectorEnv(num_envs=2, config=CFG, autoreset_mode="same_step")
    rec = _RecordVec(vec)
    benv = InterfaceVectorEnv(rec, {**RECIPE["interface"], "paired_baseline": False})
    benv.reset(seed=indices, options={"index": np.array(indices)})
    sent: list[list[np.ndarray]] = [[], []]
    live = np.ones(2, bool)
    while live.any():
        _o, _r, term, trunc, _i = benv.step(np.zeros((2, 2), np.float32))
        for k in np.flatnonzero(live):
            sent[k].append(rec.sent[k].copy())
        live &= ~(term | trunc)
    for k, index in enumerate(indices):
        ref, res = _chain_pp_actions(index)
        assert res["steps"] == len(sent[k]) > 300
        assert np.array_equal(np.array(sent[k]), np.array(ref)), k  # bit-equal
        assert np.ptp(np.array(ref)[:, 0]) > 0.01  # the identified chain moved the look-ahead


def test_scalar_interface_base_actions_are_chain_pps() -> None:
    """The scalar interface (evaluation's and the paired replay's path) with a zero residual
    sends the agent's actions bit for bit, and its base action is the agent's at every step."""
    ref, _ = _chain_pp_actions(5)
    w = InterfaceWrapper(_Record(TractorAvoidEnv(config=CFG)), RECIPE["interface"])
    w.reset(seed=5, options={"index": 5})
    bases, done = [], False
    while not done:
        bases.append(w.iface.base_action)
        _o, r, te, tr, _i = w.step(np.zeros(2, np.float32))
        assert r == 0.0  # paired baseline: a zero residual earns exactly 0 at every step
        done = te or tr
    assert np.array_equal(np.array(w.env.sent), np.array(ref))
    assert np.array_equal(np.array(bases), np.array(ref))


def _tiny_run(tmp_path: Path, **over) -> Path:
    pytest.importorskip("stable_baselines3")
    from baselines.training.train_ppo import train

    small = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "eval": None, "checkpoint_freq": 0,
             "n_envs": 2, **over}
    return train(seed=0, out=tmp_path / "run", timesteps=128, progress_bar=False,
                 config_path=config_dir() / "ppo-chain.yaml", overrides=small, argv=["--t"])


class _ZeroPolicy:
    def predict(self, obs):
        return np.zeros(2, np.float32)


def test_learned_agent_with_a_zero_residual_is_chain_pp_and_the_untrained_policy_nearly(
    tmp_path: Path,
) -> None:
    """The evaluator's learned agent of a ppo-chain run: with a zero policy output it drives
    exactly as chain-pp (bit-equal actions, the same detour RMSE); the untrained policy
    (init_zero, learning rate 0: the parameters as initialised) is not bit-equal, because
    init_zero shrinks the action head 100x rather than zeroing it, but its env actions stay
    within 1e-3 (normalised units) of chain-pp's and its detour RMSE within 0.01 cm."""
    from baselines.agents.learned import LearnedAgent

    run = _tiny_run(tmp_path, learning_rate=0.0)
    ref, ref_res = _chain_pp_actions(3)

    zero = LearnedAgent(run)
    assert not zero.privileged and zero.spec.residual == "chain-pp"
    zero._model = _ZeroPolicy()  # prepare() keeps a loaded model
    env = _Record(TractorAvoidEnv(config=CFG))
    res, _ = run_episode(env, zero, 3)
    assert np.array_equal(np.array(env.sent), np.array(ref))
    assert res["metrics"]["detour_lateral_rmse_cm"] == ref_res["metrics"]["detour_lateral_rmse_cm"]

    untrained = LearnedAgent(run)
    env = _Record(TractorAvoidEnv(config=CFG))
    res, _ = run_episode(env, untrained, 3)
    n = min(len(env.sent), len(ref))
    gap = np.abs(np.array(env.sent[:n]) - np.array(ref[:n])).max()
    assert 0.0 < gap < 1e-3
    rmse, ref_rmse = res["metrics"]["detour_lateral_rmse_cm"], ref_res["metrics"]["detour_lateral_rmse_cm"]
    assert rmse == pytest.approx(ref_rmse, abs=0.01)


def test_reset_info_reaches_the_base_as_the_evaluator_gives_it() -> None:
    """The batched interface resets each sub-env's chain-pp on agent_info (rich objects, no truth)."""
    vec = TractorAvoidVectorEnv(num_envs=1, config=CFG, autoreset_mode="same_step")
    benv = InterfaceVectorEnv(vec, {**RECIPE["interface"], "paired_baseline": False})
    benv.reset(seed=[2], options={"index": np.array([2])})
    agent = benv.base.agents[0]
    env = TractorAvoidEnv(config=CFG)
    _o, info = env.reset(seed=2, options={"index": 2})
    ref = ChainPursuitAgent(**make_agent("chain-pp").params())
    ref.reset(agent_info(info, ref, env))
    assert agent.wheelbase_m == ref.wheelbase_m and agent.lookahead_m() == ref.lookahead_m()
    assert not any(str(k).startswith("true_") for k in strip_info(info))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0, width=32), min_size=4, max_size=4),
       st.lists(st.floats(-1.0, 1.0, width=32), min_size=4, max_size=4))
def test_a_lengthen_only_residual_never_shortens_the_base_look_ahead(u, base) -> None:
    """``residual_lookahead: lengthen``: the look-ahead sent is never below the base's (the
    short-look-ahead cliff of screens S9-S12), the speed residual is the two-way one, and a
    residual that lengthens is what the two-way residual sends."""
    u = np.array(u, np.float32).reshape(2, 2)
    b = np.array(base, np.float32).reshape(2, 2)
    both = InterfaceSpec.from_config({"residual": "chain-pp", "residual_scale": 0.25})
    longer = InterfaceSpec.from_config({"residual": "chain-pp", "residual_scale": 0.25,
                                        "residual_lookahead": "lengthen"})
    has = np.zeros(2, bool)
    _, a2 = env_actions(both, u, None, has, b, 2)
    _, a1 = env_actions(longer, u, None, has, b, 2)
    assert np.all(a1[:, 0] >= np.minimum(b[:, 0], 1.0))
    assert np.array_equal(a1[:, 1], a2[:, 1])
    pos = np.clip(u[:, 0], -1, 1) >= 0
    assert np.array_equal(a1[pos, 0], a2[pos, 0])
    assert np.array_equal(a1[~pos, 0], np.clip(b[~pos, 0], -1, 1))


def test_lengthen_needs_a_pursuit_residual() -> None:
    with pytest.raises(ValueError, match="residual_lookahead must be one of"):
        InterfaceSpec.from_config({"residual": "chain-pp", "residual_lookahead": "shorten"})
    with pytest.raises(ValueError, match="needs a pursuit residual"):
        InterfaceSpec.from_config({"residual": "mpc", "residual_lookahead": "lengthen"})
