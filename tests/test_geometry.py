"""Path geometry: projection, goal point, extension, circles and polygons."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from tractor_gym.geometry import (
    ReferencePath,
    box_point_distance,
    min_enclosing_circle,
    point_in_polygon,
    polygon_area,
    polygon_is_simple,
    transform_points,
    wrap_angle,
)


def smooth_path(seed: int, length: float = 40.0) -> ReferencePath:
    """A random smooth path: integrate a curvature that is a sum of a few gentle sines."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, length, int(length / 0.02) + 1)
    amp = rng.uniform(-0.08, 0.08, size=3)
    freq = rng.uniform(0.05, 0.3, size=3)
    phase = rng.uniform(0, 2 * np.pi, size=3)
    kappa = sum(a * np.sin(f * s + p) for a, f, p in zip(amp, freq, phase, strict=True))
    h0 = rng.uniform(-np.pi, np.pi)
    heading = h0 + np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(s))])
    # integrate exactly enough (trapezoid on cos/sin at 2 cm)
    x = np.concatenate(
        [[0.0], np.cumsum(0.5 * (np.cos(heading[1:]) + np.cos(heading[:-1])) * 0.02)]
    )
    y = np.concatenate(
        [[0.0], np.cumsum(0.5 * (np.sin(heading[1:]) + np.sin(heading[:-1])) * 0.02)]
    )
    return ReferencePath.from_samples(x, y, heading, kappa)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    frac=st.floats(0.05, 0.95),
    d=st.floats(-1.5, 1.5),
    use_hint=st.booleans(),
)
def test_projection_of_normal_offset_returns_offset(
    seed: int, frac: float, d: float, use_hint: bool
) -> None:
    """A point offset by d along the left normal projects back to (s, d)."""
    path = smooth_path(seed)
    s0 = frac * path.length
    x, y, h = path.pose_at(s0)
    px, py = x - d * math.sin(h), y + d * math.cos(h)
    hint = s0 + 1.0 if use_hint else None
    proj = path.project(px, py, s_hint=hint)
    # |kappa| <= 0.24 1/m so |d| <= 1.5 m stays inside the radius of curvature: unique foot point
    assert proj.lateral_error == pytest.approx(d, abs=2e-4)
    assert proj.s == pytest.approx(s0, abs=2e-3)
    assert wrap_angle(proj.path_heading - h) == pytest.approx(0.0, abs=1e-3)


def test_straight_path_projection_and_extension() -> None:
    path = ReferencePath.straight([0.0, 0.0], [10.0, 0.0])
    p = path.project(5.0, 2.0)
    assert (p.s, p.lateral_error) == pytest.approx((5.0, 2.0))
    p = path.project(3.0, -1.0)
    assert p.lateral_error == pytest.approx(-1.0)  # right is negative
    # past the end: straight extension, s > length
    p = path.project(14.0, 0.5)
    assert p.s == pytest.approx(14.0) and p.lateral_error == pytest.approx(0.5)
    p = path.project(-2.0, 0.0)
    assert p.s == pytest.approx(-2.0)
    assert path.pose_at(12.0) == pytest.approx((12.0, 0.0, 0.0))
    ext = path.extended(5.0)
    assert ext.length == pytest.approx(15.0)
    assert ext.end_pose() == pytest.approx((15.0, 0.0, 0.0))


def test_heading_error_sign() -> None:
    path = ReferencePath.straight([0.0, 0.0], [10.0, 0.0])
    p = path.project(1.0, 0.0)
    assert p.heading_error(0.1) == pytest.approx(0.1)
    assert p.heading_error(2 * math.pi - 0.1) == pytest.approx(-0.1)


def test_goal_point_arc_and_euclidean() -> None:
    r = 10.0
    t = np.linspace(0.0, math.pi, 2000)
    path = ReferencePath.from_samples(r * np.sin(t), r - r * np.cos(t))
    assert np.allclose(path.curvature[5:-5], 1.0 / r, atol=1e-4)
    gx, gy, gs = path.goal_point(0.0, 3.0, mode="arc")
    assert gs == pytest.approx(3.0)
    assert math.hypot(gx - r * math.sin(0.3), gy - (r - r * math.cos(0.3))) < 1e-3
    gx, gy, _ = path.goal_point(0.0, 3.0, mode="euclidean", from_xy=(0.0, 0.0))
    assert math.hypot(gx, gy) == pytest.approx(3.0, abs=1e-9)
    # vehicle farther than L_d from the path: falls back to the arc point, still ahead
    gx, gy, gs = path.goal_point(0.0, 2.0, mode="euclidean", from_xy=(0.0, -5.0))
    assert gs == pytest.approx(2.0)


def test_goal_point_past_end_uses_extension() -> None:
    path = ReferencePath.straight([0.0, 0.0], [10.0, 0.0])
    gx, gy, gs = path.goal_point(9.5, 2.0, mode="euclidean", from_xy=(9.5, 0.3))
    assert gy == pytest.approx(0.0) and gx > 10.0 and gs > 10.0
    assert math.hypot(gx - 9.5, gy - 0.3) == pytest.approx(2.0)


def test_path_pickles_and_rejects_bad_input() -> None:
    path = smooth_path(3)
    clone = pickle.loads(pickle.dumps(path))
    assert np.array_equal(clone.x, path.x)
    assert clone.project(1.0, 1.0).s == path.project(1.0, 1.0).s
    with pytest.raises(ValueError, match="non-finite"):
        ReferencePath.from_polyline([[0, 0], [np.nan, 1]])
    with pytest.raises(ValueError, match="at least 2"):
        ReferencePath.from_polyline([[0, 0]])
    with pytest.raises(ValueError, match="lookahead_m"):
        path.goal_point(0.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        path.project(float("nan"), 0.0)


def _brute_force_radius(arr: np.ndarray) -> float:
    """Smallest circle through 2 or 3 of the points that encloses all (exhaustive)."""
    from itertools import combinations

    best = math.inf
    pts = np.unique(arr, axis=0)
    cands = []
    for a, b in combinations(pts, 2):
        cands.append(((a + b) / 2.0, np.hypot(*(a - b)) / 2.0))
    for a, b, c in combinations(pts, 3):
        d = 2.0 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if abs(d) < 1e-12:
            continue
        ux = (a @ a * (b[1] - c[1]) + b @ b * (c[1] - a[1]) + c @ c * (a[1] - b[1])) / d
        uy = (a @ a * (c[0] - b[0]) + b @ b * (a[0] - c[0]) + c @ c * (b[0] - a[0])) / d
        cands.append((np.array([ux, uy]), float(np.hypot(a[0] - ux, a[1] - uy))))
    for center, r in cands:
        if np.all(np.hypot(*(pts - center).T) <= r * (1 + 1e-9) + 1e-9):
            best = min(best, r)
    return best


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=1, max_size=12))
@example([(0.0, 0.0), (0.0, -1.0), (1.0, 0.0), (1.1435078614979193e-66, -1.0)])  # GEOS got 0.5
def test_min_enclosing_circle_is_minimal_and_encloses(pts: list[tuple[float, float]]) -> None:
    arr = np.array(pts)
    c = min_enclosing_circle(arr)
    d = np.hypot(arr[:, 0] - c.center[0], arr[:, 1] - c.center[1])
    assert np.all(d <= c.radius + 1e-7 * max(1.0, c.radius))
    if len(np.unique(arr, axis=0)) >= 2:
        assert c.radius == pytest.approx(_brute_force_radius(arr), rel=1e-6, abs=1e-9)


def test_polygons() -> None:
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    assert polygon_area(square) == pytest.approx(4.0)
    assert polygon_area(square[::-1]) == pytest.approx(-4.0)
    assert polygon_is_simple(square)
    bowtie = np.array([[0, 0], [2, 2], [2, 0], [0, 2]], float)
    assert not polygon_is_simple(bowtie)
    assert not polygon_is_simple(np.array([[0, 0], [1, 0], [2, 0]], float))
    assert point_in_polygon((1, 1), square) and not point_in_polygon((3, 1), square)
    assert point_in_polygon((2, 1), square)  # boundary counts as inside
    moved = transform_points(np.array([[1.0, 0.0]]), 1.0, 2.0, math.pi / 2)
    assert moved[0] == pytest.approx([1.0, 3.0])


# ------------------------------------------------------------------------------------ per-step queries
_WAVY = ReferencePath.from_samples(
    *(lambda s: (s, 3.0 * np.sin(s / 6.0)))(np.linspace(0.0, 60.0, 1201))
)


@settings(max_examples=60, deadline=None)
@given(st.floats(2.0, 55.0), st.floats(-2.0, 2.0), st.floats(0.5, 12.0))
def test_hinted_projection_and_goal_point_match_the_numpy_ones(s, off, ld):
    x, y, h = _WAVY.pose_at(s)
    px, py = x - off * math.sin(h), y + off * math.cos(h)
    ref = _WAVY.project(px, py)
    hint = max(0, ref.index - 5)
    fs, flat, fh, _, _fi = _WAVY.project_near(px, py, hint)
    assert fs == pytest.approx(ref.s, abs=1e-9)
    assert flat == pytest.approx(ref.lateral_error, abs=1e-9)
    assert fh == pytest.approx(ref.path_heading, abs=1e-9)
    gx, gy, _ = _WAVY.goal_point(ref.s, ld, mode="euclidean", from_xy=(px, py))
    fx, fy = _WAVY.goal_point_near(ref.s, ld, px, py)
    assert (fx, fy) == pytest.approx((gx, gy), abs=1e-9)



@settings(max_examples=60, deadline=None)
@given(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_box_point_distance_scalar_and_array_agree_with_the_closed_form(qx, qy):
    box = (-1.0, 2.0, -0.5, 0.5)
    cx, cy = min(max(qx, -1.0), 2.0), min(max(qy, -0.5), 0.5)  # the nearest point of the box
    want = math.hypot(qx - cx, qy - cy)
    assert box_point_distance(qx, qy, box) == pytest.approx(want, abs=1e-12)
    arr = box_point_distance(np.array([qx, 0.0]), np.array([qy, 0.0]), box)
    assert arr[0] == pytest.approx(want, abs=1e-12) and arr[1] == 0.0


def _convex(seed: int, n: int, cx: float, cy: float) -> list[tuple[float, float]]:
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    r = rng.uniform(0.5, 3.0)
    return [(cx + r * np.cos(a), cy + r * np.sin(a)) for a in ang]


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 7), m=st.integers(1, 7),
       dx=st.floats(-8, 8), dy=st.floats(-8, 8))
def test_convex_distance_matches_shapely(seed: int, n: int, m: int, dx: float, dy: float) -> None:
    import shapely

    from tractor_gym.geometry import convex_distance

    a, b = _convex(seed, n, 0.0, 0.0), _convex(seed + 1, m, dx, dy)

    def geom(p: list[tuple[float, float]]):
        if len(p) == 1:
            return shapely.Point(p[0])
        if len(p) == 2:
            return shapely.LineString(p)
        return shapely.Polygon(p)

    assert convex_distance(a, b) == pytest.approx(geom(a).distance(geom(b)), abs=1e-9)


@pytest.mark.parametrize(("a", "b", "match"), [
    ([], [(0.0, 0.0)], r"^a is empty"),
    ([(0.0, 0.0)], np.empty((0, 2)), r"^b is empty"),
    (np.zeros((2, 3)), [(0.0, 0.0)], r"^a must be an \(N, 2\) array.*shape \(2, 3\)"),
    ([(0.0, 0.0)], [0.0, 1.0], r"^b must be an \(N, 2\) array.*shape \(2,\)"),
    ([(0.0, 0.0), (1.0, math.nan)], [(3.0, 0.0)], r"^a contains a non-finite point: \[1.0, nan\]"),
    ([(0.0, 0.0)], [(math.inf, 0.0)], r"^b contains a non-finite point: \[inf, 0.0\]"),
])
def test_convex_distance_rejects_empty_misshapen_or_non_finite_vertex_lists(a, b, match) -> None:
    """No read of unset memory (an empty list gave 9.77e-310) and no (2, 3) array read as 3
    points: a ValueError naming the argument and what is wrong with it."""
    from tractor_gym.geometry import convex_distance

    with pytest.raises(ValueError, match=match):
        convex_distance(a, b)
    assert convex_distance([(0.0, 0.0)], np.array([[3.0, 4.0]])) == 5.0
