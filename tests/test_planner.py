"""End-to-end planner: properties checked independently of the planner's own diagnostics."""

import importlib.util
import json
import math
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from tractor_gym.planning import Plan, PlannerConfig, plan
from tractor_gym.scenario import builtin_scenario_path, load_scenario, scenario_from_mapping
from tractor_gym.vehicle import load_vehicle


def _benchmark_module(name: str):
    """``benchmarks/<name>.py`` (not a package) loaded by path, without touching sys.path."""
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


scenario_set = _benchmark_module("planner_scenarios").scenario_set  # the benchmark's seeded set


def _frame(start, heading):
    t = np.array([math.cos(heading), math.sin(heading)])
    return np.asarray(start, float), t, np.array([-t[1], t[0]])


def make_scenario(obstacles, *, heading=0.0, length=60.0, start=(3.0, -4.0), vehicle="df2204",
                  work_width=3.0, worked_side="left", safety=0.5, boundary=None, speed=1.0):
    """``obstacles``: [(s, d, radius)] circles or [(s, d, [[ds, dd], ...])] polygons, in the
    track frame (s along the track, d to its left); ``boundary`` likewise [(s, d), ...]."""
    a, t, n = _frame(start, heading)
    obs = []
    for s, d, shape in obstacles:
        c = a + s * t + d * n
        if np.isscalar(shape):
            obs.append({"circle": {"center": c.tolist(), "radius": float(shape)}})
        else:
            obs.append({"polygon": [(c + p[0] * t + p[1] * n).tolist() for p in shape]})
    data = {"track": {"start": a.tolist(), "end": (a + length * t).tolist()},
            "work_width": work_width, "worked_side": worked_side, "safety_margin": safety,
            "obstacles": obs, "vehicle": vehicle, "speed": speed}
    if boundary is not None:
        data["boundary"] = [(a + s * t + d * n).tolist() for s, d in boundary]
    return scenario_from_mapping(data)


def independent_checks(p: Plan, sc, cfg: PlannerConfig):
    """Re-check an ok plan from its samples alone (shapely at every sample, finite differences)."""
    veh = load_vehicle(sc.vehicle)[0]
    ref = p.reference
    x, y, h, k, s = ref.x, ref.y, ref.heading, ref.curvature, ref.s
    kmax = cfg.curvature_margin / veh.min_turning_radius_m
    a, b = sc.track.start, sc.track.end
    th = math.atan2(b[1] - a[1], b[0] - a[0])
    # ends: starts at A, ends at B, with the track heading
    assert np.hypot(x[0] - a[0], y[0] - a[1]) < 1e-6
    assert np.hypot(x[-1] - b[0], y[-1] - b[1]) < 1e-6
    for hh in (h[0], h[-1]):
        assert abs((hh - th + math.pi) % (2 * math.pi) - math.pi) < 1e-6
    # dense: samples <= 5 cm apart
    assert np.max(np.hypot(np.diff(x), np.diff(y))) <= cfg.dense_spacing_m + 1e-9
    assert np.all(np.diff(s) > 0)
    # curvature: the returned values, and a finite-difference estimate from the points alone
    assert np.max(np.abs(k)) <= kmax * (1 + 1e-6)
    q = 4
    p0, p1, p2 = (np.column_stack([x, y])[i: len(x) - 2 * q + i: 1] for i in (0, q, 2 * q))
    area2 = np.abs((p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1])
                   - (p1[:, 1] - p0[:, 1]) * (p2[:, 0] - p0[:, 0]))
    lens = (np.hypot(*(p1 - p0).T) * np.hypot(*(p2 - p1).T) * np.hypot(*(p2 - p0).T))
    menger = 2 * area2 / np.maximum(lens, 1e-300)
    assert np.max(menger) <= kmax * 1.01 + 1e-3
    # headings agree with the points
    hd = np.arctan2(np.diff(y), np.diff(x))
    mid = 0.5 * (h[1:] + h[:-1])
    assert np.max(np.abs((hd - mid + math.pi) % (2 * math.pi) - math.pi)) < 0.01
    # footprint: body and implement at every sample clear every obstacle's true shape
    shapes = [veh.body.polygon(), veh.implement.polygon(sc.work_width)]
    c, sn = np.cos(h)[:, None], np.sin(h)[:, None]
    polys = []
    for sh in shapes:
        wx = x[:, None] + c * sh[None, :, 0] - sn * sh[None, :, 1]
        wy = y[:, None] + sn * sh[None, :, 0] + c * sh[None, :, 1]
        polys.append(shapely.polygons(np.stack([wx, wy], axis=2)))
    for obs in sc.obstacles:
        if obs.kind == "circle":
            geom, r = shapely.Point(obs.center), obs.radius
        else:
            geom, r = shapely.Polygon(obs.vertices), 0.0
        for pl in polys:
            assert np.min(shapely.distance(pl, geom)) - r >= cfg.clearance_min_m - 1e-6
    if sc.boundary is not None:
        field = shapely.Polygon(sc.boundary)
        for pl in polys:
            assert np.all(shapely.covered_by(pl, field))


def _check(p, sc, cfg, record=True):
    if record:
        event(f"{p.status}, {len(p.detours)} detour(s)")
    if p.status == "ok":
        assert p.reason == ""
        independent_checks(p, sc, cfg)
        for lo, hi in p.detour_windows:
            assert 0 <= lo < hi <= p.reference.length + 1e-9
    else:
        assert p.status == "infeasible" and p.reason


# ----------------------------------------------------------------------------------------------
obstacle = st.tuples(
    st.floats(22.0, 40.0),  # along the track
    st.floats(-5.0, 5.0),  # lateral offset
    st.one_of(st.floats(0.1, 3.0),  # a pole to a tree
              st.lists(st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)), min_size=3,
                       max_size=3)),
)


def _valid_polygon(shape):
    if np.isscalar(shape):
        return True
    pts = np.asarray(shape)
    area = 0.5 * abs((pts[1, 0] - pts[0, 0]) * (pts[2, 1] - pts[0, 1])
                     - (pts[1, 1] - pts[0, 1]) * (pts[2, 0] - pts[0, 0]))
    return area > 0.05


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(obs=st.lists(obstacle, min_size=1, max_size=2), heading=st.floats(-math.pi, math.pi),
       worked=st.sampled_from(["left", "right"]), safety=st.sampled_from([0.0, 0.3, 0.5]))
def test_random_layouts_tractor(obs, heading, worked, safety):
    assume(all(_valid_polygon(o[2]) for o in obs))
    try:
        sc = make_scenario(obs, heading=heading, worked_side=worked, safety=safety)
    except ValueError:
        assume(False)
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    _check(p, sc, cfg)


@settings(max_examples=20, deadline=None)
@given(s=st.floats(7.0, 13.0), d=st.floats(-1.5, 1.5), r=st.floats(0.05, 1.0),
       heading=st.floats(-math.pi, math.pi), rounding=st.sampled_from(["concentric", "tangent"]))
def test_random_layouts_platform(s, d, r, heading, rounding):
    try:
        sc = make_scenario([(s, d, r)], heading=heading, length=20.0, vehicle="mobile-platform",
                           work_width=0.8, safety=0.3)
    except ValueError:
        assume(False)
    cfg = PlannerConfig(rounding=rounding)
    p = plan(sc, config=cfg)
    _check(p, sc, cfg)


# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["paper", "paper-platform"])
def test_shipped_scenarios_plan_ok(name):
    sc = load_scenario(builtin_scenario_path(name))
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    assert p.status == "ok", p.reason
    independent_checks(p, sc, cfg)
    d = p.diagnostics
    assert d["rounded"] == [True]  # both OFCs are smaller than R_min
    assert d["max_curvature"] <= d["curvature_limit"] * (1 + 1e-6)
    assert d["min_clearance_m"] >= cfg.clearance_min_m
    assert d["extra_length_m"] > 0 and len(p.detours) == 1
    assert p.ofcs[0].side == -1  # centre in the working track, left worked: pass right
    json.dumps(p.to_dict(), allow_nan=False)


def test_no_conflict_is_the_straight_track():
    sc = make_scenario([(30.0, 6.0, 0.5)], heading=0.8)
    p = plan(sc)
    assert p.status == "ok" and p.detours == () and p.detour_windows == ()
    assert not p.ofcs[0].conflicts
    assert np.allclose(p.reference.points, p.track.points)
    assert p.diagnostics["extra_length_m"] == pytest.approx(0.0, abs=1e-9)
    assert p.diagnostics["qp_variables"] == 0


def test_rounding_reported():
    small = plan(make_scenario([(30.0, 0.0, 0.5)]))
    big = plan(make_scenario([(30.0, 0.0, 2.0)]))  # outer 4.0 < R_min 5.06: rounded
    huge = plan(make_scenario([(30.0, 0.0, 4.0)]))  # outer 6.0 > R_min: not rounded
    assert small.diagnostics["rounded"] == [True] and big.diagnostics["rounded"] == [True]
    assert huge.status == "ok" and huge.diagnostics["rounded"] == [False]
    assert huge.detours[0].initial.wrap_radii[0] >= 6.0  # (inflated if a retry needed it)


def test_boundary_closes_a_side():
    # the preferred (right, un-worked) side is closed by the field edge 4 m to the right (a 45 deg
    # return swings the 4.8 m long body front ~3 m past the track: a closer edge closes both)
    field = [(-4, -4.0), (66, -4.0), (66, 15), (-4, 15)]
    sc = make_scenario([(30.0, 0.0, 0.5)], boundary=field)
    p = plan(sc)
    assert p.status == "ok", p.reason
    assert p.ofcs[0].side == 1 and "closed" in p.ofcs[0].side_reason
    independent_checks(p, sc, PlannerConfig())
    # both sides closed: infeasible, and the reason says so
    narrow = [(-4, -2.6), (66, -2.6), (66, 2.6), (-4, 2.6)]
    q = plan(make_scenario([(30.0, 0.0, 0.5)], boundary=narrow))
    assert q.status == "infeasible" and "boundary" in q.reason
    assert "left" in q.reason and "right" in q.reason


def test_infeasible_never_crashes():
    # an obstacle just ahead of the start: the detour would have to leave before A
    p = plan(make_scenario([(6.5, 0.0, 0.5)]))
    assert p.status == "infeasible" and "before A" in p.reason
    # a huge obstacle in a narrow field
    field = [(-1, -8.0), (61, -8.0), (61, 8.0), (-1, 8.0)]
    q = plan(make_scenario([(30.0, 0.0, 6.0)], boundary=field))
    assert q.status == "infeasible" and q.reason
    json.dumps(q.to_dict(), allow_nan=False)


def test_separate_and_merged_detours():
    far = plan(make_scenario([(20.0, 0.0, 0.5), (55.0, 0.0, 0.5)], length=80.0))
    assert far.status == "ok" and len(far.detours) == 2 and len(far.detour_windows) == 2
    near = plan(make_scenario([(28.0, 0.0, 0.5), (34.0, 0.5, 0.5)]))
    assert near.status == "ok" and len(near.detours) == 1
    assert near.detours[0].ofc_indices == (0, 1)


def test_determinism_and_pickle():
    sc = make_scenario([(30.0, 0.4, 1.0), (36.0, -1.0, 0.3)], heading=2.2)
    p1, p2 = plan(sc), plan(sc)
    for name in ("x", "y", "heading", "curvature", "s"):
        assert np.array_equal(getattr(p1.reference, name), getattr(p2.reference, name))
    q = pickle.loads(pickle.dumps(p1))
    assert q.status == p1.status and np.array_equal(q.reference.x, p1.reference.x)
    assert q.detours[0].initial.length == p1.detours[0].initial.length


_FRESH_PROCESS_PLAN = """
import hashlib, sys
import numpy as np
from tractor_gym.planning import PlannerConfig, plan
from tractor_gym.scenario import builtin_scenario_path, load_scenario
p = plan(load_scenario(builtin_scenario_path("paper")), config=PlannerConfig(rounding="tangent"))
r = p.reference
h = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes()
                            for a in (r.x, r.y, r.heading, r.curvature, r.s))).hexdigest()
print(p.status, p.diagnostics["retries"], p.diagnostics["qp_iterations"], h)
"""


def test_plan_independent_of_what_the_process_planned_before():
    """The same plan, bitwise, in a fresh process and after other plans (with retries, QP
    refinements, gentler detours and polygons) in this one: no state carries over."""
    import hashlib
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    fresh = subprocess.run([sys.executable, "-c", _FRESH_PROCESS_PLAN], capture_output=True,
                           text=True, check=True, env=env).stdout.split()
    others = [make_scenario([(30.0, 0.4, 1.0), (36.0, -1.0, 0.3)], heading=2.2),
              make_scenario([(25.0, 0.5, [[-1, -1], [1.5, -1], [1, 1.5], [-1, 1]])]),
              make_scenario([(30.0, 0.0, 0.5)], work_width=3.0,
                            boundary=[(-5, -1.9), (70, -1.9), (70, 40), (-5, 40)])]
    for sc in others:
        plan(sc)
    p = plan(load_scenario(builtin_scenario_path("paper")), config=PlannerConfig(rounding="tangent"))
    r = p.reference
    h = hashlib.sha256(b"".join(np.ascontiguousarray(a).tobytes()
                                for a in (r.x, r.y, r.heading, r.curvature, r.s))).hexdigest()
    assert p.status == "ok" and p.diagnostics["retries"] >= 1  # the inflation retry is exercised
    assert fresh == [p.status, str(p.diagnostics["retries"]), str(p.diagnostics["qp_iterations"]), h]


def test_curved_track():
    base = {"work_width": 3.0, "worked_side": "left", "vehicle": "df2204", "speed": 1.0}
    track = {"points": [[0, 0], [30, 0], [60, 10]]}
    ok = plan(scenario_from_mapping({**base, "track": track, "obstacles": [
        {"circle": {"center": [30, 8], "radius": 0.5}}]}))
    assert ok.status == "ok" and ok.detours == ()
    bad = plan(scenario_from_mapping({**base, "track": track, "obstacles": [
        {"circle": {"center": [30, 0.5], "radius": 0.5}}]}))
    assert bad.status == "infeasible" and "straight" in bad.reason


def test_axis_corridor_and_margin_one():
    sc = make_scenario([(30.0, 0.0, 0.5)])
    for cfg in (PlannerConfig(corridor_frame="axis"), PlannerConfig(curvature_margin=1.0)):
        p = plan(sc, config=cfg)
        _check(p, sc, cfg, record=False)


def test_config_validation():
    with pytest.raises(ValueError, match=r"planner\.knot_spacing_m"):
        PlannerConfig(knot_spacing_m=0.0)
    with pytest.raises(ValueError, match="sample_spacing_m"):
        PlannerConfig(sample_spacing_m=0.8)
    with pytest.raises(ValueError, match="did you mean 'knot_spacing_m'"):
        PlannerConfig.from_dict({"knot_spacing": 2.0})
    with pytest.raises(ValueError, match="curvature_margin"):
        PlannerConfig(curvature_margin=1.2)
    assert PlannerConfig.from_dict({"rounding": "tangent"}).rounding == "tangent"


def test_every_val_scenario_plans_ok_without_redraw() -> None:
    """The generator leaves the planner room: no val scenario needs a re-draw."""
    from tractor_gym.generator import generate

    bad = [i for i in range(100) if not plan(generate("val", i)).ok]
    assert bad == []


# ----------------------------------------------------------------------------------------------
def dense_clearance(p: Plan, sc) -> list[float]:
    """Independent: every reference pose's body and implement polygons, and the convex hull of
    each consecutive pair (the swept area), against each obstacle's true shape (shapely only)."""
    veh = load_vehicle(sc.vehicle)[0]
    ref = p.reference
    x, y, h = ref.x, ref.y, ref.heading
    c, sn = np.cos(h)[:, None], np.sin(h)[:, None]
    geoms = []
    for sh in (veh.body.polygon(), veh.implement.polygon(sc.work_width)):
        wx = x[:, None] + c * sh[None, :, 0] - sn * sh[None, :, 1]
        wy = y[:, None] + sn * sh[None, :, 0] + c * sh[None, :, 1]
        polys = shapely.polygons(np.stack([wx, wy], axis=2))
        geoms += [polys, shapely.convex_hull(shapely.union(polys[:-1], polys[1:]))]
    out = []
    for obs in sc.obstacles:
        if obs.kind == "circle":
            geom, r = shapely.Point(obs.center), obs.radius
        else:
            geom, r = shapely.Polygon(obs.vertices), 0.0
        out.append(max(min(float(np.min(shapely.distance(g, geom))) for g in geoms) - r, 0.0))
    return out


@settings(max_examples=12, deadline=None)
@given(obs=st.lists(st.tuples(st.floats(20.0, 40.0), st.floats(-9.0, 9.0),
                              st.one_of(st.floats(0.1, 2.5),
                                        st.just([[-1.0, -0.6], [1.2, -0.5], [0.4, 1.1]]))),
                    min_size=1, max_size=3),
       heading=st.floats(-math.pi, math.pi), vehicle=st.sampled_from(["df2204",
                                                                      "mobile-platform"]))
def test_reported_clearance_is_the_true_minimum(obs, heading, vehicle):
    """Issue 13.9: the reported clearance is the swept footprint's true distance to each obstacle,
    however large (a prefilter once skipped every pose more than 1 m away)."""
    scale = 1.0 if vehicle == "df2204" else 0.3
    obs = [(s * scale, d * scale,
            shape * scale if np.isscalar(shape) else (np.asarray(shape) * scale).tolist())
           for s, d, shape in obs]
    try:
        sc = make_scenario(obs, heading=heading, vehicle=vehicle, length=60.0 * scale,
                           work_width=3.0 if vehicle == "df2204" else 0.8,
                           safety=0.5 if vehicle == "df2204" else 0.2)
    except ValueError:
        assume(False)
    p = plan(sc)
    event(p.status)
    assume(p.status == "ok")  # an infeasible plan's reference is the track, not verified
    reported = p.diagnostics["min_clearance_per_obstacle_m"]
    assert reported == pytest.approx(dense_clearance(p, sc), abs=1e-9)
    assert p.diagnostics["min_clearance_m"] == pytest.approx(min(reported), abs=1e-12)


def test_paper_clearance_is_the_body_corner_pass():
    """The paper scenario's body corner passes the tree at 2.345 m (not 2.599 m: issue 13.9)."""
    sc = load_scenario(builtin_scenario_path("paper"))
    p = plan(sc)
    assert p.diagnostics["min_clearance_m"] == pytest.approx(dense_clearance(p, sc)[0], abs=1e-9)
    assert p.diagnostics["min_clearance_m"] == pytest.approx(2.345, abs=0.005)


def test_gentler_detour_where_the_tightest_leaves_the_boundary():
    """Issue 14: DF2204, 3 m implement, a tree on the centre line, the field boundary 1.9 m right
    of the track. The tightest (R_min) detour leaves the field on both sides; a gentler left one
    (larger entry / exit radii) fits, and the plan says which attempt it used."""
    field = [(-10, -1.9), (70, -1.9), (70, 15), (-10, 15)]
    sc = make_scenario([(30.0, 0.0, 0.5)], boundary=field, start=(0.0, 0.0))
    tight = plan(sc, config=PlannerConfig(gentler_detours=False, narrower_detours=False))
    assert tight.status == "infeasible" and "no feasible side" in tight.reason
    assert "left" in tight.reason and "right" in tight.reason
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    assert p.status == "ok", p.reason
    assert p.ofcs[0].side == 1 and "gentler detour" in p.ofcs[0].side_reason
    independent_checks(p, sc, cfg)
    d = p.diagnostics
    assert d["detour_attempts"][0] > 0
    assert d["detour_turn_radius_m"][0] > 1.4 * d["r_min_m"]
    assert p.detours[0].initial.turn_radius == pytest.approx(d["detour_turn_radius_m"][0])
    assert 0.0 <= d["boundary_margin_m"] < 0.4  # it fits, narrowly
    # where the tightest fits, it is still the one used (attempt 0, R_min)
    wide = [(-10, -4.0), (70, -4.0), (70, 15), (-10, 15)]
    q = plan(make_scenario([(30.0, 0.0, 0.5)], boundary=wide, start=(0.0, 0.0)))
    assert q.ok and q.diagnostics["detour_attempts"] == [0]
    assert q.diagnostics["detour_turn_radius_m"] == [pytest.approx(q.diagnostics["r_min_m"])]


def test_iteration_budget_ends_in_a_reported_failure():
    """The tail is bounded by work (OSQP iterations over the whole plan), never the clock: a spent
    budget is an infeasible plan that says so, never an unverified one."""
    sc = load_scenario(builtin_scenario_path("paper"))
    p = plan(sc, config=PlannerConfig(max_qp_iterations=30))
    assert p.status == "infeasible"
    assert "iteration budget" in p.reason and "max_qp_iterations = 30" in p.reason
    assert p.diagnostics["qp_iterations"] <= 30
    assert plan(sc).diagnostics["qp_iterations"] < PlannerConfig().max_qp_iterations
    with pytest.raises(ValueError, match="max_qp_iterations"):
        PlannerConfig(max_qp_iterations=0)


# seeded benchmark scenario 394 (benchmarks/planner_scenarios.py): its corridor refinement used to
# cycle (one sample added per round, the violation staying at ~1.8 mm, the OSQP tolerance on
# rows of ~50 m magnitude) until the QP failed and a second knot spacing was tried
_CYCLING_CORRIDOR = {
    "name": "bench-1414-394",
    "track": {"start": [-1.335461397291727, -0.561738483717793],
              "end": [-17.22378578227425, -58.419850691407134]},
    "work_width": 0.8, "worked_side": "right", "safety_margin": 0.2,
    "obstacles": [
        {"polygon": [[-7.859528268329372, -20.995656102824416],
                     [-7.114624515109336, -21.3715534831907],
                     [-6.508548581575615, -20.96544341653374],
                     [-7.180738463044067, -20.061060547022226]]},
        {"polygon": [[-7.655809118533419, -26.828855347223847],
                     [-6.486419401673606, -26.306088264008068],
                     [-6.849926603926649, -25.4929506393047],
                     [-8.019316320786462, -26.015717722520478]]},
        {"circle": {"center": [-11.022343707966938, -37.533162474955496],
                    "radius": 0.09833450676644728}}],
    "vehicle": "mobile-platform", "speed": 1.0,
}


def test_corridor_refinement_converges_without_another_knot_spacing():
    """A corridor still violated after a refinement round is tightened everywhere by the
    violation found (minsnap ``corridor_margin_round``), so the QP converges in a few rounds at
    the first knot spacing instead of cycling into a QP failure."""
    cfg = PlannerConfig()
    p = plan(scenario_from_mapping(_CYCLING_CORRIDOR), config=cfg)
    assert p.status == "ok", p.reason
    (det,) = p.detours
    assert det.qp["status"] == "solved"
    assert det.qp["knot_spacing_m"] == pytest.approx(cfg.knot_spacing_m)
    assert det.qp["refinements"] <= 3
    assert det.qp["max_corridor_violation_m"] <= 1e-3
    assert p.diagnostics["qp_iterations"] < 1000  # 1,680 + 240 before
    assert p.diagnostics["max_curvature"] <= p.diagnostics["curvature_limit"] * (1 + 1e-6)


# ----------------------------------------------------------------------------------------------
# issue 23: narrower detours before "infeasible", and a certificate for every refusal
# seeded benchmark scenario 33 (benchmarks/planner_scenarios.py): DF2204, 3 m implement, the
# field boundary 4.40 m beyond the polygon's near edge; every detour around its OFC leaves the
# field (the corner swing of R_min turns), a long, shallow straight lateral shift fits
_BENCH_33 = {
    "name": "bench-1414-33",
    "track": {"start": [-1.082350769369448, 3.917810371542224],
              "end": [31.547620338245544, 54.2694239059287]},
    "work_width": 3.0, "worked_side": "right", "safety_margin": 0.5,
    "obstacles": [{"polygon": [[8.1855533155369, 21.42393609782087],
                               [9.149068830074361, 17.667891021715615],
                               [9.980869082526285, 18.85953278119613],
                               [10.294066658763604, 20.018682032477383],
                               [9.333920541931002, 20.866769360880646]]}],
    "vehicle": "df2204", "speed": 1.0,
    "boundary": [[-0.7704951499753143, -5.817246867801729], [40.56080158633701, 57.9614636090878],
                 [32.56527521685148, 63.142902218762444],
                 [-8.766021519460839, -0.6358082581270845]],
}


def test_lateral_shift_where_every_detour_leaves_the_boundary():
    """Issue 23: the paper's concentric detours (and the gentler ladder and tangent rounding)
    leave the field; the straight lateral shift plans ``ok``, verified, and the plan and its JSON
    say which mode made it. ``narrower_detours=False`` keeps the paper's refusal."""
    sc = scenario_from_mapping(_BENCH_33)
    paper = plan(sc, config=PlannerConfig(narrower_detours=False))
    assert paper.status == "infeasible" and "no feasible side" in paper.reason
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    assert p.status == "ok", p.reason
    independent_checks(p, sc, cfg)
    assert p.diagnostics["detour_mode"] == ["shift"]
    assert "straight lateral shift" in p.ofcs[0].side_reason
    (det,) = p.detours
    assert det.mode == "shift" and det.initial.rounding == "shift"
    roles = [sg.role for sg in det.initial.segments]
    assert "plateau" in roles and roles[0] == "entry_arc" and roles[-1] == "exit_arc"
    data = json.loads(json.dumps(p.to_dict()))
    assert data["diagnostics"]["detour_mode"] == ["shift"]
    assert data["detours"][0]["mode"] == "shift"
    assert 0.0 <= p.diagnostics["boundary_margin_m"]
    assert p.diagnostics["min_clearance_m"] >= cfg.clearance_min_m


def test_tangent_rounding_before_the_shift():
    """The stated order: concentric, its gentler ladder, tangent rounding, then a shift. With
    the tree on the centre line and the boundary 1.9 m right, gentler concentric detours fit
    (attempt > 0, concentric); without the gentler ladder tangent rounding is tried next."""
    field = [(-10, -1.9), (70, -1.9), (70, 15), (-10, 15)]
    sc = make_scenario([(30.0, 0.0, 0.5)], boundary=field, start=(0.0, 0.0))
    p = plan(sc)
    assert p.ok and p.diagnostics["detour_mode"] == ["concentric"]
    cfg = PlannerConfig(gentler_detours=False)
    q = plan(sc, config=cfg)
    assert q.ok, q.reason
    assert q.diagnostics["detour_mode"] in (["tangent"], ["shift"])
    independent_checks(q, sc, cfg)
    # where the concentric detour fits, the fallbacks change nothing
    paper = load_scenario(builtin_scenario_path("paper"))
    a, b = plan(paper), plan(paper, config=PlannerConfig(narrower_detours=False))
    assert a.diagnostics["detour_mode"] == ["concentric"]
    assert np.array_equal(a.reference.x, b.reference.x)
    assert np.array_equal(a.reference.y, b.reference.y)


def test_refusal_certificate_lateral_gap():
    """A 1 m tree on the track between field boundaries 3 m either side: the gap beyond it is
    2.00 m each side, the footprint needs 3.00 m (the implement, zero yaw) + clearance_min_m."""
    field = [(-10, -3.0), (70, -3.0), (70, 3.0), (-10, 3.0)]
    sc = make_scenario([(30.0, 0.0, 1.0)], boundary=field, start=(0.0, 0.0))
    p = plan(sc)
    assert p.status == "infeasible"
    cert = p.diagnostics["certificate"]
    assert cert["certified"] and cert["kind"] == "necessary"
    assert p.diagnostics["planner_miss"] is False
    (row,) = cert["obstacles"]
    for side in ("left", "right"):
        v = row["sides"][side]
        assert v["fails_kind"] == "lateral"
        assert v["room_m"] == pytest.approx(2.0, abs=1e-6)
        assert v["needed_m"] == pytest.approx(3.2, abs=1e-9)
        assert v["station_m"] == pytest.approx(30.0, abs=1e-6)
        assert v["bounded_by"] == "the field boundary"
    assert ("the gap between obstacle 0 and the field boundary is 2.00 m at station 30.0 m "
            "(and none wider beyond); the footprint needs 3.20 m") in p.reason
    # no detour is tried on a side whose gap is below the footprint's least width at any
    # heading (the body's 2.913 m + clearance_min_m)
    assert "least width at any heading + clearance_min_m (3.11 m)" in p.reason
    json.dumps(p.to_dict())  # the certificate is plain JSON


def test_refusal_certificate_along_track_room():
    """An obstacle 6.5 m after A: a curvature-limited shift clear of it needs more run than the
    1.7 m between A and the station where the footprint's front reaches it."""
    p = plan(make_scenario([(6.5, 0.0, 0.5)]))
    assert p.status == "infeasible"
    cert = p.diagnostics["certificate"]
    assert cert["certified"] and cert["kind"] == "necessary"
    (row,) = cert["obstacles"]
    veh = load_vehicle("df2204")[0]
    r_eff = veh.min_turning_radius_m / PlannerConfig().curvature_margin
    for v in row["sides"].values():
        assert v["fails_kind"] == "along-track"
        assert v["run_in_m"] == pytest.approx(6.5 - 4.817, abs=1e-6)
        d = v["shift_in_m"]
        assert d == pytest.approx(0.5 + 0.2 + 1.4565, abs=1e-6)  # reach + clearance + body
        assert v["run_in_needed_m"] == pytest.approx(2 * math.sqrt(r_eff * d - d * d / 4))
    assert "curvature <= K_max needs" in p.reason


@settings(max_examples=24, deadline=None, derandomize=True)
@given(r=st.floats(0.1, 2.5), d=st.floats(-2.0, 2.0), s=st.floats(25.0, 35.0),
       side=st.sampled_from([1, -1]), spare=st.floats(0.0, 2.0), other=st.floats(0.3, 3.0),
       heading=st.floats(-math.pi, math.pi), vehicle=st.sampled_from(["df2204",
                                                                      "mobile-platform"]))
def test_room_enough_means_ok(r, d, s, side, spare, other, heading, vehicle):
    """Issue 23's property: a single obstacle whose gap to the field boundary on one side is
    wider than the footprint (zero yaw) plus clearance_min_m by a clear margin (1 m, scaled),
    with along-track room far beyond a turn-radius shift, plans ``ok`` (verified)."""
    p = _room_enough_plan(r, d, s, side, spare, other, heading, vehicle)
    event(str(p.diagnostics["detour_mode"]))


def _room_enough_plan(r, d, s, side, spare, other, heading, vehicle):
    """The property's scenario planned, asserted ``ok`` and checked independently."""
    k = 1.0 if vehicle == "df2204" else 0.296
    w = 3.0 if vehicle == "df2204" else 0.8
    r, d, s = r * k, d * k, s * k
    reach = side * d + r
    b_open = max(reach + w + 0.2 + k * (1.0 + spare), 1.9 * k)
    b_other = max(max(-side * d + r, 0.0) + other * k, 1.9 * k)
    left, right = (b_open, b_other) if side == 1 else (b_other, b_open)
    length = 60.0 * k
    field = [(-8 * k, -right), (length + 8 * k, -right), (length + 8 * k, left), (-8 * k, left)]
    sc = make_scenario([(s, d, r)], boundary=field, start=(0.0, 0.0), vehicle=vehicle,
                       length=length, work_width=w, safety=0.5 if k == 1.0 else 0.2,
                       heading=heading)
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    assert p.status == "ok", p.reason
    independent_checks(p, sc, cfg)
    return p


# The property is drawn with a fixed seed (derandomize) so that the default suite cannot pass
# or fail by the draw. An unseeded run found the counterexample below (it was a strict xfail
# while it was a planner miss): every single-plateau shift left the boundary 1.9 m right of the
# track (the 4.8 m nose overshoots the track on the return S); the second pass's stepped shift
# with unequal arcs (a gentle last arc) plans it.
def test_room_enough_counterexample_plans():
    p = _room_enough_plan(1.0, 2.0, 34.0, 1, 0.0, 1.0, 0.0, "df2204")
    assert p.diagnostics["detour_mode"] == ["stepped"]
    assert p.diagnostics["boundary_margin_m"] >= 0.0
    assert p.diagnostics.get("planner_miss") is None  # ok plans carry no certificate


def _seeded(i):
    return scenario_from_mapping(scenario_set(i + 1)[i])


@pytest.mark.parametrize("index, sides", [(84, None), (165, {0: "left", 2: "right"})])
def test_stepped_shift_plans_the_former_misses(index, sides):
    """Issue 23's planner misses on the seeded set: bench-1414-84 (a shift to the right whose
    equal-arc S-curves swing the footprint 0.01 m past the boundary) and bench-1414-165 (obstacle 0 open
    on its left only, obstacle 2 on its right only: the path threads between them). Both plan
    ``ok`` with a stepped shift, verified independently; the paper's setting still refuses."""
    sc = _seeded(index)
    cfg = PlannerConfig()
    p = plan(sc, config=cfg)
    assert p.status == "ok", p.reason
    independent_checks(p, sc, cfg)
    assert "stepped" in p.diagnostics["detour_mode"]
    det = next(d for d in p.detours if d.mode == "stepped")
    assert "stepped shift" in p.ofcs[det.ofc_indices[0]].side_reason
    arcs = [sg.radius for sg in det.initial.segments if sg.kind == "arc"]
    if sides:  # a plateau each side of the track, joined by a step
        for i, name in sides.items():
            assert side_name_of(p.ofcs[i].side) == name
        assert any(sg.role == "step_arc" for sg in det.initial.segments)
    else:  # one plateau; unequal arcs keep the nose's overshoot off the near boundary
        assert max(arcs) > 4 * min(arcs)
    assert plan(sc, config=PlannerConfig(narrower_detours=False)).status == "infeasible"


def side_name_of(side):
    return "left" if side == 1 else "right"


def test_refusal_certificate_assignment_swing():
    """bench-1414-386 (DF2204): obstacle 1 passes only on its right (rear axle >= 2.67 m
    right), obstacle 2 only on its left (<= 1.88 m right), 11.5 m later; the crossing of 0.79 m
    has the run a curvature-limited S needs, but the gentlest such S swings the implement's
    rear 0.15 m past the boundary 4.45 m right of the track: a "swing" certificate (condition
    5), no planner miss."""
    p = plan(_seeded(386))
    assert p.status == "infeasible"
    assert p.diagnostics["planner_miss"] is False
    cert = p.diagnostics["certificate"]
    assert cert["certified"] and cert["kind"] == "swing"
    assert cert["crossing"]["assignments"] == 1
    assert ("passing obstacle 1 on its right, obstacle 2 on its left: the gentlest "
            "curvature-limited stepped shift for them (offsets -2.67, -1.88 m left) swings the "
            "footprint 0.15 m past the field boundary") in p.reason
    json.dumps(p.to_dict())


@pytest.mark.slow
def test_seeded_set_refusals_are_certified():
    """Issue 23 on the benchmark's seeded 500-set: at most 28 refusals (56 before), no plan the
    paper's setting makes ok lost, and every refusal certified (no planner miss)."""
    refused, misses = [], []
    for i, data in enumerate(scenario_set(500)):
        sc = scenario_from_mapping(data)
        p = plan(sc)
        if not p.ok:
            refused.append(i)
            assert "certificate" in p.diagnostics
            if p.diagnostics["planner_miss"]:
                misses.append(i)
            assert plan(sc, config=PlannerConfig(narrower_detours=False)).status != "ok"
    assert len(refused) <= 16  # 18 before the second pass (stepped shifts)
    assert not misses, misses


def test_clearance_retry_walks_the_whole_ladder_again():
    """bench-1414-912 (seeded index 912, DF2204, field boundary): the first pass's concentric
    detour leaves the boundary by 0.083 m; the clearance retry inflates obstacle 0's OFC by
    0.978 m, and since its outer circle (2.44 m) is inside R (5.06 m) concentric rounding then
    follows R + f = 6.04 m: a gentler arc whose footprint stays inside. The retry must walk the
    whole ladder again and find that attempt 0 (concentric), as 756712c does. A retry floor that
    started the ladder at the attempt the first pass used (tried in 3a48ae0, reverted) gave
    attempt 9 (tangent), a path 65.104 m long. ``benchmarks/hash_plans.py``'s hash of this plan
    at 756712c (this machine): 9c4e2dce3f79c0b6...; the figures below are 756712c's."""
    sc = _seeded(912)
    p = plan(sc)
    assert p.status == "ok", p.reason
    d = p.diagnostics
    assert d["retries"] == 1 and d["detour_attempts"] == [0]
    assert d["detour_mode"] == ["concentric"] and [dt.side for dt in p.detours] == [-1]
    assert d["ofc_inflation_m"][0] == pytest.approx(0.9775808679585066, abs=1e-9)
    r = p.reference
    assert r.length == pytest.approx(65.76550299059258, abs=1e-6)  # 65.104 with the floor
    assert float(np.max(np.abs(r.curvature))) == pytest.approx(0.1458069823620297, abs=1e-6)
    assert float(np.trapezoid(np.abs(r.curvature), r.s)) == pytest.approx(3.3374054886764233,
                                                                          abs=1e-6)
    independent_checks(p, sc, PlannerConfig())
