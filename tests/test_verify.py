"""The planner's shortcuts in its boundary checks decide exactly what the full computations
decide (issue 23 item 3: faster, with every plan unchanged)."""

import math

import numpy as np
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

from tractor_gym.planning.corridor import boundary_caps
from tractor_gym.planning.room import TrackRoom
from tractor_gym.planning.verify import (
    swept_boundary_leaves,
    swept_boundary_margin,
    world_footprints,
)
from tractor_gym.vehicle import load_vehicle

_VEH = load_vehicle("df2204")[0]
_SHAPES = (np.asarray(_VEH.body.polygon(), float), np.asarray(_VEH.implement.polygon(3.0), float))
# a convex field (a rotated rectangle) and a non-convex one (an L), both around a 60 m track
_CONVEX = np.array([[-5.0, -6.0], [65.0, -7.0], [66.0, 7.5], [-4.0, 6.5]])
_L_SHAPE = np.array([[-5.0, -6.0], [65.0, -6.0], [65.0, 3.0], [30.0, 3.0], [30.0, 8.0],
                     [-5.0, 8.0]])


def _path(y0: float, amp: float, phase: float, n: int) -> tuple[np.ndarray, ...]:
    """A smooth S-like rear-axle path along x (samples, headings, arc length)."""
    x = np.linspace(0.0, 60.0, n)
    y = y0 + amp * np.sin(x / 60.0 * 2.0 * math.pi + phase)
    heading = np.arctan2(np.gradient(y, x), 1.0) if n > 1 else np.zeros(1)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    return x, y, heading, s


@settings(max_examples=60, deadline=None)
@given(y0=st.floats(-4.0, 4.0), amp=st.floats(0.0, 4.0), phase=st.floats(0.0, 6.3),
       n=st.integers(1, 300), convex=st.booleans())
def test_leaves_is_the_margins_sign(y0: float, amp: float, phase: float, n: int,
                                    convex: bool) -> None:
    x, y, heading, s = _path(y0, amp, phase, n)
    boundary = _CONVEX if convex else _L_SHAPE
    margin = swept_boundary_margin(x, y, heading, s, _SHAPES, boundary)
    assert swept_boundary_leaves(x, y, heading, s, _SHAPES, boundary) == (margin < 0)


def test_leaves_sees_a_footprint_outside_between_the_sparse_poses() -> None:
    """One pose alone pokes out (not on the every-8th grid): the full pass must find it."""
    x, y, heading, s = _path(0.0, 0.0, 0.0, 81)
    assert not swept_boundary_leaves(x, y, heading, s, _SHAPES, _CONVEX)
    y = y.copy()
    y[13] = 6.0  # the implement's corner crosses the upper edge here only
    margin = swept_boundary_margin(x, y, heading, s, _SHAPES, _CONVEX)
    assert margin < 0
    assert swept_boundary_leaves(x, y, heading, s, _SHAPES, _CONVEX)


def _room(boundary: np.ndarray) -> TrackRoom:
    return TrackRoom(origin=np.zeros(2), tangent=np.array([1.0, 0.0]),
                     normal=np.array([0.0, 1.0]), heading_rad=0.0, length_m=60.0,
                     r_min_m=5.0, curvature_max=0.19, shapes=_SHAPES, obstacles=(),
                     boundary=boundary, clearance_min_m=0.2)


@settings(max_examples=40, deadline=None)
@given(y0=st.floats(-4.0, 4.0), amp=st.floats(0.0, 4.0), phase=st.floats(0.0, 6.3),
       share=st.sampled_from([1.0, 0.25, 0.05, 0.0]), convex=st.booleans())
def test_boundary_caps_equal_the_caps_over_every_vertex(y0: float, amp: float, phase: float,
                                                        share: float, convex: bool) -> None:
    """The line-distance prefilter leaves every cap bit-identical to measuring all vertices."""
    x, y, _, _ = _path(y0, amp, phase, 240)
    ref = np.column_stack([x, y])
    seg = np.diff(ref, axis=0)
    tan = seg / np.hypot(*seg.T)[:, None]
    boundary = _CONVEX if convex else _L_SHAPE
    hd = np.arctan2(tan[:, 1], tan[:, 0])
    hd = np.concatenate([hd, hd[-1:]])
    ring = shapely.LinearRing(boundary)
    dist = np.full(len(ref), math.inf)
    for sh in _SHAPES:
        fp = world_footprints(ref[:, 0], ref[:, 1], hd, sh)
        d = shapely.distance(shapely.points(fp.reshape(-1, 2)), ring).reshape(fp.shape[:2])
        dist = np.minimum(dist, d.min(axis=1))
    want = np.clip(share * (dist - 0.05), 0.0, 0.5)
    got = boundary_caps(_room(boundary), ref, tan, share, 0.5)
    assert got.tobytes() == want.tobytes()


def test_boundary_caps_near_and_far_from_the_field_edge() -> None:
    """A path whose crest comes near the upper edge: capped there, not elsewhere."""
    x, y, _, _ = _path(3.5, 1.5, 0.0, 240)
    ref = np.column_stack([x, y])
    seg = np.diff(ref, axis=0)
    tan = seg / np.hypot(*seg.T)[:, None]
    caps = boundary_caps(_room(_CONVEX), ref, tan, 1.0, 0.5)
    assert np.min(caps) < 0.25
    assert np.max(caps) == 0.5
    assert 0.0 < np.count_nonzero(caps < 0.5) < len(caps)
