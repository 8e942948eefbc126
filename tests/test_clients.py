"""The RL libraries that build or wrap a Gymnasium vector env, on the native batched env of
``gym.make_vec`` (``TractorAvoidVectorEnv``): torchrl and skrl. Each sub-env's episode must be the
scalar env's for the same seed and actions (observations and rewards as float32, the step info's
float64 values exact), with the shapes the library promises, across an episode end.

Marked ``clients`` (excluded from the default suite): ``make test-clients`` installs the
``clients`` extra and runs them (docs/env.md, "Clients")."""

from __future__ import annotations

import contextlib

import gymnasium as gym
import numpy as np
import pytest

from tractor_gym.envs.vector import TractorAvoidVectorEnv

pytestmark = pytest.mark.clients

ID = "tractor_gym:TractorAvoid-v0"
# steering mode: sub-env 0 steers hard left and leaves the path (off_path) after 44 steps from
# seed 7, so every rollout below crosses an episode end; sub-env 1 drives on
CONFIG = {"action_type": "steering"}
SEED, N, T = 7, 2, 60
ACTIONS = np.zeros((T, N, 2), dtype=np.float32)
ACTIONS[:, 0] = [1.0, 1.0]
ACTIONS[:, 1] = [-0.3, -0.5]  # slower: leaves the path after 117 steps
PROGRESS = 28  # observation index of `progress` (arc length / reference length)


def _scalar_episode(k: int) -> dict[str, np.ndarray]:
    """Sub-env k's first episode on the scalar env: seed SEED + k (the vector rule), actions
    ACTIONS[:, k], at most T steps."""
    env = gym.make(ID, config=CONFIG)
    try:
        obs, _ = env.reset(seed=SEED + k)
        out: dict[str, list] = {"obs": [obs], "reward": [], "lateral": [], "code": [], "end": []}
        for t in range(T):
            obs, reward, terminated, truncated, info = env.step(ACTIONS[t, k])
            out["obs"].append(obs)
            out["reward"].append(reward)
            out["lateral"].append(info["true_lateral_error"])
            out["code"].append(info["termination_code"])
            out["end"].append(terminated or truncated)
            if terminated or truncated:
                break
        return {key: np.asarray(val) for key, val in out.items()}
    finally:
        env.close()


@pytest.fixture(scope="module")
def scalar() -> list[dict[str, np.ndarray]]:
    episodes = [_scalar_episode(k) for k in range(N)]
    # the premise of the episode-end checks: sub-env 0 leaves the path inside the rollout
    assert len(episodes[0]["reward"]) == 44 and episodes[0]["end"][-1]
    assert int(episodes[0]["code"][-1]) == 5  # TERMINATIONS[5] == "off_path"
    assert len(episodes[1]["reward"]) == T and not episodes[1]["end"].any()
    return episodes


# ---------------------------------------------------------------------------------- torchrl
def test_torchrl_gym_wrapper_steps_the_native_vector_env(scalar):
    """GymWrapper over ``gym.make_vec(..., autoreset_mode="disabled")`` (torchrl's preferred
    mode: it resets finished sub-envs itself with ``reset(options={"reset_mask": ...})``): one
    rollout of batch size (N, T) through sub-env 0's episode end, every value the scalar env's."""
    import torch
    import torchrl  # noqa: F401  (marked clients: a broken install fails, it is never skipped)
    from torchrl.envs import GymWrapper
    from torchrl.envs.libs.gym import default_info_dict_reader

    venv = gym.make_vec(ID, num_envs=N, config=CONFIG, autoreset_mode="disabled")
    assert type(venv) is TractorAvoidVectorEnv  # the native env, not a Sync/AsyncVectorEnv
    env = GymWrapper(venv)
    try:
        assert env._env is venv and tuple(env.batch_size) == (N,)
        env.set_info_dict_reader(default_info_dict_reader())  # every step-info key, typed
        steps = iter(range(T))

        def policy(td):
            td["action"] = torch.from_numpy(ACTIONS[next(steps)])
            return td

        td0 = env.reset(seed=SEED)  # sub-env k gets seed SEED + k
        ro = env.rollout(T, policy, auto_reset=False, tensordict=td0, break_when_any_done=False)
    finally:
        env.close()
    assert tuple(ro.batch_size) == (N, T)
    assert ro["observation"].shape == (N, T, 29) and ro["observation"].dtype == torch.float32
    assert ro["next", "reward"].shape == (N, T, 1)
    assert ro["next", "true_lateral_error"].dtype == torch.float64
    assert ro["next", "true_pose"].shape == (N, T, 3)
    for k in range(N):
        ep = scalar[k]
        n = len(ep["reward"])
        obs = ro["observation"][k, :n].numpy()
        nxt = ro["next", "observation"][k, :n].numpy()
        np.testing.assert_array_equal(obs, ep["obs"][:n])
        np.testing.assert_array_equal(nxt, ep["obs"][1:])  # the terminal obs, not a reset obs
        np.testing.assert_array_equal(
            ro["next", "reward"][k, :n, 0].numpy(), ep["reward"].astype(np.float32)
        )
        np.testing.assert_array_equal(
            ro["next", "true_lateral_error"][k, :n].numpy(), ep["lateral"]
        )
        np.testing.assert_array_equal(ro["next", "termination_code"][k, :n].numpy(), ep["code"])
        np.testing.assert_array_equal(ro["next", "done"][k, :n, 0].numpy(), ep["end"])
    # after sub-env 0's end: a reset (a new track from its start), then real steps again
    n = len(scalar[0]["reward"])
    after = ro["observation"][0, n].numpy()
    assert after[PROGRESS] == 0.0 and not np.array_equal(after, scalar[0]["obs"][-1])
    assert ro["next", "observation"][0, n, PROGRESS] > 0.0  # the action was applied
    assert ro["next", "reward"][0, n, 0] != 0.0
    assert not ro["next", "done"][0, n:, 0].any()


def test_torchrl_gym_env_num_envs_builds_async_scalar_envs():
    """``GymEnv(id, num_envs=N)`` (torchrl 0.15) never calls ``gym.make_vec``: it builds
    Gymnasium's AsyncVectorEnv over N scalar ``gym.make`` envs in subprocesses, in Gymnasium's
    default NEXT_STEP autoreset mode (which GymWrapper itself refuses). docs/env.md says so; if
    this fails, torchrl changed and the paragraph needs updating."""
    import torchrl  # noqa: F401  (marked clients: a broken install fails, it is never skipped)
    from torchrl.envs import GymEnv

    env = GymEnv(ID, num_envs=N, config=CONFIG)
    try:
        inner = env.base_env._env if hasattr(env, "base_env") else env._env
        assert type(inner) is gym.vector.AsyncVectorEnv
        assert inner.autoreset_mode == gym.vector.AutoresetMode.NEXT_STEP
        assert tuple(env.batch_size) == (N,)
    finally:
        env.close()


@pytest.mark.parametrize("route", ["GymEnv(num_envs)", "GymWrapper(same_step)"])
def test_torchrl_autoreset_routes_stop_at_the_first_episode_end(route):
    """torchrl's autoreset routes (GymEnv(num_envs=N); GymWrapper over a SAME_STEP vector env)
    fail at the first episode end with KeyError 'scenario_id': their terminal_obs_reader builds
    its "final" spec by updating its observation spec in place, once from the reset info
    (reset keys) and again from the step info, so the final keys hold reset-only keys the step
    never has. A torchrl bug triggered by any env whose reset info has keys the step info lacks
    (docs/env.md gives the workaround, autoreset_mode="disabled", tested above). If this test
    fails, torchrl fixed it: update docs/env.md and test the route's values."""
    import torch
    import torchrl  # noqa: F401  (marked clients: a broken install fails, it is never skipped)
    from torchrl.envs import GymEnv, GymWrapper

    if route == "GymEnv(num_envs)":
        env = GymEnv(ID, num_envs=N, config=CONFIG)
    else:
        env = GymWrapper(gym.make_vec(ID, num_envs=N, config=CONFIG, autoreset_mode="same_step"))
    steps = iter(range(T))

    def policy(td):
        td["action"] = torch.from_numpy(ACTIONS[next(steps)])
        return td

    try:
        td0 = env.reset(seed=SEED)
        with pytest.raises(KeyError, match="scenario_id"):
            env.rollout(T, policy, auto_reset=False, tensordict=td0, break_when_any_done=False)
    finally:
        env.close()
    assert next(steps) == 44  # it failed in step 44, the one that ends sub-env 0's episode


# ------------------------------------------------------------------------------------- skrl
@contextlib.contextmanager
def _skrl_seed(seed: int):
    """skrl's wrapper resets a vector env once, with ``skrl.config.torch.key`` as the seed."""
    from skrl import config

    old = config.torch.key
    config.torch.key = seed
    try:
        yield
    finally:
        config.torch.key = old


def test_skrl_gymnasium_wrapper_steps_the_native_vector_env(scalar):
    """skrl's ``wrap_env(gym.make_vec(...), wrapper="gymnasium")``: skrl resets a vector env
    once and relies on its autoreset (its trainers take the step's observation as the next
    state), so the env is made with ``autoreset_mode="same_step"``: the step that ends sub-env
    0's episode returns its reset observation, the terminal one is in ``info["final_obs"]``."""
    import skrl  # noqa: F401  (marked clients: a broken install fails, it is never skipped)
    import torch
    from skrl.envs.wrappers.torch import wrap_env

    venv = gym.make_vec(ID, num_envs=N, config=CONFIG, autoreset_mode="same_step")
    assert type(venv) is TractorAvoidVectorEnv
    with _skrl_seed(SEED):
        env = wrap_env(venv, wrapper="gymnasium")
    try:
        assert env.num_envs == N
        assert env.observation_space == venv.single_observation_space
        assert env.action_space == venv.single_action_space
        obs, _ = env.reset()
        assert obs.shape == (N, 29) and obs.dtype == torch.float32
        observations, rewards, ends, infos = [obs.numpy().copy()], [], [], []
        for t in range(T):
            obs, reward, terminated, truncated, info = env.step(torch.from_numpy(ACTIONS[t]))
            assert obs.shape == (N, 29) and reward.shape == (N, 1) and reward.dtype == torch.float32
            assert terminated.shape == truncated.shape == (N, 1)
            observations.append(obs.numpy().copy())
            rewards.append(reward[:, 0].numpy().copy())
            ends.append((terminated | truncated)[:, 0].numpy().copy())
            infos.append(info)
        # skrl's reset of a vector env returns the last step's observation (no second reset)
        np.testing.assert_array_equal(env.reset()[0].numpy(), observations[-1])
    finally:
        env.close()
    observations, rewards, ends = np.asarray(observations), np.asarray(rewards), np.asarray(ends)
    for k in range(N):
        ep = scalar[k]
        n = len(ep["reward"])
        np.testing.assert_array_equal(observations[:n, k], ep["obs"][:n])
        np.testing.assert_array_equal(rewards[:n, k], ep["reward"].astype(np.float32))
        np.testing.assert_array_equal(ends[:n, k], ep["end"])
        lateral = [infos[t]["true_lateral_error"][k] for t in range(n - 1)]
        np.testing.assert_array_equal(lateral, ep["lateral"][: n - 1])
        last = infos[n - 1]  # an episode's last step: its info in final_info, else at the top
        ended = "_final_obs" in last and bool(last["_final_obs"][k])
        src = last["final_info"] if ended else last
        assert src["true_lateral_error"][k] == ep["lateral"][n - 1]
    # sub-env 0's end (step n): the terminal observation and step info in final_obs/final_info,
    # the reset observation in obs; then the new episode's real steps
    n = len(scalar[0]["reward"])
    end = infos[n - 1]
    assert end["_final_obs"].tolist() == [True, False]
    np.testing.assert_array_equal(end["final_obs"][0], scalar[0]["obs"][-1])
    assert end["final_info"]["true_lateral_error"][0] == scalar[0]["lateral"][-1]
    assert observations[n, 0, PROGRESS] == 0.0
    assert observations[n + 1, 0, PROGRESS] > 0.0 and rewards[n, 0] != 0.0
    assert not ends[n:, 0].any()


def test_skrl_under_next_step_records_a_reset_only_step(scalar):
    """Why skrl needs ``autoreset_mode="same_step"`` (docs/env.md): under Gymnasium's default
    NEXT_STEP the step after sub-env 0's end only resets it (reward 0, the action ignored), and
    skrl, taking each step's output as a transition, records it. If this fails, skrl now handles
    NEXT_STEP: update docs/env.md."""
    import skrl  # noqa: F401  (marked clients: a broken install fails, it is never skipped)
    import torch
    from skrl.envs.wrappers.torch import wrap_env

    with _skrl_seed(SEED):
        env = wrap_env(gym.make_vec(ID, num_envs=N, config=CONFIG), wrapper="gymnasium")
    n = len(scalar[0]["reward"])
    try:
        env.reset()
        for t in range(n):
            obs, reward, terminated, _, _ = env.step(torch.from_numpy(ACTIONS[t]))
        assert terminated[0, 0] and reward[0, 0] == np.float32(scalar[0]["reward"][-1])
        np.testing.assert_array_equal(obs[0].numpy(), scalar[0]["obs"][-1])  # the terminal obs
        obs, reward, terminated, truncated, _ = env.step(torch.from_numpy(ACTIONS[n]))
    finally:
        env.close()
    assert reward[0, 0] == 0.0 and not terminated[0, 0] and not truncated[0, 0]
    assert obs[0, PROGRESS] == 0.0 and reward[1, 0] != 0.0  # sub-env 1 stepped as usual
