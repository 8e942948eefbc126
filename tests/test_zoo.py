"""The rl-zoo3 route: ``configs/zoo/ppo.yml`` agrees with train_ppo's ``configs/ppo.yaml``, and
``python -m rl_zoo3.train`` / ``rl_zoo3.enjoy`` run a few thousand steps with it.

rl-zoo3 runs in subprocesses: importing ``rl_zoo3`` replaces gymnasium's ``TimeLimit`` globally.
"""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines.training.config import ENV_ID, PPO_KEYS, load_hyperparams

pytest.importorskip("stable_baselines3")  # the zoo module's callback is an SB3 callback

from baselines.training.zoo import (
    CALLBACK,
    WRAPPER,
    ZooInterfaceWrapper,
    gather_run,
    read_zoo_config,
)

ROOT = Path(__file__).resolve().parent.parent
ZOO_YML = ROOT / "configs" / "zoo" / "ppo.yml"
NO_ZOO = importlib.util.find_spec("rl_zoo3") is None
ZOO_REASON = "rl_zoo3 is not installed (pip install -c constraints.txt -e '.[zoo]'; make test-zoo)"


def zoo_eval(text: str):
    """How rl-zoo3 reads its string-valued keys (``eval``), with nothing but ``dict``."""
    return eval(text, {"__builtins__": {}}, {"dict": dict})


def zoo_hp() -> dict:
    return yaml.safe_load(ZOO_YML.read_text())[ENV_ID]


#: train_ppo keys with no rl-zoo3 counterpart (the zoo's own options do these; the zoo file's
#: header says so): the batched training envs, the fixed val evaluation, checkpoints
NOT_IN_ZOO = {"vec_env", "eval", "checkpoint_freq"}


def test_zoo_file_is_train_ppo_config() -> None:
    zoo, ours = zoo_hp(), load_hyperparams(ENV_ID)
    for key in ("n_timesteps", "n_envs", "policy"):
        assert zoo[key] == ours[key], key
    assert {k for k in PPO_KEYS if k in zoo} == {k for k in PPO_KEYS if k in ours}
    for key in PPO_KEYS:
        if key in ours:
            assert zoo[key] == ours[key], key
    assert zoo_eval(zoo["normalize"]) == ours["normalize"]
    assert zoo_eval(zoo["policy_kwargs"]) == ours["policy_kwargs"]
    assert zoo["env_kwargs"] == {"config": ours["env_config"]}
    assert zoo["env_kwargs"]["config"]["split"] == "train"
    assert zoo["env_kwargs"]["config"]["realism"] == "field"  # the leaderboard's default conditions
    # the learned interface: rl-zoo3's env_wrapper (a list of {class: kwargs}) with its keys
    assert ours["interface"] and zoo["env_wrapper"] == [{WRAPPER: ours["interface"]}]
    # train_ppo's start as the residual's base: the zoo's callback
    assert ours["init_zero"] is True and zoo["callback"] == CALLBACK
    assert zoo_eval(zoo["monitor_kwargs"]) == {"info_keywords": ("is_success",)}
    # every train_ppo key is carried over or named as outside the zoo route
    carried = set(PPO_KEYS) | {
        "n_timesteps", "n_envs", "policy", "normalize", "env_config", "policy_kwargs",
        "interface", "init_zero",
    }  # fmt: skip
    assert set(ours) <= carried | NOT_IN_ZOO, sorted(set(ours) - carried - NOT_IN_ZOO)
    # keys rl-zoo3 would pass to PPO(...) unknown: a typo fails at train time, catch it here
    known = set(PPO_KEYS) | {
        "n_timesteps", "n_envs", "policy", "normalize", "env_kwargs", "monitor_kwargs",
        "policy_kwargs", "env_wrapper", "callback",
    }  # fmt: skip
    assert set(zoo) <= known, sorted(set(zoo) - known)


def test_default_recipe_is_the_shipped_ppo_row() -> None:
    """configs/ppo.yaml (train_ppo's default, and so the zoo file) is the recipe of the shipped
    `ppo` row (configs/ppo-adaptive.yaml, the config docs/ppo.md names for it)."""
    ours = load_hyperparams(ENV_ID)
    assert ours == load_hyperparams(ENV_ID, ROOT / "configs" / "ppo-adaptive.yaml")
    shipped = yaml.safe_load((ROOT / "models/ppo/TractorAvoid-v0/seed0/config.yaml").read_text())
    hp = shipped["hyperparams"]
    assert hp["env_config"] == ours["env_config"]
    iface = {k: v for k, v in hp["interface"].items() if k != "residual_params"}
    assert iface == ours["interface"]
    for key in PPO_KEYS:
        assert hp.get(key) == ours.get(key), key


def test_zoo_module_serves_the_yaml() -> None:
    """``-conf tractor_gym.configs.zoo.ppo`` (rl-zoo3 imports it and reads ``hyperparams``)."""
    spec = importlib.util.spec_from_file_location("zoo_ppo", ZOO_YML.with_name("ppo.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.hyperparams == yaml.safe_load(ZOO_YML.read_text())


def zoo_env():
    """The env as rl-zoo3 builds it from the zoo file: gym.make with env_kwargs, then the
    env_wrapper entries (rl_zoo3.utils.get_wrapper_class: ``cls(env, **kwargs)`` in order)."""
    import importlib

    import gymnasium as gym

    import tractor_gym  # noqa: F401

    hp = zoo_hp()
    env = gym.make(ENV_ID, **hp["env_kwargs"])
    for entry in hp["env_wrapper"]:
        ((name, kwargs),) = entry.items()
        module, _, cls = name.rpartition(".")
        env = getattr(importlib.import_module(module), cls)(env, **kwargs)
    return env


def test_zoo_env_kwargs_make_an_env_any_seed_resets() -> None:
    """rl-zoo3 seeds every env (a random seed without --seed): the train split takes any seed.
    The env it builds is train_ppo's scalar training env: the same observations, actions and
    rewards (the policy's 2-d residual on adaptive-pp, 8 steps of history in the observation)."""
    import gymnasium as gym

    from baselines.agents.interface import wrap_env

    env = zoo_env()
    assert isinstance(env, ZooInterfaceWrapper) and env.iface.base is not None
    assert env.action_space.shape == (2,)
    ours = load_hyperparams(ENV_ID)
    ref = wrap_env(gym.make(ENV_ID, config=ours["env_config"]), ours["interface"])
    assert env.observation_space == ref.observation_space
    obs, _ = env.reset(seed=7)
    obs_ref, _ = ref.reset(seed=7)
    assert np.array_equal(obs, obs_ref)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, 2).astype(np.float32)
        o, r, *_ = env.step(a)
        o_ref, r_ref, *_ = ref.step(a)
        assert np.array_equal(o, o_ref) and r == r_ref
    ref.close()
    for seed in (0, 123, 2**31 - 1):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
    for _ in range(5):
        obs, reward, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    env.close()


def test_zoo_wrapper_refuses_a_residual_of_another_action_mode() -> None:
    import gymnasium as gym

    import tractor_gym  # noqa: F401

    env = gym.make(ENV_ID, config={"action_type": "pursuit"})
    with pytest.raises(ValueError, match=r"residual 'mpc' drives the 'steering'.*action_type is 'pursuit'"):
        ZooInterfaceWrapper(env, residual="mpc")
    with pytest.raises(ValueError, match="unknown interface key 'histroy'"):
        ZooInterfaceWrapper(env, histroy=8)
    env.close()


def fake_zoo_run(root: Path, hp: dict) -> Path:
    """A folder laid out as rl_zoo3.train leaves it, its config.yml written as rl-zoo3 writes it
    (``yaml.dump`` of an OrderedDict: a Python tag)."""
    from collections import OrderedDict

    run = root / "logs" / "ppo" / f"{ENV_ID}_1"
    (run / ENV_ID).mkdir(parents=True)
    (run / f"{ENV_ID}.zip").write_bytes(b"model bytes")
    (run / ENV_ID / "vecnormalize.pkl").write_bytes(b"vecnormalize bytes")
    saved = OrderedDict([(k, hp[k]) for k in sorted(hp)])
    (run / ENV_ID / "config.yml").write_text(yaml.dump(saved))
    return run


def test_zoo_folder_carries_the_interface(tmp_path: Path) -> None:
    """``python -m baselines.zoo folder RUN OUT``: the model and VecNormalize copied and
    a config.yaml from which ``sb3:OUT`` rebuilds the interface (the env config, the wrapper's
    keys, the residual base's parameters); an OUT that holds a model is refused."""
    from baselines.agents.registry import make_agent
    from baselines.training.zoo import main

    hp = zoo_hp()
    run = fake_zoo_run(tmp_path, hp)
    assert "OrderedDict" in (run / ENV_ID / "config.yml").read_text()
    assert read_zoo_config(run / ENV_ID / "config.yml") == hp
    out = gather_run(run, tmp_path / "zoo-ppo")
    assert (out / "model.zip").read_bytes() == b"model bytes"
    assert (out / "vecnormalize.pkl").read_bytes() == b"vecnormalize bytes"
    rec = yaml.safe_load((out / "config.yaml").read_text())
    ours = load_hyperparams(ENV_ID)
    assert rec["hyperparams"]["env_config"] == ours["env_config"]
    iface = rec["hyperparams"]["interface"]
    assert iface["residual_params"] == make_agent("adaptive-pp").params()
    assert {k: v for k, v in iface.items() if k != "residual_params"} == ours["interface"]
    assert main(["folder", str(run), str(out)]) == 2  # nothing overwrites a user's model
    assert main(["folder", str(tmp_path / "nothing"), str(tmp_path / "o2")]) == 2


def test_zoo_config_reader_runs_no_code(tmp_path: Path) -> None:
    p = tmp_path / "config.yml"
    p.write_text("!!python/object/apply:os.system\n- echo pwned > " + str(tmp_path / "x") + "\n")
    with pytest.raises(ValueError, match=r"not an rl-zoo3 config\.yml"):
        read_zoo_config(p)
    assert not (tmp_path / "x").exists()
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match=r"not an rl-zoo3 config\.yml"):
        read_zoo_config(p)


def run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run(
        [sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, (proc.stdout[-3000:], proc.stderr[-3000:])
    return proc


@pytest.mark.slow
@pytest.mark.zoo
@pytest.mark.skipif(NO_ZOO, reason=ZOO_REASON)
def test_rl_zoo3_train_then_enjoy(tmp_path: Path) -> None:
    """The README's route with 4,096 steps (one rollout of 4 x 1024) and one evaluation, then
    its scoring steps: the run gathered into a folder, converted, and ``sb3:FOLDER`` driving
    through the interface the run trained with."""
    from stable_baselines3 import PPO

    from baselines.agents.learned import LearnedAgent
    from baselines.agents.registry import make_agent

    common = ["--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tractor_gym", "-f", "logs"]
    run(
        ["-m", "rl_zoo3.train", *common, "-conf", str(ZOO_YML), "--seed", "0", "-n", "4096",
         "--eval-freq", "4096", "--eval-episodes", "2", "--num-threads", "1"],
        tmp_path,
    )  # fmt: skip
    exp = tmp_path / "logs" / "ppo" / f"{ENV_ID}_1"
    model = PPO.load(str(exp / f"{ENV_ID}.zip"), device="cpu")
    assert model.num_timesteps == 4096
    ours = load_hyperparams(ENV_ID)
    assert model.n_steps == ours["n_steps"] and model.n_envs == ours["n_envs"]
    assert model.gamma == ours["gamma"] and model.use_sde
    assert model.observation_space.shape == zoo_env().observation_space.shape  # the interface's
    # the callback started the policy as adaptive-pp (mean head 100x down; one update since)
    assert float(model.policy.action_net.weight.abs().max()) < 0.05
    assert (exp / ENV_ID / "vecnormalize.pkl").is_file()
    ev = np.load(exp / "evaluations.npz")
    assert ev["timesteps"].tolist() == [4096] and ev["results"].shape == (1, 2)
    assert "successes" in ev.files  # is_success reaches rl-zoo3's EvalCallback

    out = run(
        ["-m", "rl_zoo3.enjoy", *common, "--no-render", "--deterministic", "-n", "3000",
         "--num-threads", "1"],
        tmp_path,
    ).stdout  # fmt: skip
    assert f"Loading logs/ppo/{ENV_ID}_1/{ENV_ID}.zip" in out
    assert re.search(r"^Episode Reward: -?[\d.]+$", out, re.M), out[-2000:]
    m = re.search(r"^Success rate: ([\d.]+)%$", out, re.M)
    assert m and 0.0 <= float(m.group(1)) <= 100.0

    run(["-m", "baselines.zoo", "folder", str(exp), "zoo-ppo"], tmp_path)
    out = run(["-m", "baselines.sb3_io", "convert", "zoo-ppo"], tmp_path).stdout
    assert '"n_actions_differing": 0' in out
    agent = make_agent(f"sb3:{tmp_path / 'zoo-ppo'}")
    assert isinstance(agent, LearnedAgent) and agent.spec.residual == "adaptive-pp"
    assert agent.spec.history == ours["interface"]["history"]
    assert agent.env_config["realism"] == "field"
