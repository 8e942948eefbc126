"""Shortest-tangent initial path G-H-E-F-J-I (paper Fig. 5)."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from tractor_gym.planning.ofc import OFC
from tractor_gym.planning.tangent import initial_path

R = 5.06


def _ofc(s, d, heading, outer, idx=0, start=(0.0, 0.0)):
    t = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-t[1], t[0]])
    c = np.asarray(start) + s * t + d * n
    return OFC(
        (float(c[0]), float(c[1])),
        max(outer - 2.0, 0.05),
        outer - 0.5,
        outer,
        idx,
        d,
        s,
        True,
        1,
        "test",
    )


def _local(ip, pts):
    """World points -> detour frame (x along the track, y towards the detour side)."""
    h = ip.track_heading
    p = np.asarray(pts) - ip.track_start
    return np.column_stack(
        [
            math.cos(h) * p[:, 0] + math.sin(h) * p[:, 1],
            ip.side * (-math.sin(h) * p[:, 0] + math.cos(h) * p[:, 1]),
        ]
    )


def _check_c1_and_clearance(ip, group):
    segs = ip.segments
    for a, b in itertools.pairwise(segs):
        assert np.hypot(*np.subtract(a.end, b.start)) < 1e-9
        assert abs(a.heading_end - b.heading_start) < 1e-9
    # G, I on the track with the track heading; the path starts at G and ends at I
    assert np.allclose(segs[0].start, ip.G, atol=1e-9)
    assert np.allclose(segs[-1].end, ip.I, atol=1e-9)
    assert abs(segs[0].heading_start - ip.track_heading) < 1e-12
    assert abs(segs[-1].heading_end - ip.track_heading) < 1e-9
    loc = _local(ip, np.array([ip.G, ip.I]))
    assert np.allclose(loc[:, 1], 0.0, atol=1e-9)
    assert loc[0, 0] == pytest.approx(ip.s_G) and loc[1, 0] == pytest.approx(ip.s_I)
    assert ip.s_G < ip.s_I
    # clearance: >= rho from every wrapped circle everywhere, = rho on the wrap arcs
    smp = ip.sample(0.02)
    for o in group:
        rho = max(o.outer_radius, ip.r_min)
        d = np.hypot(*(smp.points - np.asarray(o.center)).T)
        if ip.rounding == "concentric":
            assert d.min() >= rho - 1e-9
        else:
            assert d.min() >= o.outer_radius - 1e-9
    for seg in segs:
        if seg.role == "wrap_arc":
            pts = seg.point_at(np.linspace(0, seg.length, 50))
            assert np.allclose(np.hypot(*(pts - np.asarray(seg.center)).T), seg.radius, atol=1e-9)
        if seg.role in ("entry_arc", "exit_arc"):
            assert seg.radius == pytest.approx(ip.r_min)
            assert seg.curvature == pytest.approx(ip.side / ip.r_min)
    # sampling: spacing, exact heading/curvature, length
    assert np.max(np.diff(smp.s)) <= 0.02 + 1e-12
    assert smp.s[-1] == pytest.approx(ip.length)
    assert ip.length == pytest.approx(sum(s.length for s in segs))
    assert set(np.round(np.abs(smp.curvature), 9)) <= {0.0} | {
        round(1 / r, 9) for r in [ip.r_min, *ip.wrap_radii]
    }


@settings(max_examples=30, deadline=None)
@given(
    d=st.floats(-6.0, 6.0),
    outer=st.floats(1.0, 9.0),
    heading=st.floats(-math.pi, math.pi),
    side=st.sampled_from([1, -1]),
    rounding=st.sampled_from(["concentric", "tangent"]),
    theta=st.sampled_from([math.pi / 6, math.pi / 4, math.pi / 3]),
)
def test_single_ofc_properties(d, outer, heading, side, rounding, theta):
    o = _ofc(40.0, d, heading, outer)
    rho = max(outer, R)
    if rounding == "tangent" and outer < R:
        reach = side * d + outer
    else:
        reach = side * d + rho
    if reach <= 1e-6:
        with pytest.raises(ValueError, match="reach"):
            initial_path((0, 0), heading, o, side, R, rounding=rounding)
        return
    ip = initial_path((0.0, 0.0), heading, o, side, R, max_departure_rad=theta, rounding=rounding)
    _check_c1_and_clearance(ip, [o])
    assert ip.rounded == (outer < R,)
    assert ip.departure_rad <= theta + 1e-12
    # lateral excursion on the detour side: at least the OFC's far edge
    loc = _local(ip, ip.sample(0.05).points)
    assert loc[:, 1].max() == pytest.approx(reach, abs=1e-3)  # sampled: the sagitta
    assert loc[:, 1].min() >= -1e-9


def test_paper_geometry_named_points():
    o = _ofc(30.0, 0.0, 0.0, 2.5)
    ip = initial_path((0, 0), 0.0, o, -1, R)
    assert [s.role for s in ip.segments] == [
        "entry_arc",
        "entry_line",
        "wrap_arc",
        "exit_line",
        "exit_arc",
    ]
    assert ip.rounded == (True,) and ip.wrap_radii[0] == pytest.approx(R)
    # H on O1 and on the line; E on the OFC; symmetric about the OFC
    o1 = ip.segments[0].center
    assert np.hypot(*(ip.H - o1)) == pytest.approx(R)
    assert np.hypot(*(ip.E - np.array(o.center))) == pytest.approx(R)
    assert ip.s_G + ip.s_I == pytest.approx(60.0)
    assert ip.departure_rad == pytest.approx(math.pi / 4)
    # G-H-E: the straight line is a cross tangent: O1 and the OFC on opposite sides of it
    u = (ip.E - ip.H) / np.hypot(*(ip.E - ip.H))
    cross = lambda p: u[0] * (p[1] - ip.H[1]) - u[1] * (p[0] - ip.H[0])  # noqa: E731
    assert np.sign(cross(o1)) == -np.sign(cross(np.array(o.center)))
    assert abs(cross(o1)) == pytest.approx(R) and abs(cross(np.array(o.center))) == pytest.approx(R)


def test_shallow_detour_straight_parts_vanish():
    # OFC mostly on the other side: the arcs of R_min meet the OFC arc directly (H == E)
    o = _ofc(30.0, -4.0, 0.3, 6.0)
    ip = initial_path((0, 0), 0.3, o, 1, R)
    assert [s.role for s in ip.segments] == ["entry_arc", "wrap_arc", "exit_arc"]
    assert np.allclose(ip.H, ip.E) and np.allclose(ip.F, ip.J)
    assert ip.departure_rad < math.pi / 4
    # O1 touches the OFC externally: |O1 - C| = R + rho
    o1 = np.asarray(ip.segments[0].center)
    assert np.hypot(*(o1 - np.asarray(o.center))) == pytest.approx(R + 6.0)
    _check_c1_and_clearance(ip, [o])


def _family_length(xg, xi, r1, r2, c, rho):
    """Length of the arc(r1)-line-arc(rho)-line-arc(r2) path from G=(xg,0) to I=(xi,0) around the
    circle (c, rho) in the detour frame; an independent construction (None if impossible)."""

    def half(o, r, cc):
        delta = o - cc
        dist = np.hypot(*delta)
        q = (r + rho) / dist
        if q > 1:
            return None
        alpha = math.atan2(delta[1], delta[0])
        best = None
        for psi in (alpha - math.asin(q), alpha - math.pi + math.asin(q)):
            psi = (psi + math.pi) % (2 * math.pi) - math.pi
            n = np.array([-math.sin(psi), math.cos(psi)])
            u = np.array([math.cos(psi), math.sin(psi)])
            h, e = o - r * n, cc + rho * n
            ell = float(u @ (e - h))
            if 0 < psi < math.pi and ell >= -1e-12:
                best = (psi, ell)
        return best

    a = half(np.array([xg, r1]), r1, np.asarray(c))
    b = half(np.array([-xi, r2]), r2, np.asarray(c) * [-1, 1])
    if a is None or b is None:
        return None
    return r1 * a[0] + a[1] + rho * (a[0] + b[0]) + b[1] + r2 * b[0]


def test_shortest_among_perturbed_variants():
    for d, outer in [(0.0, 2.5), (1.0, 6.0), (-2.0, 7.0)]:
        o = _ofc(30.0, d, 0.0, outer)
        ip = initial_path((0, 0), 0.0, o, 1, R)
        rho = max(outer, R)
        c = (30.0, d)
        ours = _family_length(ip.s_G, ip.s_I, R, R, c, rho)
        assert ours == pytest.approx(ip.length, rel=1e-9)  # the independent construction agrees
        for r1 in (R, 1.02 * R, 1.2 * R, 1.6 * R):
            for r2 in (R, 1.05 * R, 1.5 * R):
                for rr in (rho, rho + 0.05, rho + 0.5):
                    alt = _family_length(ip.s_G, ip.s_I, r1, r2, c, rr)
                    if alt is not None:
                        assert alt >= ip.length - 1e-9, (r1, r2, rr)
        # a steeper departure shortens the window but lengthens the detour (and vice versa)
        steep = initial_path((0, 0), 0.0, o, 1, R, max_departure_rad=math.pi / 3)
        if steep.departure_rad > ip.departure_rad + 1e-9:
            assert steep.extra_length >= ip.extra_length - 1e-9
            assert steep.s_I - steep.s_G <= ip.s_I - ip.s_G + 1e-9


def test_rotation_equivariance_and_determinism():
    o0 = _ofc(30.0, 0.7, 0.0, 3.0)
    base = initial_path((0, 0), 0.0, o0, -1, R)
    for h in (0.4, -1.9, 3.0):
        start = (12.0, -7.0)
        oh = _ofc(30.0, 0.7, h, 3.0, start=start)
        ip = initial_path(start, h, oh, -1, R)
        assert ip.length == pytest.approx(base.length, rel=1e-12)
        assert ip.s_G == pytest.approx(base.s_G) and ip.s_I == pytest.approx(base.s_I)
        loc = _local(ip, np.array([ip.E, ip.F]))
        assert np.allclose(loc, _local(base, np.array([base.E, base.F])), atol=1e-9)
        again = initial_path(start, h, oh, -1, R)
        assert np.array_equal(ip.sample(0.1).points, again.sample(0.1).points)


def test_group_wraps_convex_hull():
    a = _ofc(28.0, 0.5, 0.2, 5.5, idx=0)
    b = _ofc(36.0, 1.5, 0.2, 6.5, idx=1)
    ip = initial_path((0, 0), 0.2, [a, b], 1, R)
    roles = [s.role for s in ip.segments]
    assert roles.count("wrap_arc") == 2 and "wrap_line" in roles
    assert ip.ofc_indices == (0, 1)
    _check_c1_and_clearance(ip, [a, b])
    # a circle inside the hull is not visited but still cleared
    inner = _ofc(32.0, -1.0, 0.2, 5.2, idx=2)
    ip3 = initial_path((0, 0), 0.2, [a, b, inner], 1, R)
    assert 2 not in ip3.ofc_indices and ip3.group_indices == (0, 1, 2)
    _check_c1_and_clearance(ip3, [a, b, inner])


@settings(max_examples=25, deadline=None)
@given(
    d1=st.floats(-3, 3),
    d2=st.floats(-3, 3),
    gap=st.floats(0.5, 12.0),
    o1=st.floats(2.0, 7.0),
    o2=st.floats(2.0, 7.0),
    side=st.sampled_from([1, -1]),
    heading=st.floats(-3.1, 3.1),
)
# the hull edge between the two circles is the return tangent up to rounding (found by hypothesis)
@example(d1=0.0, d2=2.00001, gap=2.00001, o1=2.0, o2=2.0, side=-1, heading=0.0)
# unequal radii, the return tangent touches both up to 1e-10 (within the old 1e-9 tie tolerance)
@example(d1=0.0, d2=-2.642960657150475, gap=5.3865349682542805, o1=7.0, o2=4.0, side=1, heading=0.0)
# the second circle (rounded to R_min) is internally tangent to the first up to rounding
@example(d1=0.0, d2=0.0, gap=1.94, o1=7.0, o2=2.0, side=1, heading=0.7)
def test_group_properties(d1, d2, gap, o1, o2, side, heading):
    a = _ofc(30.0, d1, heading, o1, idx=0)
    b = _ofc(30.0 + gap, d2, heading, o2, idx=1)
    if max(side * d1 + max(o1, R), side * d2 + max(o2, R)) <= 1e-6:
        return
    ip = initial_path((0.0, 0.0), heading, [a, b], side, R)
    _check_c1_and_clearance(
        ip, [o for o in (a, b) if side * o.offset_m + max(o.outer_radius, R) > 1e-9]
    )


@pytest.mark.parametrize(
    "psi,frac,outer,o3",
    [(-0.5, 0.12, 6.5, 2.0), (-0.6, 0.5, 2.0, 2.0), (-0.6, 0.12, 5.5, 7.0), (0.5, 0.5, 6.5, 5.5)],
)
def test_group_three_circles_on_one_tangent(psi, frac, outer, o3):
    # a third circle touches the common outer tangent of two others (up to rounding); when that
    # line is the return (or departure) tangent the exit contact is a tie the wrap must agree on
    rho, r3 = max(outer, R), max(o3, R)
    u = np.array([math.cos(psi), math.sin(psi)])
    n = np.array([-u[1], u[0]])
    p1 = np.array([30.0, 0.0]) + 8.0 * u
    q = np.array([30.0, 0.0]) + frac * 8.0 * u + (rho - r3) * n
    for side in (1, -1):  # (side -1: the mirror image)
        group = [
            _ofc(30.0, 0.0, 0.0, outer, idx=0),
            _ofc(p1[0], side * p1[1], 0.0, outer, idx=1),
            _ofc(q[0], side * q[1], 0.0, o3, idx=2),
        ]
        ip = initial_path((0.0, 0.0), 0.0, group, side, R)
        _check_c1_and_clearance(ip, group)


@pytest.mark.parametrize(
    "kw,msg",
    [
        ({"side": 0}, "side"),
        ({"r_min": -1.0}, "r_min"),
        ({"rounding": "square"}, "rounding"),
        ({"max_departure_rad": 2.0}, "max_departure_rad"),
    ],
)
def test_bad_arguments(kw, msg):
    args = dict(side=1, r_min=R)
    args.update({k: v for k, v in kw.items() if k in args})
    extra = {k: v for k, v in kw.items() if k not in args}
    with pytest.raises(ValueError, match=msg):
        initial_path((0, 0), 0.0, _ofc(30, 0, 0, 3.0), args["side"], args["r_min"], **extra)


def test_turn_radius_gives_a_gentler_c1_detour():
    """A larger entry / exit radius (gentler detour): those arcs have that radius, the wrap keeps
    the R_min rounding, junctions stay C1, and the detour is longer and starts earlier."""
    ofc = _ofc(30.0, 0.0, 0.0, 2.5)
    tight = initial_path((0.0, 0.0), 0.0, ofc, 1, 5.0)
    gentle = initial_path((0.0, 0.0), 0.0, ofc, 1, 5.0, turn_radius=15.0)
    assert gentle.turn_radius == 15.0 and tight.turn_radius == 5.0
    for seg in gentle.segments:
        if seg.role in ("entry_arc", "exit_arc"):
            assert seg.radius == pytest.approx(15.0)
        if seg.role == "wrap_arc":
            assert seg.radius == pytest.approx(5.0)  # the OFC (outer 2.5 m) rounded to R_min
    for a, b in zip(gentle.segments[:-1], gentle.segments[1:]):
        assert np.allclose(a.end, b.start, atol=1e-9)
        assert abs(a.heading_end - b.heading_start) < 1e-9
    assert gentle.s_G < tight.s_G and gentle.length > tight.length
    with pytest.raises(ValueError, match="turn_radius"):
        initial_path((0.0, 0.0), 0.0, ofc, 1, 5.0, turn_radius=4.0)


# ----------------------------------------------------------------------------------------------
# straight lateral shift (issue 23)
@settings(max_examples=40, deadline=None)
@given(d=st.floats(0.05, 14.0), r1=st.floats(5.0, 60.0), r2=st.floats(5.0, 60.0),
       plateau=st.floats(0.0, 20.0), heading=st.floats(-math.pi, math.pi),
       side=st.sampled_from([1, -1]))
def test_lateral_shift_geometry(d, r1, r2, plateau, heading, side):
    """C1 junctions, the plateau at the shift at the track heading, back on the track at I, and
    the S-curves' runs are :func:`s_curve_run` (the two-arc run, or 2R beyond d = 2R)."""
    from tractor_gym.planning.tangent import lateral_shift_path, s_curve_run

    x_e = 30.0
    ip = lateral_shift_path((1.0, -2.0), heading, side, d, (x_e, x_e + plateau), r1, r2, 5.0)
    t = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-t[1], t[0]])
    for a, b in zip(ip.segments[:-1], ip.segments[1:]):
        assert np.allclose(a.end, b.start, atol=1e-9)
        assert abs(a.heading_end - b.heading_start) < 1e-9
    smp = ip.sample(0.05)
    rel = smp.points - np.array([1.0, -2.0])
    lat = side * (rel @ n)
    assert lat.max() == pytest.approx(d, abs=1e-9)
    assert lat.min() >= -1e-9
    assert ip.s_G == pytest.approx(x_e - s_curve_run(d, r1), abs=1e-9)
    assert ip.s_I == pytest.approx(x_e + plateau + s_curve_run(d, r2), abs=1e-9)
    assert np.allclose(ip.I, np.array([1.0, -2.0]) + ip.s_I * t, atol=1e-9)
    assert abs((smp.heading[-1] - heading + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert np.max(np.abs(smp.curvature)) <= 1.0 / min(r1, r2) + 1e-12
    on = [sg for sg in ip.segments if sg.role == "plateau"]
    if plateau > 1e-9:
        assert len(on) == 1 and abs((on[0].heading_start - heading + math.pi) % (2 * math.pi)
                                    - math.pi) < 1e-9


def test_s_curve_run_and_radius():
    from tractor_gym.planning.tangent import s_curve_radius, s_curve_run

    # DESIGN-NOTES section 8: d = 3.16 m needs 15.6 m at R = 20 m and 22 m at R = 40 m
    assert s_curve_run(3.16, 20.0) == pytest.approx(15.6, abs=0.05)
    assert s_curve_run(3.16, 40.0) == pytest.approx(22.26, abs=0.01)  # "22 m"
    assert s_curve_run(12.0, 5.0) == pytest.approx(10.0)  # d > 2R: two quarter circles
    assert s_curve_run(-1.0, 5.0) == 0.0
    r = s_curve_radius(3.16, 17.5)
    assert s_curve_run(3.16, r) == pytest.approx(17.5)
    # the inflection heading of the two-arc S is 2 atan(d / run)
    assert math.acos(1 - 3.16 / (2 * r)) == pytest.approx(2 * math.atan(3.16 / 17.5))
    with pytest.raises(ValueError, match="run"):
        s_curve_radius(3.0, 2.0)
    with pytest.raises(ValueError):
        s_curve_run(1.0, 0.0)


@settings(max_examples=40, deadline=None)
@given(y1=st.floats(-6.0, 6.0), y2=st.floats(-6.0, 6.0), gap=st.floats(0.0, 10.0),
       r=st.floats(5.0, 30.0), split=st.floats(0.2, 0.8), heading=st.floats(-math.pi, math.pi))
def test_stepped_shift_geometry(y1, y2, gap, r, split, heading):
    """Two plateaus (either side, any step between them, equal or unequal arcs): C1 junctions,
    each plateau at its offset at the track heading, the middle S centred between them and no
    shorter than its run, back on the track at I; a too short gap is a ValueError."""
    from tractor_gym.planning.tangent import s_curve_run, stepped_shift_path

    assume(abs(y1) > 1e-3 and abs(y2) > 1e-3)
    d = abs(y2 - y1)
    run = s_curve_run(d, r)
    x1 = 30.0 + 5.0
    x2 = x1 + run + gap
    radii = [r, (2 * r * split, 2 * r * (1 - split)) if 2 * r * min(split, 1 - split) >= 5.0
             else r, r]
    if not isinstance(radii[1], float):  # an unequal S's run
        ra, rb = radii[1]
        psi = math.acos(1 - d / (ra + rb)) if d < ra + rb else math.pi / 2
        run = (ra + rb) * math.sin(psi) if d < ra + rb else ra + rb
        x2 = x1 + run + gap
    ip = stepped_shift_path((1.0, -2.0), heading, [(y1, 30.0, x1), (y2, x2, x2 + 4.0)], radii,
                            5.0, (0, 1))
    t = np.array([math.cos(heading), math.sin(heading)])
    n = np.array([-t[1], t[0]])
    for a, b in zip(ip.segments[:-1], ip.segments[1:]):
        assert np.allclose(a.end, b.start, atol=1e-9)
        assert abs(a.heading_end - b.heading_start) < 1e-9
    smp = ip.sample(0.05)
    rel = smp.points - np.array([1.0, -2.0])
    along, lat = rel @ t, rel @ n
    for y, lo, hi in ((y1, 30.0, x1 + 0.5 * gap), (y2, x2 - 0.5 * gap, x2 + 4.0)):
        on = (along > lo + 1e-6) & (along < hi - 1e-6)
        assert np.allclose(lat[on], y, atol=1e-9)
    assert np.allclose(ip.I, np.array([1.0, -2.0]) + ip.s_I * t, atol=1e-9)
    assert abs((smp.heading[-1] - heading + math.pi) % (2 * math.pi) - math.pi) < 1e-9
    assert ip.side == (1 if (y1 if abs(y1) >= abs(y2) else y2) > 0 else -1)
    if d > 1e-3:
        with pytest.raises(ValueError, match="needs"):
            stepped_shift_path((1.0, -2.0), heading,
                               [(y1, 30.0, x1), (y2, x1 + 0.5 * run, x1 + run + 4.0)], [r, r, r],
                               5.0)


def test_lateral_shift_is_the_one_level_stepped_shift():
    """lateral_shift_path is stepped_shift_path with one level: the same segments, bitwise."""
    from tractor_gym.planning.tangent import lateral_shift_path, stepped_shift_path

    a = lateral_shift_path((1.0, -2.0), 0.7, -1, 3.2, (30.0, 41.0), 20.0, 33.0, 5.0, (2,))
    b = stepped_shift_path((1.0, -2.0), 0.7, [(-3.2, 30.0, 41.0)], [20.0, 33.0], 5.0, (2,))
    assert a.segments == b.segments and a.s_G == b.s_G and a.s_I == b.s_I
    assert np.array_equal(a.sample(0.05).points, b.sample(0.05).points)
