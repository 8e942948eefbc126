"""Gymnasium contract with third-party clients: any seed on any split, batchable info (the
same flat keys every step, numpy scalars / fixed-shape arrays), vector envs, time limits."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

ID = "tractor_gym:TractorAvoid-v0"
# pure pursuit at 1.0 wheelbase look-ahead and the nominal speed, in normalised units
FLAGS = ("collision", "collision_boundary", "is_success", "action_clipped")
STEADY = np.array([2 * (1.0 - 0.2) / 3.8 - 1, 2 * (1.0 - 0.3) / 1.7 - 1], dtype=np.float32)


def _check_flat(info: dict, shapes: dict | None = None, allow=("episode_metrics",)) -> dict:
    """Every value a numpy scalar or array; returns key -> (type, shape) for comparisons."""
    out = {}
    for k, v in info.items():
        if k in allow:
            continue
        if k in FLAGS:  # Python bools: a vector env stacks them as a bool column
            assert type(v) is bool, (k, type(v))
            out[k] = (bool, ())
            continue
        assert isinstance(v, (np.generic, np.ndarray)), (k, type(v))
        if isinstance(v, np.ndarray):
            assert v.dtype != object, k
        out[k] = (type(v) if isinstance(v, np.generic) else np.ndarray, np.shape(v))
    if shapes is not None:
        assert out == shapes
    return out


@pytest.mark.parametrize("split", ["train", "val", "test"])
def test_check_env_on_every_split_with_arbitrary_seeds(split):
    env = gym.make(ID, config={"split": split})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)  # reseeds with 123 and 456 itself
    assert [str(w.message) for w in caught if issubclass(w.category, UserWarning)] == []
    for seed in (0, 199, 200, 123_456_789, 2**40 + 3):
        _, info = env.reset(seed=seed)
        if split != "train":
            size = 100 if split == "val" else 200
            assert int(info["index"]) == seed % size
    # a seed is a seed: the same seed reproduces np_random and the scenario
    a = env.reset(seed=456)[1]["scenario_id"], env.unwrapped.np_random.random()
    b = env.reset(seed=456)[1]["scenario_id"], env.unwrapped.np_random.random()
    assert a == b


def test_info_shape_rule_over_reset_and_many_steps():
    for action_type in ("pursuit", "steering"):
        env = TractorAvoidEnv(config={"split": "test", "action_type": action_type})
        reset_shapes = step_shapes = None
        for index in (0, 7):  # two scenarios: keys and shapes do not depend on the scenario
            _, info = env.reset(options={"index": index})
            reset_shapes = _check_flat(info, reset_shapes, allow=())
            action = STEADY if action_type == "pursuit" else np.array([0.0, 0.0], np.float32)
            for _ in range(400):
                _, _, te, tr, info = env.step(action)
                if te or tr:
                    assert isinstance(info["episode_metrics"], dict)  # the one exception
                    break
                assert "episode_metrics" not in info
                step_shapes = _check_flat(info, step_shapes)
                assert all(
                    math.isfinite(v) for v in info.values() if isinstance(v, np.floating)
                )
                # numbers only: torchrl's GymEnv(num_envs=2) fails to stack string entries
                assert not [k for k, v in info.items() if np.asarray(v).dtype.kind in "USO"]


def _run_blocks(envs, seeds, per_env):
    """The documented whole-split recipe: env k starts at scenario seeds[k] and, resetting
    without a seed, moves to the next index; keep its first ``per_env`` episodes."""
    n = envs.num_envs
    _obs, info = envs.reset(seed=list(seeds))
    firsts = [str(s) for s in info["scenario_id"]]
    got: list[list[str]] = [[] for _ in range(n)]
    while any(len(g) < per_env for g in got):
        _obs, _, term, trunc, info = envs.step(np.stack([STEADY] * n))
        for k in np.flatnonzero(term | trunc):
            if len(got[k]) < per_env:
                # a dict info is batched key by key: episode_metrics[name][k]
                m = {name: col[k] for name, col in info["episode_metrics"].items()}
                got[k].append(str(m["scenario_id"]))
                assert m["termination"] in ("success", "end_failed", "time_limit", "collision",
                                            "boundary", "off_path")
    return firsts, got


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs_seeds_near_the_split_size_meet_each_scenario_once(mode):
    envs = gym.make_vec(ID, num_envs=4, vectorization_mode=mode, config={"split": "test"})
    try:
        # the failure: make_vec(seed=198) with 4 envs on test (seeds 198..201)
        _, info = envs.reset(seed=198)
        assert [str(s) for s in info["scenario_id"]] == ["test/198", "test/199", "test/0",
                                                          "test/1"]
        assert info["nominal_speed_mps"].dtype == np.float64
        assert info["sensed_pose"].shape == (4, 3)
        _, _, _, _, info = envs.step(np.stack([STEADY] * 4))
        assert info["true_pose"].shape == (4, 3) and info["collision"].shape == (4,)
        assert info["t_s"].dtype == np.float64 and info["reward_lateral"].dtype == np.float64
        firsts, got = _run_blocks(envs, [192, 194, 196, 198], 2)
        assert firsts == ["test/192", "test/194", "test/196", "test/198"]
        flat = sorted(s for g in got for s in g)
        assert flat == [f"test/{i}" for i in range(192, 200)]  # each scenario exactly once
    finally:
        envs.close()


def test_sb3_make_vec_env_with_large_seed_on_val():
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env(ID, n_envs=2, seed=10_000, env_kwargs={"config": {"split": "val"}})
    obs = venv.reset()
    assert obs.shape == (2, 29)
    venv.close()


def test_time_limit_factor_must_exceed_one_and_ends_episodes_with_metrics():
    for bad in (1.0, 0.5):
        with pytest.raises(ValueError, match=r"time_limit_factor must be > 1\.0"):
            gym.make(ID, config={"time_limit_factor": bad})
    env = gym.make(ID, config={"split": "val", "time_limit_factor": 1.1})
    _, info = env.reset(options={"index": 3})
    v_nom = float(info["nominal_speed_mps"])
    slow = env.unwrapped.action_mapper.to_action(3.0, 0.5 * v_nom)
    steps = 0
    while True:
        _, _, te, tr, info = env.step(slow)
        steps += 1
        if te or tr:
            break
    assert tr and not te and info["episode_metrics"]["termination"] == "time_limit"
    m = info["episode_metrics"]
    assert m["termination"] == "time_limit" and not m["success"] and m["steps"] == steps
    assert m["duration_s"] == pytest.approx(steps * 0.1)
    assert m["duration_s"] > 1.1 * m["nominal_duration_s"]
    assert env.unwrapped.episode_metrics() == m


def test_episode_metrics_for_users_who_wrap_their_own_time_limit():
    env = gym.wrappers.TimeLimit(gym.make(ID, config={"split": "val"}), max_episode_steps=50)
    env.reset(options={"index": 0})
    while True:
        _, _, te, tr, info = env.step(STEADY)
        if te or tr:
            break
    assert tr and "episode_metrics" not in info  # the user's limit, not the env's
    m = env.unwrapped.episode_metrics()
    assert m["termination"] == "not_ended" and m["steps"] == 50 and not m["success"]
    assert m["duration_s"] == pytest.approx(5.0) and m["lateral_rmse_cm"] >= m["lateral_mean_cm"]
    assert "true_dead_time_s" in m


def test_train_ppo_eval_env_meets_the_same_val_scenarios_every_evaluation():
    from baselines.training.callbacks import make_env

    venv = make_env("TractorAvoid-v0", 1, 10_000, {"split": "val"}, "dummy")
    try:
        for _ in range(2):  # two evaluations: what FixedScenarioEvalCallback + evaluate_policy do
            venv.set_options({"index": 0})
            venv.reset()
            ids = [str(venv.reset_infos[0]["scenario_id"])]
            for _ in range(2):  # the unseeded resets between an evaluation's episodes
                ids.append(str(venv.envs[0].reset()[1]["scenario_id"]))
            assert ids == ["val/0", "val/1", "val/2"]
    finally:
        venv.close()


def test_torchrl_batches_the_step_info():
    """torchrl's GymWrapper over the native vector env (the route docs/env.md recommends:
    autoreset disabled, torchrl resets finished sub-envs) with its default info reader, which
    stacks every step-info key as a typed column (skipped without torchrl; the values, episode
    ends and torchrl's other routes: tests/test_clients.py, make test-clients)."""
    pytest.importorskip("torchrl")
    import torch
    from torchrl.envs import GymWrapper
    from torchrl.envs.libs.gym import default_info_dict_reader

    env = GymWrapper(gym.make_vec(ID, num_envs=2, autoreset_mode="disabled"))
    try:
        env.set_info_dict_reader(default_info_dict_reader())
        rollout = env.rollout(12)
    finally:
        env.close()
    assert tuple(rollout.batch_size) == (2, 12)
    nxt = rollout["next"]
    assert nxt["true_lateral_error"].shape == (2, 12) and nxt["t_s"].dtype == torch.float64
    assert nxt["true_pose"].shape == (2, 12, 3) and nxt["collision"].dtype == torch.bool
    assert nxt["termination_code"].dtype == torch.int64
    one = gym.make(ID)
    try:
        dt = float(one.reset(seed=0)[1]["control_dt_s"])
    finally:
        one.close()
    assert torch.equal(nxt["t_s"][:, 0], torch.full((2,), dt, dtype=torch.float64))
