"""``chain-pp``: the look-ahead rule on the identified steering chain (baselines/agents/chain.py)
and its fit (``python -m baselines.chain_rule``)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from agents_for_tests import TruthGuard
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.agents.base import agent_info, is_privileged, strip_info
from baselines.agents.chain import (
    CHAIN_FEATURES,
    ChainPursuitAgent,
    ChainPursuitTruthAgent,
    CrossFittedChainAgent,
    LookaheadRule,
    build_chain,
)
from baselines.agents.registry import BUILTIN_AGENTS, make_agent
from baselines.evaluation.chain_rule import fit_least_squares, fit_rule_doc, main
from baselines.evaluation.episodes import effective_config, make_env, run_episode
from tractor_gym.limits import read_yaml_file

COEF = {"dead_time_s": 2.0, "steer_tau_s": 1.0, "steer_rate_max_rps": -0.2, "nominal_speed_mps": 0.9}


@settings(max_examples=40, deadline=None)
@given(
    st.floats(0.05, 0.5), st.floats(0.1, 1.0), st.floats(0.2, 0.7), st.floats(0.5, 2.0),
    st.floats(-4.0, 1.0),
)
def test_the_rule_is_the_clamped_exponential_of_the_linear_form(d, tau, rate, v, a):
    rule = LookaheadRule(a, tuple(COEF.values()), 0.3, 1.5)
    z = a + 2.0 * d + 1.0 * tau - 0.2 * rate + 0.9 * v
    want = min(max(math.exp(z), 0.3), 1.5)
    assert float(rule.lookahead_wb((d, tau, rate, v))) == pytest.approx(want, rel=1e-12)
    assert float(rule.log_lookahead_wb((d, tau, rate, v))) == pytest.approx(z, rel=1e-12, abs=1e-12)


def test_the_rule_clamps_and_is_vectorised():
    rule = LookaheadRule(0.0, (1.0, 0.0, 0.0, 0.0), 0.3, 1.5)
    x = np.array([[-10.0, 0, 0, 0], [0.0, 0, 0, 0], [10.0, 0, 0, 0]])
    np.testing.assert_allclose(rule.lookahead_wb(x), [0.3, 1.0, 1.5])


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"intercept": math.nan}, "intercept"),
        ({"intercept": True}, "intercept"),
        ({"coef": {**COEF, "slip_bias_rad": 1.0}}, "unknown"),
        ({"coef": {"dead_time_s": 1.0}}, "missing"),
        ({"coef": {**COEF, "steer_tau_s": math.inf}}, "steer_tau_s"),
        ({"coef": [1, 2, 3, 4]}, "coef"),
        ({"l_min_wb": 2.0, "l_max_wb": 1.0}, "l_min_wb"),
        ({"l_min_wb": 0.0}, "l_min_wb"),
        ({"speed_ratio": 0.0}, "speed_ratio"),
        ({"speed_ratio": "fast"}, "speed_ratio"),
    ],
)
def test_bad_parameters_are_value_errors_naming_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ChainPursuitAgent(**{"coef": COEF, **kwargs})


def test_build_chain_refuses_unknown_parameters_and_names():
    with pytest.raises(ValueError, match="lookahed"):
        build_chain("chain-pp", {"lookahed": 1.0})
    with pytest.raises(ValueError, match="no chain agent"):
        build_chain("chain-ppp")


def test_in_the_default_set_and_the_shipped_fit_loads():
    assert "chain-pp" in BUILTIN_AGENTS and "chain-pp-truth" in BUILTIN_AGENTS
    agent, bound = make_agent("chain-pp"), make_agent("chain-pp-truth")
    assert not is_privileged(agent) and is_privileged(bound)
    assert agent.uses_map is False and agent.env_config == {"action_type": "pursuit"}
    doc = read_yaml_file(
        "configs/agents/chain-pp.yaml", "agent config", mapping=True
    )
    assert agent.params()["coef"] == pytest.approx(doc["params"]["coef"])
    assert bound.params() == agent.params()  # one rule, two chain sources
    cv = CrossFittedChainAgent()
    assert len(cv.fold_rules) == doc["cross_fit"]["n_folds"] >= 2
    # the fit: longer dead time and lag ask for a longer look-ahead
    assert doc["params"]["coef"]["dead_time_s"] > 0 and doc["params"]["coef"]["steer_tau_s"] > 0


def _env(agent):
    return make_env(effective_config(agent, "val", "df2204", "field"))


def test_chain_pp_reads_no_true_key_and_truth_changes_nothing():
    """The deployed agent never touches a true_* key, and the truth smuggled into its info
    changes none of its actions; it steps its identifier once per env step, never on the reset
    info (the estimator replay)."""
    a, b = build_chain("chain-pp"), build_chain("chain-pp")
    env = _env(a)
    obs, info = env.reset(seed=4, options={"index": 4})
    info = {**info, **env.rich_info()}
    bait = {"true_conditions": {"dead_time_s": 0.49, "steer_tau_s": 0.9, "steer_rate_max_rps": 0.1}}
    a.reset(TruthGuard(info, **bait))
    b.reset(strip_info(info))
    steps = 0
    while True:
        act_a = a.act(obs, TruthGuard(info, **bait))
        np.testing.assert_array_equal(act_a, b.act(obs, strip_info(info)))
        obs, _, term, trunc, info = env.step(act_a)
        steps += 1
        assert any(k.startswith("true_") for k in info)  # the bait is there
        if term or trunc or steps >= 300:
            break
    assert a.estimates.k == steps - 1  # every step's info but the one not yet acted on


def test_chain_pp_truth_uses_the_true_chain_and_needs_it():
    agent = build_chain("chain-pp-truth")
    env = _env(agent)
    _, info = env.reset(seed=1, options={"index": 1})
    full = agent_info(info, agent, env)
    agent.reset(full)
    want = tuple(float(info[f"true_{k}"]) for k in CHAIN_FEATURES[:3])
    assert agent.chain() == pytest.approx(want)
    x = (*want, float(info["nominal_speed_mps"]))
    assert agent.lookahead_m() == pytest.approx(float(agent.rule.lookahead_wb(x)) * float(info["wheelbase_m"]))
    with pytest.raises(ValueError, match="true_conditions"):
        ChainPursuitTruthAgent().reset(strip_info(full))


def test_an_episode_runs_and_the_identifier_leaves_the_nominal_chain():
    agent = build_chain("chain-pp")
    env = _env(agent)
    res, _ = run_episode(env, agent, 3)
    m = res["metrics"]
    assert m["success"] and not m["collision"]
    assert 0.0 < m["detour_lateral_rmse_cm"] < 30.0
    _, info = env.reset(seed=3, options={"index": 3})
    true = np.array([float(info[f"true_{k}"]) for k in CHAIN_FEATURES[:3]])
    nominal = np.array([float(info[f"nominal_{k}"]) for k in CHAIN_FEATURES[:3]])
    got = np.array(agent.chain())
    assert not np.allclose(got, nominal)
    assert abs(got[1] - true[1]) < abs(nominal[1] - true[1])  # the lag, identified


def test_cross_fitted_rows_use_the_fold_of_the_index():
    f0 = {"intercept": math.log(0.4), "coef": dict.fromkeys(COEF, 0.0)}
    f1 = {"intercept": math.log(0.8), "coef": dict.fromkeys(COEF, 0.0)}
    agent = ChainPursuitAgent(coef=COEF, folds=[f0, f1])
    assert agent._rule_for({"index": 6}).intercept == pytest.approx(math.log(0.4))
    assert agent._rule_for({"index": 7}).intercept == pytest.approx(math.log(0.8))
    with pytest.raises(ValueError, match="index"):
        agent._rule_for({"index": -1})


def _oracle(n=60, speeds=(0.96,), split="val"):
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.uniform(0.1, 0.4, n), rng.uniform(0.2, 0.8, n), rng.uniform(0.25, 0.6, n),
                         rng.uniform(0.6, 1.6, n)])
    a, b = -2.5, np.array([2.0, 0.9, -0.2, 0.9])
    y = a + x @ b + rng.normal(0, 0.01, n)
    doc = {"split": split, "grid": {"lookahead_wb": [0.3, 1.5], "speed_ratio": list(speeds)},
           "scenarios": [{"index": i, "params": {"lookahead_wb": float(np.exp(y[i]))}} for i in range(n)]}
    return doc, x, (a, b)


def test_the_fit_recovers_the_coefficients_and_cross_fits():
    doc, x, (a, b) = _oracle()
    out = fit_rule_doc(doc, folds=5, features=x)
    p = out["params"]
    assert p["intercept"] == pytest.approx(a, abs=0.05)
    np.testing.assert_allclose([p["coef"][k] for k in CHAIN_FEATURES], b, atol=0.1)
    assert p["speed_ratio"] == 0.96 and (p["l_min_wb"], p["l_max_wb"]) == (0.3, 1.5)
    assert len(out["cross_fit"]["folds"]) == 5 and out["fitting"]["cv_r2_log_lookahead"] > 0.95
    intercept, _ = fit_least_squares(x, np.log([s["params"]["lookahead_wb"] for s in doc["scenarios"]]))
    assert intercept == pytest.approx(p["intercept"])


def test_the_fit_refuses_test_two_speeds_and_too_few_scenarios():
    doc, x, _ = _oracle(split="test")
    with pytest.raises(ValueError, match="test"):
        fit_rule_doc(doc, features=x)
    doc, x, _ = _oracle(speeds=(0.96, 1.0))
    with pytest.raises(ValueError, match="one speed"):
        fit_rule_doc(doc, features=x)
    doc, x, _ = _oracle(n=5)
    with pytest.raises(ValueError, match="more scenarios"):
        fit_rule_doc(doc, folds=2, features=x)


def test_the_command_exits_2_on_a_missing_oracle(tmp_path, capsys):
    assert main([str(tmp_path / "nothing"), "--dry-run"]) == 2
    assert capsys.readouterr().err.startswith("error:")


def test_agents_pickle_mid_episode_and_act_the_same():
    """The evaluator ships agents to workers: a pickled copy mid-episode acts as the original."""
    agent = build_chain("chain-pp")
    env = _env(agent)
    obs, info = env.reset(seed=2, options={"index": 2})
    info = strip_info({**info, **env.rich_info()})
    agent.reset(info)
    for _ in range(40):
        obs, _, _, _, info = env.step(agent.act(obs, info))
        info = strip_info(info)
    twin = pickle.loads(pickle.dumps(agent))
    np.testing.assert_array_equal(twin.act(obs, info), agent.act(obs, info))
    assert twin.chain() == agent.chain()


def test_each_fold_is_fitted_without_its_own_scenarios():
    """Fold j's coefficients are the least squares of the scenarios with index % k != j only (an
    outlier planted in fold 0 moves every other fold's fit but not fold 0's)."""
    doc, x, _ = _oracle(n=60)
    rng = np.random.default_rng(1)
    idx = rng.permutation(200)[:60]  # not 0..n-1: the fold is the index's, not the row's
    for s, i in zip(doc["scenarios"], idx):
        s["index"] = int(i)
    doc["scenarios"][int(np.flatnonzero(idx % 5 == 0)[0])]["params"]["lookahead_wb"] = 50.0
    y = np.log([s["params"]["lookahead_wb"] for s in doc["scenarios"]])
    out = fit_rule_doc(doc, folds=5, features=x)
    for j, fold in enumerate(out["cross_fit"]["folds"]):
        keep = idx % 5 != j
        a, b = fit_least_squares(x[keep], y[keep])
        assert fold["intercept"] == pytest.approx(a, abs=1e-9)
        np.testing.assert_allclose([fold["coef"][k] for k in CHAIN_FEATURES], b, atol=1e-9)
    full, _ = fit_least_squares(x, y)
    assert abs(out["cross_fit"]["folds"][0]["intercept"] - full) > 0.05  # the outlier is out of it


def test_the_fitting_block_counts_the_clamp_and_both_r2():
    doc, x, _ = _oracle(n=60)
    labs = [s["params"]["lookahead_wb"] for s in doc["scenarios"]]
    doc["scenarios"][0]["params"]["lookahead_wb"] = 0.3  # a label at the grid's lower edge
    doc["scenarios"][1]["params"]["lookahead_wb"] = 1.5
    f = fit_rule_doc(doc, folds=5, features=x)["fitting"]
    rule = LookaheadRule(-2.5, (2.0, 0.9, -0.2, 0.9), 0.3, 1.5)
    z = rule.log_lookahead_wb(x)
    assert f["labels_at_l_min"] >= 1 and f["labels_at_l_max"] >= 1
    assert f["labels_at_l_min"] == int(np.isclose([0.3, 1.5, *labs[2:]], 0.3).sum())
    # the synthetic truth puts some predictions beyond the clamp: the counts see them
    assert f["predictions_below_l_min"] + f["predictions_above_l_max"] >= 1
    assert f["predictions_below_l_min"] == pytest.approx(int((z < math.log(0.3)).sum()), abs=2)
    assert f["r2_log_lookahead_clamped"] != f["r2_log_lookahead"]
    assert 0.0 < f["cv_r2_log_lookahead_clamped"] <= 1.0


@pytest.mark.parametrize(
    "edit,match",
    [
        (lambda d: d["scenarios"].__setitem__(0, "x"), r"scenarios\[0\] must be a mapping"),
        (lambda d: d["scenarios"][1].pop("params"), r"scenarios\[1\] \(index 1\) 'params'"),
        (lambda d: d["scenarios"][2]["params"].__setitem__("lookahead_wb", 0.0), r"scenarios\[2\].*> 0"),
        (lambda d: d["scenarios"][2]["params"].__setitem__("lookahead_wb", "0.4"), r"lookahead_wb"),
        (lambda d: d["scenarios"][2]["params"].__setitem__("lookahead_wb", math.nan), r"finite"),
        (lambda d: d["scenarios"][3].__setitem__("index", 1), r"scenarios\[3\] 'index' 1 repeats scenarios\[1\]"),
        (lambda d: d["scenarios"][3].__setitem__("index", True), r"'index' must be an integer"),
        (lambda d: d.pop("split"), r"'split'"),
    ],
)
def test_the_fit_names_the_bad_scenario_and_field(edit, match):
    doc, x, _ = _oracle(n=20)
    edit(doc)
    with pytest.raises(ValueError, match=match):
        fit_rule_doc(doc, features=x)


def test_the_command_exits_2_with_one_line_on_a_bad_oracle(tmp_path, capsys):
    import json

    doc, _, _ = _oracle(n=20)
    doc["scenarios"][4] = {"index": 4}
    (tmp_path / "oracle.json").write_text(json.dumps(doc))
    assert main([str(tmp_path), "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scenarios[4] (index 4) 'params'" in err


def test_the_score_reports_clamped_and_unclamped_r2():
    from baselines.evaluation.chain_rule import score_rule

    doc, x, (a, b) = _oracle(n=40, split="test")  # scoring on test is allowed
    rule = LookaheadRule(a, tuple(b), 0.3, 1.5)
    ident = {"split": "test", "rows": [
        {"index": s["index"], "nominal_speed_mps": float(x[k, 3]),
         "at_start": {"chain": [float(v) for v in x[k, :3]]}}
        for k, s in enumerate(doc["scenarios"])]}
    out = score_rule(doc, rule, features=x, identified=ident)
    t = out["true_chain"]
    assert t["n"] == 40 and t["r2_unclamped"] > 0.99
    assert out["identified_at_detour_start"] == t  # fed the same chain: the same figures
    with pytest.raises(ValueError, match="split"):
        score_rule(doc, rule, features=x, identified={**ident, "split": "val"})


def test_the_score_draws_the_rule_against_the_labels(tmp_path, capsys):
    """``--score --plot PNG``: the figure of docs/ppo.md (the rule against the oracle's labels);
    ``--plot`` without ``--score`` is an input error (exit 2, one line)."""
    from baselines.evaluation.chain_rule import score_rule  # matplotlib: the default install

    doc, x, (a, b) = _oracle(n=30, split="test")
    ident = {"split": "test", "rows": [
        {"index": s["index"], "nominal_speed_mps": float(x[k, 3]),
         "at_start": {"chain": [float(v) for v in x[k, :3]]}}
        for k, s in enumerate(doc["scenarios"][:20])]}
    png = tmp_path / "rule.png"
    out = score_rule(doc, LookaheadRule(a, tuple(b), 0.3, 1.5), features=x, identified=ident, plot=png)
    assert out["plot"] == str(png) and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out["identified_at_detour_start"]["n"] == 20
    assert main([str(tmp_path), "--plot", str(png)]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_git_dirty_marks_uncommitted_changes(tmp_path):
    """Provenance records ``git_dirty`` beside the 40-hex ``git_commit``: a fit on a tree with
    uncommitted changes does not pass for that commit's."""
    import shutil
    import subprocess

    from tractor_gym.utils import git_dirty

    if shutil.which("git") is None:
        pytest.skip("no git")
    assert git_dirty(tmp_path) is None  # not a checkout
    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t", "HOME": str(tmp_path), "PATH": __import__("os").environ["PATH"]}
    run = lambda *a: subprocess.run(["git", *a], cwd=tmp_path, env=env, check=True,  # noqa: E731
                                    capture_output=True)
    run("init", "-q")
    (tmp_path / "f.py").write_text("a = 1\n")
    run("add", "f.py")
    run("commit", "-q", "-m", "c")
    assert git_dirty(tmp_path) is False
    (tmp_path / "f.py").write_text("a = 2\n")
    assert git_dirty(tmp_path) is True
    run("checkout", "-q", "f.py")
    (tmp_path / "new.py").write_text("b = 1\n")  # untracked, not ignored: code the commit lacks
    assert git_dirty(tmp_path) is True


def test_cross_fitted_rows_run_only_on_the_split_they_were_fitted_on(monkeypatch, tmp_path):
    """chain-pp-cv resets on val (the fit's split and hash: this code's val hash is the YAML's);
    on test it refuses (a "cv" row there would not be cross-validation); a YAML whose n_folds
    disagrees with its folds, or whose split hash is not this code's, is refused naming both."""
    import yaml

    import baselines.agents.chain as chain_mod

    agent = CrossFittedChainAgent()
    assert agent.fitted.n_folds == len(agent.fold_rules) == 5
    env = _env(agent)
    _, info = env.reset(seed=3, options={"index": 3})
    agent.reset(strip_info({**info, **env.rich_info()}))  # the shipped fit: val, this hash
    test_env = make_env(effective_config(agent, "test", "df2204", "field"))
    _, info = test_env.reset(seed=3, options={"index": 3})
    with pytest.raises(ValueError, match=r"fitted on split 'val'.*split 'test'"):
        agent.reset(strip_info({**info, **test_env.rich_info()}))
    test_env.close()
    doc = read_yaml_file(chain_mod.agent_config_path("chain-pp"), "chain-pp", mapping=True)
    path = tmp_path / "chain-pp.yaml"
    monkeypatch.setattr(chain_mod, "agent_config_path", lambda name: path)
    path.write_text(yaml.safe_dump({**doc, "cross_fit": {**doc["cross_fit"], "n_folds": 4}}))
    with pytest.raises(ValueError, match="n_folds 4 does not match the 5 folds"):
        CrossFittedChainAgent()
    path.write_text(yaml.safe_dump({**doc, "fitting": {**doc["fitting"], "split_hash": "ab" * 32}}))
    bad = CrossFittedChainAgent()
    _, info = env.reset(seed=3, options={"index": 3})
    with pytest.raises(ValueError, match=r"hash abab.*this code's split has hash"):
        bad.reset(strip_info({**info, **env.rich_info()}))
    env.close()


def test_chain_identification_refuses_an_unknown_split_and_an_existing_out(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "chain_identification.py"
    spec = importlib.util.spec_from_file_location("chain_identification", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--split", "tset"]) == 2
    assert capsys.readouterr().err == "error: --split must be one of train, val, test, got 'tset'\n"
    out = tmp_path / "ident.json"
    out.write_text("{}")
    assert mod.main(["--out", str(out), "--episodes", "1"]) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_text() == "{}"


def test_the_score_names_a_bad_identification_row():
    from baselines.evaluation.chain_rule import score_rule

    doc, x, (a, b) = _oracle(n=20, split="test")
    ident = {"split": "test", "rows": [{"index": 3, "at_start": {"chain": [0.2]}}]}
    with pytest.raises(ValueError, match=r"row of index 3 needs at_start\.chain"):
        score_rule(doc, LookaheadRule(a, tuple(b), 0.3, 1.5), features=x, identified=ident)


def test_estimates_rows_share_one_vehicle():
    """A batch of estimators holds one vehicle's nominal data: a row reset with another's is an
    error naming both, not a silently wrong identifier grid."""
    from baselines.agents.interface_spec import Estimates

    def info(dead_time_s):
        return {"nominal_actuator": {"dead_time_s": dead_time_s, "steer_tau_s": 0.5,
                                     "steer_rate_max_rps": 0.4},
                "wheelbase_m": 2.5, "max_steer_rad": 0.6, "sensed_pose": (0.0, 0.0, 0.0),
                "nominal_speed_mps": 1.0}

    est = Estimates(2)
    est.reset(info(0.25), row=0)
    est.reset(info(0.25), row=1)
    assert est.chains.tolist() == [[0.25, 0.5, 0.4], [0.25, 0.5, 0.4]]
    with pytest.raises(ValueError, match="row 1: its nominal vehicle data"):
        est.reset(info(0.3), row=1)
    one = Estimates()
    one.reset(info(0.25))
    one.reset(info(0.3))  # a single estimator follows its episode's vehicle
    assert one.chain == (0.3, 0.5, 0.4)
    with pytest.raises(ValueError, match="n_rows"):
        Estimates(0)
    with pytest.raises(ValueError, match="before any reset"):
        Estimates(2).step_rows([0], {k: [0.0] for k in Estimates.STEP_KEYS})
    # a bad column is refused before any row's state changes
    cols = {"t_s": [0.1, 0.1], "sensed_pose": [(0.1, 0.0, 0.0), (0.1, 0.0, 0.0)],
            "speed_mps": [1.0, 1.0], "steer_rad": [0.01, 0.01], "steer_cmd_rad": [0.02]}
    before = (est.kf.xs.copy(), est.ts.copy(), est.ident.scores.copy())
    with pytest.raises(ValueError, match="steer_cmd_rad must be one finite value per row"):
        est.step_rows([0, 1], cols)
    after = (est.kf.xs, est.ts, est.ident.scores)
    assert all(np.array_equal(b, a) for b, a in zip(before, after))
    est.step_rows([0, 1], {**cols, "steer_cmd_rad": [0.02, 0.02]})
    with pytest.raises(ValueError, match="t_s must come after"):
        est.step_rows([0, 1], {**cols, "steer_cmd_rad": [0.02, 0.02]})
