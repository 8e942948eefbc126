"""baselines.training.sb3_vecenv: SB3's VecEnv over the batched TractorAvoid-v0 (terminal_observation,
TimeLimit.truncated, reset infos, seeds and options the SB3 way), and a small PPO learn on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines.training.sb3_vecenv import Sb3VecEnv, make_sb3_vec_env
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

CFG = {"split": "val", "action_type": "steering", "realism": "ideal",
       "max_lateral_error_m": 50.0}


def test_terminal_observation_and_time_limit_the_sb3_way():
    # sub-env 0 collides (val/0 straight), sub-env 1 is cut by the time limit (slow, val/1)
    cfg = {**CFG, "time_limit_factor": 1.1}
    venv = make_sb3_vec_env(2, cfg)
    venv.seed(5)  # seeded sub-envs follow the scalar rules exactly (next index after a reset)
    venv.set_options([{"index": 0}, {"index": 1}])
    obs = venv.reset()
    assert [r["scenario_id"] for r in venv.reset_infos] == ["val/0", "val/1"]
    scalars = [TractorAvoidEnv(config=cfg) for _ in range(2)]
    for k, s in enumerate(scalars):
        np.testing.assert_array_equal(obs[k], s.reset(seed=5 + k, options={"index": k})[0])
    acts = np.array([[0.0, 0.5], [0.0, -1.0]], np.float32)
    seen = {}
    for _ in range(5000):
        obs, rew, dones, infos = venv.step(acts)
        assert rew.dtype == np.float32 and len(infos) == 2
        for k, s in enumerate(scalars):
            if k in seen:
                continue
            o, r, te, tr, i = s.step(acts[k])
            assert rew[k] == np.float32(r)
            if dones[k]:
                np.testing.assert_array_equal(infos[k]["terminal_observation"], o)
                assert infos[k]["TimeLimit.truncated"] == (tr and not te)
                assert infos[k]["is_success"] == i["is_success"]
                m = infos[k]["episode_metrics"]
                assert m["termination"] == i["episode_metrics"]["termination"]
                # the returned obs is the next episode's first (SAME_STEP autoreset)
                o_next, i_next = s.reset()
                np.testing.assert_array_equal(obs[k], o_next)
                # the next episode's reset info alone (not the ended one's final_obs/final_info)
                assert venv.reset_infos[k]["scenario_id"] == f"val/{k + 1}"
                assert set(venv.reset_infos[k]) == set(i_next)
                seen[k] = m["termination"]
            else:
                np.testing.assert_array_equal(obs[k], o)
        if len(seen) == 2:
            break
    assert seen == {0: "collision", 1: "time_limit"}
    venv.close()


def test_seeds_and_refusal_of_next_step_envs():
    venv = make_sb3_vec_env(3, {"split": "test"}, seed=198)
    venv.reset()
    assert [r["scenario_id"] for r in venv.reset_infos] == ["test/198", "test/199", "test/0"]
    assert venv.get_attr("split") == ["test"] * 3
    assert venv.env_method("split_hash", "test", indices=[0])[0] == venv.env.envs[0].split_hash(
        "test")
    with pytest.raises(ValueError, match="SAME_STEP"):
        Sb3VecEnv(gym.make_vec("TractorAvoid-v0", num_envs=2))


def test_sb3_ppo_learns_on_the_batched_env():
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env(4, {"split": "train", "train_pool_size": 4}, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0,
                device="cpu", policy_kwargs={"net_arch": [16]})
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    obs = venv.reset()
    act, _ = model.predict(obs, deterministic=True)
    assert act.shape == (4, 2)
    venv.close()


class _Fixed:
    """A policy giving one action to every sub-env (for ``evaluate_policy``)."""

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.tile(np.array([0.0, 0.5], np.float32), (len(obs), 1)), state


def test_a_monitoring_adapter_reports_monitor_and_is_scored_by_its_episodes():
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    plain = make_sb3_vec_env(2, CFG, seed=0)
    assert plain.env_is_wrapped(Monitor) == [False, False]
    with pytest.warns(UserWarning, match="not wrapped with a ``Monitor``"):
        evaluate_policy(_Fixed(), plain, n_eval_episodes=2)
    venv = Sb3VecEnv(gym.make_vec("TractorAvoid-v0", num_envs=2, config=CFG,
                                  autoreset_mode="same_step"), monitor=True)
    venv.seed(0)
    assert venv.env_is_wrapped(Monitor) == [True, True]
    assert venv.env_is_wrapped(gym.Wrapper, indices=[1]) == [True]  # a Monitor is one
    assert venv.env_is_wrapped(gym.wrappers.TimeLimit) == [False, False]
    rewards, lengths = evaluate_policy(_Fixed(), venv, n_eval_episodes=2, warn=True,
                                       return_episode_rewards=True)
    # the scalar env's episodes (seed 0 and 1: val/0 and val/1, straight into the obstacle)
    for k in range(2):
        env = TractorAvoidEnv(config=CFG)
        env.reset(seed=k)
        ret, n = 0.0, 0
        while True:
            _, r, te, tr, _ = env.step(np.array([0.0, 0.5], np.float32))
            ret, n = ret + r, n + 1
            if te or tr:
                break
        assert lengths[k] == n and rewards[k] == pytest.approx(round(ret, 6), abs=1e-6)
