"""Bounded scenario input (issue 13 items 6 and 7): documented limits checked before any work,
and inputs that used to be accepted silently wrong, or rejected with a confusing message."""

from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym.limits import LIMITS, LimitError, Limits, check_tree, parse_json, parse_yaml
from tractor_gym.scenario import load_scenario, read_mission_csv, scenario_from_mapping

BASE = "track: {start: [0, 0], end: [60, 0]}\nworked_side: left\n"
MAP = {"track": {"start": [0.0, 0.0], "end": [60.0, 0.0]}, "worked_side": "left"}


def write(tmp_path: Path, name: str, text: str | bytes) -> Path:
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def alias_bomb(levels: int = 9) -> str:
    lines = ['  a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    names = "abcdefghijklmnop"
    for p, c in itertools.pairwise(names[:levels]):
        lines.append(f"  {c}: &{c} [{', '.join(['*' + p] * 9)}]")
    return "metadata:\n" + "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------- item 6
def test_alias_bomb_under_metadata_is_refused(tmp_path) -> None:
    """9 levels of 9 aliases: 9^9 = 387M strings once expanded; refused while parsing."""
    p = write(tmp_path, "bomb.yaml", BASE + alias_bomb())
    with pytest.raises(ValueError, match="alias"):
        load_scenario(p)
    env = gym.make("tractor_gym:TractorAvoid-v0")
    with pytest.raises(ValueError, match="alias"):
        env.reset(seed=0, options={"scenario": str(p)})
    env.close()


def test_harmless_single_alias_is_refused_too(tmp_path) -> None:
    text = "track: &t {start: [0, 0], end: [60, 0]}\nworked_side: left\nmetadata: {copy: *t}\n"
    with pytest.raises(ValueError, match=r"alias \(\*name\) of the anchor \(&name\) at line 1"):
        load_scenario(write(tmp_path, "a.yaml", text))


def test_shared_references_from_python_stop_at_the_node_limit() -> None:
    """The same bomb built in Python (shared lists) is walked only up to the limit."""
    x: list = ["lol"] * 9
    for _ in range(8):
        x = [x] * 9
    with pytest.raises(LimitError, match="max_metadata_nodes") as err:
        scenario_from_mapping({**MAP, "metadata": {"bomb": x}})
    assert err.value.limit == "max_metadata_nodes"


def test_metadata_text_limit() -> None:
    big = {"notes": "x" * (LIMITS.max_metadata_bytes + 1)}
    with pytest.raises(LimitError, match="max_metadata_bytes"):
        scenario_from_mapping({**MAP, "metadata": big})
    ok = scenario_from_mapping({**MAP, "metadata": {"notes": "x" * 1000, "n": [1, 2, 3]}})
    assert ok.to_dict()["metadata"] == {"notes": "x" * 1000, "n": [1, 2, 3]}


def test_million_metre_track_is_refused(tmp_path) -> None:
    p = write(
        tmp_path, "long.yaml", "track: {start: [0, 0], end: [1000000, 0]}\nworked_side: left\n"
    )
    with pytest.raises(LimitError, match=r"track length 1000000.0 m exceeds .*max_track_length_m"):
        load_scenario(p)
    ok = scenario_from_mapping({**MAP, "track": {"start": [0, 0], "end": [4000, 0]}})
    assert ok.track.length == 4000.0


def test_50_mb_obstacle_list_is_refused_by_size_before_reading(tmp_path) -> None:
    row = "  - circle: {center: [30, 5], radius: 0.5}\n"
    p = write(tmp_path, "big.yaml", BASE + "obstacles:\n" + row * (50_000_000 // len(row)))
    assert p.stat().st_size > 50_000_000
    with pytest.raises(LimitError, match=r"\d+ bytes exceeds limits.max_file_bytes = 1048576"):
        load_scenario(p)


def test_obstacle_and_vertex_counts() -> None:
    obstacles = [{"circle": {"center": [30.0, 5.0], "radius": 0.1}}] * 1_000_000
    with pytest.raises(LimitError, match=r"1000000 obstacles exceeds limits.max_obstacles = 100"):
        scenario_from_mapping({**MAP, "obstacles": obstacles})
    ring = [[30 + 2 * math.cos(t), 8 + 2 * math.sin(t)] for t in np.linspace(0, 6.28, 65)[:-1]]
    assert len(ring) == 64
    scenario_from_mapping({**MAP, "obstacles": [{"polygon": ring}]})  # at the limit: fine
    ring65 = [[30 + 2 * math.cos(t), 8 + 2 * math.sin(t)] for t in np.linspace(0, 6.28, 66)[:-1]]
    with pytest.raises(LimitError, match=r"obstacles\[0\].polygon: 65 points .*max_polygon_vert"):
        scenario_from_mapping({**MAP, "obstacles": [{"polygon": ring65}]})
    t60 = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    many = [
        {"polygon": np.column_stack([x + 0.4 * np.cos(t60), 9 + 0.4 * np.sin(t60)]).tolist()}
        for x in range(1, 60, 3)
    ] * 2  # 40 obstacles (within max_obstacles) of 60 vertices each: 2400 in all
    with pytest.raises(LimitError, match=r"2400 polygon vertices exceeds .*max_total_polygon"):
        scenario_from_mapping({**MAP, "obstacles": many})
    boundary = [[math.cos(t) * 100 + 30, math.sin(t) * 100] for t in np.linspace(0, 6.28, 300)]
    with pytest.raises(LimitError, match="max_boundary_vertices"):
        scenario_from_mapping({**MAP, "boundary": boundary})
    with pytest.raises(LimitError, match="max_track_points"):
        scenario_from_mapping({**MAP, "track": {"points": [[i * 0.1, 0.0] for i in range(20_001)]}})


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_100k_deep_nesting_is_a_limit_error_not_a_recursion_error(tmp_path, suffix) -> None:
    deep = "[" * 100_000 + "]" * 100_000
    if suffix == ".json":
        text = json.dumps({**MAP, "metadata": {"x": 0}}).replace("0}}", deep + "}}")
    else:
        text = BASE + "metadata: {x: " + deep + "}\n"
    with pytest.raises(LimitError, match=r"nesting depth 1000\d\d exceeds .*max_nesting_depth"):
        load_scenario(write(tmp_path, "deep" + suffix, text))


def test_deep_block_yaml_and_python_nesting() -> None:
    """Block-style nesting (no brackets) is caught after parsing, as is a nested Python value."""
    text = (
        BASE
        + "metadata:\n"
        + "".join(" " * i + f"k{i}:\n" for i in range(1, 60))
        + "  " * 31
        + " v\n"
    )
    with pytest.raises(LimitError, match="max_nesting_depth"):
        parse_yaml(text, "t")
    x: list = []
    for _ in range(100_000):
        x = [x]
    with pytest.raises(LimitError, match="max_nesting_depth"):
        scenario_from_mapping({**MAP, "metadata": {"x": x}})


def test_limit_error_is_a_value_error_naming_the_limit() -> None:
    err = LimitError("thing: 7", "max_obstacles")
    assert isinstance(err, ValueError)
    assert str(err) == "thing: 7 exceeds limits.max_obstacles = 100 (see docs/scenarios.md#limits)"
    with pytest.raises(AssertionError):
        LimitError("x", "max_nonsense")


@settings(max_examples=40, deadline=None)
@given(
    st.recursive(
        st.integers() | st.text(max_size=5),
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c, max_size=3),
        max_leaves=30,
    )
)
def test_check_tree_counts_every_value(tree) -> None:
    def count(x) -> int:
        if isinstance(x, dict):
            return 1 + sum(count(v) for v in x.values())
        if isinstance(x, list):
            return 1 + sum(count(v) for v in x)
        return 1

    n = count(tree)
    assert check_tree(tree, "t", max_depth=100, max_nodes=n) == n
    with pytest.raises(LimitError):
        check_tree(tree, "t", max_depth=100, max_nodes=n - 1)
    # JSON text of the tree parses to the same tree within the limits
    deep_ok = Limits(max_nesting_depth=200)  # the generated trees may nest deeper than 32
    assert parse_json(json.dumps(tree), "t", deep_ok) == tree


# ------------------------------------------------------------------------------------- item 7
@pytest.mark.parametrize(
    ("csv_text", "message"),
    [
        ("x,y,speed\n0,0,1\n30,0,-5\n60,0,1\n", r"row 3 column 'speed': must be in \[0.0, 20.0\]"),
        ("x,y,heading\n0,0,0\n30,0,3.1416\n60,0,0\n", "row 3 heading 3.1416 rad points against"),
        ("x,y\n0,0\n30,0\n0,0\n", r"track.csv row 3 \[30.0, 0.0\]: the track turns by 180.0 deg"),
        ("x,y\n0,0\n1e300,0\n", r"row 3 column 'x' = 1e\+300 exceeds limits.max_abs_coordinate_m"),
    ],
)
def test_mission_csv_errors(tmp_path, csv_text, message) -> None:
    write(tmp_path, "m.csv", csv_text)
    with pytest.raises(ValueError, match=message):
        load_scenario(write(tmp_path, "s.yaml", "track: {csv: m.csv}\nworked_side: left\n"))


def test_mission_csv_with_byte_order_mark(tmp_path) -> None:
    p = write(
        tmp_path, "bom.csv", "\ufeffx,y,heading,speed\n0,0,0,1.0\n30,0,0,1.2\n60,0,0,1.0\n".encode()
    )
    track = read_mission_csv(p)
    assert track.points.tolist() == [[0, 0], [30, 0], [60, 0]]
    assert track.speed.tolist() == [1.0, 1.2, 1.0]


def test_yaml_path_checks_heading_and_speed_too() -> None:
    pts = [[0, 0], [30, 0], [60, 0]]
    with pytest.raises(ValueError, match=r"track.points\[0\] heading -3.1 rad points against"):
        scenario_from_mapping({**MAP, "track": {"points": pts, "heading": [-3.1, 0, 0]}})
    with pytest.raises(ValueError, match=r"track.speed\[1\] must be >= 0.0, got -5"):
        scenario_from_mapping({**MAP, "track": {"points": pts, "speed": [1, -5, 1]}})
    with pytest.raises(ValueError, match="one value per point"):
        scenario_from_mapping({**MAP, "track": {"points": pts, "speed": [1, 1]}})
    # headings that follow a gentle curve are fine
    curve = [[x, 0.002 * x * x] for x in range(0, 61, 10)]
    head = [math.atan(0.004 * x) for x in range(0, 61, 10)]
    assert scenario_from_mapping({**MAP, "track": {"points": curve, "heading": head}})


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_duplicate_keys_are_errors(tmp_path, suffix) -> None:
    if suffix == ".yaml":
        text = BASE + "track: {start: [0, 0], end: [30, 0]}\n"
        match = r"duplicate key 'track' at line 3 \(first at line 1\)"
    else:
        text = (
            '{"track": {"start": [0, 0], "end": [60, 0]}, "worked_side": "left", '
            '"track": {"start": [0, 0], "end": [30, 0]}}'
        )
        match = "duplicate key 'track'"
    with pytest.raises(ValueError, match=match):
        load_scenario(write(tmp_path, "d" + suffix, text))
    nested = BASE + "obstacles:\n  - circle: {center: [30, 5], radius: 1, radius: 2}\n"
    with pytest.raises(ValueError, match="duplicate key 'radius'"):
        load_scenario(write(tmp_path, "n.yaml", nested))


def test_reversing_track_names_the_field() -> None:
    with pytest.raises(
        ValueError, match=r"track.points\[1\] \[30.0, 0.0\]: the track turns by 180"
    ):
        scenario_from_mapping({**MAP, "track": {"points": [[0, 0], [30, 0], [0, 0]]}})
    crossing = [[0, 0], [30, 0], [30, 10], [15, 10], [15, -10]]
    with pytest.raises(ValueError, match="crosses itself"):
        scenario_from_mapping({**MAP, "track": {"points": crossing}})


def test_huge_coordinates_are_refused_naming_the_field(tmp_path) -> None:
    p = write(tmp_path, "h.yaml", "track: {start: [0, 0], end: [1e300, 0]}\nworked_side: left\n")
    with pytest.raises(
        LimitError, match=r"track.end\[0\] = 1e\+300 exceeds .*max_abs_coordinate_m"
    ):
        load_scenario(p)
    far = {**MAP, "obstacles": [{"circle": {"center": [30.0, 30_000.0], "radius": 1.0}}]}
    with pytest.raises(LimitError, match=r"obstacles\[0\]: a point 30000 m .*max_extent_m"):
        scenario_from_mapping(far)


def _far(base: dict, ox: float, oy: float) -> dict:
    d = copy.deepcopy(base)
    d["track"] = {k: [v[0] + ox, v[1] + oy] for k, v in d["track"].items()}
    for o in d.get("obstacles", []):
        if "circle" in o:
            c = o["circle"]["center"]
            o["circle"]["center"] = [c[0] + ox, c[1] + oy]
        else:
            o["polygon"] = [[x + ox, y + oy] for x, y in o["polygon"]]
    if "boundary" in d:
        d["boundary"] = [[x + ox, y + oy] for x, y in d["boundary"]]
    return d


NEAR = {
    "track": {"start": [0.0, 0.0], "end": [60.0, 0.0]},
    "worked_side": "left",
    "obstacles": [
        {"circle": {"center": [30.0, 0.5], "radius": 0.6}},
        {"polygon": [[40.25, 4.0], [42.0, 4.0], [42.0, 6.0], [41.0, 5.0], [40.0, 6.0]]},
    ],
    "boundary": [[-10.0, -15.0], [70.0, -15.0], [70.0, 15.0], [-10.0, 15.0]],
}


@pytest.mark.parametrize(("ox", "oy"), [(1e9, 1e9), (-3.7e6, 5.41e6), (500_000.25, 4_420_000.75)])
def test_far_coordinates_are_moved_to_a_local_frame(tmp_path, ox, oy) -> None:
    """UTM-like and 1e9 m coordinates load, plan and drive exactly like the same field near
    the origin; the file's coordinates come back from to_dict and save."""
    near = scenario_from_mapping(NEAR)
    far = scenario_from_mapping(_far(NEAR, ox, oy))
    assert far.origin == (math.floor(ox), math.floor(oy))
    np.testing.assert_allclose(
        far.track.points, near.track.points - (far.origin - np.array([ox, oy])), atol=1e-6
    )
    d = far.to_dict()
    assert d["track"]["start"] == [ox, oy]
    assert scenario_from_mapping(d) == far
    assert load_scenario(far.save(tmp_path / "far.yaml")) == far

    def drive(scen) -> dict:
        from baselines.agents.base import agent_info, strip_info
        from baselines.agents.registry import make_agent

        agent = make_agent("paper")
        env = gym.make("tractor_gym:TractorAvoid-v0", config=dict(agent.env_config))
        obs, info = env.reset(seed=0, options={"scenario": scen})
        info = agent_info(info, agent, env)  # with the env's rich objects, as the evaluator
        agent.reset(info)
        while True:
            obs, _r, term, trunc, info = env.step(agent.act(obs, strip_info(info)))
            if term or trunc:
                env.close()
                return info["episode_metrics"]

    if ox == 1e9:  # the same local geometry exactly: the same episode
        m_near, m_far = drive(near), drive(far)
        assert m_far["termination"] == "success"
        for key in ("collisions", "lateral_rmse_cm", "min_clearance_m", "duration_s", "steps"):
            assert m_far[key] == m_near[key], key
