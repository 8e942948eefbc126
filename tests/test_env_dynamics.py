"""TractorAvoid-v0: dynamics, collisions, tracking quality, splits and noise streams."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tractor_gym import generator
from tractor_gym.conditions import draw_conditions
from tractor_gym.envs.fuzz import fuzz
from tractor_gym.envs.rewards import TERMINATIONS
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv

FREE = {  # an obstacle-free 60 m job
    "name": "free",
    "track": {"start": [0.0, 0.0], "end": [60.0, 0.0]},
    "obstacles": [],
    "work_width": 3.0,
    "worked_side": "left",
    "vehicle": "df2204",
    "speed": 1.0,
}


def _with_obstacles(obstacles):
    return {**FREE, "name": "obst", "obstacles": obstacles}


def _fit_circle(x, y):
    a = np.column_stack([x, y, np.ones_like(x)])
    b = x * x + y * y
    c, *_ = np.linalg.lstsq(a, b, rcond=None)
    cx, cy = c[0] / 2, c[1] / 2
    return math.sqrt(c[2] + cx * cx + cy * cy)


def test_ideal_constant_steering_traces_the_kinematic_circle():
    env = TractorAvoidEnv(
        config={
            "realism": "ideal",
            "action_type": "steering",
            "reference": "track",
            "max_lateral_error_m": 100.0,
        }
    )
    env.reset(seed=0, options={"scenario": FREE})
    delta = 0.2
    act = env.action_mapper.to_action(delta, 1.0)
    d_cmd, _v_cmd = env.action_mapper.to_physical(act)
    xs, ys = [], []
    for k in range(120):
        _, _, te, tr, info = env.step(act)
        assert not (te or tr)
        if k >= 1:  # the first step turns the wheels (ideal: instantly) from straight
            xs.append(info["true_pose"][0])
            ys.append(info["true_pose"][1])
    radius = _fit_circle(np.array(xs), np.array(ys))
    expected = env.params.wheelbase_m / math.tan(d_cmd)
    assert radius == pytest.approx(expected, rel=1e-3)


def test_realistic_pure_pursuit_completes_paper():
    """Fixed look-ahead 1.0 x wheelbase (3.04 m) at the nominal 1.0 m/s, realism 'realistic'.
    Measured: mean ~6 cm, RMSE ~8 cm, max ~16-22 cm (seed-dependent noise/slip)."""
    env = TractorAvoidEnv()
    env.reset(seed=0, options={"scenario": "paper"})
    act = env.action_mapper.to_action(1.0 * env.params.wheelbase_m, env.nominal_speed_mps)
    while True:
        _, _, te, tr, info = env.step(act)
        if te or tr:
            break
    m = info["episode_metrics"]
    assert m["termination"] == "success" and m["collisions"] == 0
    assert m["lateral_rmse_cm"] < 15.0
    assert m["lateral_max_cm"] < 40.0
    assert m["mean_speed_mps"] >= 0.8 * m["nominal_speed_mps"]


def _straight_into(obstacles, max_steps=600):
    env = TractorAvoidEnv(
        config={
            "realism": "ideal",
            "action_type": "steering",
            "reference": "track",
            "max_lateral_error_m": 50.0,
        }
    )
    env.reset(seed=0, options={"scenario": _with_obstacles(obstacles)})
    act = env.action_mapper.to_action(0.0, 1.0)
    costs, infos = [], []
    for _ in range(max_steps):
        _, _, te, tr, info = env.step(act)
        costs.append(info["cost"])
        infos.append(info)
        if te or tr:
            break
    return env, costs, infos


def test_straight_drive_reports_first_contact_on_time():
    cx, r = 30.0, 0.5
    env, costs, infos = _straight_into([{"circle": {"center": [cx, 0.0], "radius": r}}])
    last = infos[-1]
    assert bool(last["collision"]) is True and last["episode_metrics"]["termination"] == "collision"
    assert costs[-1] == 1.0 and all(c == 0.0 for c in costs[:-1])
    front = env.params.body.length_m - env.params.body.rear_overhang_m
    t_contact = (cx - r - front) / 1.0  # rear axle starts at x=0 at 1 m/s, no acceleration
    assert abs(last["collision_time_s"] - t_contact) <= 0.01 + 1e-9
    assert not last["collision_boundary"] and last["collision_index"] == 0
    assert TERMINATIONS[int(last["termination_code"])] == "collision"
    # before the contact: the same keys with their no-value sentinels
    assert infos[0]["collision_time_s"] == -1.0 and infos[0]["collision_index"] == -1
    assert not infos[0]["collision_boundary"] and infos[0]["termination_code"] == 0
    assert last["episode_metrics"]["collisions"] == 1
    assert last["episode_metrics"]["first_collision_time_s"] == last["collision_time_s"]


def test_obstacle_clear_of_the_swept_strip_never_collides():
    half = 1.5  # max(body half width 1.4565, implement half width 1.5)
    r = 0.5
    _, costs, infos = _straight_into([{"circle": {"center": [30.0, half + 3.0 + r], "radius": r}}])
    assert sum(costs) == 0
    m = infos[-1]["episode_metrics"]
    assert m["termination"] in ("success", "end_failed") and m["collisions"] == 0
    assert m["min_clearance_m"] == pytest.approx(3.0, abs=1e-6)


def test_collision_not_terminal_counts_each_contact_once():
    env = TractorAvoidEnv(
        config={
            "realism": "ideal",
            "action_type": "steering",
            "reference": "track",
            "max_lateral_error_m": 50.0,
            "collision_terminal": False,
        }
    )
    env.reset(
        seed=0,
        options={"scenario": _with_obstacles([{"circle": {"center": [30.0, 0.0], "radius": 0.5}}])},
    )
    act = env.action_mapper.to_action(0.0, 1.0)
    costs = []
    while True:
        _, _, te, tr, info = env.step(act)
        costs.append(info["cost"])
        if te or tr:
            break
    assert sum(costs) == 1  # driving through the pole: one contact
    assert info["episode_metrics"]["collisions"] == 1
    assert info["episode_metrics"]["termination"] == "end_failed" and not info["is_success"]


# ------------------------------------------------------------------------------------ splits
def test_val_seed_selects_scenario_and_unseeded_resets_cycle():
    env = TractorAvoidEnv(config={"split": "val"})
    _, info = env.reset(seed=5)
    assert info["scenario_id"] == "val/5" and info["index"] == 5 and info["split"] == "val"
    # under the default "field" realism the job's speed is the scenario's drawn working speed
    speed = draw_conditions("val", 5).nominal_speed_mps
    expected = generator.generate("val", 5, "df2204", info["plan_attempts"])
    assert env.scenario == dataclasses.replace(expected, speed=speed)
    assert info["nominal_speed_mps"] == speed
    _, info = env.reset()
    assert info["scenario_id"] == "val/6"
    _, info = env.reset(seed=99)
    _, info = env.reset()
    assert info["scenario_id"] == "val/0"
    # a seed is a seed: any seed is valid and maps to scenario seed % N
    _, info = env.reset(seed=100)
    assert info["scenario_id"] == "val/0"
    _, info = env.reset(seed=123_456)
    assert info["scenario_id"] == "val/56" and info["index"] == 56
    # the explicit form wins over the seed and checks its range
    _, info = env.reset(seed=7, options={"index": 42})
    assert info["scenario_id"] == "val/42"
    with pytest.raises(ValueError, match=r"options\['index'\] 100 is out of range"):
        env.reset(options={"index": 100})
    with pytest.raises(ValueError, match="out of range"):
        env.reset(options={"scenario": "val/100"})
    _, info = env.reset(options={"split": "test", "index": 17})
    assert info["scenario_id"] == "test/17"
    _, info = env.reset()
    assert info["scenario_id"] == "test/18"  # the split option persists
    _, info = env.reset(options={"scenario": "val/3"})
    assert info["scenario_id"] == "val/3"


def test_same_noise_for_different_agents_on_a_scenario():
    envs = [TractorAvoidEnv(config={"split": "test"}) for _ in range(2)]
    heading_noise = []
    rng = np.random.default_rng(0)
    for env in envs:
        _, info = env.reset(seed=4)
        noise = []
        for _ in range(40):
            _, _, te, tr, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            dh = info["sensed_pose"][2] - info["true_pose"][2]
            noise.append((dh + math.pi) % (2 * math.pi) - math.pi)
            if te or tr:
                break
        heading_noise.append(np.array(noise))
    n = min(map(len, heading_noise))
    assert n >= 20
    np.testing.assert_allclose(heading_noise[0][:n], heading_noise[1][:n], atol=1e-12)
    assert np.std(heading_noise[0]) > 0


def test_train_scenarios_differ_from_val_and_test():
    def geom(s):
        d = s.to_dict()
        return str((d["track"], d["obstacles"]))

    held_out = {geom(generator.generate(sp, i)) for sp in ("val", "test") for i in range(30)}
    env = TractorAvoidEnv()
    for seed in range(4):
        _, info = env.reset(seed=seed)
        assert info["split"] == "train"
        assert geom(env.scenario) not in held_out


def test_redraw_stats_and_infeasible_user_scenario():
    env = TractorAvoidEnv()
    assert env.redraw_stats == {}
    blocked = {  # a boundary hugging the track on both sides: no room for any detour
        **FREE,
        "name": "blocked",
        "obstacles": [{"circle": {"center": [30.0, 0.0], "radius": 1.0}}],
        "boundary": [[-10.0, -2.2], [70.0, -2.2], [70.0, 2.2], [-10.0, 2.2]],
    }
    with pytest.raises(ValueError, match="infeasible"):
        env.reset(options={"scenario": blocked})


def test_short_fuzz_run():
    out = fuzz(3000, seed=1, max_episode_steps=300)
    assert out["counts"]["steps"] == 3000
    assert out["counts"]["episodes"] >= 10


def test_closed_form_clearance_matches_pymunk():
    env = TractorAvoidEnv(config={"split": "val"})
    checked = 0
    for i in (0, 1, 2, 3):
        env.reset(seed=i)
        rng = np.random.default_rng(i)
        while True:
            _, _, te, tr, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
            if not info["collision"]:
                x, y, h = info["true_pose"]
                env.sim.world.set_pose(x, y, h)
                exact = env.sim.world.clearance(include_boundary=False)
                assert info["min_clearance_m"] == pytest.approx(exact, abs=1e-9)
                checked += 1
            if te or tr:
                break
    assert checked > 100


def test_split_hash_is_stable_and_config_sensitive():
    a = TractorAvoidEnv().split_hash("val")
    assert len(a) == 64 and a == TractorAvoidEnv().split_hash("val")
    assert TractorAvoidEnv(config={"realism": "ideal"}).split_hash("val") != a
    with pytest.raises(ValueError, match="unbounded"):
        TractorAvoidEnv().split_hash("train")


def test_train_pool_size_bounds_indices():
    env = TractorAvoidEnv(config={"train_pool_size": 3})
    seen = {env.reset(seed=s)[1]["index"] for s in range(12)}
    assert seen <= {0, 1, 2}


@pytest.mark.parametrize("terminal", [True, False])
def test_sweep_prefilter_never_misses_a_contact(terminal):
    """Random episodes on generated scenarios (boundaries, polygons, several obstacles): the env
    with its prefilter and one that sweeps every substep of every step agree exactly."""
    results = []
    for force in (False, True):
        env = TractorAvoidEnv(
            config={
                "split": "val",
                "action_type": "steering",
                "collision_terminal": terminal,
                "realism": "ideal",
            }
        )
        rng = np.random.default_rng(7)
        out = []
        for i in (0, 1, 2, 3, 4, 5, 6, 7):
            env.reset(seed=i)
            env.sim.sweep_every_step = force
            held = rng.uniform(-1, 1, 2).astype(np.float32)
            while True:
                if rng.random() < 0.1:
                    held = rng.uniform(-1, 1, 2).astype(np.float32)
                _, _, te, tr, info = env.step(held)
                out.append((info["cost"], info["collision_time_s"]))
                if te or tr:
                    out.append(info["episode_metrics"]["termination"])
                    break
        results.append(out)
    assert results[0] == results[1]
    assert sum(c for c, _ in (r for r in results[0] if isinstance(r, tuple))) > 0


def test_simulator_step_checks_its_commands_as_the_vehicle_does():
    """EpisodeSimulator.step (the fused kernel) and Tractor.step_n share one input check: a
    non-finite or non-number command is a ValueError naming the field, never a compiled-code
    TypingError or a silent NaN state; an int command is the same step as its float."""
    env = TractorAvoidEnv({"split": "test", "realism": "field"})
    env.reset(seed=0, options={"index": 0})
    sim = env.sim
    for bad, field in (((math.nan, 1.0), "steer_cmd"), ((0.0, math.inf), "speed_cmd")):
        with pytest.raises(ValueError, match=f"step {field} must be finite"):
            sim.step(*bad)
        with pytest.raises(ValueError, match=f"step {field} must be finite"):
            sim.tractor.step_n(*bad, 1)
    for bad in (("x", 1.0), (0.0, None)):
        with pytest.raises(ValueError, match="step commands must be numbers, got steer="):
            sim.step(*bad)
    assert sim.steps == 0 and math.isfinite(sim.pose[0])
    twin = TractorAvoidEnv({"split": "test", "realism": "field"})
    twin.reset(seed=0, options={"index": 0})
    for _ in range(5):
        a, b = sim.step(0, 2), twin.sim.step(0.0, 2.0)
        assert a.state == b.state and a.step_length_m == b.step_length_m
