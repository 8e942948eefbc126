"""Tests of tractor_gym.planning.minsnap (minimum snap, eq. 1-17, with sound curvature)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tractor_gym.planning.minsnap import (
    MinSnapResult,
    MinSnapSettings,
    build_qp,
    densify,
    minimum_snap,
    snap_cost_matrix,
)

# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------


def lines_and_arcs(pieces, ds=0.02, start=(0.0, 0.0), heading=0.0):
    """Dense exact polyline of consecutive (length, curvature) pieces."""
    pts = [np.array(start, float)]
    p, th = np.array(start, float), heading
    for length, k in pieces:
        s = np.linspace(0.0, length, max(1, int(np.ceil(length / ds))) + 1)[1:]
        if abs(k) < 1e-12:
            q = p + np.outer(s, [np.cos(th), np.sin(th)])
        else:
            q = p + np.stack(
                [(np.sin(th + k * s) - np.sin(th)) / k, -(np.cos(th + k * s) - np.cos(th)) / k], 1
            )
        pts.append(q)
        p, th = q[-1], th + k * length
    return np.vstack(pts)


def detour(radius=6.0, angle_deg=40.0, lead=4.0, mid=2.0):
    """Leave the track on a 6 m arc, straight, round the obstacle, straight, arc back."""
    a = radius * np.deg2rad(angle_deg)
    return lines_and_arcs(
        [(lead, 0), (a, 1 / radius), (mid, 0), (2 * a, -1 / radius), (mid, 0), (a, 1 / radius),
         (lead, 0)]
    )


def knots_on(ref, n_seg):
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))]
    sk = np.linspace(0, s[-1], n_seg + 1)
    return np.stack([np.interp(sk, s, ref[:, 0]), np.interp(sk, s, ref[:, 1])], 1)


def falling(n, r):
    return np.array([math.perm(j, r) if j >= r else 0 for j in range(n + 1)], float)


def mono_row(n, r, tau):
    return np.array([math.perm(j, r) * tau ** (j - r) if j >= r else 0.0 for j in range(n + 1)])


K_DETOUR = 1.0 / 6.0 * 0.9


# ----------------------------------------------------------------------------------------------
# cost matrix, densify
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("degree", [5, 7, 9])
def test_snap_cost_matrix_matches_numerical_integration(degree):
    q = snap_cost_matrix(degree)
    x, w = np.polynomial.legendre.leggauss(40)
    tau, w = (x + 1) / 2, w / 2
    rows = np.array([mono_row(degree, 4, t) for t in tau])  # (g, n+1)
    num = np.einsum("g,gj,gl->jl", w, rows, rows)
    np.testing.assert_allclose(q, num, rtol=1e-12, atol=1e-9)
    assert np.allclose(q, q.T)
    assert np.all(q[:4] == 0) and np.all(q[:, :4] == 0)
    assert q[4, 4] == 576.0


def test_densify_eq7_count():
    pts = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 0.3], [2.0, 0.3]])
    out = densify(pts, 0.5)
    # ceil(2/0.5)+1 = 5 points on the first segment, ceil(0.3/0.5)+1 = 2 on the second
    assert len(out) == 5 + 1
    steps = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert steps.max() <= 0.5 + 1e-12 and steps.min() > 0
    with pytest.raises(ValueError, match="spacing_m"):
        densify(pts, 0.0)


# ----------------------------------------------------------------------------------------------
# optimality: closed form and an independent cvxpy formulation
# ----------------------------------------------------------------------------------------------


def closed_form_min_snap(knots, t0, t1, n=7, cont=3):
    """Equality-constrained min snap through all knots, one KKT solve per coordinate."""
    k = len(knots) - 1
    T = np.linalg.norm(np.diff(knots, axis=0), axis=1)
    q = snap_cost_matrix(n)
    n1 = n + 1
    H = np.zeros((k * n1, k * n1))
    for i in range(k):
        H[i * n1:(i + 1) * n1, i * n1:(i + 1) * n1] = T[i] ** -7 * q
    out = np.zeros((k, n1, 2))
    for d in range(2):
        rows, rhs = [], []

        def row(seg, r, tau, scale=1.0):
            a = np.zeros(k * n1)
            a[seg * n1:(seg + 1) * n1] = scale * mono_row(n, r, tau)
            return a

        rows += [row(0, 0, 0.0), row(k - 1, 0, 1.0)]
        rhs += [knots[0, d], knots[-1, d]]
        rows += [row(0, 1, 0.0, 1 / T[0]), row(k - 1, 1, 1.0, 1 / T[-1])]
        rhs += [t0[d], t1[d]]
        for r in (2, 3):
            rows += [row(0, r, 0.0), row(k - 1, r, 1.0)]
            rhs += [0.0, 0.0]
        for i in range(1, k):
            rows.append(row(i, 0, 0.0))
            rhs.append(knots[i, d])
            for r in range(cont + 1):
                rows.append(row(i - 1, r, 1.0, T[i - 1] ** -r) - row(i, r, 0.0, T[i] ** -r))
                rhs.append(0.0)
        A = np.array(rows)
        kkt = np.block([[2 * H, A.T], [A, np.zeros((len(A), len(A)))]])
        sol = np.linalg.solve(kkt, np.r_[np.zeros(k * n1), rhs])
        out[:, :, d] = sol[: k * n1].reshape(k, n1)
    obj = sum(T[i] ** -7 * out[i, :, d] @ q @ out[i, :, d] for i in range(k) for d in range(2))
    return out, obj


@pytest.mark.parametrize(
    "knots",
    [
        [[0, 0], [3, 1], [6, 0], [9, 2], [12, 2]],
        [[0, 0], [2, 0], [4, 1], [6, 3], [8, 4], [10, 4]],
        [[0, 0], [5, 0.5], [9, -1]],
    ],
)
def test_fixed_interior_equals_closed_form_kkt(knots):
    knots = np.asarray(knots, float)
    t0, t1 = np.array([1.0, 0.0]), np.array([1.0, 0.0])
    ref_c, ref_obj = closed_form_min_snap(knots, t0, t1)
    res = minimum_snap(
        knots, start_tangent=t0, end_tangent=t1, fix_interior=True,
        settings=MinSnapSettings(corridor_half_size_m=math.inf),
    )
    assert res.ok, res.status
    assert res.objective == pytest.approx(ref_obj, rel=1e-4)
    u = np.linspace(0, res.length_parameter, 400)
    ours = res.evaluate(u)
    # evaluate the closed form the same way
    U = np.r_[0, np.cumsum(res.durations)]
    seg = np.clip(np.searchsorted(U, u, side="right") - 1, 0, len(res.durations) - 1)
    tau = (u - U[seg]) / res.durations[seg]
    theirs = np.array([[mono_row(7, 0, t) @ ref_c[i, :, d] for d in range(2)]
                       for i, t in zip(seg, tau)])
    assert np.max(np.abs(ours - theirs)) < 1e-3
    np.testing.assert_allclose(res.evaluate(U[1:-1]), knots[1:-1], atol=1e-9)


def cvxpy_same_qp(knots, ref, settings, t0, t1):
    """Independent cvxpy formulation (monomial coefficients) of the corridor + sound-curvature
    QP on the sample set the module uses in its first round."""
    cp = pytest.importorskip("cvxpy")
    qp = build_qp(knots, start_tangent=t0, end_tangent=t1, reference=ref, settings=settings)
    n = settings.degree
    n1 = n + 1
    k = len(knots) - 1
    rs = np.r_[0, np.cumsum(np.linalg.norm(np.diff(ref, axis=0), axis=1))]
    # knots lie on ref: their arc lengths on it
    S = np.array([rs[np.argmin(np.linalg.norm(ref - p, axis=1))] for p in knots])
    T = np.diff(S)
    cx, cy = cp.Variable((k, n1)), cp.Variable((k, n1))
    q = snap_cost_matrix(n)
    L = np.linalg.cholesky(q[4:, 4:])
    cost = sum(T[i] ** -7 * (cp.sum_squares(L.T @ cx[i, 4:]) + cp.sum_squares(L.T @ cy[i, 4:]))
               for i in range(k))
    cons = []

    def at(i, r, tau):
        b = mono_row(n, r, tau) * T[i] ** -r
        return b @ cx[i], b @ cy[i]

    for (i, tau, p, t) in ((0, 0.0, knots[0], t0), (k - 1, 1.0, knots[-1], t1)):
        x, y = at(i, 0, tau)
        cons += [x == p[0], y == p[1]]
        x, y = at(i, 1, tau)
        cons += [x == t[0], y == t[1]]
        for r in (2, 3):
            x, y = at(i, r, tau)
            cons += [x == 0, y == 0]
    for i in range(1, k):
        for r in range(settings.continuity + 1):
            xa, ya = at(i - 1, r, 1.0)
            xb, yb = at(i, r, 0.0)
            cons += [xa == xb, ya == yb]
    N = settings.polygon_sides
    ang = (2 * np.arange(N) + 1) * np.pi / N
    h = settings.curvature_max * settings.speed_floor**2 * np.cos(np.pi / N)
    hs = settings.corridor_half_size_m
    for i, tau, s in zip(qp.sample_segment, qp.sample_tau, qp.sample_s):
        j = min(np.searchsorted(rs, s, side="right") - 1, len(rs) - 2)
        tan = (ref[j + 1] - ref[j]) / np.linalg.norm(ref[j + 1] - ref[j])
        pos = ref[j] + (s - rs[j]) / (rs[j + 1] - rs[j]) * (ref[j + 1] - ref[j])
        nor = np.array([-tan[1], tan[0]])
        x, y = at(i, 0, tau)
        lat = nor[0] * (x - pos[0]) + nor[1] * (y - pos[1])
        lon = tan[0] * (x - pos[0]) + tan[1] * (y - pos[1])
        cons += [lat <= hs, lat >= -hs, lon <= hs, lon >= -hs]
        vx, vy = at(i, 1, tau)
        cons.append(tan[0] * vx + tan[1] * vy >= settings.speed_floor)
        ax, ay = at(i, 2, tau)
        cons += [np.cos(a) * ax + np.sin(a) * ay <= h for a in ang]
    prob = cp.Problem(cp.Minimize(1e3 * cost), cons)
    prob.solve(solver=cp.CLARABEL)
    return prob.status, prob.value / 1e3


def test_corridor_curvature_qp_matches_cvxpy():
    ref = detour(angle_deg=40.0)
    knots = knots_on(ref, 8)
    s = MinSnapSettings(curvature_max=K_DETOUR)
    t = np.array([1.0, 0.0])
    res = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref, settings=s)
    assert res.ok, res.status
    assert res.refinements == 0  # so the first-round QP is the one solved
    status, value = cvxpy_same_qp(knots, ref, s, t, t)
    assert status == "optimal"
    assert res.objective == pytest.approx(value, rel=1e-2)


# ----------------------------------------------------------------------------------------------
# boundary conditions and continuity
# ----------------------------------------------------------------------------------------------


def assert_boundary_and_continuity(res, knots, t0, t1, cont=3):
    U = np.r_[0, np.cumsum(res.durations)]
    end = res.length_parameter
    np.testing.assert_allclose(res.evaluate(0.0)[0], knots[0], atol=1e-9)
    np.testing.assert_allclose(res.evaluate(end)[0], knots[-1], atol=1e-9)
    if t0 is not None:
        np.testing.assert_allclose(res.evaluate(0.0, 1)[0], t0 / np.linalg.norm(t0), atol=1e-9)
        for r in (2, 3):
            assert np.max(np.abs(res.evaluate(0.0, r))) < 1e-9
    if t1 is not None:
        np.testing.assert_allclose(res.evaluate(end, 1)[0], t1 / np.linalg.norm(t1), atol=1e-9)
        for r in (2, 3):
            assert np.max(np.abs(res.evaluate(end, r))) < 1e-9
    c, T = res.coefficients, res.durations
    n = c.shape[1] - 1
    for i in range(1, len(T)):
        for r in range(cont + 1):
            left = mono_row(n, r, 1.0) @ c[i - 1] / T[i - 1] ** r
            right = mono_row(n, r, 0.0) @ c[i] / T[i] ** r
            scale = max(1.0, np.max(np.abs(left)), np.max(np.abs(right)))
            assert np.max(np.abs(left - right)) <= 1e-6 * scale, (i, r, left, right)
    assert U[-1] == pytest.approx(end)


def test_boundary_conditions_and_continuity_hold():
    ref = detour(angle_deg=40.0)
    knots = knots_on(ref, 12)
    t = np.array([1.0, 0.0])
    res = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref,
                       settings=MinSnapSettings(curvature_max=K_DETOUR))
    assert res.ok, res.status
    assert_boundary_and_continuity(res, knots, t, t)
    assert res.equality_residual < 1e-9


def test_free_ends_leave_derivatives_free():
    knots = np.array([[0, 0], [2, 1], [4, 0], [6, 1.0]])
    res = minimum_snap(knots, fix_interior=True, settings=MinSnapSettings(corridor_half_size_m=1))
    assert res.ok, res.status
    assert_boundary_and_continuity(res, knots, None, None)
    # the natural end conditions of min snap leave a non-zero acceleration at free ends possible
    assert np.linalg.norm(res.evaluate(0.0, 1)) > 0


# ----------------------------------------------------------------------------------------------
# curvature on the 6 m detour: the sound rows hold, the paper's eq. 14 does not
# ----------------------------------------------------------------------------------------------


def dense_corridor_violation(res, ref, half):
    """Nearest-point distance of the dense path from the reference minus the half width."""
    smp = res.sample(0.05)
    p = np.stack([smp["x"], smp["y"]], 1)
    a, b = ref[:-1], ref[1:]
    ab = b - a
    t = np.clip(np.einsum("pmd,md->pm", p[:, None] - a[None], ab) / np.sum(ab**2, 1), 0, 1)
    d = np.linalg.norm(p[:, None] - (a[None] + t[..., None] * ab[None]), axis=2).min(axis=1)
    return float(np.max(d - half))


def test_detour_curvature_bounded_densely_and_corridor_held():
    ref = detour(angle_deg=45.0)
    knots = knots_on(ref, 12)
    t = np.array([1.0, 0.0])
    free = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref)
    assert free.ok and free.max_curvature > K_DETOUR * 1.2  # the constraint matters here
    res = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref,
                       settings=MinSnapSettings(curvature_max=K_DETOUR))
    assert res.ok, res.status
    assert res.max_curvature <= K_DETOUR * (1 + 1e-6)
    assert res.max_corridor_violation_m <= 1e-3
    smp = res.sample(0.02)
    assert np.max(np.abs(smp["curvature"])) <= K_DETOUR * (1 + 1e-6)
    assert np.max(np.diff(smp["s"])) <= 0.02 + 1e-12
    # independent check: distance to the reference polyline within the 0.5 m box (+1 mm);
    # the nearest point can only be closer than the box's own point
    assert dense_corridor_violation(res, ref, 0.5 * math.sqrt(2)) <= 1e-3
    assert dense_corridor_violation(res, ref, 0.5) <= 1e-3


def test_paper_eq14_alone_does_not_bound_curvature():
    ref = detour(angle_deg=45.0)
    knots = knots_on(ref, 12)
    t = np.array([1.0, 0.0])
    res = minimum_snap(
        knots, start_tangent=t, end_tangent=t, reference=ref,
        settings=MinSnapSettings(curvature_max=K_DETOUR, curvature_method="paper"),
    )
    assert not res.ok
    assert "curvature not met" in res.status
    assert res.max_curvature > K_DETOUR * 1.1


def test_lateral_bounds_and_axis_frame():
    ref = detour(angle_deg=40.0)
    knots = knots_on(ref, 10)
    t = np.array([1.0, 0.0])

    def bounds(s):
        return np.full_like(s, 0.5), np.full_like(s, 0.1)  # 0.5 m right, 0.1 m left

    res = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref,
                       lateral_bounds=bounds, settings=MinSnapSettings(curvature_max=K_DETOUR))
    assert res.ok, res.status
    assert res.max_corridor_violation_m <= 1e-3
    axis = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref,
                        settings=MinSnapSettings(corridor_frame="axis"))
    assert axis.ok, axis.status


def test_warm_start_and_refinement_report():
    ref = detour(angle_deg=45.0)
    knots = knots_on(ref, 8)
    t = np.array([1.0, 0.0])
    s = MinSnapSettings(curvature_max=K_DETOUR)
    first = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref, settings=s)
    assert first.ok, first.status
    again = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref, settings=s,
                         warm_start=first)
    assert again.ok
    assert again.objective == pytest.approx(first.objective, rel=1e-2)
    with pytest.raises(ValueError, match="warm_start"):
        minimum_snap(knots, warm_start=np.zeros((2, 8, 2)))


def test_impossible_curvature_is_reported_not_solved():
    ref = detour(angle_deg=45.0)
    knots = knots_on(ref, 8)
    t = np.array([1.0, 0.0])
    res = minimum_snap(knots, start_tangent=t, end_tangent=t, reference=ref,
                       settings=MinSnapSettings(curvature_max=0.02, max_iter=4000))
    assert not res.ok
    assert res.status.startswith("osqp:") or "not met" in res.status
    if not np.all(np.isfinite(res.coefficients)):
        with pytest.raises(ValueError, match="finite coefficients"):
            res.evaluate(0.0)


# ----------------------------------------------------------------------------------------------
# property-based
# ----------------------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    curv=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=5),
    n_seg=st.integers(3, 12),
    h0=st.floats(-0.35, 0.35),
    h1=st.floats(-0.35, 0.35),
    kmax=st.one_of(st.none(), st.floats(0.12, 0.4)),
    fix=st.booleans(),
)
def test_random_paths_solve_or_report(curv, n_seg, h0, h1, kmax, fix):
    ref = lines_and_arcs([(3.0, c) for c in curv], ds=0.05)
    knots = knots_on(ref, n_seg)
    s = MinSnapSettings(curvature_max=kmax, max_iter=4000, max_refinements=4)
    t0 = np.array([np.cos(h0), np.sin(h0)])
    t1 = np.array([np.cos(h1), np.sin(h1)])
    res = minimum_snap(knots, start_tangent=t0, end_tangent=t1, reference=ref, settings=s,
                       fix_interior=fix)
    assert isinstance(res, MinSnapResult)
    if res.ok:
        assert res.max_corridor_violation_m <= 1e-3
        if kmax is not None:
            assert res.max_curvature <= kmax * (1 + 1e-6)
        assert np.all(np.isfinite(res.coefficients))
        assert_boundary_and_continuity(res, knots, t0, t1)
    else:
        assert res.status != "solved" and res.status


# ----------------------------------------------------------------------------------------------
# input validation, pickling
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(waypoints=[[0, 0], [np.nan, 1]]), "waypoints"),
        (dict(waypoints=[[0, 0], [np.inf, 1]]), "waypoints"),
        (dict(waypoints=[[0, 0]]), "waypoints"),
        (dict(waypoints=[[0, 0], [0, 0]]), "waypoints"),
        (dict(durations=[1.0, -1.0]), "durations"),
        (dict(durations=[1.0, 0.0]), "durations"),
        (dict(durations=[1.0]), "durations"),
        (dict(start_tangent=[0.0, 0.0]), "start_tangent"),
        (dict(end_tangent=[np.nan, 1.0]), "end_tangent"),
        (dict(reference=[[0, 5], [1, 5]]), "reference"),
        (dict(lateral_bounds=lambda s: (-np.ones_like(s), np.ones_like(s))), "lateral_bounds"),
        (dict(lateral_bounds=3.0), "lateral_bounds"),
    ],
)
def test_bad_input_raises_value_error(kwargs, match):
    args = dict(waypoints=[[0, 0], [1, 0], [2, 0.5]])
    args.update(kwargs)
    wp = args.pop("waypoints")
    with pytest.raises(ValueError, match=match):
        minimum_snap(wp, **args)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(degree=4), "degree"),
        (dict(continuity=7), "continuity"),
        (dict(corridor_half_size_m=-0.1), "corridor_half_size_m"),
        (dict(curvature_max=0.0), "curvature_max"),
        (dict(curvature_max=-1.0), "curvature_max"),
        (dict(sample_spacing_m=0.0), "sample_spacing_m"),
        (dict(corridor_frame="paht"), "did you mean 'path'"),
        (dict(curvature_method="papr"), "did you mean 'paper'"),
        (dict(polygon_sides=3), "polygon_sides"),
        (dict(eps_abs=0.0), "eps_abs"),
        (dict(corridor_margin_round=-1), "corridor_margin_round"),
        (dict(corridor_margin_round=1.5), "corridor_margin_round"),
        (dict(osqp_check_dualgap=1), "osqp_check_dualgap"),
    ],
)
def test_bad_settings_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        MinSnapSettings(**kwargs)


def test_settings_from_dict_suggests_key():
    assert MinSnapSettings.from_dict({"degree": 9}).degree == 9
    with pytest.raises(ValueError, match="did you mean 'curvature_max'"):
        MinSnapSettings.from_dict({"curvature_mx": 0.1})


def test_result_pickles_and_evaluate_validates():
    ref = detour(angle_deg=40.0)
    knots = knots_on(ref, 6)
    res = minimum_snap(knots, start_tangent=[1, 0], end_tangent=[1, 0], reference=ref,
                       settings=MinSnapSettings(curvature_max=K_DETOUR))
    back = pickle.loads(pickle.dumps(res))
    assert back.status == res.status
    np.testing.assert_array_equal(back.coefficients, res.coefficients)
    np.testing.assert_allclose(back.evaluate([0.0, 1.0]), res.evaluate([0.0, 1.0]))
    with pytest.raises(ValueError, match="u must lie"):
        res.evaluate(res.length_parameter + 1.0)
    with pytest.raises(ValueError, match="derivative"):
        res.evaluate(0.0, derivative=99)


def test_iteration_budget_is_a_reported_failure():
    ref = np.column_stack([np.linspace(0, 20, 401), 1.5 * np.sin(np.linspace(0, np.pi, 401))])
    knots = ref[::40]
    st = MinSnapSettings(curvature_max=0.3)
    full = minimum_snap(knots, reference=ref, settings=st, start_tangent=[1, 0.5],
                        end_tangent=[1, -0.5])
    assert full.ok and full.iterations > 10
    cut = minimum_snap(knots, reference=ref, settings=st, start_tangent=[1, 0.5],
                       end_tangent=[1, -0.5], iteration_budget=10)
    assert not cut.ok and cut.iterations <= 10
    assert "maximum iterations" in cut.status or "iteration budget" in cut.status
