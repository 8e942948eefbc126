"""The ``field`` realism (the default): per-scenario conditions, what agents know, presets."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import tractor_gym  # noqa: F401  (registers the id)
from tractor_gym.conditions import REALISM_FIELDS, FieldConditions, draw_conditions
from tractor_gym.envs.tractor_avoid import NOMINAL_FIELDS, TractorAvoidEnv
from tractor_gym.vehicle import load_vehicle

PRESETS = load_vehicle("df2204")[1]


def _true(info):
    return {k: float(info[f"true_{k}"]) for k in REALISM_FIELDS}


def test_field_is_the_default_and_sets_each_scenarios_conditions():
    env = TractorAvoidEnv(config={"split": "test"})
    assert env.config["realism"] == "field"
    seen = []
    for index in (3, 17, 3):
        _, info = env.reset(options={"index": index})
        cond = draw_conditions("test", index)
        want = cond.realism_overrides(0.01)
        got = _true(info)
        assert got == pytest.approx(want, abs=1e-12)
        assert info["nominal_speed_mps"] == pytest.approx(cond.nominal_speed_mps)
        assert env.scenario.speed == pytest.approx(cond.nominal_speed_mps)
        assert env.unwrapped.conditions == cond
        assert FieldConditions.from_flat(info).dead_time_s == pytest.approx(want["dead_time_s"])
        seen.append(got)
    assert seen[0] == seen[2] and seen[0] != seen[1]
    # the realism the vehicle runs with is the one reported
    r = env.unwrapped.sim.tractor.realism
    assert r.steer_tau_s == pytest.approx(draw_conditions("test", 3).steer_tau_s)


def test_conditions_do_not_depend_on_order_agent_or_env_instance():
    a = TractorAvoidEnv(config={"split": "val", "action_type": "steering"})
    b = TractorAvoidEnv(config={"split": "val"})
    _, ia = a.reset(options={"index": 7})
    for i in (1, 2, 3):
        b.reset(options={"index": i})
    _, ib = b.reset(options={"index": 7})
    assert _true(ia) == _true(ib)
    assert ia["nominal_speed_mps"] == ib["nominal_speed_mps"]


def test_train_draws_conditions_too_and_they_vary():
    env = TractorAvoidEnv(config={"split": "train", "train_pool_size": 1000})
    env.reset(seed=0)
    taus, speeds = [], []
    for _ in range(6):
        _, info = env.reset()
        idx = int(info["index"])
        assert _true(info)["steer_tau_s"] == pytest.approx(draw_conditions("train", idx).steer_tau_s)
        taus.append(float(info["true_steer_tau_s"]))
        speeds.append(float(info["nominal_speed_mps"]))
    assert np.ptp(taus) > 0.05 and np.ptp(speeds) > 0.05
    assert all(0.6 <= v <= 1.5 for v in speeds)


def test_nominal_parameters_are_the_data_sheet_not_the_episode():
    env = TractorAvoidEnv(config={"split": "val"})
    _, info = env.reset(options={"index": 1})
    real = PRESETS["realistic"]
    for k in NOMINAL_FIELDS:
        assert info[f"nominal_{k}"] == getattr(real, k)
        assert isinstance(info[f"nominal_{k}"], np.floating)
    assert "nominal_slip_bias_rad" not in info
    assert info["physics_dt_s"] == pytest.approx(0.01) and info["control_dt_s"] == pytest.approx(0.1)
    assert info["true_dead_time_s"] != info["nominal_dead_time_s"] or (
        info["true_steer_tau_s"] != info["nominal_steer_tau_s"]
    )


def test_episode_metrics_record_the_true_conditions():
    env = gym.make("TractorAvoid-v0", config={"split": "test"})
    _, info = env.reset(options={"index": 5})
    am = env.unwrapped.action_mapper
    while True:
        _, _, te, tr, step = env.step(am.to_action(3.0, info["nominal_speed_mps"]))
        if te or tr:
            break
    m = step["episode_metrics"]
    assert {f"true_{k}" for k in REALISM_FIELDS} <= set(m)
    assert FieldConditions.from_flat(m) == dataclasses.replace(
        draw_conditions("test", 5), dead_time_s=FieldConditions.from_flat(m).dead_time_s
    )


def test_realistic_and_ideal_stay_and_report_their_preset():
    for name in ("realistic", "ideal"):
        env = TractorAvoidEnv(config={"split": "val", "realism": name})
        _, info = env.reset(options={"index": 2})
        assert env.conditions is None
        assert _true(info) == {k: getattr(PRESETS[name], k) for k in REALISM_FIELDS}
        assert info["nominal_dead_time_s"] == PRESETS["realistic"].dead_time_s


def test_field_mapping_overrides_and_user_scenarios():
    env = TractorAvoidEnv(config={"split": "val", "realism": {"base": "field", "gnss_sigma_m": 0.0}})
    _, info = env.reset(options={"index": 4})
    cond = draw_conditions("val", 4)
    assert info["true_gnss_sigma_m"] == 0.0
    assert info["true_steer_tau_s"] == pytest.approx(cond.steer_tau_s)
    # a user scenario has no (split, index): the realistic preset and the scenario's own speed
    env = TractorAvoidEnv()
    _, info = env.reset(seed=0, options={"scenario": "paper"})
    assert env.conditions is None
    assert _true(info) == {k: getattr(PRESETS["realistic"], k) for k in REALISM_FIELDS}
    assert info["nominal_speed_mps"] == pytest.approx(env.scenario.speed)


def test_split_hash_depends_on_the_realism_mode():
    f = TractorAvoidEnv(config={"split": "val"}).split_hash("val")
    r = TractorAvoidEnv(config={"split": "val", "realism": "realistic"}).split_hash("val")
    assert f != r and len(f) == 64


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"realism": "realstic"}, r"realism .*'realstic'.*did you mean 'realistic'"),
        ({"vehicle": "df204"}, r"vehicle.*'df204'.*did you mean 'df2204'"),
        ({"realism": {"base": "feild"}}, r"realism.base .*did you mean 'field'"),
        ({"vehicle": {"base": "mobile-platfrom"}}, r"did you mean 'mobile-platform'"),
        ({"realism": {"base": "field", "dead_time_s": -1}}, r"realism.*dead_time_s"),
        ({"realism": {"gnss_sigma": 0.01}}, r"realism.*gnss_sigma"),
    ],
)
def test_misspelt_presets_rejected_at_make(config, match):
    with pytest.raises(ValueError, match=match):
        gym.make("TractorAvoid-v0", config=config)


def test_evaluator_gives_true_conditions_only_to_privileged_agents():
    from baselines.agents.base import agent_info
    from baselines.agents.model_based import make_model_based
    from baselines.evaluation.episodes import effective_config, make_env, run_episode

    mpc, truth = make_model_based("mpc"), make_model_based("mpc-truth")
    env = make_env(effective_config(mpc, "val", "df2204", "field"))
    _, info = env.reset(seed=9, options={"index": 9})
    plain = agent_info(info, mpc, env)
    assert not any(str(k).startswith("true_") for k in plain)
    assert {"scenario", "reference", "detour_windows", "action_ranges", "strata"} <= set(plain)
    assert plain["nominal_dead_time_s"] == PRESETS["realistic"].dead_time_s
    priv = agent_info(info, truth, env)
    cond = draw_conditions("val", 9)
    assert priv["true_conditions"]["steer_tau_s"] == pytest.approx(cond.steer_tau_s)
    assert "true_dead_time_s" in priv and "episode_metrics" not in priv
    # the bound adopts the true actuator parameters through the evaluator
    result, meta = run_episode(env, truth, 9)
    assert meta["scenario_id"] == "val/9" and set(meta["strata"]) >= {"placement", "size"}
    assert truth.model.steer_tau_s == pytest.approx(cond.steer_tau_s)
    assert result["metrics"]["true_steer_tau_s"] == pytest.approx(cond.steer_tau_s)
    result, _ = run_episode(env, mpc, 9)
    assert mpc.nominal_model.steer_tau_s == PRESETS["realistic"].steer_tau_s


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(min_value=0, max_value=2**63 - 1))
def test_any_seed_maps_to_scenario_seed_mod_n(seed):
    env = _VAL_ENV
    _, info = env.reset(seed=seed)
    assert int(info["index"]) == seed % 100 and str(info["scenario_id"]) == f"val/{seed % 100}"
    assert _true(info)["steer_tau_s"] == pytest.approx(draw_conditions("val", seed % 100).steer_tau_s)


_VAL_ENV = TractorAvoidEnv(config={"split": "val"})
