"""Tests of tractor_gym.collision against closed-form geometry and shapely."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym.collision import CollisionWorld, convex_pieces
from tractor_gym.geometry import box_point_distance, polygon_area, transform_points
from tractor_gym.scenario import Scenario, scenario_from_mapping
from tractor_gym.vehicle import load_vehicle

DF, _ = load_vehicle("df2204")
FRONT = DF.body.length_m - DF.body.rear_overhang_m  # 4.817 m ahead of the rear axle
L_SHAPE = [[0, 0], [12, 0], [12, 3], [4, 3], [4, 14], [0, 14]]  # notch: x in (4, 12], y > 3
STAR = [[30 + 4 * r * math.cos(a), -12 + 4 * r * math.sin(a)]
        for a, r in zip(np.linspace(0, 2 * math.pi, 9, endpoint=False),
                        [1, 0.45, 0.9, 0.5, 1, 0.4, 0.8, 0.55, 0.95])]


def _scenario(obstacles: list[dict], boundary=None, start=(-60.0, -40.0),
              end=(-60.0, 40.0)) -> Scenario:
    d = {"track": {"start": list(start), "end": list(end)}, "obstacles": obstacles,
         "work_width": 3.0, "worked_side": "left", "vehicle": "df2204", "speed": 1.0}
    if boundary is not None:
        d["boundary"] = boundary
    return scenario_from_mapping(d)


def _parts(x: float, y: float, h: float, world: CollisionWorld) -> list[shapely.Polygon]:
    return [shapely.Polygon(transform_points(p, x, y, h)) for p in
            (DF.body.polygon(), DF.implement.polygon(world.work_width_m))]


def _true_distance(world: CollisionWorld, x: float, y: float, h: float,
                   boundary: bool = True) -> float:
    parts = shapely.union_all(_parts(x, y, h, world))
    best = math.inf
    for o in world.scenario.obstacles:
        if o.kind == "circle":
            best = min(best, max(0.0, parts.distance(shapely.Point(o.center)) - o.radius))
        else:
            best = min(best, parts.distance(shapely.Polygon(o.vertices)))
    if boundary and world.scenario.boundary is not None:
        best = min(best, parts.distance(shapely.LinearRing(world.scenario.boundary)))
    return best


# --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("heading", [0.0, 0.7, -2.4])
def test_straight_into_circle_first_contact(heading: float) -> None:
    u = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-u[1], u[0]])
    s_c, r = 40.003, 1.0
    centre = s_c * u + 0.7 * n  # in front of the front edge (|0.7| < half body width)
    world = CollisionWorld(_scenario([{"circle": {"center": centre.tolist(), "radius": r}}],
                                     start=(-50 * u).tolist(), end=(100 * u).tolist()), DF)
    s = np.arange(0.0, 38.0, 0.01)
    poses = np.column_stack([s * u[0], s * u[1], np.full(len(s), heading)])
    s_star = s_c - r - FRONT  # the front edge reaches the circle
    expected = int(np.argmax(s >= s_star))
    got = None
    for k in range(0, len(poses), 10):  # as the env: 10 physics substeps per control step
        i = world.sweep(poses[k:k + 10])
        if i is not None:
            got = k + i
            break
    assert got == expected
    c = world.last_contact
    assert c is not None and c.part == "body" and c.target == "obstacle" and c.index == 0
    assert c.depth_m == pytest.approx(s[got] - s_star, abs=1e-9)
    world.set_pose(*poses[expected - 1])
    assert world.query() is None
    assert world.clearance() == pytest.approx(s_star - s[expected - 1], abs=1e-9)


def test_implement_contact() -> None:
    world = CollisionWorld(_scenario([{"circle": {"center": [-1.75, 2.0], "radius": 0.6}}]), DF)
    world.set_pose(0.0, 0.0, 0.0)
    c = world.query()
    assert c is not None and c.part == "implement" and c.index == 0
    assert c.depth_m == pytest.approx(0.1, abs=1e-9)
    assert [x.part for x in world.query_all()] == ["implement"]


def test_obstacle_clear_of_strip_never_collides() -> None:
    half = max(3.0, DF.body.width_m) / 2
    r = 1.2
    world = CollisionWorld(_scenario(
        [{"circle": {"center": [40.0, -(half + 3.0 + r)], "radius": r}},
         {"polygon": [[60, half + 3], [63, half + 3], [63, half + 6], [60, half + 6]]}],
        start=(0.0, 0.0), end=(100.0, 0.0)), DF)
    s = np.arange(0.0, 90.0, 0.01)
    poses = np.column_stack([s, np.zeros_like(s), np.zeros_like(s)])
    for k in range(0, len(poses), 10):
        assert world.sweep(poses[k:k + 10]) is None
    world.set_pose(41.75, 0.0, 0.0)  # implement (the widest part) abeam the circle
    assert world.clearance() == pytest.approx(3.0, abs=1e-9)
    world.set_pose(62.0, 0.0, 0.0)
    assert world.clearance() == pytest.approx(3.0, abs=1e-9)


def test_non_convex_polygon_notch() -> None:
    world = CollisionWorld(_scenario([{"polygon": L_SHAPE}]), DF)
    # whole vehicle (x in [x-2.5, x+4.817], |y - y0| <= 1.5) inside the notch: no contact,
    # though the L's convex hull covers it
    world.set_pose(6.6, 8.5, 0.0)
    assert world.query() is None
    assert world.clearance() == pytest.approx(0.1, abs=1e-9)
    assert shapely.convex_hull(shapely.Polygon(L_SHAPE)).intersects(
        shapely.union_all(_parts(6.6, 8.5, 0.0, world)))
    assert world.sweep([[6.6, 8.5, 0.0], [6.6, 8.6, 0.0]]) is None
    world.set_pose(6.4, 8.5, 0.0)  # implement's rear edge 0.1 m into the vertical arm
    c = world.query()
    assert c is not None and c.part == "implement" and c.depth_m == pytest.approx(0.1, abs=1e-9)
    world.set_pose(6.6, 4.4, 0.0)  # lower edges 0.1 m into the horizontal arm
    assert {x.part for x in world.query_all()} == {"body", "implement"}
    # sweep down into the notch's floor: first contact where y - 1.5 <= 3
    ys = np.linspace(6.0, 4.0, 201)
    poses = np.column_stack([np.full_like(ys, 6.6), ys, np.zeros_like(ys)])
    assert world.sweep(poses) == int(np.argmax(ys - 1.5 <= 3.0 + 1e-12))
    assert world.last_contact is not None and world.last_contact.part == "implement"


def test_boundary_contact() -> None:
    boundary = [[-80, -60], [60, -60], [60, 60], [-80, 60]]
    world = CollisionWorld(_scenario([], boundary=boundary), DF)
    x = np.arange(40.0, 56.0, 0.01)
    poses = np.column_stack([x, np.full_like(x, 10.0), np.zeros_like(x)])
    expected = int(np.argmax(x + FRONT >= 60.0))
    got = None
    for k in range(0, len(poses), 10):
        i = world.sweep(poses[k:k + 10])
        if i is not None:
            got = k + i
            break
    assert got == expected
    c = world.last_contact
    assert c is not None and c.target == "boundary" and c.index == 1 and c.part == "body"
    world.set_pose(0.0, 60.0 - 1.5 + 0.02, math.pi)  # implement 2 cm over the top edge
    assert [(c.part, c.target, c.index) for c in world.query_all()] == [
        ("implement", "boundary", 2)]
    assert world.clearance(include_boundary=False) == world.clearance_range_m


def _mixed_world() -> CollisionWorld:
    sc = _scenario(
        [{"circle": {"center": [10.0, 5.0], "radius": 1.3}},
         {"polygon": L_SHAPE},
         {"polygon": [[-10, 10], [-6, 9], [-5, 13], [-9, 14]]},
         {"polygon": STAR}],
        boundary=[[-90, -50], [45, -50], [45, 30], [-90, 30]], end=(-60.0, 20.0))
    return CollisionWorld(sc, DF, clearance_range_m=30.0)


WORLD = _mixed_world()
SMALL_RANGE_WORLD = CollisionWorld(WORLD.scenario, DF, clearance_range_m=3.0)


@settings(max_examples=50, deadline=None)
@given(x=st.floats(-15, 42), y=st.floats(-25, 27), h=st.floats(-math.pi, math.pi))
def test_clearance_matches_shapely(x: float, y: float, h: float) -> None:
    WORLD.set_pose(x, y, h)
    true = _true_distance(WORLD, x, y, h)
    assert WORLD.clearance() == pytest.approx(min(true, 30.0), abs=1e-6)
    true_obs = _true_distance(WORLD, x, y, h, boundary=False)
    assert WORLD.clearance(include_boundary=False) == pytest.approx(min(true_obs, 30.0), abs=1e-6)
    if true > 1e-7:
        assert WORLD.query() is None
    elif true == 0.0:
        assert WORLD.query() is not None


def test_sweep_matches_per_pose_query() -> None:
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(300):
        p0 = np.array([rng.uniform(-15, 42), rng.uniform(-25, 27), rng.uniform(-4, 4)])
        step = rng.uniform(0.0, 0.4)
        dh = rng.normal(0.0, 0.05, 10).cumsum()
        hs = p0[2] + dh
        xs = p0[0] + np.concatenate([[0], np.cumsum(step * np.cos(hs[:-1]))])
        ys = p0[1] + np.concatenate([[0], np.cumsum(step * np.sin(hs[:-1]))])
        poses = np.column_stack([xs, ys, hs])
        expected = None
        for i, p in enumerate(poses):
            WORLD.set_pose(*p)
            if WORLD.query() is not None:
                expected = i
                break
        assert WORLD.sweep(poses) == expected
        hits += expected is not None
        if expected is None:
            assert WORLD.pose == tuple(poses[-1])
    assert 30 < hits < 270  # both outcomes exercised


def test_pickle_round_trip() -> None:
    WORLD.set_pose(7.3, 1.0, 0.4)
    clone = pickle.loads(pickle.dumps(WORLD))
    assert clone.pose == WORLD.pose
    rng = np.random.default_rng(1)
    for _ in range(50):
        p = (rng.uniform(-15, 42), rng.uniform(-25, 27), rng.uniform(-4, 4))
        for w in (WORLD, clone):
            w.set_pose(*p)
        assert clone.query_all() == WORLD.query_all()
        assert clone.clearance() == WORLD.clearance()
    poses = np.array([[0.0, 8.0, 0.0], [4.0, 8.0, 0.0], [8.0, 8.0, 0.0]])
    assert clone.sweep(poses) == WORLD.sweep(poses)


def test_convex_pieces_exact() -> None:
    for poly in (L_SHAPE, STAR, [[0, 0], [2, 0], [2, 2], [1, 2], [0, 2]]):
        pieces = convex_pieces(poly)
        union = shapely.union_all([shapely.Polygon(p) for p in pieces])
        target = shapely.Polygon(poly)
        assert union.symmetric_difference(target).area < 1e-9
        assert sum(abs(polygon_area(p)) for p in pieces) == pytest.approx(target.area)
        for p in pieces:
            assert shapely.Polygon(p).convex_hull.area == pytest.approx(abs(polygon_area(p)))
    assert len(convex_pieces(L_SHAPE)) == 2


def test_bad_input() -> None:
    sc = _scenario([])
    with pytest.raises(ValueError, match="work_width_m"):
        CollisionWorld(sc, DF, work_width_m=0.0)
    with pytest.raises(ValueError, match="clearance_range_m"):
        CollisionWorld(sc, DF, clearance_range_m=float("inf"))
    with pytest.raises(ValueError, match="vehicle_params"):
        CollisionWorld(sc, "df2204")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="rows of"):
        CollisionWorld(sc, DF).sweep([[0.0, 1.0]])


# ------------------------------------------------------------------------------------ per-step
@settings(max_examples=60, deadline=None)
@given(x=st.floats(-15, 42), y=st.floats(-25, 27), h=st.floats(-math.pi, math.pi))
def test_obstacle_clearance_matches_pymunk_and_bounds_the_gap(x: float, y: float, h: float) -> None:
    """The closed-form per-step clearance equals pymunk's (obstacles only, capped at the range);
    the gap to the enclosing circles never exceeds it."""
    clear, gap = WORLD.obstacle_clearance(x, y, h)
    WORLD.set_pose(x, y, h)
    exact = WORLD.clearance(include_boundary=False)
    assert clear == pytest.approx(exact, abs=1e-9)
    assert gap <= max(clear, 0.0) + 1e-9


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-15, 42), y=st.floats(-25, 27), h=st.floats(-math.pi, math.pi),
       move=st.floats(0.05, 1.5), seed=st.integers(0, 2**16))
def test_could_touch_false_means_no_contact_within_the_move(
        x: float, y: float, h: float, move: float, seed: int) -> None:
    """If could_touch says no, no pose whose every vehicle point moved at most ``move`` from
    (x, y, h) touches anything (obstacles or boundary)."""
    _, gap = WORLD.obstacle_clearance(x, y, h)
    if WORLD.could_touch(x, y, h, move, gap):
        return
    rng = np.random.default_rng(seed)
    r = WORLD.vehicle_radius_m
    for _ in range(20):
        dh = rng.uniform(-1.0, 1.0) * move / (2.0 * r)  # rotation moves points <= r |dh|
        t = rng.uniform(0.0, 1.0) * (move - r * abs(dh))
        a = rng.uniform(-math.pi, math.pi)
        WORLD.set_pose(x + t * math.cos(a), y + t * math.sin(a), h + dh)
        assert WORLD.query() is None


def test_could_touch_true_near_an_obstacle_and_a_boundary_edge() -> None:
    x, y, h = 10.0 - 6.0, 5.0, 0.0  # body front 4.8 m ahead: 1.2 m - 1.3 m from the circle
    _, gap = WORLD.obstacle_clearance(x, y, h)
    assert gap < 0.0 and WORLD.could_touch(x, y, h, 0.1, gap)
    x, y = -30.0, -50.0 + 2.0  # 2 m above the bottom edge, heading along it
    _, gap = WORLD.obstacle_clearance(x, y, h)
    assert WORLD.could_touch(x, y, h, 1.0, gap)
    assert not WORLD.could_touch(-30.0, -20.0, 0.0, 0.5, math.inf)


def test_clearance_exact_where_edges_are_parallel() -> None:
    # Chipmunk's penetration depth of the rounded implement against the L's lower piece read the
    # whole range (clearance 0) here; the exact distance is 0.5 m.
    WORLD.set_pose(15.0, -1.5, 0.0)
    assert WORLD.clearance() == pytest.approx(_true_distance(WORLD, 15.0, -1.5, 0.0), abs=1e-9)
    assert WORLD.clearance() == pytest.approx(0.5, abs=1e-9)


def _obstacle_clearance_via_pymunk(world: CollisionWorld, x: float, y: float, h: float
                                   ) -> float:
    """The per-step clearance as it was computed with a pymunk query (the reference)."""
    vp = world.vehicle_params
    rects = []
    for poly in (vp.body.polygon(), vp.implement.polygon(world.work_width_m)):
        (x0, y0), (x1, y1) = poly.min(axis=0).tolist(), poly.max(axis=0).tolist()
        rects.append((x0, x1, y0, y1))
    best = world.clearance_range_m
    c, s = math.cos(h), math.sin(h)
    need_world = False
    for obs in world.scenario.obstacles:
        enc = obs.enclosing_circle
        cx, cy, r = float(enc.center[0]), float(enc.center[1]), float(enc.radius)
        dx, dy = cx - x, cy - y
        lx, ly = c * dx + s * dy, c * dy - s * dx
        d = min(box_point_distance(lx, ly, rect) for rect in rects) - r
        if obs.kind == "circle":
            if d < best:
                best = d if d > 0.0 else 0.0
        elif d < best:
            need_world = True
    if need_world:
        world.set_pose(x, y, h)
        best = min(best, float(world.clearance(include_boundary=False)))
    return best


@settings(max_examples=80, deadline=None)
@given(x=st.floats(-15, 42), y=st.floats(-25, 27), h=st.floats(-math.pi, math.pi))
def test_obstacle_clearance_bit_identical_to_the_pymunk_query(x: float, y: float, h: float
                                                              ) -> None:
    """The pruned exact distance (no pymunk query) gives the very float the query gave, with
    obstacles inside and beyond the range (30 m and 3 m worlds)."""
    for world in (WORLD, SMALL_RANGE_WORLD):
        assert world.obstacle_clearance(x, y, h)[0] == _obstacle_clearance_via_pymunk(
            world, x, y, h)


def _could_touch_python(world: CollisionWorld, x: float, y: float, h: float, move: float,
                        gap: float) -> bool:
    """CollisionWorld.could_touch as it was in Python before it was compiled (the reference)."""
    if gap <= move:
        return True
    reach = world.vehicle_radius_m + move
    c, s = math.cos(h), math.sin(h)
    corners = [(x + c * px - s * py, y + s * px + c * py) for px, py in world._corners]
    for ax, ay, bx, by, nx, ny in world._edges:
        ex, ey = bx - ax, by - ay
        t = ((x - ax) * ex + (y - ay) * ey) / (ex * ex + ey * ey)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        dx, dy = ax + t * ex - x, ay + t * ey - y
        if dx * dx + dy * dy > reach * reach:
            continue
        sd = [(cx - ax) * nx + (cy - ay) * ny for cx, cy in corners]
        if min(sd) > move or max(sd) < -move:
            continue
        return True
    return False


@settings(max_examples=120, deadline=None)
@given(x=st.floats(-60, 60), y=st.floats(-55, 55), h=st.floats(-math.pi, math.pi),
       move=st.floats(0.05, 3.0), collided=st.booleans())
def test_step_clearance_is_obstacle_clearance_and_the_python_could_touch(
        x: float, y: float, h: float, move: float, collided: bool) -> None:
    """The fused per-step call gives the clearance of the pymunk-query reference (0 after a
    contact) and the Python prefilter's answer (on obstacle_clearance's gap), near obstacles and
    across the boundary edges."""
    for world in (WORLD, SMALL_RANGE_WORLD):
        clear, gap = world.obstacle_clearance(x, y, h)
        assert clear == _obstacle_clearance_via_pymunk(world, x, y, h)
        if collided:
            clear, gap = 0.0, 0.0
        want = _could_touch_python(world, x, y, h, move, gap)
        assert world.could_touch(x, y, h, move, gap) == want
        assert world.step_clearance(x, y, h, move, collided) == (clear, want)
