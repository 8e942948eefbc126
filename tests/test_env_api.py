"""TractorAvoid-v0: Gymnasium contract, determinism, pickling, vector envs, rendering, config."""

from __future__ import annotations

import multiprocessing
import os
import pickle
import warnings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from tractor_gym.envs.rewards import REWARD_TERMS, TERMINATIONS
from tractor_gym.envs.tractor_avoid import ActionMapper, TractorAvoidEnv

PAPER = {"scenario": "paper"}


def _same(a, b) -> bool:
    """Deep equality of observations/infos (arrays exactly)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if isinstance(a, float) and a != a:
        return b != b
    return bool(a == b)


@pytest.mark.parametrize("action_type", ["pursuit", "steering"])
def test_check_env_zero_warnings(action_type):
    env = gym.make("TractorAvoid-v0", config={"action_type": action_type})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    bad = [
        str(w.message)
        for w in caught
        if "gymnasium" in (w.filename + str(w.category))
        or "gym" in str(w.message).lower()
        or issubclass(w.category, UserWarning)
    ]
    assert bad == [], bad
    env.close()


def test_spaces_are_fixed_and_identical_across_vehicles():
    a = TractorAvoidEnv()
    b = TractorAvoidEnv(config={"vehicle": "mobile-platform"})
    assert a.observation_space == b.observation_space
    assert a.action_space == b.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    assert np.all(np.isfinite(a.observation_space.low))
    assert np.all(np.isfinite(a.observation_space.high))
    assert a.observation_space.shape == (29,)


def _rollout(env, seed, actions, options=None):
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, info["scenario_id"])]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append((obs, r, te, tr, info))
        if te or tr:
            break
    return out


def test_same_seed_same_actions_identical_episode():
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (800, 2)).astype(np.float32)
    cfg = {"record_trajectory": True}
    r1 = _rollout(TractorAvoidEnv(config=cfg), 7, actions, PAPER)
    r2 = _rollout(TractorAvoidEnv(config=cfg), 7, actions, PAPER)
    assert len(r1) == len(r2) > 10
    for x, y in zip(r1, r2, strict=True):
        assert _same(x, y)
    # a generated training scenario too
    r3 = _rollout(TractorAvoidEnv(), 11, actions[:200])
    r4 = _rollout(TractorAvoidEnv(), 11, actions[:200])
    for x, y in zip(r3, r4, strict=True):
        assert _same(x, y)


def test_pickle_mid_episode_continues_identically():
    env = TractorAvoidEnv()
    env.reset(seed=3, options=PAPER)
    rng = np.random.default_rng(1)
    for _ in range(250):  # into the detour, near the obstacle
        env.step(rng.uniform(-1, 1, 2).astype(np.float32))
    clone = pickle.loads(pickle.dumps(env))
    actions = rng.uniform(-1, 1, (150, 2)).astype(np.float32)
    for a in actions:
        x = env.step(a)
        y = clone.step(a)
        assert _same(x, y)
        if x[2] or x[3]:
            break


def _child_make(q):
    import gymnasium as gym

    env = gym.make("tractor_gym:TractorAvoid-v0")
    obs, _ = env.reset(seed=0)
    q.put(obs.shape)


def test_make_in_spawn_child():
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_child_make, args=(q,))
    p.start()
    shape = q.get(timeout=120)
    p.join(60)
    assert shape == (29,)
    assert p.exitcode == 0


def _make_env():
    return gym.make("tractor_gym:TractorAvoid-v0")


def test_vector_envs_smoke():
    sync = gym.vector.SyncVectorEnv([_make_env, _make_env])
    obs, _ = sync.reset(seed=0)
    assert obs.shape == (2, 29)
    for _ in range(5):
        obs, r, _, _, _ = sync.step(sync.action_space.sample())
    assert np.all(np.isfinite(r))
    sync.close()
    asyn = gym.vector.AsyncVectorEnv([_make_env, _make_env], context="spawn")
    obs, _ = asyn.reset(seed=0)
    obs, r, _te, _tr, _info = asyn.step(asyn.action_space.sample())
    assert obs.shape == (2, 29) and np.all(np.isfinite(r))
    asyn.close()


def test_sb3_make_vec_env_smoke():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env

    venv = make_vec_env("tractor_gym:TractorAvoid-v0", n_envs=2, seed=0)
    obs = venv.reset()
    assert obs.shape == (2, 29)
    for _ in range(5):
        obs, _r, _done, _info = venv.step(np.stack([venv.action_space.sample()] * 2))
    venv.close()
    assert sb3 is not None


def test_render_modes():
    env = gym.make("TractorAvoid-v0", render_mode="rgb_array")
    env.reset(seed=0, options=PAPER)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # something was drawn
    env.close()
    human = gym.make("TractorAvoid-v0", render_mode="human")
    human.reset(seed=0, options=PAPER)
    human.step(human.action_space.sample())
    assert human.render() is None
    human.close()


def test_record_video_writes_a_file(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    folder = tmp_path / "videos"
    env = RecordVideo(
        gym.make("TractorAvoid-v0", render_mode="rgb_array"),
        str(folder),
        episode_trigger=lambda i: True,
        disable_logger=True,
    )
    env.reset(seed=0, options=PAPER)
    for _ in range(20):
        env.step(env.action_space.sample())
    try:
        env.close()
    except Exception as exc:  # pragma: no cover - moviepy/ffmpeg trouble
        pytest.skip(f"moviepy failed: {exc}")
    files = list(folder.glob("*.mp4"))
    assert files and files[0].stat().st_size > 0


# ------------------------------------------------------------------------------------ config
def test_unknown_config_key_suggests_nearest():
    with pytest.raises(ValueError, match="did you mean 'physics_hz'"):
        TractorAvoidEnv(config={"physic_hz": 100})
    with pytest.raises(ValueError, match="did you mean 'progress'"):
        TractorAvoidEnv(config={"reward": {"progres": 1.0}})
    with pytest.raises(ValueError, match="control_hz"):
        TractorAvoidEnv(config={"physics_hz": 100, "control_hz": 7})
    with pytest.raises(ValueError, match="time_limit_factor"):
        TractorAvoidEnv(config={"time_limit_factor": -1})
    env = TractorAvoidEnv(config={"planner": {"knot_spacing": 1.0}})
    with pytest.raises(ValueError, match="knot_spacing_m"):
        env.reset(seed=0, options=PAPER)


def test_reset_config_changing_spaces_rejected_other_changes_apply():
    env = TractorAvoidEnv()
    env.reset(seed=0, options=PAPER)
    with pytest.raises(ValueError, match="action_type"):
        env.reset(options={"config": {"action_type": "steering"}})
    with pytest.raises(ValueError, match="observation"):
        env.reset(options={"config": {"observation": {"n_obstacles": 2}}})
    _, info = env.reset(options={"config": {"realism": "ideal"}, **PAPER})
    assert env.config["realism"] == "ideal"
    assert info["scenario_id"] == "user/paper"


def test_non_finite_action_raises_and_out_of_range_is_clipped_and_counted():
    env = TractorAvoidEnv()
    env.reset(seed=0, options=PAPER)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, dtype=np.float32))
    _, _, _, _, info = env.step(np.array([3.0, -0.5], dtype=np.float32))
    assert bool(info["action_clipped"]) is True
    assert info["lookahead_m"] == pytest.approx(env.action_mapper.first_high)
    _, _, _, _, info = env.step(np.array([0.0, 0.0], dtype=np.float32))
    assert bool(info["action_clipped"]) is False
    env.step(np.array([0.0, -7.0], dtype=np.float32))
    assert env.recorder.actions_clipped == 2


def test_action_mapper_round_trip_and_ranges():
    from tractor_gym.vehicle import load_vehicle

    params, _ = load_vehicle("df2204")
    am = ActionMapper.from_vehicle(params, 1.0)
    assert am.ranges["lookahead_m"] == pytest.approx((0.2 * 3.042, 4.0 * 3.042))
    assert am.ranges["speed_mps"] == pytest.approx((0.3, 2.0))
    a = am.to_action(6.0, 1.2)
    la, v = am.to_physical(a)
    assert la == pytest.approx(6.0, abs=1e-5) and v == pytest.approx(1.2, abs=1e-6)
    st = ActionMapper.from_vehicle(params, 1.0, "steering")
    assert st.to_physical([1.0, -1.0]) == pytest.approx((params.max_steer_rad, 0.3))
    assert pickle.loads(pickle.dumps(am)) == am
    env = TractorAvoidEnv()
    _, info = env.reset(seed=0, options=PAPER)
    assert env.action_mapper == am
    assert env.rich_info()["action_ranges"] == am.ranges
    assert np.array_equal(info["action_physical_low"], [am.first_low, am.speed_low_mps])
    assert np.array_equal(info["action_physical_high"], [am.first_high, am.speed_high_mps])
    assert info["action_type"] == "pursuit"


def test_reset_info_and_step_info_keys():
    env = TractorAvoidEnv(config={"record_trajectory": True})
    _, info = env.reset(seed=0, options=PAPER)
    for key in (
        "scenario_id",
        "split",
        "index",
        "strata_placement",
        "reference_kind",
        "n_detour_windows",
        "plan_status",
        "vehicle",
        "wheelbase_m",
        "max_steer_rad",
        "nominal_speed_mps",
        "action_physical_low",
        "sensed_pose",
        "time_limit_s",
    ):
        assert key in info, key
    # user scenario: the generated-only values hold their sentinels
    assert info["split"] == "" and info["index"] == -1 and info["strata_placement"] == ""
    rich = env.rich_info()
    assert set(rich["reference"]) == {"x", "y", "heading", "curvature", "s"}
    assert rich["scenario"] is env.scenario and rich["reference"] is env.reference
    assert rich["detour_windows"] == env.detour_windows and len(env.detour_windows) == 1
    assert info["n_detour_windows"] == 1 and rich["strata"] == {}
    assert info["plan_status"] == "ok" and info["vehicle"] == "df2204"
    a = env.action_mapper.to_action(1.0 * env.params.wheelbase_m, 1.0)
    while True:
        _obs, r, te, tr, info = env.step(a)
        for key in (
            "true_pose",
            "true_lateral_error",
            "true_heading_error",
            "sensed_pose",
            "speed_mps",
            "steer_rad",
            "lookahead_point",
            "progress",
            "min_clearance_m",
            "collision",
            "cost",
            "is_success",
            "reward_progress",
            "action_clipped",
        ):
            assert key in info, key
        assert sum(info[f"reward_{k}"] for k in REWARD_TERMS) == pytest.approx(r)
        if te or tr:
            break
    m = info["episode_metrics"]
    assert m["termination"] == "success" and m["success"] and m["reached_end"]
    for key in (
        "lateral_mean_cm",
        "lateral_rmse_cm",
        "lateral_max_cm",
        "lateral_p95_cm",
        "detour_lateral_mean_cm",
        "detour_lateral_rmse_cm",
        "detour_lateral_max_cm",
        "detour_lateral_p95_cm",
        "heading_rms_rad",
        "heading_max_rad",
        "collisions",
        "duration_s",
        "mean_speed_mps",
        "nominal_speed_mps",
        "min_clearance_m",
        "path_length_m",
        "extra_distance_m",
        "steering_effort_rps",
        "steer_min_rad",
        "steer_max_rad",
        "actions_clipped",
    ):
        assert key in m, key
    assert m["lateral_rmse_cm"] >= m["lateral_mean_cm"]
    assert m["detour_lateral_max_cm"] <= m["lateral_max_cm"]
    traj = m["trajectory"]
    assert len(traj["t"]) == m["steps"] + 1 == len(traj["lateral_error"])
    assert np.max(np.abs(traj["lateral_error"])) * 100 == pytest.approx(m["lateral_max_cm"])


def test_env_time_limit_truncates_with_metrics():
    env = TractorAvoidEnv(config={"time_limit_factor": 1.05})
    env.reset(seed=0, options=PAPER)
    slow = env.action_mapper.to_action(2.0 * env.params.wheelbase_m, 0.5)
    while True:
        _, _, te, tr, info = env.step(slow)
        if te or tr:
            break
    assert tr and not te
    assert info["episode_metrics"]["termination"] == "time_limit"
    assert TERMINATIONS[int(info["termination_code"])] == "time_limit"
    assert not info["episode_metrics"]["success"]


def test_registration_has_no_external_time_limit():
    spec = gym.spec("TractorAvoid-v0")
    assert spec.max_episode_steps is None
    env = gym.make("TractorAvoid-v0")
    assert "TimeLimit" not in str(env)


def test_a_failed_step_leaves_the_recorder_as_it_was(monkeypatch):
    """The recorder's series row and clip count are committed only after the compiled step
    returns: a step that raises leaves the episode's series and metrics unchanged."""
    env = TractorAvoidEnv({"split": "test"})
    env.reset(seed=0, options={"index": 0})
    for _ in range(3):
        env.step(np.array([2.0, 0.5], dtype=np.float32))  # clipped
    before = env.episode_metrics()
    rows = env.recorder.column(0).size

    def boom(*args, **kwargs):
        raise RuntimeError("step failed")

    monkeypatch.setattr(env.sim, "env_step", boom)
    with pytest.raises(RuntimeError, match="step failed"):
        env.step(np.array([2.0, 0.5], dtype=np.float32))
    assert env.recorder.column(0).size == rows == 4
    after = env.episode_metrics()
    assert after["actions_clipped"] == before["actions_clipped"] == 3
    assert after["steps"] == before["steps"] == 3
