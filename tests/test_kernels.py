"""The compiled kernels give, bit for bit, the numbers of the same code run by the Python
interpreter (``py_func``): no fastmath, no fused multiply-add, libm's sin/cos/tan."""

from __future__ import annotations

import ast
import math
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym import kernels
from tractor_gym import step_kernel as sk
from tractor_gym.envs.tractor_avoid import TractorAvoidEnv
from tractor_gym.geometry import ReferencePath, wrap_angle
from tractor_gym.vehicle import Realism, Tractor, load_vehicle


def _params(rk4: bool, nd: int, rate: float, walk: float) -> np.ndarray:
    p = np.empty(kernels.N_PHYSICS_PARAMS)
    p[kernels.P_DT] = 0.01
    p[kernels.P_INV_L] = 1.0 / 2.3
    p[kernels.P_N_DELAY] = nd
    p[kernels.P_STEER_GAIN] = 1.0 - math.exp(-0.01 / 0.15)
    p[kernels.P_STEER_STEP] = rate * 0.01
    p[kernels.P_SPEED_GAIN] = 1.0 - math.exp(-0.01 / 0.5)
    p[kernels.P_ACCEL_STEP] = 0.8 * 0.01
    p[kernels.P_WALK_STEP] = walk * 0.1
    p[kernels.P_WALK_MAX] = 0.03
    p[kernels.P_BIAS] = 0.01
    p[kernels.P_RK4] = 1.0 if rk4 else 0.0
    return p


@settings(max_examples=30, deadline=None, derandomize=True)
@given(
    rk4=st.booleans(), nd=st.integers(0, 4), rate=st.sampled_from([0.3, 2.0, math.inf]),
    walk=st.sampled_from([0.0, 0.02]), seed=st.integers(0, 2**32),
)
def test_physics_substeps_compiled_equals_interpreted(rk4, nd, rate, walk, seed):
    rng = np.random.default_rng(seed)
    p = _params(rk4, nd, rate, walk)
    normals = rng.standard_normal(400)
    fifo_a, fifo_b = np.zeros(nd), np.zeros(nd)
    poses_a, poses_b = np.empty((10, 3)), np.empty((10, 3))
    sa = sb = (1.0, -2.0, 3.1, 0.0, 0.5, 0.0, 0, 0)
    for _ in range(40):
        sc, vc = float(rng.uniform(-0.6, 0.6)), float(rng.uniform(0.0, 3.0))
        sa = kernels.physics_substeps(*sa, sc, vc, 10, p, fifo_a, normals, poses_a)
        sb = kernels.physics_substeps.py_func(*sb, sc, vc, 10, p, fifo_b, normals, poses_b)
        assert tuple(map(float, sa)) == tuple(map(float, sb))
        np.testing.assert_array_equal(poses_a, poses_b)
        np.testing.assert_array_equal(fifo_a, fifo_b)
        assert -math.pi <= sa[2] < math.pi


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_project_near_compiled_equals_interpreted(seed):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0 * math.pi, 400)
    path = ReferencePath.from_samples(8.0 * t, 5.0 * np.sin(t))
    args = path._kernel_args()
    hint = 0
    for x in np.linspace(-5.0, 80.0, 60):
        y = float(rng.uniform(-8.0, 8.0))
        a = kernels.project_near(float(x), y, hint, 3, *args)
        b = kernels.project_near.py_func(float(x), y, hint, 3, *args)
        assert tuple(map(float, a)) == tuple(map(float, b))
        full = path.project(float(x), y)
        if a[4] == full.index:  # the same segment: the same projection as the full search
            assert a[0] == full.s and a[1] == full.lateral_error
        hint = a[4]


def test_tractor_refills_slip_normals_in_sequence():
    """Normals drawn ahead in blocks (the kernel needs n of them at once) follow the generator's
    one sequence: a run in steps of 7 equals a run in steps of 1."""
    params = load_vehicle("df2204")[0]
    realism = Realism(
        dead_time_s=0.03, steer_tau_s=0.1, slip_walk_sigma_rad=0.02, slip_max_rad=0.05
    )
    a, b = Tractor(params, realism), Tractor(params, realism)
    a.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(3))
    b.reset(0.0, 0.0, 0.0, 1.0, np.random.default_rng(3))
    for k in range(600):
        a.step_n(0.1 * math.sin(k / 9), 1.5, 7)
        for _ in range(7):
            b.step_n(0.1 * math.sin(k / 9), 1.5, 1)
    assert a.state == b.state


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32), m=st.integers(0, 6))
def test_circle_clearance_compiled_equals_interpreted(seed, m):
    rng = np.random.default_rng(seed)
    circles = np.column_stack([rng.uniform(-20, 20, (m, 2)), rng.uniform(0.2, 3.0, m)])
    is_circle = rng.uniform(size=m) < 0.5
    rects = np.array([[-1.0, 4.8, -1.45, 1.45], [-3.5, -2.0, -1.5, 1.5]])
    for _ in range(30):
        x, y, h = (float(v) for v in rng.uniform(-15, 15, 3))
        c, s = math.cos(h), math.sin(h)
        a = kernels.circle_clearance(x, y, c, s, circles, is_circle, rects, 5.0)
        b = kernels.circle_clearance.py_func(x, y, c, s, circles, is_circle, rects, 5.0)
        assert a == b
        qx, qy = (float(v) for v in rng.uniform(-6, 6, 2))
        assert kernels.box_point_distance(qx, qy, -1.0, 4.8, -1.45, 1.45) == (
            kernels.box_point_distance.py_func(qx, qy, -1.0, 4.8, -1.45, 1.45)
        )


def test_wrap_angle_equals_geometry_bit_for_bit():
    rng = np.random.default_rng(5)
    vals = [*rng.uniform(-12.0, 12.0, 3000).tolist(), math.pi, -math.pi, 0.0, -0.0, 3 * math.pi]
    for a in vals:
        w = kernels.wrap_angle(a)
        assert math.copysign(1.0, w) == math.copysign(1.0, wrap_angle(a)) and w == wrap_angle(a)


@settings(max_examples=6, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32), action_type=st.sampled_from(["pursuit", "steering"]))
def test_encode_observation_compiled_equals_interpreted(seed, action_type):
    """The observation of whole episodes (random actions: obstacles near and far, detour
    windows ahead and behind) is the interpreted kernel's, bit for bit."""
    env = TractorAvoidEnv(config={"split": "test", "action_type": action_type}, plan_store=False)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"index": seed % 20})
    enc = env._encoder
    for _ in range(300):
        obs, _, te, tr, _ = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        sim, m = env.sim, env.sim.measurement
        args = (
            sim.sensed[0], sim.sensed[1], sim.sensed[2], m.x_m, m.y_m, m.heading_rad,
            m.speed_mps, m.steer_rad, *env._ev[sk.E_STEER_CMD:sk.E_A1 + 1].tolist(), enc._kparams,
            enc._curv_grid, enc._curv_offsets, enc._obstacles, enc._windows, enc._low, enc._high,
        )
        a = kernels.encode_observation(*args)
        b = kernels.encode_observation.py_func(*args)
        np.testing.assert_array_equal(a, obs)
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype == np.float32
        if te or tr:
            break


def test_all_names_every_public_kernel_and_constant():
    tree = ast.parse(Path(kernels.__file__).read_text())
    public = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    public |= {t.id for node in tree.body if isinstance(node, ast.Assign)
               for t in node.targets if isinstance(t, ast.Name)}
    public = {n for n in public if not n.startswith("_")}
    assert {"encode_observation", "wrap_angle", "O_GRID", "N_OBS_PARAMS"} <= public
    assert sorted(kernels.__all__) == sorted(public)


def test_py_hypot_is_cpythons_math_hypot_bit_for_bit():
    """Over every magnitude (subnormal to huge, ratios 1e-9 to 1e3) and the special values, the
    compiled hypot is ``math.hypot``'s float. How often libm's (``np.hypot``) differs is a property
    of the machine's libm, not of this code: printed, not asserted."""
    rng = np.random.default_rng(11)
    libm_differs = 0
    for scale in (1e-310, 1e-300, 1e-8, 1.0, 7.0, 1e6, 1e300):
        xs = (rng.standard_normal(20_000) * scale).tolist()
        ys = (rng.standard_normal(20_000) * scale
              * rng.choice([1e-9, 1e-3, 1.0, 1e3], 20_000)).tolist()
        for x, y in zip(xs, ys, strict=True):
            want = math.hypot(x, y)
            assert kernels.py_hypot(x, y) == want, (x, y)
            libm_differs += float(np.hypot(x, y)) != want
    print(f"np.hypot (libm) differs from math.hypot on {libm_differs} of 140000 pairs here")
    specials = [0.0, -0.0, 5e-324, 2.2250738585072014e-308, 1e308, math.inf, -math.inf, math.nan]
    for x in specials:
        for y in specials:
            got, want = kernels.py_hypot(x, y), math.hypot(x, y)
            assert got == want or (math.isnan(got) and math.isnan(want)), (x, y)


# subnormal pairs on which CPython 3.11's branch (division by the maximum) and 3.12's (rescaling
# by DBL_MIN) give different floats: math.hypot of 3.11 gives the first, of 3.12+ the second
_SUBNORMAL_BRANCH_PAIRS = [
    ((-5.761205222847e-311, -1.1074551402067e-311), 5.8666807061007e-311, 5.8666807061e-311),
    ((3.0646240121743e-310, -1.03957141633e-313), 3.0646241884943e-310, 3.06462418849423e-310),
]


def test_py_hypot_takes_this_interpreters_subnormal_branch(monkeypatch):
    """kernels._PY_LT_312 (from sys.version_info) picks py_hypot's branch for a subnormal
    maximum; on pairs where the two branches differ, the compiled py_hypot is this interpreter's
    math.hypot, so a wrong pick (or a CPython that changed its branch) fails here."""
    interpreted = kernels.py_hypot.py_func  # reads kernels._PY_LT_312 at each call
    for (x, y), want_311, want_312 in _SUBNORMAL_BRANCH_PAIRS:
        for lt_312, want in ((True, want_311), (False, want_312)):
            monkeypatch.setattr(kernels, "_PY_LT_312", lt_312)
            assert interpreted(x, y) == want, (x, y, lt_312)
        assert want_311 != want_312
        assert kernels.py_hypot(x, y) == math.hypot(x, y), (x, y, sys.version_info[:2])
        assert math.hypot(x, y) == (want_311 if sys.version_info < (3, 12) else want_312)


def _convex_distance_python(a, b):
    """geometry.convex_distance as it was in Python before it was compiled (the reference)."""
    def overlap(a, b):
        axes = []
        for poly in (a, b):
            n = len(poly)
            for i in range(n if n > 2 else n - 1):
                (ax, ay), (bx, by) = poly[i], poly[(i + 1) % n]
                axes.append((ay - by, bx - ax))
                if n == 2:
                    axes.append((bx - ax, by - ay))
        if not axes:
            return a[0] == b[0]
        for nx, ny in axes:
            if nx == 0.0 and ny == 0.0:
                continue
            pa = [x * nx + y * ny for x, y in a]
            pb = [x * nx + y * ny for x, y in b]
            if max(pa) < min(pb) or max(pb) < min(pa):
                return False
        return True

    if overlap(a, b):
        return 0.0
    best = math.inf
    for p, q in ((a, b), (b, a)):
        n = len(q)
        edges = []
        for i in range(n if n > 2 else n - 1 if n == 2 else 0):
            (ax, ay), (bx, by) = q[i], q[(i + 1) % n]
            dx, dy = bx - ax, by - ay
            edges.append((ax, ay, dx, dy, dx * dx + dy * dy))
        for px, py in p:
            for ax, ay, dx, dy, l2 in edges:
                t = 0.0 if l2 <= 0.0 else ((px - ax) * dx + (py - ay) * dy) / l2
                t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
                best = min(best, math.hypot(ax + t * dx - px, ay + t * dy - py))
    if best == math.inf:
        (ax, ay), (bx, by) = a[0], b[0]
        best = math.hypot(bx - ax, by - ay)
    return best


@settings(max_examples=150, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32), n=st.integers(1, 7), m=st.integers(1, 7),
       dx=st.floats(-6, 6), dy=st.floats(-6, 6), snap=st.booleans())
def test_convex_distance_compiled_equals_the_python_formula(seed, n, m, dx, dy, snap):
    """The compiled convex distance (points, segments, polygons; apart, touching, overlapping;
    integer-snapped vertices give exact touches and parallel edges) is the Python formula's
    float."""
    from tractor_gym.geometry import convex_distance

    rng = np.random.default_rng(seed)

    def poly(k, cx, cy):
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        r = rng.uniform(0.5, 3.0)
        pts = np.column_stack([cx + r * np.cos(ang), cy + r * np.sin(ang)])
        return [tuple(map(float, v)) for v in (np.round(pts) if snap else pts)]

    a, b = poly(n, 0.0, 0.0), poly(m, dx, dy)
    assert convex_distance(a, b) == _convex_distance_python(a, b)
    assert convex_distance(b, a) == _convex_distance_python(b, a)


def _goal_point_near_python(path, s, ld, vx, vy):
    """ReferencePath.goal_point_near as it was in Python before it was compiled (the
    reference; math.hypot decides the first branch)."""
    import bisect

    from tractor_gym.geometry import _circle_segment_exit, _extension_exit, _position

    X, Y, S, H = (a.tolist() for a in (path.x, path.y, path.s, path.heading))
    length, L2 = S[-1], ld * ld
    px, py = _position(s, X, Y, S, H)
    d0 = math.hypot(px - vx, py - vy)
    if d0 * d0 >= L2:
        return _position(s + ld, X, Y, S, H)
    n = len(S)
    s0 = s if s > 0.0 else 0.0
    i0 = bisect.bisect_right(S, s0)
    i1 = bisect.bisect_right(S, s + 3.0 * ld)
    skip = bisect.bisect_left(S, s + (ld - d0) - 1e-9, i0) - 1
    j = skip if skip > i0 else i0
    last = i1 if i1 < n - 1 else n - 1
    while j <= last:
        dx, dy = X[j] - vx, Y[j] - vy
        if dx * dx + dy * dy >= L2:
            ax, ay = _position(s0, X, Y, S, H) if j == i0 else (X[j - 1], Y[j - 1])
            bx, by = X[j], Y[j]
            t = _circle_segment_exit(vx, vy, ax, ay, bx, by, L2)
            if t is not None:
                return ax + t * (bx - ax), ay + t * (by - ay)
            break
        j += 1
    base = (s if s > length else length) - length
    hit = _extension_exit(X[-1], Y[-1], H[-1], base, vx, vy, L2)
    if hit is not None:
        return hit[0], hit[1]
    return _position(s + ld, X, Y, S, H)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_goal_point_near_compiled_equals_the_python_formula(seed):
    """The compiled goal point is the Python formula's, bit for bit: vehicles near and off the
    path (including exactly ``ld`` from the point at ``s``, where the first branch flips),
    before the start, past the end, short and long look-aheads."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * math.pi, int(rng.integers(3, 300)))
    path = ReferencePath.from_samples(
        rng.uniform(3.0, 9.0) * t, rng.uniform(0.0, 6.0) * np.sin(t * rng.uniform(0.5, 2.0)))
    for _ in range(60):
        s = float(rng.uniform(-3.0, path.length + 5.0))
        ld = float(rng.choice([0.05, 0.5, 2.0, 9.0, 40.0]) * rng.uniform(0.5, 1.5))
        px, py = path.position_at(s)
        a = float(rng.uniform(-math.pi, math.pi))
        r = ld if rng.uniform() < 0.3 else float(rng.uniform(0.0, 2.0 * ld))
        vx, vy = px + r * math.cos(a), py + r * math.sin(a)
        got = path.goal_point_near(s, ld, vx, vy)
        assert tuple(map(float, got)) == _goal_point_near_python(path, s, ld, vx, vy)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_goal_point_helpers_of_geometry_and_kernels_are_equal_bit_for_bit(seed):
    """geometry's _position, _circle_segment_exit and _extension_exit (ReferencePath.position_at
    and goal_point) and their compiled twins in kernels (goal_point_near) give the same floats
    (None there where the kernel gives -1): points before, along and past the path; segments
    leaving, missing and degenerate; extensions hit and missed."""
    from tractor_gym import geometry

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0 * math.pi, int(rng.integers(2, 200)))
    path = ReferencePath.from_samples(
        rng.uniform(3.0, 9.0) * t, rng.uniform(0.0, 6.0) * np.sin(t * rng.uniform(0.5, 2.0)))
    arrs = path.sampled_arrays()
    lists = [a.tolist() for a in arrs]
    knots = lists[2]
    for _ in range(200):
        s = (float(rng.choice(knots)) if rng.uniform() < 0.2
             else float(rng.uniform(-5.0, path.length + 5.0)))
        assert geometry._position(s, *lists) == kernels._position(s, *arrs), s
        vx, vy, ax, ay = (float(v) for v in rng.uniform(-5.0, 5.0, 4))
        bx, by = (ax, ay) if rng.uniform() < 0.1 else tuple(float(v) for v in
                                                           rng.uniform(-5.0, 5.0, 2))
        L2 = float(rng.uniform(0.0, 60.0))
        py_t = geometry._circle_segment_exit(vx, vy, ax, ay, bx, by, L2)
        c_t = kernels._circle_segment_exit(vx, vy, ax, ay, bx, by, L2)
        assert c_t == (-1.0 if py_t is None else py_t), (vx, vy, ax, ay, bx, by, L2)
        eh, base = float(rng.uniform(-math.pi, math.pi)), float(rng.choice([0.0, 2.5]))
        py_hit = geometry._extension_exit(ax, ay, eh, base, vx, vy, L2)
        c_hit = kernels._extension_exit(ax, ay, eh, base, vx, vy, L2)
        assert c_hit == ((0.0, 0.0, -1.0) if py_hit is None else py_hit), (ax, ay, eh, base)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_pure_pursuit_compiled_equals_the_python_formula(seed):
    """control.pure_pursuit_steer (compiled) is the Python formula's float: goals ahead, beside,
    behind (full lock) and on the vehicle, and the env's pursuit_command is goal point + steer."""
    rng = np.random.default_rng(seed)
    L, ms = 2.3, 0.6

    def python(x, y, h, gx, gy):
        dx, dy = gx - x, gy - y
        chord = math.hypot(dx, dy)
        if chord < 1e-9:
            return 0.0, 0.0, 0.0
        alpha = wrap_angle(math.atan2(dy, dx) - h)
        if abs(alpha) >= 0.5 * math.pi:
            delta = math.copysign(ms, alpha)
        else:
            delta = math.atan2(2.0 * L * math.sin(alpha), chord)
        return min(max(delta, -ms), ms), chord, alpha

    from tractor_gym.control import pure_pursuit_steer

    for _ in range(200):
        x, y, h = (float(v) for v in rng.uniform(-5, 5, 3))
        r = float(rng.choice([0.0, 1e-10, 0.3, 4.0]))
        a = float(rng.uniform(-math.pi, math.pi))
        gx, gy = x + r * math.cos(a), y + r * math.sin(a)
        assert pure_pursuit_steer(x, y, h, gx, gy, L, ms) == python(x, y, h, gx, gy)
    t = np.linspace(0.0, 2.0 * math.pi, 200)
    path = ReferencePath.from_samples(8.0 * t, 4.0 * np.sin(t))
    for _ in range(50):
        s = float(rng.uniform(0.0, path.length))
        px, py = path.position_at(s)
        x, y, h, ld = px + rng.normal(), py + rng.normal(), float(rng.normal()), 3.0
        gx, gy = path.goal_point_near(s, ld, x, y)
        want = (pure_pursuit_steer(x, y, h, gx, gy, L, ms)[0], gx, gy)
        assert kernels.pursuit_command(s, ld, x, y, h, *path.sampled_arrays(), L, ms) == want


@settings(max_examples=20, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**32))
def test_truth_step_is_the_projection_and_the_python_clamps(seed):
    """truth_step = math.hypot's step length, project_near, geometry.wrap_angle and Python's
    min(max(s, 0), length), bit for bit, before the start, along and past the end."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 3.0 * math.pi, 300)
    path = ReferencePath.from_samples(8.0 * t, 5.0 * np.sin(t))
    hint, s_prev, x0, y0 = 0, 0.0, 0.0, 0.0
    for x in np.linspace(-6.0, path.points[-1, 0] + 6.0, 80).tolist():
        y, h = float(rng.uniform(-8.0, 8.0)), float(rng.uniform(-7.0, 7.0))
        got = kernels.truth_step(x, y, h, x0, y0, hint, *path.projection_args(), path.length,
                                 s_prev)
        s, lat, ph, _, idx = path.project_near(x, y, hint)
        s_new = min(max(s, 0.0), path.length)
        assert got == (math.hypot(x - x0, y - y0), s, lat, wrap_angle(h - ph), s_new,
                       s_new - s_prev, idx)
        hint, s_prev, x0, y0 = idx, s_new, x, y


def test_sensed_pose_is_the_python_formula():
    """Tractor.measure's compiled pose = the formula it replaced, bit for bit (offsets, errors,
    headings across the wrap)."""
    rng = np.random.default_rng(8)
    for _ in range(3000):
        x, y = (float(v) for v in rng.uniform(-100, 100, 2))
        phi = float(rng.uniform(-math.pi, math.pi))
        ox, oy = float(rng.choice([0.0, 1.2])), float(rng.choice([0.0, -0.3]))
        ex, ey, eh = (float(v) for v in rng.normal(0.0, 0.05, 3))
        c, s = math.cos(phi), math.sin(phi)
        ax, ay, ph = x + c * ox - s * oy + ex, y + s * ox + c * oy + ey, phi + eh
        cn, sn = math.cos(ph), math.sin(ph)
        want = (ax - (cn * ox - sn * oy), ay - (sn * ox + cn * oy), wrap_angle(ph))
        assert kernels.sensed_pose(x, y, phi, ox, oy, ex, ey, eh) == want


def test_the_per_step_measurement_is_a_frozen_measurement():
    """Tractor.measure's fast-built reading is an ordinary Measurement: equal to one built by
    its constructor, hashable, frozen, with the dataclass's fields."""
    import dataclasses

    import pytest

    from tractor_gym.vehicle import Measurement

    params = load_vehicle("df2204")[0]
    tr = Tractor(params, Realism(gnss_sigma_m=0.02, heading_sigma_rad=0.01))
    tr.reset(1.0, 2.0, 0.3, 1.5, np.random.default_rng(0))
    tr.step_n(0.1, 1.5, 10)
    m = tr.measure()
    again = Measurement(m.x_m, m.y_m, m.heading_rad, m.speed_mps, m.steer_rad)
    assert type(m) is Measurement and m == again and hash(m) == hash(again)
    assert dataclasses.astuple(m) == dataclasses.astuple(again) and repr(m) == repr(again)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.x_m = 0.0  # type: ignore[misc]
