"""The learned interface's privileged inputs and paired baseline (issue 22, items 1 and 3):
``truth`` (the true conditions, normalised over their field ranges) for the policy
(``ppo-truth``: a privileged bound) or the critic only (a Dict observation), and
``paired_baseline`` (the reward relative to the base rule driven alone on the same scenario)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines.agents.base import agent_info, is_privileged, strip_info
from baselines.agents.interface import (
    TRUTH_FIELDS,
    Interface,
    InterfaceSpec,
    InterfaceWrapper,
    paired_rewards,
    truth_features,
    truth_values,
)
from baselines.training.config import ENV_ID
from tractor_gym import config_dir
from tractor_gym.conditions import DISTRIBUTIONS
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

RECIPE = yaml.safe_load((config_dir() / "ppo.yaml").read_text())[ENV_ID]


def _env() -> TractorAvoidEnv:
    return TractorAvoidEnv(config={**RECIPE["env_config"], "action_type": "pursuit", "split": "val"})


def _iface(**over) -> dict:
    return {**RECIPE["interface"], **over}


def test_truth_features_map_the_field_ranges_to_unit_and_do_not_clip() -> None:
    lo = [-DISTRIBUTIONS[n].high if DISTRIBUTIONS[n].signed else DISTRIBUTIONS[n].low for n in TRUTH_FIELDS]
    hi = [DISTRIBUTIONS[n].high for n in TRUTH_FIELDS]
    f = truth_features(np.array([lo, hi, [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]]), TRUTH_FIELDS)
    assert np.allclose(f[0], -1.0) and np.allclose(f[1], 1.0) and np.allclose(f[2], 0.0, atol=1e-6)
    # the slip bias is signed: -3 deg is -1, +3 deg is +1
    assert math.isclose(lo[0], -math.radians(3.0))
    # outside the stated range: outside [-1, 1] (never a silent clip)
    assert truth_features(np.array([[0.7]]), ("dead_time_s",))[0, 0] == pytest.approx(3.0)


def test_truth_spec_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="dead_time"):
        InterfaceSpec.from_config({"truth": ["dead_time"]})
    with pytest.raises(ValueError, match="truth_input"):
        InterfaceSpec.from_config({"truth": "all", "truth_input": "value"})
    with pytest.raises(ValueError, match="'all' or a list"):
        InterfaceSpec.from_config({"truth": "dead_time_s"})
    with pytest.raises(ValueError, match="twice"):
        InterfaceSpec.from_config({"truth": ["steer_tau_s", "steer_tau_s"]})
    with pytest.raises(ValueError, match="pursuit residual"):
        InterfaceSpec.from_config({"paired_baseline": True})
    with pytest.raises(ValueError, match="true or false"):
        InterfaceSpec.from_config({"residual": "adaptive-pp", "paired_baseline": "yes"})
    s = InterfaceSpec.from_config({"truth": "all"})
    assert s.truth == TRUTH_FIELDS and s.privileged and not s.asymmetric and not s.trivial
    a = InterfaceSpec.from_config({"truth": ["dead_time_s"], "truth_input": "critic"})
    assert a.asymmetric and not a.privileged


def test_the_policy_sees_the_episodes_true_conditions() -> None:
    """ppo-truth's observation ends with the episode's true conditions, normalised; an agent's
    (stripped) info has none, so a privileged interface refuses it, and agent_info gives them
    to a privileged agent only."""
    env = _env()
    w = InterfaceWrapper(env, _iface(truth="all"))
    obs, info = w.reset(seed=4, options={"index": 4})
    r = env.realism
    want = truth_features(np.array([[getattr(r, n) for n in TRUTH_FIELDS]]), TRUTH_FIELDS)[0]
    assert np.array_equal(obs[-len(TRUTH_FIELDS):], want)
    assert w.observation_space.shape == (len(obs),)
    # a different scenario, different conditions in the same columns
    obs2, _ = w.reset(seed=9, options={"index": 9})
    assert not np.array_equal(obs2[-len(TRUTH_FIELDS):], want)
    spec = InterfaceSpec.from_config(_iface(truth="all"))
    plain = _env()
    o, info = plain.reset(seed=4, options={"index": 4})
    with pytest.raises(ValueError, match="privileged"):
        Interface(spec, _obs_names(plain)).reset(o, strip_info(info))

    class Bound:
        privileged = True

    got = truth_values(agent_info(info, Bound()), TRUTH_FIELDS)
    assert np.array_equal(got, [getattr(r, n) for n in TRUTH_FIELDS])
    assert np.array_equal(Interface(spec, _obs_names(plain)).reset(o, agent_info(info, Bound(), plain)), obs)


def _obs_names(env) -> list[str]:
    from tractor_gym.envs.observation import observation_fields

    return observation_fields(env.config["observation"])[0]


def test_critic_truth_is_a_dict_observation_and_evaluation_builds_the_actor_part_only() -> None:
    env = _env()
    w = InterfaceWrapper(env, _iface(truth="all", truth_input="critic"))
    obs, _info = w.reset(seed=4, options={"index": 4})
    assert set(obs) == {"actor", "critic"} and obs["critic"].shape == (len(TRUTH_FIELDS),)
    plain = InterfaceWrapper(_env(), _iface())
    o_plain, _ = plain.reset(seed=4, options={"index": 4})
    assert np.array_equal(obs["actor"], o_plain)  # the actor sees what ppo's policy sees
    spec = InterfaceSpec.from_config(_iface(truth="all", truth_input="critic"))
    ev = Interface(spec, _obs_names(env), actor_only=True)
    e = _env()
    o, i = e.reset(seed=4, options={"index": 4})
    i = agent_info(i, ev.base, e)  # what the evaluator gives an unprivileged agent: no truth
    assert not any(k.startswith("true_") for k in i)
    pobs = ev.reset(o, i)  # no truth needed, none read
    assert np.array_equal(pobs, o_plain)
    assert ev.observation_space(e.observation_space).shape == o_plain.shape


def test_paired_baseline_returns_what_the_policy_adds_over_its_base() -> None:
    """A zero residual earns exactly 0 at every step; another policy's paired return equals its
    own training return less the base's on the same scenario (each driven without pairing)."""
    paired = InterfaceWrapper(_env(), _iface(paired_baseline=True))
    paired.reset(seed=2, options={"index": 2})
    done, rs = False, []
    while not done:
        _o, r, te, tr, _i = paired.step(np.zeros(2, np.float32))
        rs.append(r)
        done = te or tr
    assert len(rs) > 100 and all(r == 0.0 for r in rs)

    def drive(w, acts):
        w.reset(seed=2, options={"index": 2})
        total, k = 0.0, 0
        while True:
            _o, r, te, tr, _i = w.step(acts[min(k, len(acts) - 1)])
            total += r
            k += 1
            if te or tr:
                return total, k

    rng = np.random.default_rng(0)
    acts = np.clip(0.6 + 0.3 * rng.standard_normal((3000, 2)), -1, 1).astype(np.float32)
    r_pair, n_pair = drive(paired, acts)
    r_own, n_own = drive(InterfaceWrapper(_env(), _iface()), acts)
    r_base, n_base = drive(InterfaceWrapper(_env(), _iface()), np.zeros((1, 2), np.float32))
    assert n_pair == n_own and n_own != n_base  # a different episode length is handled
    assert r_pair == pytest.approx(r_own - r_base, abs=1e-9)
    assert abs(r_own - r_base) > 1e-3  # the policy drove differently from its base


def test_paired_rewards_settle_the_base_tail_at_the_end() -> None:
    b = np.array([1.0, 2.0, 4.0, 0.0])
    base = [np.stack([b, np.cumsum(b[::-1])[::-1]])]
    out = [paired_rewards(np.array([10.0]), base, np.array([t]), np.array([t == 1]))[0] for t in (0, 1)]
    assert out == [9.0, 10.0 - 6.0]  # the last step pays the rest of the base episode
    longer = [paired_rewards(np.array([1.0]), base, np.array([t]), np.array([False]))[0] for t in (3, 7)]
    assert longer == [1.0, 1.0]  # past the base episode's end nothing is subtracted


def test_ppo_truth_run_is_a_privileged_learned_agent(tmp_path: Path) -> None:
    """A run of configs/ppo-truth.yaml (shortened) loads as a LearnedAgent marked privileged,
    which the evaluator feeds the truth; it acts as its safe policy on the training
    interface's observations."""
    pytest.importorskip("stable_baselines3")
    from baselines.agents import sb3_io
    from baselines.agents.learned import LearnedAgent
    from baselines.evaluation.episodes import run_episode
    from baselines.training.train_ppo import train

    small = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "eval": None, "checkpoint_freq": 0,
             "n_envs": 2}
    run = train(seed=0, out=tmp_path / "truth", timesteps=128, progress_bar=False,
                config_path=config_dir() / "ppo-truth.yaml", overrides=small, argv=["--t"])
    agent = LearnedAgent(run)
    assert is_privileged(agent) and agent.spec.truth == TRUTH_FIELDS
    pol = sb3_io.load_safe(run)
    seen = []
    act = agent.act

    def spy(obs, info):
        seen.append(dict(info))
        return act(obs, info)

    agent.act = spy
    env = TractorAvoidEnv(config={**agent.env_config, "split": "val"})
    res, _ = run_episode(env, agent, 3)
    assert res["steps"] > 50 and "true_conditions" in seen[0]
    w = InterfaceWrapper(TractorAvoidEnv(config={**agent.env_config, "split": "val"}), agent.spec)
    obs, _ = w.reset(seed=3, options={"index": 3})
    first = pol.predict(obs)
    agent2 = LearnedAgent(run)
    e2 = TractorAvoidEnv(config={**agent.env_config, "split": "val"})
    o2, i2 = e2.reset(seed=3, options={"index": 3})
    agent2.reset(agent_info(i2, agent2, e2))
    a2 = agent2.act(o2, agent_info(i2, agent2, e2))
    assert np.array_equal(a2, w.iface.env_action(first))


def test_paired_training_env_monitors_both_returns(tmp_path: Path) -> None:
    """train_ppo's batched VecEnv with a paired baseline writes each episode's training return
    (what PPO sees) and its base's beside the env's return: a zero residual's is exactly 0."""
    pytest.importorskip("stable_baselines3")
    import csv

    from baselines.training.envs import make_env

    cfg = dict(RECIPE["env_config"], train_pool_size=4)
    venv = make_env(ENV_ID, 2, 0, cfg, "batched", monitor_dir=str(tmp_path),
                    interface=_iface(paired_baseline=True))
    venv.reset()
    eps = []
    while len(eps) < 2:
        _o, _r, dones, infos = venv.step(np.zeros((2, 2), np.float32))
        eps += [infos[k]["episode"] for k in np.flatnonzero(dones)]
    venv.close()
    assert all(e["train_return"] == 0.0 and e["base_return"] != 0.0 for e in eps)
    with (tmp_path / "batched.monitor.csv").open() as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    assert {"r", "l", "t", "is_success", "train_return", "base_return"} <= set(rows[0])
    assert float(rows[0]["base_return"]) == eps[0]["base_return"]
