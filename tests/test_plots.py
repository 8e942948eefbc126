"""Leaderboard figures (baselines/evaluation/plots.py) and the plan figure: they run on small record sets and
write PNGs; the outlier rule that keeps ordinary agents readable."""

import math

import numpy as np
import pytest

from baselines.evaluation.plots import (
    agent_styles,
    clip_limit,
    plot_gallery,
    plot_profile,
    plot_strata,
)
from baselines.evaluation.ranking import summarize

PNG = b"\x89PNG\r\n\x1a\n"
AGENTS = {"good": 3.0, "also-good": 3.3, "bad": 35.0}  # detour RMSE scale (cm) per agent
STRATA = [
    {"n_obstacles": "1", "placement": "centre", "size": "small", "shape": "circle",
     "difficulty": "easy"},
    {"n_obstacles": "2", "placement": "offset", "size": "large", "shape": "polygon",
     "difficulty": "hard"},
]


def _scene(index: int) -> dict:
    x = np.linspace(0.0, 60.0, 121)
    y = np.where(np.abs(x - 30) < 10, 4.0 * np.cos((x - 30) / 10 * math.pi / 2) ** 2, 0.0)
    box = [[28.0, -0.5], [31.0, -0.5], [31.0, 0.5], [28.0, 0.5]]
    return {"track": [[0.0, 0.0], [60.0, 0.0]], "obstacles": [box],
            "reference": {"x": x.tolist(), "y": (y * (1 + 0.1 * index)).tolist()}}


def _records(n_scenarios: int = 6, trajectories: bool = True) -> list[dict]:
    rng = np.random.default_rng(0)
    recs = []
    for i in range(n_scenarios):
        scene = _scene(i)
        for agent, scale in AGENTS.items():
            err = scale * (1 + 0.2 * rng.random())
            collided = agent == "bad" and i == 1
            m = {"lateral_max_cm": 2 * err, "lateral_rmse_cm": err, "lateral_mean_cm": err,
                 "lateral_p95_cm": 1.5 * err, "detour_lateral_rmse_cm": err,
                 "detour_lateral_mean_cm": err, "detour_lateral_max_cm": 2 * err,
                 "detour_lateral_p95_cm": 1.5 * err, "collision": collided,
                 "collisions": int(collided), "reached_end": not collided,
                 "termination": "collision" if collided else "success",
                 "mean_speed_mps": 1.0, "nominal_speed_mps": 1.0, "duration_s": 60.0,
                 "min_clearance_m": 1.0, "heading_rms_rad": 0.01, "heading_max_rad": 0.02}
            r = {"agent": agent, "member": "", "index": i, "scenario_id": f"test/{i}",
                 "strata": STRATA[i % 2], "metrics": m, "compute_ms_per_step": 0.01}
            if trajectories and i < 4:
                ref = scene["reference"]
                r["scene"] = scene
                r["trajectory"] = {"x": ref["x"], "y": (np.asarray(ref["y"]) + err / 100).tolist()}
            recs.append(r)
    return recs


@pytest.fixture(scope="module")
def records():
    return _records()


@pytest.fixture(scope="module")
def summary(records):
    return summarize(records, resamples=50, seed=0)


def test_profile_writes_png(tmp_path, records, summary):
    path = tmp_path / "profile.png"
    plot_profile(records, summary["order"], path)
    assert path.read_bytes()[:8] == PNG


def test_strata_writes_png_with_an_outlier_and_without(tmp_path, records, summary):
    path = tmp_path / "strata.png"
    plot_strata(summary, path)
    assert path.read_bytes()[:8] == PNG
    calm = summarize([r for r in records if r["agent"] != "bad"], resamples=50, seed=0)
    plot_strata(calm, tmp_path / "calm.png")
    assert (tmp_path / "calm.png").read_bytes()[:8] == PNG


def test_gallery_writes_png_and_says_when_there_is_nothing_to_draw(tmp_path, records, summary):
    path = tmp_path / "gallery.png"
    assert plot_gallery(records, summary["order"], path) is True
    assert path.read_bytes()[:8] == PNG
    empty = tmp_path / "none.png"
    assert plot_gallery(_records(trajectories=False), summary["order"], empty) is False
    assert not empty.exists()
    one = [r for r in records if r["index"] == 0 and r["agent"] == "good"]
    assert plot_gallery(one, ["good"], tmp_path / "one.png") is True


def test_figures_leave_no_temporaries(tmp_path, records, summary):
    plot_profile(records, summary["order"], tmp_path / "p.png")
    plot_strata(summary, tmp_path / "s.png")
    plot_gallery(records, summary["order"], tmp_path / "g.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.png", "p.png", "s.png"]


def test_clip_limit_clips_only_an_outlier():
    assert clip_limit({"a": 4.0, "b": 4.5, "c": 5.1}) is None  # nobody stands out
    assert clip_limit({"a": 4.0, "b": 4.5, "c": 50.0}) == pytest.approx(1.3 * 4.5)
    assert clip_limit({"a": 4.0, "b": 4.5, "c": 5.0, "d": 40.0, "e": 60.0}) == pytest.approx(
        1.3 * 5.0)
    assert clip_limit({"a": 4.0}) is None
    assert clip_limit({"a": 4.0, "b": math.nan, "c": 60.0}) is None  # two finite: median 32


def test_agent_styles_distinct_and_stable():
    names = ["ppo", "best-constant", "adaptive-pp", "rpp", "paper", "stanley"]
    st = agent_styles(names)
    pairs = {(s["color"], str(s["ls"])) for s in st.values()}
    assert len(pairs) == len(names)
    assert len({s["color"] for s in st.values()}) == len(names)
    assert agent_styles(names[:3]) == {n: st[n] for n in names[:3]}


def test_plan_figure_one_legend_entry_per_kind(tmp_path):
    from tractor_gym.planning.planner import plan
    from tractor_gym.plotting import plan_figure, save_plan_figure
    from tractor_gym.scenario import scenario_from_mapping

    sc = scenario_from_mapping({
        "track": {"start": [0, 0], "end": [100, 0]}, "work_width": 3.0, "worked_side": "left",
        "obstacles": [{"circle": {"center": [30, 0], "radius": 0.3}},
                      {"circle": {"center": [33, 0.5], "radius": 0.3}},
                      {"circle": {"center": [70, 0.2], "radius": 0.4}}],
        "vehicle": "df2204", "speed": 1.0})
    p = plan(sc)
    assert p.status == "ok" and sum(p.diagnostics["rounded"]) >= 2 and len(p.detours) == 2
    fig = plan_figure(p, sc)
    top, bottom = fig.axes[:2]
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert len(labels) == len(set(labels))
    assert "OFC rounded up to R_min" in labels and "QP corridor" in labels
    assert "detour window" in [t.get_text() for t in bottom.get_legend().get_texts()]
    out = save_plan_figure(p, tmp_path / "plan.png", sc)
    assert out.read_bytes()[:8] == PNG
