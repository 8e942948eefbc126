"""Scenario files: round trips and every kind of bad input."""

from __future__ import annotations

import copy
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from tractor_gym.scenario import (
    Obstacle,
    Track,
    load_scenario,
    read_mission_csv,
    scenario_from_mapping,
    write_mission_csv,
)

BASE = {
    "name": "unit",
    "track": {"start": [0.0, 0.0], "end": [60.0, 0.0]},
    "work_width": 3.0,
    "worked_side": "left",
    "safety_margin": 0.5,
    "obstacles": [
        {"circle": {"center": [30.0, 0.5], "radius": 0.6}},
        {"polygon": [[40.0, 4.0], [42.0, 4.0], [42.0, 6.0], [41.0, 5.0], [40.0, 6.0]]},
    ],
    "boundary": [[-10.0, -15.0], [70.0, -15.0], [70.0, 15.0], [-10.0, 15.0]],
    "vehicle": "df2204",
    "speed": 1.0,
}


def mapping(**changes):
    d = copy.deepcopy(BASE)
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v
    return d


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
def test_round_trip(tmp_path: Path, suffix: str) -> None:
    scen = scenario_from_mapping(BASE)
    path = scen.save(tmp_path / f"s{suffix}")
    again = load_scenario(path)
    assert again == scen
    assert again.to_dict() == scen.to_dict()
    assert pickle.loads(pickle.dumps(scen)) == scen


def test_polygon_enclosing_circle_is_exact() -> None:
    scen = scenario_from_mapping(BASE)
    c = scen.obstacles[1].enclosing_circle
    # the three corners (40,4), (42,4), (42,6)/(40,6): the square's circumcircle
    assert c.center == pytest.approx((41.0, 5.0))
    assert c.radius == pytest.approx(np.sqrt(2.0))
    assert scen.obstacles[0].enclosing_circle.radius == 0.6


def test_mission_csv_track(tmp_path: Path) -> None:
    track = Track(np.array([[0.0, 0.0], [20.0, 0.0], [40.0, 5.0]]), None, np.array([1.0, 1.0, 0.8]))
    write_mission_csv(track, tmp_path / "mission.csv")
    assert read_mission_csv(tmp_path / "mission.csv") == track
    d = mapping(
        track={"csv": "mission.csv"},
        boundary=None,
        obstacles=[{"circle": {"center": [10.0, 0.0], "radius": 0.5}}],
    )
    (tmp_path / "s.yaml").write_text(json.dumps(d))  # JSON is valid YAML
    scen = load_scenario(tmp_path / "s.yaml")
    assert scen.track == track
    # extra columns (AgOpenGPS-like) are ignored; a missing column is an error
    (tmp_path / "bad.csv").write_text("easting,y\n0,0\n1,1\n")
    with pytest.raises(ValueError, match="missing column 'x'"):
        read_mission_csv(tmp_path / "bad.csv")
    (tmp_path / "nan.csv").write_text("x,y\n0,0\nnan,1\n")
    with pytest.raises(ValueError, match="row 3 column 'x'"):
        read_mission_csv(tmp_path / "nan.csv")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"worked_side": None}, "missing key scenario.worked_side"),
        ({"obstacle": []}, "did you mean 'obstacles'"),
        ({"speed": float("nan")}, "speed must be finite"),
        ({"speed": -1.0}, "speed must be > 0"),
        ({"work_width": 0.0}, "work_width must be > 0"),
        ({"worked_side": "up"}, "worked_side must be 'left' or 'right'"),
        ({"safety_margin": -0.1}, "safety_margin must be >= 0"),
        (
            {"obstacles": [{"circle": {"center": [30, 0], "radius": -1.0}}]},
            r"obstacles\[0\].circle.radius must be > 0",
        ),
        (
            {"obstacles": [{"circle": {"center": [30, 0], "radius": 1.0, "radus": 2}}]},
            r"obstacles\[0\].circle.radus; did you mean 'radius'",
        ),
        ({"obstacles": [{"circle": {"centre": [30, 0], "radius": 1.0}}]}, "did you mean 'center'"),
        (
            {"obstacles": [{"polygon": [[0, 0], [2, 2], [2, 0], [0, 2]]}]},
            r"obstacles\[0\].polygon is not a simple polygon",
        ),
        (
            {"obstacles": [{"circle": {"center": [1.0, 0.0], "radius": 0.5}}]},
            r"obstacles\[0\].*covers the start pose",
        ),
        ({"obstacles": [{"square": {}}]}, r"unknown key obstacles\[0\].square"),
        ({"track": {"start": [0, 0], "end": [0, 0]}}, "zero-length segment"),
        ({"track": {"start": [0, 0]}}, "missing key track.end"),
        ({"track": {"start": [0, 0], "end": [60, "a"]}}, r"track.end\[1\] must be a number"),
        ({"boundary": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "boundary is not a simple polygon"),
        ({"boundary": [[5, -5], [70, -5], [70, 5], [5, 5]]}, "track.start .* outside the boundary"),
        ({"vehicle": "df2240"}, "vehicle: .*df2240"),
        ({"vehicle": {"base": "df2204", "wheelbase_m": 0.0}}, "wheelbase"),
        ({"vehicle": {"base": "df2204", "max_steer_deg": 90.0}}, "max_steer"),
    ],
)
def test_bad_input_names_field_and_value(changes: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        scenario_from_mapping(mapping(**changes))


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
    (tmp_path / "s.txt").write_text("{}")
    with pytest.raises(ValueError, match=r"\.yaml, \.yml or \.json"):
        load_scenario(tmp_path / "s.txt")
    (tmp_path / "s.yaml").write_text("track: [unclosed\n")
    with pytest.raises(ValueError, match="cannot parse"):
        load_scenario(tmp_path / "s.yaml")
    (tmp_path / "l.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="top level must be a mapping"):
        load_scenario(tmp_path / "l.yaml")


def test_obstacle_distance() -> None:
    sq = Obstacle.polygon([[0, 0], [0, 2], [2, 2], [2, 0]])  # clockwise in, stored CCW
    assert sq.distance_to_point(1, 1) == 0.0
    assert sq.distance_to_point(3, 1) == pytest.approx(1.0)
    assert sq.distance_to_point(3, 3) == pytest.approx(np.sqrt(2))
    c = Obstacle.circle((0, 0), 1.0)
    assert c.distance_to_point(3, 4) == pytest.approx(4.0)
    poly = c.as_polygon(16)
    assert np.all(np.hypot(poly[:, 0], poly[:, 1]) >= 1.0)  # circumscribed: conservative


def test_start_pose_check_matches_the_exact_footprint_overlap() -> None:
    """Obstacles near and far from the start pose: the scenario is refused exactly when shapely
    says the obstacle overlaps the body or implement (the enclosing-circle shortcut never
    changes the decision)."""
    import shapely

    from tractor_gym.geometry import transform_points
    from tractor_gym.vehicle import load_vehicle

    params = load_vehicle("df2204")[0]
    shapes = [shapely.Polygon(transform_points(p, 0.0, 0.0, 0.0)) for p in
              (params.body.polygon(), params.implement.polygon(3.0))]
    rng = np.random.default_rng(11)
    refused = 0
    for k in range(120):
        cx, cy = rng.uniform(-9.0, 9.0), rng.uniform(-6.0, 6.0)
        if k % 2:
            r = rng.uniform(0.1, 2.0)
            obs = {"circle": {"center": [cx, cy], "radius": r}}
            exact = any(s.distance(shapely.Point(cx, cy)) < r for s in shapes)
        else:
            w, h = rng.uniform(0.2, 2.0, 2)
            poly = [[cx, cy], [cx + w, cy], [cx + w, cy + h], [cx, cy + h]]
            obs = {"polygon": poly}
            exact = any(s.intersects(shapely.Polygon(poly)) for s in shapes)
        data = mapping(obstacles=[obs])
        if exact:
            refused += 1
            with pytest.raises(ValueError, match="covers the start pose"):
                scenario_from_mapping(data)
        else:
            scenario_from_mapping(data)
    assert 15 < refused < 105  # both outcomes exercised
