"""PPO training runs: learn, save/load, resume, shipped models (fast); learning quality (slow)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from baselines.agents.base import Agent
from baselines.training.config import parse_seeds
from baselines.training.train_ppo import main, train

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(  # the learned rows' shipped seeds (baselines.agents.LEARNED_ROWS)
    p for row in ("ppo", "ppo-mpc-residual") for p in (ROOT / "models" / row / "TractorAvoid-v0").glob("seed*/agent.json")
)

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
    """The run's model and a val env as it trained (its env config, seen through its
    interface: the default recipe's residual on adaptive-pp and history)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.training.callbacks import make_env

    hp = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]
    cfg = {**hp["env_config"], "split": "val"}
    venv = make_env("TractorAvoid-v0", 1, 0, cfg, "dummy", interface=hp.get("interface"))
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


def test_evaluations_record_detour_rmse_and_survive_resume(tmp_path: Path) -> None:
    """evaluations.npz holds the ranking metric of every evaluation episode, and a resumed run
    appends to the evaluations made before instead of replacing them."""
    ev = {"split": "val", "freq": 256, "n_episodes": 1}
    run = tiny_run(tmp_path / "run", timesteps=256, eval=ev)
    with np.load(run / "evaluations.npz") as f:
        assert list(f["timesteps"]) == [256]
        first = f["detour_lateral_rmse_cm"].copy()
    assert first.shape == (1, 1) and np.isfinite(first).all() and first[0, 0] > 0
    assert main(["--resume", str(run), "--timesteps", "512", "--no-progress"]) == 0
    with np.load(run / "evaluations.npz") as f:
        assert list(f["timesteps"]) == [256, 512]
        assert f["detour_lateral_rmse_cm"].shape == (2, 1)
        assert f["detour_lateral_rmse_cm"][0, 0] == first[0, 0]
        assert f["results"].shape == (2, 1)


def drive(agent, scenario: str = "paper") -> dict:
    """One episode of a shipped scenario with the agent's env overrides; its metrics."""
    import gymnasium as gym

    from baselines.agents.base import agent_info

    env = gym.make("tractor_gym:TractorAvoid-v0", config=dict(agent.env_config))
    obs, info = env.reset(seed=0, options={"scenario": scenario})
    info = agent_info(info, agent, env)
    agent.reset(info)
    while True:
        obs, _r, terminated, truncated, step_info = env.step(agent.act(obs, info))
        info = agent_info(step_info, agent)
        if terminated or truncated:
            return step_info["episode_metrics"]


@pytest.mark.skipif(not SHIPPED, reason="no shipped learned models in models/*/TractorAvoid-v0")
@pytest.mark.parametrize("model_zip", SHIPPED, ids=lambda p: f"{p.parents[2].name}-{p.parent.name}")
def test_shipped_model_completes_paper(model_zip: Path) -> None:
    """Every shipped seed (through the interface it was trained with) drives the paper scenario
    under the default field conditions to a success: no contact, at least 0.95 x nominal."""
    from baselines.agents.learned import LearnedAgent
    from baselines.agents.registry import make_agent

    agent = make_agent(f"sb3:{model_zip.parent}")
    assert isinstance(agent, LearnedAgent)
    m = drive(agent)
    assert m["collisions"] == 0
    assert m["termination"] == "success"
    assert m["mean_speed_mps"] / m["nominal_speed_mps"] >= 0.95
    assert m["lateral_rmse_cm"] < 10.0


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
    """Learning quality of the shipped `ppo` recipe (configs/ppo-adaptive.yaml, a learned
    correction of adaptive-pp's look-ahead and speed): 60k steps beat a uniformly random
    (L_d, v) policy on val in the same action ranges (fewer failures, lower lateral RMSE) and do
    not fall below the tracker they start from (adaptive-pp): no more failures, detour-window
    RMSE at most 5 % above it."""
    from baselines.agents.registry import make_agent
    from baselines.evaluation.workers import evaluate

    run = train(
        seed=0,
        out=tmp_path / "run",
        timesteps=60_000,
        progress_bar=False,
        config_path=Path(__file__).resolve().parents[1] / "configs" / "ppo-adaptive.yaml",
        overrides={"eval": {"split": "val", "freq": 60_000, "n_episodes": 5}},
        argv=["--slow-test"],
    )
    ppo_agent = make_agent(f"sb3:{run}")
    assert ppo_agent.env_config["action_type"] == "pursuit"
    rnd = RandomPursuitAgent()
    rnd.env_config = dict(ppo_agent.env_config)  # same action ranges
    base = make_agent("adaptive-pp")
    base.env_config = dict(ppo_agent.env_config)
    ppo = evaluate(ppo_agent, split="val", episodes=20, progress=False)
    rand = evaluate(rnd, split="val", episodes=20, progress=False)
    start = evaluate(base, split="val", episodes=20, progress=False)

    def fails(recs):
        return sum(r["metrics"]["termination"] != "success" for r in recs)

    def rmse(recs, key="lateral_rmse_cm"):
        return float(np.mean([r["metrics"][key] for r in recs]))

    assert fails(ppo) <= fails(rand)
    assert rmse(ppo) < rmse(rand)
    assert fails(ppo) <= fails(start)
    key = "detour_lateral_rmse_cm"
    assert rmse(ppo, key) <= 1.05 * rmse(start, key)


# ------------------------------------------------------------ the learned agents' interface
def _field_env(action_type: str = "pursuit", extra: dict | None = None):
    import gymnasium as gym

    cfg = {"split": "val", "action_type": action_type, **(extra or {})}
    return gym.make("tractor_gym:TractorAvoid-v0", config=cfg)


def test_interface_spec_rejects_bad_input() -> None:
    from baselines.agents.interface import InterfaceSpec

    with pytest.raises(ValueError, match=r"histroy.*did you mean.*history"):
        InterfaceSpec.from_config({"histroy": 4})
    with pytest.raises(ValueError, match="residual 'mcp'"):
        InterfaceSpec.from_config({"residual": "mcp"})
    with pytest.raises(ValueError, match="repeat"):
        InterfaceSpec.from_config({"repeat": 0})
    assert InterfaceSpec.from_config(None).trivial
    assert not InterfaceSpec.from_config({"history": 2}).trivial


def test_history_appends_previous_observations() -> None:
    from baselines.agents.interface import HISTORY_FIELDS, InterfaceWrapper
    from tractor_gym.envs.observation import OBSERVATION_FIELDS

    env = InterfaceWrapper(_field_env(), {"history": 3})
    n = len(OBSERVATION_FIELDS)
    idx = [OBSERVATION_FIELDS.index(f) for f in HISTORY_FIELDS]
    assert env.observation_space.shape == (n + 3 * len(idx),)
    obs, _ = env.reset(seed=2, options={"index": 2})
    raw = [obs[:n]] * 3  # before any step the history repeats the reset observation
    rng = np.random.default_rng(0)
    for _ in range(6):
        assert env.observation_space.contains(obs)
        hist = obs[n:].reshape(3, len(idx))
        for k in range(3):
            assert np.array_equal(hist[k], raw[-3 + k][idx])
        raw.append(obs[:n])
        obs, *_ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))


def test_residual_of_zero_drives_exactly_like_mpc() -> None:
    """The residual interface with a zero action is the base agent: the same env actions and
    observations step by step as `mpc` driving through the evaluator's info path."""
    from baselines.agents.base import agent_info
    from baselines.agents.interface import InterfaceWrapper
    from baselines.agents.model_based import make_model_based

    wrapped = InterfaceWrapper(_field_env("steering"), {"residual": "mpc", "history": 1})
    assert wrapped.action_space.shape == (1,)
    plain = _field_env("steering")
    mpc = make_model_based("mpc")
    o1, _ = wrapped.reset(seed=5, options={"index": 5})
    o2, info = plain.reset(seed=5, options={"index": 5})
    mpc.reset(agent_info(info, mpc, plain))
    a_info = agent_info(info, mpc, plain)
    for _ in range(60):
        a = mpc.act(o2, a_info)
        assert o1[-1] == pytest.approx(float(a[0]))  # the base command is observed
        o1, r1, t1, _, _ = wrapped.step(np.zeros(1, np.float32))
        o2, r2, t2, _, info = plain.step(a)
        a_info = agent_info(info, mpc)
        assert np.array_equal(o1[: len(o2)], o2)
        assert r1 == r2
        if t1 or t2:
            break


def test_residual_of_zero_on_adaptive_pp_drives_exactly_like_it() -> None:
    """A pursuit residual (two components: look-ahead and speed) with a zero action is the
    tuned `adaptive-pp`: the same env actions step by step, and its action is observed."""
    from baselines.agents.base import agent_info
    from baselines.agents.interface import InterfaceWrapper
    from baselines.agents.registry import make_agent

    cfg = {"action": {"lookahead_wheelbases": [0.3, 1.5], "speed_nominal_ratio": [0.95, 1.05]}}
    wrapped = InterfaceWrapper(_field_env("pursuit", cfg), {"residual": "adaptive-pp"})
    assert wrapped.action_space.shape == (2,)
    plain = _field_env("pursuit", cfg)
    base = make_agent("adaptive-pp")
    o1, _ = wrapped.reset(seed=3, options={"index": 3})
    o2, info = plain.reset(seed=3, options={"index": 3})
    a_info = agent_info(info, base, plain)
    base.reset(a_info)
    for _ in range(60):
        a = base.act(o2, a_info)
        assert np.array_equal(o1[-2:], a)
        o1, r1, t1, _, _ = wrapped.step(np.zeros(2, np.float32))
        o2, r2, t2, _, info = plain.step(a)
        a_info = agent_info(info, base)
        assert np.array_equal(o1[: len(o2)], o2)
        assert r1 == r2
        if t1 or t2:
            break
    # a non-zero residual moves the look-ahead by residual_scale x a in normalised units
    it = wrapped.iface
    before = it._base_action.copy()
    moved = it.env_action(np.array([1.0, 0.0], np.float32))
    assert moved[0] == pytest.approx(min(before[0] + it.spec.residual_scale, 1.0))
    assert moved[1] == pytest.approx(before[1])


def test_detour_weight_costs_the_square_of_the_detour_rmse() -> None:
    """Summed over an episode, the detour term is w (detour RMSE / 2 cm)^2 (to the step
    discretisation), and it changes only the reward, never the observation."""
    from baselines.agents.interface import InterfaceWrapper

    class Counting(InterfaceWrapper):
        total = 0.0

        def detour_cost(self, info):
            c = super().detour_cost(info)
            self.total += c
            return c

    env = Counting(_field_env("pursuit"), {"residual": "adaptive-pp", "detour_weight": 2.0})
    plain = InterfaceWrapper(_field_env("pursuit"), {"residual": "adaptive-pp"})
    o1, _ = env.reset(seed=0, options={"index": 0})
    o2, _ = plain.reset(seed=0, options={"index": 0})
    while True:
        o1, r1, t1, tr1, _ = env.step(np.zeros(2, np.float32))
        o2, r2, t2, tr2, _ = plain.step(np.zeros(2, np.float32))
        assert np.array_equal(o1, o2) and r1 <= r2 and (t1, tr1) == (t2, tr2)
        if t1 or tr1:
            break
    rmse_cm = env.unwrapped.episode_metrics()["detour_lateral_rmse_cm"]
    assert rmse_cm > 1.0
    assert env.total == pytest.approx(2.0 * (rmse_cm / 2.0) ** 2, rel=0.01)


def test_oscillation_penalty_costs_only_rate_reversals() -> None:
    from baselines.agents.interface import Interface, InterfaceSpec
    from tractor_gym.envs.observation import OBSERVATION_FIELDS

    it = Interface(InterfaceSpec(oscillation_penalty=2.0), OBSERVATION_FIELDS)
    k = OBSERVATION_FIELDS.index("steer_cmd")
    obs = np.zeros(len(OBSERVATION_FIELDS), np.float32)
    it.reset(obs, {})
    pens = []
    for cmd in (0.1, 0.2, 0.3, 0.1, 0.3):  # steady rise, then two reversals
        obs = obs.copy()
        obs[k] = cmd
        pens.append(it.penalty(obs))
    assert pens[:3] == [0.0, 0.0, 0.0]
    assert pens[3] == pytest.approx(2.0 * 0.1 * 0.2, rel=1e-5)
    assert pens[4] == pytest.approx(2.0 * 0.2 * 0.2, rel=1e-5)


def test_learned_agent_replays_the_training_interface(tmp_path: Path) -> None:
    """A run trained through an interface (history, lower decision rate) acts in the evaluator
    exactly as its policy does through the training wrapper."""
    from baselines.agents import sb3_io
    from baselines.agents.base import strip_info
    from baselines.agents.interface import InterfaceWrapper
    from baselines.agents.learned import LearnedAgent

    spec = {"history": 2, "repeat": 2, "smoothing": 0.5}
    run = tiny_run(tmp_path / "run", interface=spec)
    agent = LearnedAgent(run)
    pol = sb3_io.load_safe(run)
    env = InterfaceWrapper(_field_env(), spec)
    plain = _field_env()
    obs, _ = env.reset(seed=1, options={"index": 1})
    o2, info = plain.reset(seed=1, options={"index": 1})
    agent.reset(strip_info(info))
    for _ in range(15):  # one policy step = 2 control steps
        u = pol.predict(obs)
        obs, _r, done, trunc, _ = env.step(u)
        for _k in range(2):
            o2, _r2, _d2, _t2, info = plain.step(agent.act(o2, strip_info(info)))
        assert np.array_equal(obs[: len(o2)], o2)
        if done or trunc:
            break


def test_convert_checks_an_interface_run_and_sb3_dir_loads_it(tmp_path: Path) -> None:
    """The safe-format check of a residual run rolls out through its interface (the policy's
    observation is longer than the env's); `sb3:DIR` builds the LearnedAgent for it."""
    from baselines.agents import sb3_io
    from baselines.agents.learned import LearnedAgent
    from baselines.agents.registry import make_agent

    run = tiny_run(tmp_path / "run", interface={"history": 2, "residual": "adaptive-pp"})
    res = sb3_io.convert_legacy(run, check_out=run / "safe_load_check.npz", n_check=40)
    assert res["n_observations"] == 40 and res["n_actions_differing"] == 0
    n_env = _field_env().observation_space.shape[0]
    with np.load(run / "safe_load_check.npz") as f:  # env obs + 2 x 6 history + 2 base action
        assert f["obs"].shape[1] == n_env + 2 * 6 + 2 and f["actions"].shape == (40, 2)
    agent = make_agent(f"sb3:{run}")
    assert isinstance(agent, LearnedAgent) and agent.env_config["action_type"] == "pursuit"
    # the run recorded its base's parameters, and the agent rebuilds the base from them
    rec = yaml.safe_load((run / "config.yaml").read_text())["hyperparams"]["interface"]
    assert rec["residual_params"] == make_agent("adaptive-pp").params()
    assert agent.spec.residual_params == rec["residual_params"]


def test_residual_base_is_rebuilt_from_recorded_parameters() -> None:
    """A retuned configs/agents/*.yaml must not change what a trained residual corrects."""
    from baselines.agents.interface import Interface, InterfaceSpec, residual_base
    from tractor_gym.envs.observation import OBSERVATION_FIELDS

    assert residual_base("adaptive-pp", {"t_la_s": 3.0, "l_min_wb": 0.5}).t_la_s == 3.0
    assert residual_base("mpc", {"r_du": 123.0}).params()["r_du"] == 123.0
    spec = InterfaceSpec.from_config({"residual": "adaptive-pp", "residual_params": {"t_la_s": 2.5}})
    assert Interface(spec, OBSERVATION_FIELDS).base.t_la_s == 2.5
    with pytest.raises(ValueError, match=r"residual_params needs interface\.residual"):
        InterfaceSpec(residual_params={"t_la_s": 1.0})


def test_from_run_reproduces_the_policy(tmp_path: Path) -> None:
    """`--from-run DIR/config.yaml` trains the same policy again (CPU, same seed)."""
    from baselines.agents import sb3_io

    run = tiny_run(tmp_path / "a", interface={"history": 1}, policy_kwargs={"log_std_init": -2.0})
    assert main(["--from-run", str(run / "config.yaml"), "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 0
    p1 = np.load(run / sb3_io.POLICY_NPZ)
    p2 = np.load(tmp_path / "b" / sb3_io.POLICY_NPZ)
    assert sorted(p1.files) == sorted(p2.files)
    for k in p1.files:
        assert np.array_equal(p1[k], p2[k]), k


def test_curriculum_and_off_policy_algorithms(tmp_path: Path) -> None:
    from baselines.training.config import curriculum_stages

    stages = curriculum_stages(
        {"curriculum": [{"until": 100, "env_config": {"realism": "ideal"}}]}, {"split": "train"}, 300
    )
    assert stages == [(100, {"split": "train", "realism": "ideal"}), (300, {"split": "train"})]
    with pytest.raises(ValueError, match="until must increase"):
        curriculum_stages({"curriculum": [{"until": 5}, {"until": 5}]}, {}, 10)
    run = tiny_run(
        tmp_path / "c",
        curriculum=[{"until": 128, "env_config": {"realism": "ideal"}}],
    )
    assert json.loads((run / "train_stats.json").read_text())["timesteps"] == 256
    assert (run / "monitor" / "from128").is_dir()  # the second stage's episodes
    sac = train(  # on the plain env (the first release's recipe): init_action through SAC's squash
        seed=1,
        out=tmp_path / "sac",
        timesteps=200,
        n_envs=1,
        config_path=ROOT / "configs" / "ppo-realistic.yaml",
        overrides={"algo": "sac", "learning_starts": 100, "batch_size": 32, "eval": None,
                   "checkpoint_freq": 0, "init_action": {"lookahead_wb": 0.4, "speed_ratio": 0.85}},
        progress_bar=False,
        argv=["--test"],
    )
    from baselines.agents.learned import LearnedAgent

    agent = LearnedAgent(sac)
    assert agent.algo == "SAC"
    m = drive(agent)
    assert m["steps"] > 0
