"""Issue 15 on the leaderboard: what agents are told (privileged flag), field conditions in the
records, the bound row, the score-2.0 speed rule, the per-condition breakdown and the oracle."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
import pytest

from baselines.agents.base import Agent, action_mapper_from, agent_info, is_privileged, strip_info
from baselines.evaluation.breakdown import condition_levels, condition_spread
from baselines.evaluation.oracle import pick
from baselines.evaluation.ranking import summarize
from baselines.evaluation.records import SUCCESS_MIN_SPEED_RATIO, episode_success
from baselines.evaluation.report import BOUND_LABEL, leaderboard_markdown, leaderboard_table
from baselines.evaluation.workers import evaluate
from tractor_gym.conditions import draw_conditions


def _true_keys(obj: Any, path: str = "") -> list[str]:
    """Every ``true_*`` key in a (nested) mapping."""
    out: list[str] = []
    if isinstance(obj, Mapping):
        for k, v in obj.items():
            if str(k).startswith("true_"):
                out.append(path + str(k))
            out += _true_keys(v, path + str(k) + ".")
    return out


class SpyAgent(Agent):
    """Drives straight at the nominal speed for a few steps' worth and remembers every ``true_*``
    key and the reset info's ``true_conditions`` it was shown."""

    name = "spy"
    env_config: ClassVar[dict] = {"action_type": "steering", "max_lateral_error_m": 100.0}

    def reset(self, info: dict) -> None:
        self.codec = action_mapper_from(info)
        self.v = float(info["nominal_speed_mps"])
        self.seen = set(_true_keys(info))
        self.conditions = info.get("true_conditions")
        self.metrics_seen = "episode_metrics" in info

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self.seen |= set(_true_keys(info))
        self.metrics_seen |= "episode_metrics" in info
        return self.codec.to_action(0.0, self.v)

    def params(self) -> dict:
        return {"v": getattr(self, "v", None)}


class PrivilegedSpy(SpyAgent):
    name = "spy-truth"
    privileged: ClassVar[bool] = True


class TruthySpy(SpyAgent):
    """A truthy non-bool is not the explicit flag."""

    name = "spy-truthy"
    privileged = 1  # type: ignore[assignment]


def test_agent_info_strips_true_keys_unless_privileged():
    info = {"true_pose": (1, 2, 3), "pose": (0, 0, 0), "nested": {"true_slip": 0.1, "x": 1},
            "episode_metrics": {"success": True}, "true_conditions": {"dead_time_s": 0.2}}
    plain = agent_info(info, SpyAgent())
    assert _true_keys(plain) == [] and "episode_metrics" not in plain
    assert plain == strip_info(info) and plain["nested"] == {"x": 1}
    assert agent_info(info, TruthySpy()) == plain  # only the explicit flag counts
    full = agent_info(info, PrivilegedSpy())
    assert {"true_pose", "true_conditions"} <= set(full) and "episode_metrics" not in full
    assert is_privileged(PrivilegedSpy()) and not is_privileged(SpyAgent())
    assert not is_privileged(TruthySpy())


def _run(agent: Agent, indices=(0, 1)) -> list[dict]:
    # a spy records what the worker's copy saw: run in this process (jobs=1 keeps the object)
    from baselines.evaluation.workers import EpisodeWorker, Task, prepare_run

    run = prepare_run({"k": agent}, "val", "df2204", "field")
    worker = EpisodeWorker(run)
    recs: list[dict] = []
    seen: list[set] = []
    conds: list[Any] = []
    try:
        for i in indices:
            worker.run_task(Task(i, ("k",)), recs.append)
            a = run.agents["k"]
            seen.append(set(a.seen))
            conds.append(a.conditions)
            assert not a.metrics_seen  # no agent ever sees the score
    finally:
        worker.close()
    for r, s, c in zip(recs, seen, conds):
        r["_seen"], r["_conditions"] = s, c
    return recs


def test_non_privileged_agent_sees_no_true_key_and_records_say_so():
    recs = _run(SpyAgent())
    for r in recs:
        assert r["_seen"] == set() and r["_conditions"] is None
        assert r["privileged"] is False


def test_privileged_agent_gets_the_truth_and_records_say_so():
    recs = _run(PrivilegedSpy())
    for r in recs:
        assert "true_pose" in r["_seen"] and "true_conditions" in r["_seen"]
        # the drawn actuator/slip/RTK values in force (dead time in whole physics steps)
        want = draw_conditions("val", r["index"]).realism_overrides()
        assert r["_conditions"] == pytest.approx(want)
        assert r["privileged"] is True


def test_conditions_in_records_are_per_scenario_and_independent_of_the_agent():
    a = evaluate(SpyAgent(), "val", indices=[0, 1, 2], realism="field", progress=False)
    b = evaluate("best-constant", "val", indices=[0, 1, 2], realism="field", progress=False)
    for ra, rb in zip(a, b):
        c = draw_conditions("val", ra["index"])
        want = {**c.to_dict(), **c.realism_overrides()}  # as applied: dead time in whole steps
        assert ra["true_conditions"] == pytest.approx(want)
        assert rb["true_conditions"] == ra["true_conditions"]
        # the scenario's nominal speed is the drawn working speed
        assert ra["metrics"]["nominal_speed_mps"] == pytest.approx(want["nominal_speed_mps"])
    assert a[0]["true_conditions"] != a[1]["true_conditions"]  # they vary
    # a second run gives the same conditions (a pure function of (split, index))
    c = evaluate("best-constant", "val", indices=[2], realism="field", progress=False)
    assert c[0]["true_conditions"] == b[2]["true_conditions"]


@pytest.mark.parametrize(
    ("ratio", "ok"), [(0.96, True), (0.9501, True), (0.9499, False), (0.85, False)]
)
def test_success_needs_095_of_the_nominal_speed(ratio, ok):
    assert SUCCESS_MIN_SPEED_RATIO == 0.95
    m = {"reached_end": True, "collision": False, "termination": "success",
         "nominal_speed_mps": 1.3, "mean_speed_mps": ratio * 1.3}
    assert episode_success(m) is ok


def _synthetic(name: str, rmse: list[float], privileged: bool = False) -> list[dict]:
    out = []
    for i, e in enumerate(rmse):
        out.append({
            "agent": name, "member": "", "index": i, "split": "val", "uses_map": True,
            "privileged": privileged,
            "strata": {"difficulty": ["easy", "hard"][i % 2], "n_obstacles": "1",
                       "placement": "centre", "size": "small", "shape": "circle"},
            "true_conditions": draw_conditions("val", i).to_dict(),
            "metrics": {"collision": False, "collisions": 0, "reached_end": True,
                        "termination": "success", "mean_speed_mps": 1.0,
                        "nominal_speed_mps": 1.0, "detour_lateral_rmse_cm": e,
                        "lateral_rmse_cm": e, "lateral_max_cm": 2 * e, "duration_s": 60.0},
            "compute_ms_per_step": 0.01,
        })
    return out


def test_bound_row_is_shown_below_and_never_ranked():
    n = 30
    rng = np.random.default_rng(1)
    base = rng.uniform(4, 8, n)
    recs = (
        _synthetic("pursuit", list(base))
        + _synthetic("mpc", list(base * 0.3))
        + _synthetic("mpc-truth", list(base * 0.05), privileged=True)
    )
    s = summarize(recs, resamples=200)
    assert s["order"] == ["mpc", "pursuit"] and s["bounds"] == ["mpc-truth"]
    b = s["agents"]["mpc-truth"]
    assert b["rank"] is None and b["privileged"] is True and b["tied_with"] == []
    assert s["agents"]["mpc"]["rank"] == 1  # the far better bound does not take rank 1
    table = leaderboard_table(s).splitlines()
    assert BOUND_LABEL in table[-1] and "mpc-truth" in table[-1]  # the last row
    assert "sees the truth" in leaderboard_markdown(s)


def test_per_condition_breakdown_and_spread():
    n = 30
    recs = _synthetic("a", [1.0 + i for i in range(n)])
    s = summarize(recs, resamples=100)
    pc = s["agents"]["a"]["per_condition"]
    assert set(pc) == set(condition_levels(recs[0]))
    for key, groups in pc.items():
        assert sum(g["n_scenarios"] for g in groups.values()) == n, key
    # the groups hold exactly the scenarios of each level
    dead = [condition_levels(r)["dead_time_s"] for r in recs]
    for lev, g in pc["dead_time_s"].items():
        sel = [r["metrics"]["detour_lateral_rmse_cm"] for r, d in zip(recs, dead) if d == lev]
        assert g["n_scenarios"] == len(sel)
        assert g["detour_lateral_rmse_cm"]["mean"] == pytest.approx(np.mean(sel))
    spread = s["conditions"]
    assert spread["n_scenarios"] == n
    dt = [draw_conditions("val", i).dead_time_s for i in range(n)]
    c = spread["conditions"]["dead_time_s"]
    assert c["min"] == pytest.approx(min(dt)) and c["max"] == pytest.approx(max(dt))
    assert sum(c["levels"].values()) == n
    sb = spread["conditions"]["slip_bias_rad"]
    assert sb["unit"] == "deg" and sb["abs_max"] <= 3.0 + 1e-9
    assert condition_spread(_synthetic("b", [1.0]) [:0]) == {}
    md = leaderboard_markdown(s)
    assert "by field condition" in md and "dead_time_s" in md


def test_oracle_picks_safety_then_success_then_rmse():
    def v(coll, succ, rmse):
        return {"collision_rate": coll, "success_rate": succ, "detour_lateral_rmse_cm": rmse}

    assert pick([v(1, 0, 0.5), v(0, 0, 3.0), v(0, 1, 9.0)]) == 2
    assert pick([v(0, 1, 4.0), v(0, 1, 2.0), v(0, 1, 2.0)]) == 1  # first wins ties
    assert pick([v(0, 1, math.nan), v(0, 1, 7.0)]) == 1


def test_tuning_grids_can_meet_the_speed_rule_and_build():
    from baselines.evaluation.tune import GRIDS, build

    for name, spec in GRIDS.items():
        assert spec["realism"] == "field", name
        speeds = spec["grid"].get("speed_ratio") or [spec["fixed"]["speed_ratio"]]
        # commanding exactly 0.95 leaves ~0.0005 of margin: every grid speed is above it
        assert min(speeds) > SUCCESS_MIN_SPEED_RATIO + 0.005, name
        p = {**spec["fixed"], **{k: v[-1] for k, v in spec["grid"].items()}}
        agent = build(name, p)
        assert {k: agent.params()[k] for k in p} == pytest.approx(p), name
    # rpp slows in curves and near obstacles: it is offered no command below nominal
    assert min(GRIDS["rpp"]["grid"]["speed_ratio"]) >= 1.0


def test_an_agent_cannot_choose_its_conditions():
    from baselines.evaluation.episodes import effective_config

    class Picky(SpyAgent):
        env_config: ClassVar[dict] = {"action_type": "pursuit", "realism": "ideal"}

    cfg = effective_config(Picky(), "test", "df2204", "field")
    assert cfg["realism"] == "field" and cfg["action_type"] == "pursuit"
    assert effective_config(Picky(), "test", "df2204", "realistic")["realism"] == "realistic"
