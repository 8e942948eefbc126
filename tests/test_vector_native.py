"""The natively batched TractorAvoid-v0 (``gym.make_vec``'s vector_entry_point): the same
episodes as the scalar env, Gymnasium's vector contract (autoreset modes, typed info columns,
wrappers), per-sub-env seeds and scenarios, unseeded sub-envs on distinct scenarios."""

from __future__ import annotations

import math
import pickle
import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import tractor_gym  # noqa: F401  (registers the id)
from tractor_gym.envs.scenarios import ScenarioSource
from tractor_gym.envs.tractor_avoid import STEP_INFO_KEYS, TractorAvoidEnv
from tractor_gym.envs.vector import TractorAvoidVectorEnv

ID = "TractorAvoid-v0"
N = 3
# one plan cache for every env of this module (plans are pure functions of split and index)
_SOURCE = ScenarioSource()


def _vec(num_envs: int, config: dict, **kw) -> TractorAvoidVectorEnv:
    envs = TractorAvoidVectorEnv(num_envs=num_envs, config=config, **kw)
    for env in envs.envs:
        env.scenarios = _SOURCE
    return envs


def _scalar(config: dict) -> TractorAvoidEnv:
    env = TractorAvoidEnv(config=config)
    env.scenarios = _SOURCE
    return env


def _policy(rng: np.random.Generator, base: np.ndarray, noise: float) -> np.ndarray:
    """Actions around ``base`` (out-of-range ones included: they are clipped and counted)."""
    return (base + noise * rng.standard_normal(base.shape)).astype(np.float32)


def _assert_metrics_equal(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, va in a.items():
        vb = b[key]
        if isinstance(va, float) and math.isnan(va):
            assert math.isnan(vb), key
        elif isinstance(va, float):
            assert vb == pytest.approx(va, abs=1e-9, rel=0.0), key
        else:
            assert va == vb, key


@pytest.mark.parametrize("realism", ["field", "realistic", "ideal"])
@pytest.mark.parametrize("action_type", ["pursuit", "steering"])
@settings(
    max_examples=2, deadline=None, derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    phases=[Phase.explicit, Phase.generate],  # no shrinking: an example is whole episodes
)
@given(
    split=st.sampled_from(["val", "test", "train"]),
    seeds=st.lists(st.integers(0, 2**40), min_size=N, max_size=N),
    explicit=st.lists(st.one_of(st.none(), st.integers(0, 5)), min_size=N, max_size=N),
    base=st.tuples(st.floats(-0.6, 0.6), st.floats(-1.0, 1.0)),
    noise=st.sampled_from([0.0, 0.3, 1.0]),
    wide=st.booleans(),
)
def test_every_sub_env_plays_the_scalar_envs_episodes(
    action_type, realism, split, seeds, explicit, base, noise, wide
):
    """For the same split, index, seed and actions every sub-env gives the scalar env's
    observations, rewards, flags, step info and episode metrics (to 1e-9; in fact bit-equal),
    over two whole episodes each (the second from the NEXT_STEP autoreset's unseeded reset)."""
    cfg = {
        "split": split, "realism": realism, "action_type": action_type,
        "time_limit_factor": 1.2, "train_pool_size": 6,
    }
    if wide:  # leave the path without an off_path end: boundary hits and collisions
        cfg["max_lateral_error_m"] = 50.0
    envs = _vec(N, cfg)
    scalars = [_scalar(cfg) for _ in range(N)]
    options = {"index": list(explicit)}
    obs, info = envs.reset(seed=seeds, options=options)
    for k, env in enumerate(scalars):
        opt = {} if explicit[k] is None else {"index": explicit[k]}
        o, i = env.reset(seed=seeds[k], options=opt)
        np.testing.assert_array_equal(obs[k], o)
        assert info["scenario_id"][k] == i["scenario_id"]
    rng = np.random.default_rng(seeds[0])
    base_a = np.array(base, dtype=np.float64)
    episodes = [0] * N
    pending = [False] * N  # NEXT_STEP: sub-env k resets at this step
    ends = set()
    for _ in range(20_000):
        if min(episodes) >= 2:
            break
        actions = _policy(rng, np.tile(base_a, (N, 1)), noise)
        obs, rew, term, trunc, info = envs.step(actions)
        for k, env in enumerate(scalars):
            if pending[k]:
                o, i = env.reset()
                pending[k] = False
                assert info["scenario_id"][k] == i["scenario_id"]
                assert "_t_s" not in info or not info["_t_s"][k]
                assert rew[k] == 0.0 and not (term[k] or trunc[k])
                np.testing.assert_array_equal(obs[k], o)
                continue
            o, r, te, tr, i = env.step(actions[k])
            # bit-equal in fact (the same core), so within the 1e-9
            assert np.array_equal(obs[k], o), (k, obs[k] - o)
            assert rew[k] == r and term[k] == te and trunc[k] == tr
            for key in STEP_INFO_KEYS:
                assert np.array_equal(info[key][k], i[key]), (key, info[key][k], i[key])
            if te or tr:
                assert info["_episode_metrics"][k]
                got = {m: col[k] for m, col in info["episode_metrics"].items()
                       if not m.startswith("_")}
                want = i["episode_metrics"]
                _assert_metrics_equal(
                    {m: v.item() if isinstance(v, np.generic) else v for m, v in got.items()},
                    want,
                )
                ends.add(want["termination"])
                episodes[k] += 1
                pending[k] = True
    assert min(episodes) >= 2
    assert all(info[key].dtype != object for key in STEP_INFO_KEYS if key in info)


def test_equality_covers_collisions_boundary_hits_and_non_terminal_contact():
    """The batched path on the episodes that end in contact: straight into an obstacle
    (collision), steering off the track into the field boundary (boundary), and with
    ``collision_terminal=False`` (contacts counted, the episode goes on)."""
    seen = set()
    for terminal in (True, False):
        cfg = {"split": "val", "action_type": "steering", "realism": "ideal",
               "max_lateral_error_m": 50.0, "collision_terminal": terminal,
               "time_limit_factor": 1.5}
        # sub-env k: val/0 straight (obstacle), val/0 steering left (boundary), val/4 right
        actions = np.array([[0.0, 0.5], [0.15, 0.5], [-0.15, 0.5]], dtype=np.float32)
        envs = _vec(3, cfg)
        scalars = [_scalar(cfg) for _ in range(3)]
        envs.reset(seed=[1, 2, 3], options={"index": [0, 0, 4]})
        for k, idx in enumerate((0, 0, 4)):
            scalars[k].reset(seed=k + 1, options={"index": idx})
        done = [False] * 3
        contacts = [0] * 3
        while not all(done):
            obs, rew, term, trunc, info = envs.step(actions)
            for k in range(3):
                if done[k]:
                    continue
                o, r, te, tr, i = scalars[k].step(actions[k])
                assert np.array_equal(obs[k], o) and rew[k] == r
                assert (term[k], trunc[k]) == (te, tr)
                contacts[k] += int(i["collision"])
                assert info["collision"][k] == i["collision"]
                assert info["collision_boundary"][k] == i["collision_boundary"]
                if te or tr:
                    done[k] = True
                    m = info["episode_metrics"]
                    assert m["termination"][k] == i["episode_metrics"]["termination"]
                    assert m["collisions"][k] == i["episode_metrics"]["collisions"]
                    seen.add((terminal, i["episode_metrics"]["termination"]))
        if not terminal:
            assert max(contacts[:1]) >= 1  # drove through the obstacle and on
    assert (True, "collision") in seen and (True, "boundary") in seen
    assert (False, "boundary") in seen


def test_info_columns_are_typed_and_is_success_sums():
    """Flags are bool columns (np.bool_ scalars would stack as dtype=object, whose mean is a
    logical OR): sums and means over sub-envs count."""
    envs = gym.make_vec(ID, num_envs=4, config={"split": "val", "time_limit_factor": 1.5})
    assert isinstance(envs.unwrapped, TractorAvoidVectorEnv)
    envs.reset(seed=0)
    steady = np.tile(np.array([-0.58, 0.0], np.float32), (4, 1))
    successes = 0
    ended = 0
    for _ in range(3000):
        _, _, term, trunc, info = envs.step(steady)
        for key in ("is_success", "collision", "collision_boundary", "action_clipped"):
            assert info[key].dtype == np.bool_, key
        successes += int(info["is_success"].sum())
        ended += int((term | trunc).sum())
        if ended >= 4:
            break
    assert ended >= 4 and 1 <= successes <= ended
    assert info["t_s"].dtype == np.float64 and info["true_pose"].shape == (4, 3)
    # the sync path (Gymnasium's SyncVectorEnv over scalar envs) types them the same way
    sync = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", config={"split": "val"})
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    sync.reset(seed=0)
    _, _, _, _, info = sync.step(steady[:2])
    assert info["is_success"].dtype == np.bool_ and info["collision"].dtype == np.bool_


def test_unseeded_sub_envs_never_play_the_same_scenario_at_once():
    for split, extra in (("val", {}), ("train", {"train_pool_size": 8})):
        envs = _vec(3, {"split": split, "time_limit_factor": 1.5, **extra})
        envs.reset()
        rng = np.random.default_rng(0)
        played = set()
        for _ in range(1500):
            keys = [e.episode_key for e in envs.envs]
            assert len(set(keys)) == 3, keys
            played.update(keys)
            envs.step(rng.uniform(-1, 1, (3, 2)).astype(np.float32))
        assert len(played) > 3
        if split == "val":  # from val/0, 1, 2 (the scalar rule, skipping what is in play)
            assert {("val", i) for i in range(4)} <= played


def test_numpy_seeds_are_ints_and_bad_seeds_name_the_entry():
    envs = _vec(4, {"split": "test"})
    obs, info = envs.reset(seed=[5, 6, 7, 8])
    for seed in (np.arange(5, 9), [np.int64(5), np.uint32(6), 7, np.int8(8)], np.int64(5),
                 (5, 6, 7, 8)):
        o, i = envs.reset(seed=seed)
        assert np.array_equal(o, obs) and list(i["scenario_id"]) == list(info["scenario_id"])
        assert list(i["scenario_id"]) == ["test/5", "test/6", "test/7", "test/8"]
    _, i = envs.reset(seed=[None, np.int64(50), None, 3])
    assert list(i["scenario_id"])[1::2] == ["test/50", "test/3"]
    for seed, msg in (
        ([1, -2, 3, 4], "reset seed[1] must be an integer >= 0 or None, got -2"),
        (np.array([1.0, 2.0, 3.0, 4.0]), "reset seed[0] must be an integer >= 0 or None, "
         "got np.float64(1.0)"),
        ([1, 2, 3, True], "reset seed[3] must be an integer >= 0 or None, got True"),
        ([1, 2, "3", 4], "reset seed[2] must be an integer >= 0 or None, got '3'"),
        (np.zeros((4, 2), int), "reset seed[0] must be an integer >= 0 or None, got array("),
        (np.arange(3), "reset seed: a list must have num_envs = 4 seeds, got 3"),
        (-1, "reset seed must be an integer >= 0, .* got -1"),
        (2.0, "reset seed must be an integer >= 0, .* got 2.0"),
        ("1234", "reset seed must be an integer >= 0, .* got '1234'"),
    ):
        with pytest.raises(ValueError, match=re.escape(msg) if "*" not in msg else msg):
            envs.reset(seed=seed)


def test_seeds_and_per_sub_env_scenarios_follow_the_scalar_rules():
    envs = _vec(4, {"split": "test"})
    _, info = envs.reset(seed=198)  # sub-env k gets seed 198 + k: seed % 200
    assert list(info["scenario_id"]) == ["test/198", "test/199", "test/0", "test/1"]
    _, info = envs.reset(seed=[5, 6, 7, 8], options={"index": [None, 50, None, 3]})
    assert list(info["scenario_id"]) == ["test/5", "test/50", "test/7", "test/3"]
    _, info = envs.reset(options={"scenario": ["test/9", "paper", "val/2", "test/9"]})
    assert list(info["scenario_id"]) == ["test/9", "user/paper", "val/2", "test/9"]
    with pytest.raises(ValueError, match="num_envs = 4"):
        envs.reset(options={"index": [1, 2]})
    with pytest.raises(ValueError, match="num_envs"):
        envs.reset(seed=[1, 2])
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 2\)"):
        envs.step(np.zeros((3, 2)))
    before = [e.sim.steps for e in envs.envs]
    bad = np.zeros((4, 2), np.float32)
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[2\] must be finite"):
        envs.step(bad)
    assert [e.sim.steps for e in envs.envs] == before  # no sub-env moved
    with pytest.raises(ValueError, match="num_envs must be an integer"):
        TractorAvoidVectorEnv(num_envs=0)


def test_same_step_and_disabled_autoreset():
    cfg = {"split": "val", "action_type": "steering", "realism": "ideal",
           "max_lateral_error_m": 50.0}
    act = np.array([[0.0, 0.5], [0.5, 0.5]], dtype=np.float32)  # collision, boundary
    same = _vec(2, cfg, autoreset_mode="same_step")
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    scalar = _scalar(cfg)
    same.reset(seed=0, options={"index": [0, 4]})
    scalar.reset(seed=0, options={"index": 0})
    while True:
        obs, _, term, trunc, info = same.step(act)
        o, _, te, tr, i = scalar.step(act[0])
        if te or tr:
            break
    assert term[0] and info["_final_obs"][0]
    np.testing.assert_array_equal(info["final_obs"][0], o)
    fin = info["final_info"]
    assert fin["episode_metrics"]["termination"][0] == i["episode_metrics"]["termination"]
    assert fin["is_success"].dtype == np.bool_ and fin["_t_s"][0]
    # the top level holds sub-env 0's reset info (the next scenario, val/1) and its obs
    assert info["scenario_id"][0] == "val/1" and info["_scenario_id"][0]
    assert not info["_t_s"][0]
    np.testing.assert_array_equal(obs[0], scalar.reset()[0])

    off = _vec(2, cfg, autoreset_mode="disabled")
    off.reset(seed=0, options={"index": [0, 4]})
    while True:
        _, _, term, trunc, _ = off.step(act)
        if (term | trunc).any():
            break
    with pytest.raises(RuntimeError, match="reset_mask"):
        off.step(act)
    done = term | trunc
    _, info = off.reset(options={"reset_mask": done})
    assert info["_scenario_id"].tolist() == done.tolist()
    off.step(act)


def test_gymnasium_vector_wrappers_and_pickling():
    from gymnasium.wrappers.vector import (
        ClipReward,
        NormalizeObservation,
        NormalizeReward,
        RecordEpisodeStatistics,
    )

    envs = gym.make_vec(ID, num_envs=3, config={"split": "val", "time_limit_factor": 1.5})
    envs = RecordEpisodeStatistics(NormalizeReward(NormalizeObservation(ClipReward(envs, -5, 5))))
    envs.reset(seed=0)
    episodes = 0
    rng = np.random.default_rng(1)
    for _ in range(3000):
        obs, _, _, _, info = envs.step(rng.uniform(-1, 1, (3, 2)).astype(np.float32))
        assert obs.shape == (3, 29) and np.isfinite(obs).all()
        if "episode" in info:
            episodes += int(info["_episode"].sum())
            assert (info["episode"]["l"][info["_episode"]] > 0).all()
        if episodes >= 2:
            break
    assert episodes >= 2
    raw = _vec(2, {"split": "val"})
    raw.reset(seed=3)
    copy = pickle.loads(pickle.dumps(raw))
    a = np.zeros((2, 2), np.float32)
    np.testing.assert_array_equal(raw.step(a)[0], copy.step(a)[0])


def test_the_whole_split_recipe_meets_each_scenario_once():
    """docs/env.md's recipe (seeded first resets, unseeded autoresets) on the native env."""
    envs = gym.make_vec(ID, num_envs=4, config={"split": "test"})
    steady = np.tile(np.array([-0.58, 0.0], np.float32), (4, 1))
    envs.reset(seed=[192, 194, 196, 198])
    got: list[list[str]] = [[] for _ in range(4)]
    while any(len(g) < 2 for g in got):
        _, _, term, trunc, info = envs.step(steady)
        for k in np.flatnonzero(term | trunc):
            if len(got[k]) < 2:
                got[k].append(str(info["episode_metrics"]["scenario_id"][k]))
    assert sorted(s for g in got for s in g) == [f"test/{i}" for i in range(192, 200)]


def _assert_same_info(a: dict, b: dict, where: str) -> None:
    assert a.keys() == b.keys(), (where, sorted(set(a) ^ set(b)))
    for key, va in a.items():
        vb = b[key]
        if isinstance(va, dict):
            _assert_same_info(va, vb, f"{where}.{key}")
        elif key == "final_obs":
            for x, y in zip(va, vb, strict=True):
                assert (x is None and y is None) or np.array_equal(x, y), where
        else:
            assert va.dtype == vb.dtype and va.shape == vb.shape, (where, key, va.dtype, vb.dtype)
            if va.dtype == object:
                assert [str(x) for x in va] == [str(x) for x in vb], (where, key)
            else:
                assert np.array_equal(va, vb, equal_nan=True), (where, key)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_info_layout_is_gymnasiums_sync_vector_envs(mode):
    """Step by step, the native env's observations and info (keys, `_key` masks, dtypes,
    values, final_obs / final_info, episode_metrics) equal Gymnasium's SyncVectorEnv over
    scalar envs in the same autoreset mode, across episode ends."""
    cfg = {"split": "val", "action_type": "steering", "realism": "ideal",
           "max_lateral_error_m": 50.0}
    nat = gym.make_vec(ID, num_envs=2, config=cfg, autoreset_mode=mode)
    syn = gym.make_vec(ID, num_envs=2, vectorization_mode="sync", config=cfg,
                       vector_kwargs={"autoreset_mode": mode})
    oa, ia = nat.reset(seed=[0, 4])
    ob, ib = syn.reset(seed=[0, 4])
    assert np.array_equal(oa, ob)
    _assert_same_info(ia, ib, "reset")
    act = np.array([[0.0, 0.5], [0.5, 0.5]], dtype=np.float32)  # collision, boundary
    ends = 0
    for t in range(2000):
        ra, rb = nat.step(act), syn.step(act)
        for x, y in zip(ra[:4], rb[:4], strict=True):
            assert np.array_equal(x, y), t
        _assert_same_info(ra[4], rb[4], f"step {t}")
        ends += int((ra[2] | ra[3]).sum())
        if ends >= 3:
            break
    assert ends >= 3


def test_step_info_reads_the_row_as_the_layout_says():
    """step_info (generated from the layout) reads each key at the column STEP_INFO_LAYOUT gives
    it, with the scalar env's types, in STEP_INFO_KEYS order; the layout covers the row."""
    from tractor_gym.envs.tractor_avoid import (
        STEP_INFO_ARRAYS,
        STEP_INFO_FLAGS,
        STEP_INFO_INTS,
        STEP_INFO_LAYOUT,
        STEP_INFO_WIDTH,
        step_info,
    )

    assert [k for k, _, _ in STEP_INFO_LAYOUT] == list(STEP_INFO_KEYS)
    assert sum(w for _, _, w in STEP_INFO_LAYOUT) == STEP_INFO_WIDTH == 33
    for bit in (0.0, 1.0):
        row = np.arange(STEP_INFO_WIDTH, dtype=np.float64) + 0.25
        for key, off, _ in STEP_INFO_LAYOUT:
            if key in STEP_INFO_FLAGS:
                row[off] = bit
            elif key in STEP_INFO_INTS:
                row[off] = -1.0 if bit else 7.0
        info = step_info(row)
        assert list(info) == list(STEP_INFO_KEYS)
        for key, off, width in STEP_INFO_LAYOUT:
            val = info[key]
            if key in STEP_INFO_ARRAYS:
                assert width == STEP_INFO_ARRAYS[key] and val.dtype == np.float64
                assert val.tolist() == row[off:off + width].tolist()
            elif key in STEP_INFO_FLAGS:
                assert type(val) is bool and val == bool(bit)
            elif key in STEP_INFO_INTS:
                assert type(val) is np.int64 and val == row[off]
            else:
                assert type(val) is np.float64 and val == row[off]


@pytest.mark.parametrize("action_type", ["pursuit", "steering"])
def test_a_real_step_puts_every_value_in_its_layout_column(action_type):
    """env.step's info (one compiled call, step_kernel.env_step / begin_step + end_step) against
    a twin episode stepped through the separate public pieces (the action parse and map, the
    pursuit, EpisodeSimulator.step, EpisodeRules.end and reward), key by key of
    STEP_INFO_LAYOUT, collisions included: a value added to or dropped from the row (a new
    reward term) cannot shift the keys after it silently."""
    from tractor_gym.envs import tractor_avoid
    from tractor_gym.envs.rewards import REWARD_TERMS, TERMINATIONS
    from tractor_gym.envs.tractor_avoid import STEP_INFO_LAYOUT

    cfg = {"split": "test", "realism": "field", "action_type": action_type,
           "max_lateral_error_m": 50.0, "collision_terminal": False}
    env, twin = _scalar(cfg), _scalar(cfg)
    clipped_seen, collided_seen = set(), set()
    # the last episode steers hard (steering) or looks far ahead (pursuit): it collides
    for index, base in ((1, (0.3, 0.5)), (4, (0.3, 0.5)), (7, (0.9, 0.9))):
        env.reset(seed=3, options={"index": index})
        twin.reset(seed=3, options={"index": index})
        rng = np.random.default_rng(index)
        prev, collisions, path_len = 0.0, 0, 0.0
        for _ in range(2000):
            action = _policy(rng, np.array(base), 1.0 if index != 7 else 0.05)
            _, reward, terminated, truncated, info = env.step(action)
            a0, a1, clipped = tractor_avoid.parse_action(action)
            first, v_cmd = twin.action_mapper.map_unit(a0, a1)
            sim = twin.sim
            if action_type == "pursuit":
                steer_cmd, gx, gy = sim.pursuit_steer(first)
            else:
                steer_cmd, gx, gy = first, 0.0, 0.0
            out = sim.step(steer_cmd, v_cmd)
            path_len += out.step_length_m
            collisions += int(out.collided)
            end = twin._rules.end(out, collisions, path_len, sim.time_s)
            want_reward, terms = twin._rules.reward(out, steer_cmd - prev, end)
            prev = steer_cmd
            m = sim.measurement
            collided = bool(out.collided)
            want = {
                "t_s": sim.time_s, "true_pose": list(sim.pose),
                "true_lateral_error": out.lateral_error_m,
                "true_heading_error": out.heading_error_rad,
                "sensed_pose": [m.x_m, m.y_m, m.heading_rad],
                "speed_mps": out.state.speed_mps, "steer_rad": out.state.steer_rad,
                "steer_cmd_rad": steer_cmd, "target_speed_mps": v_cmd,
                "lookahead_m": first if action_type == "pursuit" else 0.0,
                "lookahead_point": [gx, gy],
                "progress": sim.s_progress_m / sim.true_ref.length,
                "min_clearance_m": out.clearance_m, "collision": collided,
                "cost": float(collided),
                "collision_time_s": out.contact_time_s if collided else -1.0,
                "collision_boundary": collided and out.boundary_hit,
                "collision_index": (out.contact_index if collided and out.contact_index
                                    is not None else -1),
                "is_success": end.success,
                **{f"reward_{t}": terms[t] for t in REWARD_TERMS},
                "action_clipped": clipped,
                "termination_code": (TERMINATIONS.index(end.termination)
                                     if end.terminated or end.truncated else 0),
            }
            assert list(terms) == list(REWARD_TERMS)
            assert [k for k, _, _ in STEP_INFO_LAYOUT] == list(want)
            for key, _, width in STEP_INFO_LAYOUT:
                got = info[key]
                got = got.tolist() if width > 1 else got
                assert got == want[key], (key, got, want[key])
            assert reward == want_reward == pytest.approx(sum(terms.values()), abs=1e-12)
            assert (terminated, truncated) == (end.terminated, end.truncated)
            clipped_seen.add(clipped)
            collided_seen.add(collided)
            if terminated or truncated:
                assert info["episode_metrics"]["collisions"] == collisions
                assert info["episode_metrics"]["path_length_m"] == path_len
                break
    assert clipped_seen == {False, True}
    assert collided_seen == {False, True}
