"""The learned agents' figures (baselines.learned_figures): the arrays they plot are the env's
episode (the leaderboard's episode path), a residual's base is the classical rule, the learning
curves are the runs' files."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from baselines.agents.base import agent_info
from baselines.agents.learned import load_model_dir
from baselines.agents.registry import make_agent
from baselines.evaluation.episodes import effective_config, make_env, run_episode
from baselines.training import learned_figures as lf
from tractor_gym.conditions import draw_conditions

ROOT = Path(__file__).resolve().parent.parent
SHIPPED_PPO = ROOT / "models" / "ppo" / "TractorAvoid-v0" / "seed0"
PNG = b"\x89PNG\r\n\x1a\n"
SHORT = 7  # val scenario 7: a 43 m track


def _tiny_residual(out: Path, base: str) -> Path:
    pytest.importorskip("stable_baselines3")
    from baselines.training.train_ppo import train

    return train(
        seed=3,
        out=out,
        timesteps=64,
        n_envs=1,
        overrides={
            "n_steps": 64,
            "batch_size": 64,
            "n_epochs": 1,
            "eval": None,
            "checkpoint_freq": 0,
            "init_action": None,
            "init_zero": True,
            "interface": {"residual": base, "history": 2, "residual_scale": 0.2},
        },
        progress_bar=False,
        argv=["--test"],
    )


@pytest.mark.skipif(not (SHIPPED_PPO / "agent.json").is_file(), reason="no shipped ppo model")
def test_trace_is_the_leaderboard_episode(tmp_path):
    agent = load_model_dir(SHIPPED_PPO, name="ppo")
    t = lf.trace_episode(agent, SHORT, "val", "field")
    # the leaderboard's own episode path gives the same episode
    ref_agent = load_model_dir(SHIPPED_PPO, name="ppo")
    env = make_env(effective_config(ref_agent, "val", "df2204", "field"))
    res, _ = run_episode(env, ref_agent, SHORT)
    assert res["steps"] == t["s_m"].size
    assert res["metrics"]["detour_lateral_rmse_cm"] == t["metrics"]["detour_lateral_rmse_cm"]
    # and a plain loop over the env's step info gives the arrays that are plotted
    obs, info = env.reset(seed=SHORT, options={"index": SHORT})
    a_info = agent_info(info, ref_agent, env)
    ref = a_info["reference"]
    nominal = float(a_info["nominal_speed_mps"])
    ref_agent.reset(a_info)
    la, v, lat = [], [], []
    while True:
        obs, _r, done, trunc, info = env.step(ref_agent.act(obs, a_info))
        la.append(float(info["lookahead_m"]))
        v.append(float(info["target_speed_mps"]) / nominal)
        lat.append(100.0 * float(info["true_lateral_error"]))
        if done or trunc:
            break
        a_info = agent_info(info, ref_agent)
    np.testing.assert_array_equal(t["lookahead_m"], la)
    np.testing.assert_array_equal(t["speed_ratio"], v)
    np.testing.assert_array_equal(t["lateral_cm"], lat)
    s = t["s_m"]
    assert np.all(np.diff(s) > -0.02) and s[0] < 0.5
    assert s[-1] == pytest.approx(float(np.asarray(ref["s"])[-1]), abs=1.0)
    np.testing.assert_allclose(
        t["curvature_inv_m"], np.interp(s, np.asarray(ref["s"]), np.asarray(ref["curvature"]))
    )
    drawn = draw_conditions("val", SHORT).to_dict()  # the env's dead time: whole physics steps
    assert t["conditions"]["dead_time_s"] == pytest.approx(drawn.pop("dead_time_s"), abs=0.005)
    assert {k: t["conditions"][k] for k in drawn} == pytest.approx(drawn)
    assert t["windows"] and all(0 <= a < b <= s[-1] + 1 for a, b in t["windows"])
    # the shipped ppo row is a correction of adaptive-pp: its base is traced beside it
    assert t["residual"] == "adaptive-pp" and t["base_lookahead_m"].shape == t["lookahead_m"].shape
    out = lf.actions_figure([t, t], tmp_path / "fig" / "a.png")
    assert out.read_bytes()[:8] == PNG


def test_a_pursuit_residual_shows_the_adaptive_rule(tmp_path):
    run = _tiny_residual(tmp_path / "run", "adaptive-pp")
    t = lf.trace_episode(load_model_dir(run), SHORT, "val", "field")
    assert t["residual"] == "adaptive-pp" and t["action_type"] == "pursuit"
    p = make_agent("adaptive-pp").params()
    lo, hi = t["action_ranges"]["lookahead_m"]
    wb = t["wheelbase_m"]
    # the base acts on the sensed speed of the step before (the info it is given)
    rule = np.clip(t["speed_mps"][:-1] * p["t_la_s"], p["l_min_wb"] * wb, p["l_max_wb"] * wb)
    np.testing.assert_allclose(t["base_lookahead_m"][1:], np.clip(rule, lo, hi), atol=1e-5)
    np.testing.assert_allclose(t["base_speed_ratio"], p["speed_ratio"], atol=1e-5)
    # the policy's correction is at most residual_scale x half the range
    assert np.max(np.abs(t["lookahead_m"] - t["base_lookahead_m"])) <= 0.2 * (hi - lo) / 2 + 1e-6
    assert lf.actions_figure([t], tmp_path / "b.png").read_bytes()[:8] == PNG


def test_a_steering_residual_shows_the_base_steering(tmp_path):
    run = _tiny_residual(tmp_path / "run", "mpc")
    t = lf.trace_episode(load_model_dir(run), SHORT, "val", "field")
    assert t["action_type"] == "steering" and "lookahead_m" not in t
    lo, hi = t["action_ranges"]["steer_rad"]
    d = t["steer_cmd_rad"] - t["base_steer_cmd_rad"]
    assert np.max(np.abs(d)) <= 0.2 * (hi - lo) / 2 + 1e-6
    assert np.std(t["base_steer_cmd_rad"]) > 0.01  # mpc steers (the track has a detour)
    assert lf.actions_figure([t], tmp_path / "c.png").read_bytes()[:8] == PNG


def _curve_run(path: Path, n_train: int = 100, rmse: bool = False, csv_evals: bool = True) -> Path:
    path.mkdir(parents=True)
    rng = np.random.default_rng(len(path.name))
    rows = [
        (int(1000 * (k + 1)), "train_episode_reward", float(rng.normal())) for k in range(n_train)
    ]
    t = np.array([20_000, 40_000, 60_000])
    res = rng.normal(0.3, 0.01, (3, 4))
    succ = (rng.random((3, 4)) > 0.3).astype(float)
    if csv_evals:
        for i, x in enumerate(t):
            rows.append((int(x), "eval_mean_reward", float(res[i].mean())))
            rows.append((int(x), "eval_success_rate", float(succ[i].mean())))
    with (path / "learning_curve.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timesteps", "series", "value", "std"])
        for r in sorted(rows):
            w.writerow([*r, "nan"])
    extra = {"detour_lateral_rmse_cm": rng.uniform(3, 9, (3, 4))} if rmse else {}
    np.savez(path / "evaluations.npz", timesteps=t, results=res, successes=succ, **extra)
    return path


def test_curves_plot_what_the_runs_recorded(tmp_path):
    a = _curve_run(tmp_path / "a" / "seed0")
    b = _curve_run(tmp_path / "b" / "seed0", n_train=40, rmse=True, csv_evals=False)
    out = tmp_path / "curves.png"
    got = lf.curves_figure([a, b], out)
    assert out.read_bytes()[:8] == PNG
    assert sorted(got) == ["a/seed0", "b/seed0"]  # same names: the parent tells them apart
    curves_a = lf.read_curves(a)
    y = curves_a["train"][:, 1]
    k = len(y) // 20
    np.testing.assert_allclose(
        got["a/seed0"]["train"][:, 1], np.convolve(y, np.ones(k) / k, "valid")
    )
    np.testing.assert_array_equal(got["a/seed0"]["train"][:, 0], curves_a["train"][k - 1 :, 0])
    ev = np.load(b / "evaluations.npz")
    np.testing.assert_allclose(
        got["b/seed0"]["eval_detour_rmse_cm"][:, 1], ev["detour_lateral_rmse_cm"].mean(axis=1)
    )
    np.testing.assert_allclose(got["b/seed0"]["eval_success"][:, 1], ev["successes"].mean(axis=1))
    assert "eval_detour_rmse_cm" not in got["a/seed0"]  # a recorded none: nothing drawn for it
    # without any detour RMSE the middle panel is the evaluation reward
    got = lf.curves_figure([a], tmp_path / "c2.png")
    ea = np.load(a / "evaluations.npz")
    np.testing.assert_allclose(got["seed0"]["eval_reward"][:, 1], ea["results"].mean(axis=1))


def test_cli(tmp_path, capsys):
    a = _curve_run(tmp_path / "seed0")
    out = tmp_path / "figs" / "lc.png"
    assert lf.main(["curves", str(a), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == PNG
    (tmp_path / "empty").mkdir()
    assert lf.main(["curves", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no learning_curve.csv" in capsys.readouterr().err
    assert lf.main(["actions", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "no model" in capsys.readouterr().err
    if (SHIPPED_PPO / "agent.json").is_file():
        with pytest.raises(ValueError, match="--seed 'seed9'"):
            lf.resolve_model(SHIPPED_PPO.parent, "seed9")
        assert lf.resolve_model(SHIPPED_PPO.parent) == SHIPPED_PPO
        assert lf.main(["actions", str(SHIPPED_PPO), "--indices", "x", "--out", str(out)]) == 2
