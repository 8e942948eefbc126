"""The learned rows' quality bar (baselines.ppo_report) on hand-made leaderboard records: its
numbers equal a direct computation, the targets follow them, the files go where they should."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from baselines.evaluation.stats import iqm, paired_bootstrap_diff
from baselines.training import ppo_report
from tractor_gym.conditions import FieldConditions, draw_conditions

N = 24
HASH = "a" * 64
DIFF = ("easy", "medium", "hard")
RESAMPLES = 300


def _rec(agent, index, rmse, member="", collision=False, success=True, params=None):
    cond = draw_conditions("test", index).to_dict()
    nominal = cond["nominal_speed_mps"]
    return {
        "agent": agent,
        "member": member,
        "agent_params": params or {},
        "uses_map": False,
        "split": "test",
        "split_hash": HASH,
        "realism": "field",
        "index": index,
        "strata": {"difficulty": DIFF[index % 3], "n_obstacles": "1"},
        "true_conditions": cond,
        "metrics": {
            "detour_lateral_rmse_cm": rmse,
            "lateral_rmse_cm": rmse,
            "collision": collision,
            "collisions": int(collision),
            "reached_end": not collision,
            "termination": "collision" if collision else "end",
            "mean_speed_mps": nominal * (0.96 if success else 0.9),
            "nominal_speed_mps": nominal,
        },
    }


@pytest.fixture()
def world():
    """Per-scenario detour RMSE (cm) of every row (learned rows: one column per seed)."""
    rng = np.random.default_rng(3)
    base = rng.uniform(4.0, 12.0, N)
    return {
        "paper": base * 1.3,
        "best-constant": base * 1.1,
        "adaptive-pp": base,  # the best pursuit agent
        "rpp": base * 1.05 + 0.5,
        "mpc": base * 0.6,
        "ppo": base[:, None] * np.array([0.78, 0.80, 0.86]) + rng.normal(0, 0.1, (N, 3)),
        "ppo-mpc-residual": base[:, None] * np.array([0.7, 0.75, 0.8]),
    }


def _write_run(path: Path, world, collide=(), fail=()) -> Path:
    """A run directory with episodes.jsonl for ``world``; ``collide`` / ``fail``: (agent, member,
    index) episodes that collide / are too slow."""
    path.mkdir(parents=True, exist_ok=True)
    recs = []
    for agent, vals in world.items():
        vals = np.asarray(vals)
        if vals.ndim == 1:
            for i in range(N):
                recs.append(
                    _rec(
                        agent,
                        i,
                        float(vals[i]),
                        collision=(agent, "", i) in collide,
                        success=(agent, "", i) not in fail,
                    )
                )
        else:
            params = (
                {"residual": "mpc"} if agent == "ppo-mpc-residual" else {"residual": "adaptive-pp"}
            )
            for j in range(vals.shape[1]):
                m = f"seed{j}"
                for i in range(N):
                    recs.append(
                        _rec(
                            agent,
                            i,
                            float(vals[i, j]),
                            member=m,
                            params=params,
                            collision=(agent, m, i) in collide,
                            success=(agent, m, i) not in fail,
                        )
                    )
    (path / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return path


def _strata():
    return [DIFF[i % 3] for i in range(N)]


def test_ppo_numbers_equal_a_direct_computation(tmp_path, world):
    run = _write_run(tmp_path / "run", world)
    bar = ppo_report.quality_bar(run, None, resamples=RESAMPLES)
    e = bar["rows"]["ppo"]
    c = e["comparison"]
    assert c["reference"] == "adaptive-pp"
    assert c["candidates"]["adaptive-pp"] == pytest.approx(iqm(world["adaptive-pp"]))
    a = world["ppo"].mean(axis=1)  # seeds averaged per scenario
    b = world["adaptive-pp"]
    assert c["iqm"] == pytest.approx(iqm(a))
    assert c["pooled_iqm"] == pytest.approx(iqm(world["ppo"]))  # the leaderboard's pooling
    assert c["ref_iqm"] == pytest.approx(iqm(b))
    assert c["rel"] == pytest.approx(iqm(a) / iqm(b) - 1.0)
    d = paired_bootstrap_diff(a, b, "iqm", _strata(), RESAMPLES, 0)
    assert c["diff"] == pytest.approx(d["diff"])
    assert c["ci95"] == pytest.approx(d["ci95"])
    assert c["ci95"][1] < 0
    for j in range(3):
        s = c["per_seed"][f"seed{j}"]
        assert s["iqm"] == pytest.approx(iqm(world["ppo"][:, j]))
        assert s["rel"] == pytest.approx(iqm(world["ppo"][:, j]) / iqm(b) - 1.0)
    assert (c["rel"] <= -0.15) == e["targets"]["rel"]
    assert e["targets"] == {"rel": True, "ci": True, "collisions": True, "success": True}
    assert e["met"] and e["residual"] == "adaptive-pp"
    assert c["collisions"] == {"k": 0, "n": 3 * N, "rate": 0.0}
    assert c["successes"]["k"] == 3 * N


def test_second_row_against_mpc(tmp_path, world):
    run = _write_run(tmp_path / "run", world)
    e = ppo_report.quality_bar(run, None, resamples=RESAMPLES)["rows"]["ppo-mpc-residual"]
    c = e["comparison"]
    a = world["ppo-mpc-residual"].mean(axis=1)
    assert c["reference"] == "mpc"
    assert c["ratio"] == pytest.approx(iqm(a) / iqm(world["mpc"]))
    assert c["ratio"] > 1.0  # 0.75 / 0.6 = 1.25: within 1.3 x mpc, but a residual on mpc needs < 1
    assert e["targets"]["ratio"] is False and e["targets"]["ci"] is False and not e["met"]
    md = ppo_report.report_markdown(
        ppo_report.quality_bar(run, None, resamples=RESAMPLES), "cmd", "abc1234"
    )
    sec = md.split("### `ppo-mpc-residual`")[1]
    assert "NOT MET" in sec and "< 1.0 (a residual on `mpc`)" in sec
    assert "| dead_time_s (s) |" in sec  # the breakdown of a row that misses a target


def test_second_row_not_on_mpc_uses_the_ratio_target(tmp_path, world):
    run = _write_run(tmp_path / "run", world)
    lines = (run / "episodes.jsonl").read_text().replace('"residual": "mpc"', '"history": 8')
    (run / "episodes.jsonl").write_text(lines)
    e = ppo_report.quality_bar(run, None, resamples=RESAMPLES)["rows"]["ppo-mpc-residual"]
    assert e["residual"] is None
    assert set(e["targets"]) == {"ratio", "collisions"}
    assert e["targets"]["ratio"] and e["met"]  # 1.25 <= 1.3


def test_collisions_and_slow_episodes_miss_the_targets(tmp_path, world):
    run = _write_run(
        tmp_path / "run",
        world,
        collide={("ppo", "seed1", 5)},
        fail={("ppo", "seed0", 2), ("ppo", "seed2", 7)},
    )
    bar = ppo_report.quality_bar(run, None, resamples=RESAMPLES)
    e = bar["rows"]["ppo"]
    c = e["comparison"]
    assert c["collisions"]["k"] == 1 and c["ref_collisions"]["k"] == 0
    assert c["successes"]["k"] == 3 * N - 3  # the collision is not a success either
    assert e["targets"]["collisions"] is False and e["targets"]["success"] is False
    assert not e["met"]
    # breakdown: each level's IQMs are those of its scenarios
    g = next(x for x in c["breakdown"] if x["key"] == "dead_time_s" and x["n"] > 2)
    sel = [
        i
        for i in range(N)
        if FieldConditions.from_mapping(draw_conditions("test", i).to_dict()).levels()[
            "dead_time_s"
        ]
        == g["level"]
    ]
    assert g["n"] == len(sel)
    assert g["iqm"] == pytest.approx(iqm(world["ppo"][sel].mean(axis=1)))
    assert g["ref_iqm"] == pytest.approx(iqm(world["adaptive-pp"][sel]))
    hard = next(x for x in c["breakdown"] if x["key"] == "difficulty" and x["level"] == "hard")
    assert hard["n"] == N // 3


def test_ppo_that_is_not_enough_better_misses_the_relative_target(tmp_path, world):
    world = dict(world, ppo=world["adaptive-pp"][:, None] * np.array([0.9, 0.92, 0.94]))
    e = ppo_report.quality_bar(_write_run(tmp_path / "run", world), None, resamples=RESAMPLES)[
        "rows"
    ]["ppo"]
    assert e["comparison"]["rel"] == pytest.approx(-0.08)
    assert e["targets"]["rel"] is False and e["targets"]["ci"] is True and not e["met"]


def _oracle(path: Path, values, **over) -> Path:
    doc = {
        "split": "test",
        "split_hash": HASH,
        "realism": "field",
        "git_commit": "f" * 40,
        "scenarios": [
            {
                "index": i,
                "detour_lateral_rmse_cm": float(v),
                "success": True,
                "mean_speed_mps": 0.97 * draw_conditions("test", i).nominal_speed_mps,
            }
            for i, v in enumerate(values)
        ],
    }
    doc.update(over)
    path.write_text(json.dumps(doc))
    return path


def test_oracle_gap_fraction(tmp_path, world):
    run = _write_run(tmp_path / "run", world)
    o = world["adaptive-pp"] * 0.7
    bar = ppo_report.quality_bar(run, _oracle(tmp_path / "oracle.json", o), resamples=RESAMPLES)
    g = bar["rows"]["ppo"]["oracle"]
    a, b = world["ppo"].mean(axis=1), world["adaptive-pp"]
    assert g["n"] == N
    assert g["oracle_iqm"] == pytest.approx(iqm(o))
    assert g["fraction_closed"] == pytest.approx((iqm(b) - iqm(a)) / (iqm(b) - iqm(o)))
    assert 0.0 < g["fraction_closed"] < 1.0 and not g["beyond"]
    assert g["scenarios_below_oracle"] == int((a < o).sum())
    # an oracle above the learned row: it goes beyond the line
    bar = ppo_report.quality_bar(
        run, _oracle(tmp_path / "o2.json", world["adaptive-pp"] * 0.9), resamples=RESAMPLES
    )
    g = bar["rows"]["ppo"]["oracle"]
    assert g["fraction_closed"] > 1.0 and g["beyond"]
    assert g["speed_ratio"] == pytest.approx(0.96) and g["oracle_speed_ratio"] == pytest.approx(
        0.97
    )
    assert g["oracle_successes"] == {"k": N, "n": N, "rate": 1.0}
    md = ppo_report.report_markdown(bar, "cmd", "abc1234")
    assert "goes **beyond** the line" in md and "bought with speed" not in md
    # below the line but slower than the success rule: the report says what bought it
    slow = _write_run(tmp_path / "slow", world, fail={("ppo", "seed0", i) for i in range(N)})
    bar = ppo_report.quality_bar(slow, tmp_path / "o2.json", resamples=RESAMPLES)
    assert bar["rows"]["ppo"]["oracle"]["successes"]["k"] == 2 * N
    assert "accuracy bought with speed" in ppo_report.report_markdown(bar, "cmd", "abc1234")


@pytest.mark.parametrize(
    ("over", "why"),
    [
        ({"split": "val"}, "is for split 'val'"),
        ({"realism": "realistic"}, "is for realism"),
        ({"split_hash": "b" * 64}, "matches no record"),
    ],
)
def test_oracle_from_another_run_is_not_compared(tmp_path, world, over, why):
    run = _write_run(tmp_path / "run", world)
    path = _oracle(tmp_path / "oracle.json", world["mpc"], **over)
    e = ppo_report.quality_bar(run, path, resamples=RESAMPLES)["rows"]["ppo"]
    assert "oracle" not in e and why in e["oracle_source"]
    missing = ppo_report.quality_bar(run, tmp_path / "nope.json", resamples=RESAMPLES)
    assert "no oracle file" in missing["rows"]["ppo"]["oracle_source"]


def test_cli_writes_the_report_to_the_run_and_the_doc_only_on_request(
    tmp_path, world, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    run = _write_run(tmp_path / "run", world)
    assert ppo_report.main([str(run), "--oracle", "none", "--resamples", "200"]) == 0
    text = (run / "ppo_report.md").read_text()
    assert text.startswith(ppo_report.START) and text.rstrip().endswith(ppo_report.END)
    assert "python -m baselines.ppo_report" in text and " at git " in text
    assert "### `ppo` (3 seeds, a residual on `adaptive-pp`): **MET**" in text
    assert f"this run has {N} `test` scenarios under `field`" in text  # not the targets' 200
    assert not (tmp_path / "docs").exists() and not (run / ".lock").exists()
    doc = tmp_path / "ppo.md"
    doc.write_text(f"# PPO\n\nbefore\n\n{ppo_report.START}\nold\n{ppo_report.END}\n\nafter\n")
    out = tmp_path / "elsewhere.md"
    assert (
        ppo_report.main(
            [
                str(run),
                "--oracle",
                "none",
                "--resamples",
                "200",
                "--doc",
                str(doc),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    new = doc.read_text()
    assert "old" not in new and new.startswith("# PPO\n\nbefore\n\n") and new.endswith("after\n")
    section = new.split(ppo_report.START)[1].split(ppo_report.END)[0]
    tables = lambda t: [ln for ln in t.splitlines() if ln.startswith(("|", "###"))]  # noqa: E731
    assert tables(section) == tables(out.read_text()) and len(tables(section)) > 10
    capsys.readouterr()
    assert ppo_report.main([str(run), "--resamples", "5"]) == 2
    assert "--resamples must be >= 100" in capsys.readouterr().err


def test_a_run_without_learned_rows_is_a_usage_error(tmp_path, world, capsys):
    run = _write_run(tmp_path / "run", {k: v for k, v in world.items() if not k.startswith("ppo")})
    assert ppo_report.main([str(run), "--oracle", "none"]) == 2
    assert "no episodes of a learned row" in capsys.readouterr().err


def test_the_run_is_locked_only_while_the_report_is_written_into_it(tmp_path, world, monkeypatch):
    run = _write_run(tmp_path / "run", world)
    taken = []
    real = ppo_report.RunLock

    class Spy(real):
        def acquire(self):
            taken.append(self.dir)
            return super().acquire()

    monkeypatch.setattr(ppo_report, "RunLock", Spy)
    out = tmp_path / "report.md"
    assert ppo_report.main([str(run), "--oracle", "none", "--out", str(out)]) == 0
    assert taken == [] and "### `ppo`" in out.read_text()  # elsewhere: a read-only run will do
    assert ppo_report.main([str(run), "--oracle", "none"]) == 0
    assert taken == [run] and (run / "ppo_report.md").is_file() and not (run / ".lock").exists()
