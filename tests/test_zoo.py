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

ROOT = Path(__file__).resolve().parent.parent
ZOO_YML = ROOT / "configs" / "zoo" / "ppo.yml"
NO_ZOO = importlib.util.find_spec("rl_zoo3") is None
ZOO_REASON = "rl_zoo3 is not installed (pip install -c constraints.txt -e '.[zoo]'; make test-zoo)"


def zoo_eval(text: str):
    """How rl-zoo3 reads its string-valued keys (``eval``), with nothing but ``dict``."""
    return eval(text, {"__builtins__": {}}, {"dict": dict})


def zoo_hp() -> dict:
    return yaml.safe_load(ZOO_YML.read_text())[ENV_ID]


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
    assert zoo_eval(zoo["monitor_kwargs"]) == {"info_keywords": ("is_success",)}
    # keys rl-zoo3 would pass to PPO(...) unknown: a typo fails at train time, catch it here
    known = set(PPO_KEYS) | {
        "n_timesteps", "n_envs", "policy", "normalize", "env_kwargs", "monitor_kwargs",
        "policy_kwargs",
    }  # fmt: skip
    assert set(zoo) <= known, sorted(set(zoo) - known)


def test_zoo_module_serves_the_yaml() -> None:
    """``-conf tractor_gym.configs.zoo.ppo`` (rl-zoo3 imports it and reads ``hyperparams``)."""
    spec = importlib.util.spec_from_file_location("zoo_ppo", ZOO_YML.with_name("ppo.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.hyperparams == yaml.safe_load(ZOO_YML.read_text())


def test_zoo_env_kwargs_make_an_env_any_seed_resets() -> None:
    """rl-zoo3 seeds every env (a random seed without --seed): the train split takes any seed."""
    import gymnasium as gym

    import tractor_gym  # noqa: F401

    env = gym.make(ENV_ID, **zoo_hp()["env_kwargs"])
    for seed in (0, 123, 2**31 - 1):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
    for _ in range(5):
        obs, reward, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and np.isfinite(reward)
    env.close()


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
    """The README's route with 4,096 steps (one rollout of 4 x 1024) and one evaluation."""
    from stable_baselines3 import PPO

    common = ["--algo", "ppo", "--env", ENV_ID, "--gym-packages", "tractor_gym", "-f", "logs"]
    run(
        ["-m", "rl_zoo3.train", *common, "-conf", str(ZOO_YML), "--seed", "0", "-n", "4096",
         "--eval-freq", "4096", "--eval-episodes", "2", "--num-threads", "1"],
        tmp_path,
    )  # fmt: skip
    exp = tmp_path / "logs" / "ppo" / f"{ENV_ID}_1"
    model = PPO.load(str(exp / f"{ENV_ID}.zip"), device="cpu")
    assert model.num_timesteps == 4096
    assert model.n_steps == 1024 and model.n_envs == 4 and model.gamma == 0.995
    assert (exp / ENV_ID / "vecnormalize.pkl").is_file()
    ev = np.load(exp / "evaluations.npz")
    assert ev["timesteps"].tolist() == [4096] and ev["results"].shape == (1, 2)
    assert "successes" in ev.files  # is_success reaches rl-zoo3's EvalCallback

    out = run(
        ["-m", "rl_zoo3.enjoy", *common, "--no-render", "--deterministic", "-n", "1500",
         "--num-threads", "1"],
        tmp_path,
    ).stdout  # fmt: skip
    assert f"Loading logs/ppo/{ENV_ID}_1/{ENV_ID}.zip" in out
    assert re.search(r"^Episode Reward: -?[\d.]+$", out, re.M), out[-2000:]
    m = re.search(r"^Success rate: ([\d.]+)%$", out, re.M)
    assert m and 0.0 <= float(m.group(1)) <= 100.0
