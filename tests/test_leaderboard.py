"""The leaderboard (baselines.leaderboard): files, statistics, sharding, resume, safety."""

from __future__ import annotations

import csv
import json
from typing import ClassVar

import numpy as np
import pytest

from baselines.agents.base import Agent, action_mapper_from
from baselines.evaluation import leaderboard, stats
from baselines.evaluation.episodes import TIMING_FIELDS
from baselines.evaluation.leaderboard import comparable_summary, main, read_records, summarize

QUICK = ["--resamples", "100", "--no-progress"]
AGENTS = "paper,rpp"


class StraightAgent(Agent):
    """Steers straight ahead at the nominal speed: it must hit any obstacle on its track.
    (Off-path termination is switched off so that it reaches the obstacle.)"""

    name = "straight"
    env_config: ClassVar[dict] = {"action_type": "steering", "max_lateral_error_m": 100.0}

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.v = float(info["nominal_speed_mps"])

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.codec.to_action(0.0, self.v)


def _records(out) -> list[dict]:
    recs = read_records(out / "episodes.jsonl")
    return sorted(
        ({k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in recs),
        key=lambda r: (r["agent"], r["member"], r["index"]),
    )


def _summary(out) -> dict:
    return comparable_summary(json.loads((out / "summary.json").read_text()))


@pytest.fixture(scope="module")
def full4(tmp_path_factory):
    """An uninterrupted 4-scenario run of two agents (the reference for shard and resume)."""
    out = tmp_path_factory.mktemp("full4")
    assert (
        main(["--agents", AGENTS, "--episodes", "4", "--out", str(out), "--gallery", "2", *QUICK])
        == 0
    )
    return out


def test_quick_run_writes_documented_files(full4, capsys):
    out = full4
    for name in (
        "episodes.jsonl",
        "episodes.csv",
        "summary.json",
        "leaderboard.md",
        "run.json",
        "profile.png",
        "strata.png",
        "gallery.png",
    ):
        assert (out / name).is_file(), name
    s = json.loads((out / "summary.json").read_text())
    for key in (
        "score_version",
        "split",
        "split_hash",
        "episodes",
        "vehicle",
        "realism",
        "env_id",
        "created",
        "command",
        "agents",
    ):
        assert key in s, key
    assert s["score_version"] == "2.0" and s["split"] == "test" and s["episodes"] == 4
    assert s["env_id"] == "TractorAvoid-v0" and len(s["split_hash"]) == 64
    assert set(s["agents"]) == {"paper", "rpp"}
    a = s["agents"]["rpp"]
    for key in (
        "rank",
        "uses_map",
        "n_episodes",
        "collision_rate",
        "success_rate",
        "lateral_rmse_cm",
        "lateral_mean_cm",
        "lateral_max_cm",
        "lateral_p95_cm",
        "detour_lateral_rmse_cm",
        "heading_error_rad",
        "mean_speed_mps",
        "time_to_complete_s",
        "min_clearance_m",
        "extra_distance_m",
        "steering_effort",
        "compute_ms_per_step",
        "vs_paper",
        "tied_with",
        "per_stratum",
    ):
        assert key in a, key
    assert set(a["vs_paper"]) >= {"probability_of_improvement", "rmse_diff_cm"}
    assert set(a["lateral_rmse_cm"]) >= {"mean", "iqm", "ci95"}
    assert set(a["per_stratum"]) == {"n_obstacles", "placement", "size", "shape", "difficulty"}
    assert a["uses_map"] is True and s["agents"]["paper"]["uses_map"] is False

    # records and CSV
    recs = read_records(out / "episodes.jsonl")
    assert len(recs) == 8
    rows = list(csv.DictReader((out / "episodes.csv").open()))
    assert len(rows) == 8
    assert {
        "agent",
        "index",
        "scenario_id",
        "stratum_difficulty",
        "lateral_rmse_cm",
        "compute_ms_per_step",
        "env_config_hash",
        "split_hash",
    } <= set(rows[0])
    md = (out / "leaderboard.md").read_text()
    assert "| rank | agent |" in md and "rpp" in md

    # the statistics match a hand computation from the records
    mine = [r for r in recs if r["agent"] == "rpp"]
    coll = sum(bool(r["metrics"]["collision"]) for r in mine)
    assert a["collision_rate"]["value"] == coll / 4
    assert a["collision_rate"]["ci95"] == pytest.approx(list(stats.wilson_interval(coll, 4)))
    nan = float("nan")
    det = np.array([r["metrics"]["detour_lateral_rmse_cm"] or nan for r in mine])
    assert a["detour_lateral_rmse_cm"]["iqm"] == pytest.approx(stats.iqm(det))
    assert a["detour_lateral_rmse_cm"]["mean"] == pytest.approx(np.nanmean(det))
    lo, hi = a["detour_lateral_rmse_cm"]["ci95"]
    assert lo <= a["detour_lateral_rmse_cm"]["iqm"] <= hi
    # paired with paper on the episodes where both have a detour value (an episode that ends
    # before its first detour window has none)
    paper = np.array(
        [r["metrics"]["detour_lateral_rmse_cm"] or nan for r in recs if r["agent"] == "paper"]
    )
    both = np.isfinite(det) & np.isfinite(paper)
    assert a["vs_paper"]["rmse_diff_cm"]["mean"] == pytest.approx(np.mean(det[both] - paper[both]))


def test_shards_merge_equal_a_single_run(full4, tmp_path):
    s0, s1, merged = tmp_path / "s0", tmp_path / "s1", tmp_path / "merged"
    for i, d in enumerate((s0, s1)):  # the second shard over 2 worker processes
        assert (
            main(
                [
                    "--agents",
                    AGENTS,
                    "--episodes",
                    "4",
                    "--out",
                    str(d),
                    "--shard",
                    f"{i}/2",
                    "--gallery",
                    "2",
                    "--no-plots",
                    "--jobs",
                    str(i + 1),
                    *QUICK,
                ]
            )
            == 0
        )
    assert {r["index"] for r in _records(s0)} == {0, 2}
    assert main(["merge", str(merged), str(s0), str(s1), "--no-plots"]) == 0
    assert _records(merged) == _records(full4)
    assert _summary(merged) == _summary(full4)


def test_resume_after_interruption_equals_uninterrupted(full4, tmp_path):
    out = tmp_path / "resumed"
    assert (
        main(
            [
                "--agents",
                AGENTS,
                "--episodes",
                "2",
                "--out",
                str(out),
                "--gallery",
                "2",
                "--no-plots",
                *QUICK,
            ]
        )
        == 0
    )
    # an interrupted write: half a record at the end of the file
    with (out / "episodes.jsonl").open("a") as fh:
        fh.write('{"agent": "paper", "member": "", "index": 3, "metr')
    assert (
        main(
            [
                "--agents",
                AGENTS,
                "--episodes",
                "4",
                "--out",
                str(out),
                "--resume",
                "--gallery",
                "2",
                *QUICK,
            ]
        )
        == 0
    )

    # the gallery picks 2 of 4 scenarios in both runs (0 and 3); the first run's gallery (of 2)
    # was 0 and 1, so compare without the trajectories
    def core(recs):
        return [{k: v for k, v in r.items() if k not in ("trajectory", "scene")} for r in recs]

    assert core(_records(out)) == core(_records(full4))
    assert _summary(out) == _summary(full4)


def test_straight_agent_always_collides(tmp_path):
    out = tmp_path / "straight"
    # test scenarios 0, 1, 3, 4: the primary obstacle's centre lies inside the working track
    code = main(
        [
            "--agents",
            "test_leaderboard:StraightAgent",
            "--episodes",
            "5",
            "--out",
            str(out),
            "--no-plots",
            *QUICK,
        ]
    )
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    recs = [r for r in read_records(out / "episodes.jsonl") if r["index"] != 2]
    assert all(r["strata"]["placement"] in ("centre", "offset") for r in recs)
    assert all(r["metrics"]["collision"] for r in recs)
    assert s["agents"]["straight"]["success_rate"]["value"] == 0.0


def test_ppo_absent_is_skipped(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(leaderboard, "PPO_MODELS_DIR", tmp_path / "no-models")
    out = tmp_path / "lb"
    assert (
        main(["--agents", "paper,ppo", "--episodes", "1", "--out", str(out), "--no-plots", *QUICK])
        == 0
    )
    assert "no shipped models found" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert set(s["agents"]) == {"paper"} and "ppo" in s["skipped"]


def _synthetic(name: str, coll: list[int], rmse: list[float]) -> list[dict]:
    out = []
    for i, (c, e) in enumerate(zip(coll, rmse)):
        out.append(
            {
                "agent": name,
                "member": "",
                "index": i,
                "uses_map": False,
                "strata": {
                    "difficulty": ["easy", "hard"][i % 2],
                    "n_obstacles": "1",
                    "placement": "centre",
                    "size": "small",
                    "shape": "circle",
                },
                "metrics": {
                    "collision": bool(c),
                    "collisions": c,
                    "reached_end": not c,
                    "termination": "collision" if c else "success",
                    "mean_speed_mps": 1.0,
                    "nominal_speed_mps": 1.0,
                    "detour_lateral_rmse_cm": e,
                    "lateral_rmse_cm": e,
                    "lateral_max_cm": 2 * e,
                    "duration_s": 60.0,
                },
                "compute_ms_per_step": 0.01,
            }
        )
    return out


def test_ranking_rule_and_ties():
    n = 60
    rng = np.random.default_rng(0)
    base = rng.uniform(5, 10, n)
    recs = (
        _synthetic("safe", [0] * n, list(base))
        + _synthetic("twin", [0] * n, list(base + rng.normal(0, 0.01, n)))  # ~identical
        + _synthetic("worse", [0] * n, list(base + 3.0))  # clearly worse tracking
        + _synthetic("crashy", [1] * 20 + [0] * 40, list(base - 4.0))  # fast but unsafe
        + _synthetic("one-crash", [1] + [0] * (n - 1), list(base + 6.0))
    )
    s = summarize(recs, resamples=300)
    a = s["agents"]
    assert a["safe"]["rank"] == a["twin"]["rank"] == 1  # tie: paired CI contains 0
    assert set(a["safe"]["tied_with"]) == {"twin"}
    assert a["worse"]["rank"] == 3 and a["worse"]["vs_above"]["deciding_metric"] == (
        "detour_lateral_rmse_cm"
    )
    # one collision in 60 cannot be told from none: tied with the agent above on collisions
    assert a["one-crash"]["vs_above"]["deciding_metric"] == "collision_rate"
    assert a["one-crash"]["rank"] == a["worse"]["rank"]
    # safety gates the score: the best tracker ranks last with 20 collisions
    assert s["order"][-1] == "crashy" and a["crashy"]["rank"] == 5
    assert a["crashy"]["vs_above"]["tie"] is False


def _tiny_ppo(path) -> None:
    """A barely trained PPO model with its VecNormalize statistics (as baselines.train_ppo
    saves them)."""
    torch = pytest.importorskip("torch")
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    venv = VecNormalize(make_vec_env("tractor_gym:TractorAvoid-v0", n_envs=1, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    path.mkdir(parents=True)
    model.save(str(path / "model.zip"))
    venv.save(str(path / "vecnormalize.pkl"))
    venv.close()
    from baselines.agents import sb3_io

    sb3_io.convert_legacy(path, n_check=0)  # the safe files sb3:DIR loads, as train_ppo writes


def test_ppo_seeds_are_pooled_with_spread(tmp_path, monkeypatch):
    root = tmp_path / "models"
    _tiny_ppo(root / "seed0")
    _tiny_ppo(root / "seed1")
    monkeypatch.setattr(leaderboard, "PPO_MODELS_DIR", root)
    out = tmp_path / "lb"
    assert (
        main(["--agents", "paper,ppo", "--episodes", "2", "--out", str(out), "--no-plots", *QUICK])
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    ppo = s["agents"]["ppo"]
    assert ppo["n_episodes"] == 4 and ppo["n_scenarios"] == 2
    assert ppo["seeds"]["members"] == ["seed0", "seed1"]
    assert set(ppo["seeds"]["spread"]["collision_rate"]) == {"min", "max", "sd"}
    recs = read_records(out / "episodes.jsonl")
    assert sorted((r["member"], r["index"]) for r in recs if r["agent"] == "ppo") == [
        ("seed0", 0),
        ("seed0", 1),
        ("seed1", 0),
        ("seed1", 1),
    ]


def test_output_files_have_the_mode_of_a_plain_write(full4, tmp_path):
    """The atomic writes keep the mode ``open(path, "w")`` would give (not mkstemp's 0600)."""
    import os

    (tmp_path / "plain").write_text("x")
    want = os.stat(tmp_path / "plain").st_mode & 0o777
    for name in ("episodes.jsonl", "episodes.csv", "run.json", "summary.json", "leaderboard.md"):
        assert os.stat(full4 / name).st_mode & 0o777 == want, name
