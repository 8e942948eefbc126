"""PPO training runs: learn, save/load, resume, shipped models (fast); learning quality (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from baselines.agents import Agent
from baselines.train_ppo import main, parse_seeds, train

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "models" / "ppo" / "TractorAvoid-v0").glob("seed*/agent.json"))

TINY = {
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 2,
    "eval": None,
    "checkpoint_freq": 128,
}


def tiny_run(out: Path, timesteps: int = 256, **over) -> Path:
    hp = dict(TINY, **over)
    return train(
        seed=3,
        out=out,
        timesteps=timesteps,
        n_envs=2,
        overrides=hp,
        progress_bar=False,
        argv=["--test"],
    )


def load(run: Path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.train_ppo import make_env

    venv = make_env("TractorAvoid-v0", 1, 0, {"split": "val"}, "dummy")
    venv = VecNormalize.load(str(run / "vecnormalize.pkl"), venv)
    venv.training = False
    venv.norm_reward = False
    return PPO.load(str(run / "model.zip"), device="cpu"), venv


def test_parse_seeds() -> None:
    assert parse_seeds("0-2") == [0, 1, 2]
    assert parse_seeds("1,4") == [1, 4]
    with pytest.raises(ValueError, match="--seeds"):
        parse_seeds("a-b")


def test_short_learn_writes_run_directory(tmp_path: Path) -> None:
    run = tiny_run(tmp_path / "run", eval={"split": "val", "freq": 128, "n_episodes": 1})
    for name in (
        "model.zip",
        "vecnormalize.pkl",
        "config.yaml",
        "versions.json",
        "learning_curve.csv",
        "learning_curve.png",
        "evaluations.npz",
        "final_model.zip",
        "final_vecnormalize.pkl",
    ):
        assert (run / name).is_file(), name
    versions = json.loads((run / "versions.json").read_text())
    assert versions["torch"].startswith("2.")
    assert any((run / "checkpoints").glob("ppo_vecnormalize_*_steps.pkl"))


def test_save_load_gives_identical_actions(tmp_path: Path) -> None:
    run = tiny_run(tmp_path / "run")
    m1, v1 = load(run)
    m2, v2 = load(run)
    assert np.array_equal(v1.obs_rms.mean, v2.obs_rms.mean)
    assert np.array_equal(v1.obs_rms.var, v2.obs_rms.var)
    obs1, obs2 = v1.reset(), v2.reset()
    for _ in range(20):
        a1, _ = m1.predict(obs1, deterministic=True)
        a2, _ = m2.predict(obs2, deterministic=True)
        assert np.array_equal(a1, a2)
        obs1, *_ = v1.step(a1)
        obs2, *_ = v2.step(a2)
        assert np.array_equal(obs1, obs2)


def test_resume_continues_timestep_count(tmp_path: Path) -> None:
    from stable_baselines3 import PPO

    run = tiny_run(tmp_path / "run", timesteps=256)
    assert PPO.load(str(run / "final_model.zip")).num_timesteps == 256
    assert main(["--resume", str(run), "--timesteps", "512", "--no-progress"]) == 0
    assert PPO.load(str(run / "final_model.zip")).num_timesteps == 512


def drive(agent, scenario: str = "paper") -> dict:
    """One episode of a shipped scenario with the agent's env overrides; its metrics."""
    import gymnasium as gym

    from baselines.evaluate import strip_info

    env = gym.make("tractor_gym:TractorAvoid-v0", config=dict(agent.env_config))
    obs, info = env.reset(seed=0, options={"scenario": scenario})
    agent.reset(strip_info(info))
    while True:
        obs, _r, terminated, truncated, info = env.step(agent.act(obs, strip_info(info)))
        if terminated or truncated:
            return info["episode_metrics"]


@pytest.mark.skipif(not SHIPPED, reason="no shipped PPO models in models/ppo/TractorAvoid-v0")
@pytest.mark.parametrize("model_zip", SHIPPED, ids=lambda p: p.parent.name)
def test_shipped_model_completes_paper(model_zip: Path) -> None:
    from baselines.agents import make_agent

    m = drive(make_agent(f"sb3:{model_zip.parent}"))
    assert m["collisions"] == 0
    assert m["reached_end"] and m["termination"] in ("success", "end_failed")
    # The shipped seeds were trained for the old 0.8 x nominal rule and drive at ~0.85 x: the end
    # is reached, but the env's 0.95 rule (revision 2) does not count it a success.
    assert 0.8 <= m["mean_speed_mps"] / m["nominal_speed_mps"] < 0.95
    assert m["lateral_rmse_cm"] < 15.0


class RandomPursuitAgent(Agent):
    """Uniformly random (look-ahead, speed) at every control step (seeded per episode)."""

    name = "random-pursuit"
    version = "1"
    member = ""
    uses_map = False

    def __init__(self) -> None:
        self.env_config: dict = {"action_type": "pursuit"}

    def reset(self, info: dict) -> None:
        self.rng = np.random.default_rng(int(info.get("index", 0)))

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, 2).astype(np.float32)

    def params(self) -> dict:
        return {}


@pytest.mark.slow
def test_brief_training_beats_random_policy(tmp_path: Path) -> None:
    """Learning quality: 100k steps of PPO beat a uniformly random (L_d, v) policy on val, in
    the same action ranges: fewer failures, lower lateral RMSE."""
    from baselines.agents import make_agent
    from baselines.evaluate import evaluate

    run = train(
        seed=0,
        out=tmp_path / "run",
        timesteps=100_000,
        progress_bar=False,
        overrides={"eval": {"split": "val", "freq": 50_000, "n_episodes": 10}},
        argv=["--slow-test"],
    )
    ppo_agent = make_agent(f"sb3:{run}")
    rnd = RandomPursuitAgent()
    rnd.env_config = dict(ppo_agent.env_config)  # same action ranges
    ppo = evaluate(ppo_agent, split="val", episodes=20, progress=False)
    rand = evaluate(rnd, split="val", episodes=20, progress=False)

    def fails(recs):
        return sum(r["metrics"]["termination"] != "success" for r in recs)

    def rmse(recs):
        return float(np.mean([r["metrics"]["lateral_rmse_cm"] for r in recs]))

    assert fails(ppo) <= fails(rand)
    assert rmse(ppo) < rmse(rand)
