"""The batched learned interface (InterfaceVectorEnv) against the scalar one (InterfaceWrapper):
the same policy observations, env actions, rewards, flags and terminal observations over whole
episodes for the shipped `ppo` recipe's interface (configs/ppo-adaptive.yaml); train_ppo's
batched training VecEnv against its scalar path; the scalar fallback where no batched path
exists (the `mpc` residual of configs/ppo-residual.yaml)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml

from baselines.agents.interface import (
    InterfaceSpec,
    InterfaceVectorEnv,
    InterfaceWrapper,
    batch_unsupported,
    residual_action_type,
)
from baselines.training.config import ENV_ID
from baselines.training.envs import make_env, scalar_reason
from tractor_gym import config_dir
from tractor_gym.envs.scenarios import ScenarioSource
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.envs.vector import TractorAvoidVectorEnv

N = 3
_SOURCE = ScenarioSource()  # one plan cache for the module (plans are pure in split, index)


def _recipe(name: str = "ppo-adaptive") -> dict:
    return yaml.safe_load((config_dir() / f"{name}.yaml").read_text())[ENV_ID]


class _RecordVec(gym.vector.VectorWrapper):
    """Records the env actions the interface sends to the vector env."""

    def step(self, actions):
        self.sent = np.array(actions, copy=True)
        return self.env.step(actions)


class _Record(gym.Wrapper):
    """Records the env actions the interface sends to a scalar env."""

    def step(self, action):
        self.sent.append(np.array(action, copy=True))
        return self.env.step(action)


def _env_config(hp: dict, spec: InterfaceSpec, extra: dict | None = None) -> dict:
    cfg = dict(hp["env_config"], **(extra or {}))
    if spec.residual is not None:
        cfg["action_type"] = residual_action_type(spec.residual)
    return cfg


def _row(obs, k: int):
    """Sub-env k's policy observation (a Dict observation: its keys' rows)."""
    return {n: v[k] for n, v in obs.items()} if isinstance(obs, dict) else obs[k]


def _eq(a, b) -> bool:
    if isinstance(a, dict) or isinstance(b, dict):
        return a.keys() == b.keys() and all(np.array_equal(a[n], b[n]) for n in a)
    return np.array_equal(a, b)


def _run_both(iface: dict, cfg: dict, seeds: list[int], episodes: int, noise: float) -> set:
    """Drive N sub-envs of the batched interface and N scalar interfaces with the same actions
    until every sub-env has finished ``episodes`` episodes; assert bit-equality at every step."""
    spec = InterfaceSpec.from_config(iface)
    vec = TractorAvoidVectorEnv(num_envs=N, config=cfg, autoreset_mode="same_step")
    for e in vec.envs:
        e.scenarios = _SOURCE
    rec = _RecordVec(vec)
    benv = InterfaceVectorEnv(rec, spec)
    scalars = []
    for _ in range(N):
        core = TractorAvoidEnv(config=cfg)
        core.scenarios = _SOURCE
        r = _Record(core)
        r.sent = []
        scalars.append(InterfaceWrapper(r, spec))
    assert benv.single_observation_space == scalars[0].observation_space
    assert benv.single_action_space == scalars[0].action_space
    obs, _ = benv.reset(seed=seeds)
    for k, w in enumerate(scalars):
        o, _ = w.reset(seed=seeds[k])
        assert _eq(_row(obs, k), o)
    rng = np.random.default_rng(seeds[0])
    dim = benv.single_action_space.shape[0]
    done_eps = [0] * N
    ends = set()
    steps = 0
    while min(done_eps) < episodes:
        steps += 1
        assert steps < 20_000
        acts = (noise * rng.standard_normal((N, dim))).astype(np.float32)
        obs, rew, term, trunc, info = benv.step(acts)
        for k, w in enumerate(scalars):
            o, r, te, tr, i = w.step(acts[k])
            assert np.array_equal(rec.sent[k], w.env.sent[-1]), (k, steps)
            assert rew[k] == r, (k, steps, rew[k], r)  # bit-equal (within 1e-9 a fortiori)
            assert term[k] == te and trunc[k] == tr
            if te or tr:
                assert _eq(info["final_obs"][k], o), (k, steps)
                if spec.paired_baseline:  # the episode's training return, paired, and the base's
                    assert info["final_info"]["base_return"][k] == w._base_cum[0][1, 0]
                ends.add(i["episode_metrics"]["termination"])
                done_eps[k] += 1
                o, i2 = w.reset()
                assert info["scenario_id"][k] == i2["scenario_id"]
            assert _eq(_row(obs, k), o), (k, steps)
    return ends


def test_batched_interface_equals_scalar_for_the_ppo_recipe():
    """configs/ppo-adaptive.yaml's interface (8 steps of history, the adaptive-pp residual, the
    detour term) over two whole episodes per sub-env, the second after the same-step autoreset."""
    hp = _recipe()
    spec = InterfaceSpec.from_config(hp["interface"])
    assert spec.residual == "adaptive-pp" and spec.history == 8 and spec.detour_weight > 0
    _run_both(hp["interface"], _env_config(hp, spec), [11, 12, 13], episodes=2, noise=0.5)


def test_batched_interface_smoothing_penalty_and_constant_base():
    """The array forms of smoothing and the oscillation penalty, a constant base, wide actions
    (clipped residuals), on `ideal` and `realistic`."""
    iface = {"history": 3, "residual": "best-constant", "residual_scale": 0.3, "smoothing": 0.5,
             "oscillation_penalty": 2.0, "detour_weight": 1.0}
    hp = _recipe()
    spec = InterfaceSpec.from_config(iface)
    for realism, seed in (("ideal", 3), ("realistic", 7)):
        cfg = _env_config(hp, spec, {"realism": realism})
        _run_both(iface, cfg, [seed, seed + 1, seed + 2], episodes=1, noise=2.0)
    # no residual: the policy's own action, history only
    _run_both({"history": 2, "smoothing": 0.3}, _env_config(hp, InterfaceSpec()), [5, 6, 7],
              episodes=1, noise=0.8)


def test_batched_interface_with_truth_and_paired_baseline_equals_scalar():
    """The true conditions in the policy's observation (ppo-truth) or in the critic's part of a
    Dict observation (ppo-asym), and the paired baseline's rewards (the base replayed on the same
    scenario), bit-equal on both paths over two episodes per sub-env."""
    hp = _recipe()
    spec = InterfaceSpec.from_config(hp["interface"])
    for extra, seeds in (({"truth": "all", "paired_baseline": True}, [21, 22, 23]),
                         ({"truth": ["dead_time_s", "steer_tau_s"], "truth_input": "critic"}, [4, 5, 6])):
        _run_both({**hp["interface"], **extra}, _env_config(hp, spec), seeds, episodes=2, noise=0.5)


def test_batched_chain_pp_base_and_estimates_equal_scalar():
    """configs/ppo-chain.yaml's interface (the chain-pp residual: one estimator with a row per
    sub-env stepped on the step's info columns; the estimates in the observation; the paired
    baseline) gives bit-equal base actions (the env actions sent, with wide residuals clipped),
    observations and rewards on both paths over two episodes per sub-env, and so does the
    residual without the estimates (the estimator then identifies the chain only); and the base
    actions do move (the identifier changes the look-ahead within the episode)."""
    hp = _recipe("ppo-chain")
    spec = InterfaceSpec.from_config(hp["interface"])
    assert spec.residual == "chain-pp" and spec.estimates and spec.paired_baseline
    assert batch_unsupported(spec) is None
    _run_both(hp["interface"], _env_config(hp, spec), [31, 32, 33], episodes=2, noise=0.5)
    _run_both({**hp["interface"], "estimates": False, "paired_baseline": False},
              _env_config(hp, spec), [34, 35, 36], episodes=2, noise=0.5)
    _run_both({**hp["interface"], "residual_lookahead": "lengthen"}, _env_config(hp, spec),
              [37, 38, 39], episodes=1, noise=0.5)
    # a zero residual: the env actions are chain-pp's own, and its look-ahead changes
    env = TractorAvoidVectorEnv(num_envs=2, config=_env_config(hp, spec), autoreset_mode="same_step")
    rec = _RecordVec(env)
    benv = InterfaceVectorEnv(rec, {**hp["interface"], "paired_baseline": False})
    benv.reset(seed=[1, 2])
    sent = []
    for _ in range(300):
        benv.step(np.zeros((2, 2), np.float32))
        sent.append(rec.sent.copy())
    sent = np.array(sent)
    assert np.ptp(sent[:, :, 0], axis=0).min() > 0.01  # the look-ahead left the nominal chain's


def test_train_ppo_batched_venv_equals_its_scalar_path():
    """make_env's default (batched: native vector env + batched interface + SB3 adapter +
    monitor) gives the observations, rewards, dones, terminal observations and is_success of
    the scalar path (DummyVecEnv of Monitor(InterfaceWrapper(env))) for the same seed."""
    hp = _recipe()
    cfg = dict(hp["env_config"], train_pool_size=8)
    a = make_env(ENV_ID, 2, 5, cfg, "batched", interface=hp["interface"])
    b = make_env(ENV_ID, 2, 5, cfg, "dummy", interface=hp["interface"])
    assert type(a).__name__ == "Sb3VecEnv" and type(b).__name__ == "DummyVecEnv"
    oa, ob = a.reset(), b.reset()
    assert np.array_equal(oa, ob)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(3000):
        act = rng.uniform(-1, 1, (2, 2)).astype(np.float32)
        oa, ra, da, ia = a.step(act)
        ob, rb, db, ib = b.step(act)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb) and np.array_equal(da, db)
        for k in np.flatnonzero(da):
            assert np.array_equal(ia[k]["terminal_observation"], ib[k]["terminal_observation"])
            assert ia[k]["TimeLimit.truncated"] == ib[k]["TimeLimit.truncated"]
            assert ia[k]["is_success"] == ib[k]["is_success"]
            assert ia[k]["episode"]["r"] == ib[k]["episode"]["r"]
            assert ia[k]["episode"]["l"] == ib[k]["episode"]["l"]
            ends += 1
        if ends >= 3:
            break
    assert ends >= 3
    a.close()
    b.close()


def test_what_cannot_be_batched_trains_on_the_scalar_path(tmp_path):
    """The `mpc` residual (an OSQP solve per sub-env) and repeat > 1 have no batched
    path: InterfaceVectorEnv refuses them and make_env's `batched` falls back to the scalar
    DummyVecEnv, which trains them as before (configs/ppo-residual.yaml)."""
    hp = _recipe("ppo-residual")
    assert "mpc" in batch_unsupported(hp["interface"])
    assert batch_unsupported({"history": 2, "estimates": True}) is None  # one estimator per sub-env
    assert "repeat" in batch_unsupported({"repeat": 2})
    assert batch_unsupported(_recipe()["interface"]) is None
    assert scalar_reason("CartPole-v1", None) is not None
    vec = gym.make_vec(ENV_ID, num_envs=2, config={"action_type": "steering"},
                       autoreset_mode="same_step")
    with pytest.raises(ValueError, match="mpc"):
        InterfaceVectorEnv(vec, hp["interface"])
    with pytest.raises(ValueError, match="SAME_STEP"):
        InterfaceVectorEnv(gym.make_vec(ENV_ID, num_envs=2), {"history": 2})
    venv = make_env(ENV_ID, 2, 0, dict(hp["env_config"]), "batched",
                    monitor_dir=str(tmp_path / "m"), interface=hp["interface"])
    assert type(venv).__name__ == "DummyVecEnv"
    assert isinstance(venv.envs[0], InterfaceWrapper)
    obs = venv.reset()
    obs, rew, _, _ = venv.step(np.zeros((2, 1), np.float32))
    assert obs.shape == (2, venv.observation_space.shape[0]) and np.isfinite(rew).all()
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["0.monitor.csv", "1.monitor.csv"]
    with pytest.raises(ValueError, match="vec_env"):
        make_env(ENV_ID, 1, 0, None, "batch")


def test_train_ppo_records_the_path_and_monitors_the_batched_run(tmp_path):
    """A short train_ppo run of the `ppo` recipe trains batched (config.yaml's env_path, one
    monitor file whose episodes feed the learning curve); the `mpc` residual records the
    fallback to the scalar path."""
    from baselines.training.train_ppo import train

    small = {"n_steps": 512, "batch_size": 128, "n_epochs": 1, "eval": None, "checkpoint_freq": 0}
    out = train(seed=0, out=tmp_path / "ppo", timesteps=2048, n_envs=4, progress_bar=False,
                config_path=config_dir() / "ppo-adaptive.yaml", overrides=small, argv=["--t"])
    rec = yaml.safe_load((out / "config.yaml").read_text())
    assert rec["env_path"] == "batched"
    lines = (out / "monitor" / "batched.monitor.csv").read_text().splitlines()
    assert lines[1] == "r,l,t,is_success" and len(lines) >= 3  # a header and finished episodes
    curve = (out / "learning_curve.csv").read_text()
    assert curve.count("train_episode_reward") == len(lines) - 2
    small = {**small, "n_steps": 64, "batch_size": 64}
    out = train(seed=0, out=tmp_path / "res", timesteps=128, n_envs=2, progress_bar=False,
                config_path=config_dir() / "ppo-residual.yaml",
                overrides={**small, "vec_env": "batched"}, argv=["--t"])
    rec = yaml.safe_load((out / "config.yaml").read_text())
    assert rec["env_path"].startswith("dummy (the scalar path: interface.residual 'mpc'")
    assert (out / "monitor" / "0.monitor.csv").is_file()
