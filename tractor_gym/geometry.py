"""Plane geometry: reference paths, circles and polygons (floor 1: numpy only).

Conventions: SI units (m, rad); headings are measured counter-clockwise from +x; the *left* side of a
path (relative to its direction of travel) has positive lateral offset.

The central type is :class:`ReferencePath`, a densely sampled planar curve with arc length ``s``,
heading and curvature at every sample. It projects points to ``(s, signed lateral error, heading)``
(fast when given the previous ``s`` as a hint), finds the pure-pursuit goal point a look-ahead
distance ahead (along the arc or at a Euclidean distance), and extends past its end along the final
heading so that controllers stay well defined at the goal.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from tractor_gym import kernels

__all__ = [
    "Circle",
    "Projection",
    "ReferencePath",
    "box_point_distance",
    "min_enclosing_circle",
    "point_in_polygon",
    "polygon_area",
    "polygon_is_simple",
    "transform_points",
    "wrap_angle",
]


_PI = math.pi
_TWO_PI = 2.0 * math.pi


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (rad) to [-pi, pi)."""
    if type(angle) is float:  # the per-step case first
        return (angle + _PI) % _TWO_PI - _PI
    if isinstance(angle, np.ndarray):
        return (angle + np.pi) % (2.0 * np.pi) - np.pi
    return (float(angle) + _PI) % _TWO_PI - _PI


def box_point_distance(
    qx: float | np.ndarray, qy: float | np.ndarray, box: tuple[float, float, float, float]
) -> float | np.ndarray:
    """Distance (m) from point(s) (qx, qy) to the axis-aligned box ``(x0, x1, y0, y1)``, 0 inside.

    The one rectangle-circle formula: a circle of radius r centred at q (in the rectangle's frame)
    lies ``box_point_distance(q) - r`` from the rectangle. Floats give a float (the compiled
    :func:`tractor_gym.kernels.box_point_distance`, the per-step hot path), arrays an array.
    """
    x0, x1, y0, y1 = box
    if type(qx) is float and type(qy) is float:
        return kernels.box_point_distance(qx, qy, x0, x1, y0, y1)
    ex = np.maximum(np.maximum(x0 - qx, qx - x1), 0.0)
    ey = np.maximum(np.maximum(y0 - qy, qy - y1), 0.0)
    return np.hypot(ex, ey)


def convex_distance(
    a: Sequence[tuple[float, float]], b: Sequence[tuple[float, float]]
) -> float:
    """Distance (m) between two convex polygons (vertex lists in either winding; a 2-vertex list
    is a segment, a 1-vertex list a point), 0 when they touch or overlap.

    Exact: separating-axis test on every edge normal for overlap, else the least vertex-to-edge
    distance of either polygon to the other (compiled: :func:`tractor_gym.kernels.convex_distance`,
    with CPython's ``math.hypot`` bit for bit). ValueError naming ``a`` or ``b`` when it is empty,
    not (N, 2) or not finite.
    """
    pa, pb = _vertex_list(a, "a"), _vertex_list(b, "b")
    return kernels.convex_distance(pa, len(pa), pb, len(pb))


def _vertex_list(points: ArrayLike, name: str) -> np.ndarray:
    """``points`` as a contiguous (N >= 1, 2) float64 array of finite [x, y] rows, else a
    ValueError naming ``name`` (the kernels read row 0 unchecked and every row as a point)."""
    arr = np.asarray(points, dtype=np.float64)
    if arr.size == 0:
        raise ValueError(f"{name} is empty: needs at least 1 [x, y] point, got shape {arr.shape}")
    return np.ascontiguousarray(_finite_points(arr, name))


def _finite_points(points: ArrayLike, name: str, min_points: int = 1) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must be an (N, 2) array of [x, y] points, got shape {arr.shape}")
    if arr.shape[0] < min_points:
        raise ValueError(f"{name} needs at least {min_points} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.all(np.isfinite(arr), axis=1)][0].tolist()
        raise ValueError(f"{name} contains a non-finite point: {bad}")
    return arr


# --------------------------------------------------------------------------------------------------
# Circles and polygons
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Circle:
    """A circle: centre (m) and radius (m)."""

    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        cx, cy = self.center
        if not (math.isfinite(cx) and math.isfinite(cy)):
            raise ValueError(f"circle.center must be finite, got {list(self.center)}")
        if not math.isfinite(self.radius) or self.radius < 0.0:
            raise ValueError(f"circle.radius must be finite and >= 0, got {self.radius}")

    def contains(self, point: ArrayLike, tol: float = 1e-9) -> bool:
        p = np.asarray(point, dtype=float)
        return bool(np.hypot(p[0] - self.center[0], p[1] - self.center[1]) <= self.radius + tol)

    def polygon(self, n: int = 32) -> np.ndarray:
        """Inscribed regular ``n``-gon (CCW), for drawing and coarse checks."""
        t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        return np.column_stack(
            [self.center[0] + self.radius * np.cos(t), self.center[1] + self.radius * np.sin(t)]
        )


def _circle_two(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    cx, cy = (a + b) / 2.0
    return float(cx), float(cy), float(np.hypot(*(a - b)) / 2.0)


def _circle_three(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[float, float, float] | None:
    ax, ay = a
    bx, by = b
    cx, cy = c
    d = 2.0 * (ax * (by - cy) + bx * (cy - ay) + cx * (ay - by))
    if abs(d) < 1e-14:
        return None
    ux = (
        (ax**2 + ay**2) * (by - cy) + (bx**2 + by**2) * (cy - ay) + (cx**2 + cy**2) * (ay - by)
    ) / d
    uy = (
        (ax**2 + ay**2) * (cx - bx) + (bx**2 + by**2) * (ax - cx) + (cx**2 + cy**2) * (bx - ax)
    ) / d
    return float(ux), float(uy), float(np.hypot(ax - ux, ay - uy))


def min_enclosing_circle(points: ArrayLike, rng: np.random.Generator | None = None) -> Circle:
    """Exact minimum circumscribed circle of a point set (Welzl's algorithm, iterative form).

    Expected O(n) after a random shuffle; ``rng`` makes the shuffle reproducible (the result does not
    depend on it). This is the OFC's inner layer for polygon obstacles.
    """
    pts = _finite_points(points, "points")
    pts = np.unique(pts, axis=0)
    if len(pts) == 1:
        return Circle((float(pts[0, 0]), float(pts[0, 1])), 0.0)
    order = (rng or np.random.default_rng(0)).permutation(len(pts))
    p = pts[order]
    eps = 1e-12

    def inside(c: tuple[float, float, float], q: np.ndarray) -> bool:
        return math.hypot(q[0] - c[0], q[1] - c[1]) <= c[2] * (1.0 + 1e-12) + eps

    c = _circle_two(p[0], p[1])
    for i in range(2, len(p)):
        if inside(c, p[i]):
            continue
        c = _circle_two(p[0], p[i])
        for j in range(1, i):
            if inside(c, p[j]):
                continue
            c = _circle_two(p[i], p[j])
            for k in range(j):
                if inside(c, p[k]):
                    continue
                c3 = _circle_three(p[i], p[j], p[k])
                if c3 is not None:
                    c = c3
    return Circle((c[0], c[1]), c[2])


def polygon_area(polygon: ArrayLike) -> float:
    """Signed area (m^2) by the shoelace formula: positive for counter-clockwise vertices."""
    p = np.asarray(polygon, dtype=float)
    x, y = p[:, 0], p[:, 1]
    # np.roll(v, -1) is v[1:] then v[0]; concatenating the slices is the same array, faster
    xn = np.concatenate((x[1:], x[:1]))
    yn = np.concatenate((y[1:], y[:1]))
    return 0.5 * float(np.dot(x, yn) - np.dot(y, xn))


def _segments_intersect(p1, p2, p3, p4) -> bool:
    def orient(a, b, c) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(p3, p4, p1), orient(p3, p4, p2)
    d3, d4 = orient(p1, p2, p3), orient(p1, p2, p4)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and d1 * d2 < 0 and d3 * d4 < 0:
        return True

    def on_seg(a, b, c) -> bool:
        return (
            min(a[0], b[0]) - 1e-12 <= c[0] <= max(a[0], b[0]) + 1e-12
            and min(a[1], b[1]) - 1e-12 <= c[1] <= max(a[1], b[1]) + 1e-12
        )

    return (
        (abs(d1) < 1e-12 and on_seg(p3, p4, p1))
        or (abs(d2) < 1e-12 and on_seg(p3, p4, p2))
        or (abs(d3) < 1e-12 and on_seg(p1, p2, p3))
        or (abs(d4) < 1e-12 and on_seg(p1, p2, p4))
    )


def _isclose(u: float, v: float) -> bool:
    """``np.isclose(u, v)`` with its defaults (rtol 1e-5, atol 1e-8) for two Python floats."""
    if math.isfinite(u) and math.isfinite(v):
        return abs(u - v) <= 1e-8 + 1e-5 * abs(v)
    return u == v


def polygon_is_simple(polygon: ArrayLike) -> bool:
    """True if the closed polygon has >= 3 vertices, non-zero area and no self-intersection."""
    arr = np.asarray(polygon, dtype=float)
    n = len(arr)
    if n < 3 or abs(polygon_area(arr)) < 1e-12:
        return False
    p = arr.tolist()  # the same float64 values; Python floats are faster to index per vertex
    for i in range(n):
        a, b = p[i], p[(i + 1) % n]
        if _isclose(a[0], b[0]) and _isclose(a[1], b[1]):  # np.allclose(a, b): they coincide
            return False
        for j in range(i + 1, n):
            if j == i or (j + 1) % n == i or j == (i + 1) % n:
                continue  # adjacent edges share a vertex
            if _segments_intersect(a, b, p[j], p[(j + 1) % n]):
                return False
    return True


def point_in_polygon(point: ArrayLike, polygon: ArrayLike) -> bool:
    """Even-odd rule point-in-polygon test (points on the boundary count as inside)."""
    x, y = map(float, np.asarray(point, dtype=float)[:2])
    p = np.asarray(polygon, dtype=float)
    inside = False
    n = len(p)
    for i in range(n):
        x1, y1 = p[i]
        x2, y2 = p[(i + 1) % n]
        # on-edge check
        cross = (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)
        if (
            abs(cross) < 1e-12
            and min(x1, x2) - 1e-12 <= x <= max(x1, x2) + 1e-12
            and min(y1, y2) - 1e-12 <= y <= max(y1, y2) + 1e-12
        ):
            return True
        if (y1 > y) != (y2 > y):
            xin = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < xin:
                inside = not inside
    return inside


def transform_points(points: ArrayLike, x: float, y: float, heading: float) -> np.ndarray:
    """Map points from a body frame (x forward, y left) to the world frame at pose (x, y, heading)."""
    p = np.asarray(points, dtype=float)
    c, s = math.cos(heading), math.sin(heading)
    return np.column_stack([x + c * p[..., 0] - s * p[..., 1], y + s * p[..., 0] + c * p[..., 1]])


# --------------------------------------------------------------------------------------------------
# Reference path
# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Projection:
    """A point projected on a path: arc length ``s`` (m), signed lateral error (m, left positive),
    the path heading (rad) and curvature (1/m) there, and the segment index used."""

    s: float
    lateral_error: float
    path_heading: float
    curvature: float
    index: int

    def heading_error(self, heading: float) -> float:
        """Vehicle heading minus path heading, wrapped to [-pi, pi) (rad)."""
        return float(wrap_angle(heading - self.path_heading))


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """A densely sampled planar path.

    Attributes are 1-D arrays of equal length ``N >= 2``: ``x``, ``y`` (m), ``s`` (cumulative arc
    length from 0, m, strictly increasing), ``heading`` (rad, unwrapped, continuous) and
    ``curvature`` (1/m, signed: positive turns left). Build with :meth:`from_polyline` (straight
    pieces) or :meth:`from_samples` (dense samples of a smooth curve).
    """

    x: np.ndarray
    y: np.ndarray
    s: np.ndarray
    heading: np.ndarray
    curvature: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.x)
        for name in ("x", "y", "s", "heading", "curvature"):
            arr = getattr(self, name)
            if arr.shape != (n,):
                raise ValueError(f"path.{name} must have shape ({n},), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"path.{name} contains non-finite values")
        if n < 2:
            raise ValueError(f"path needs at least 2 samples, got {n}")
        if np.any(np.diff(self.s) <= 0.0):
            raise ValueError("path.s must be strictly increasing (duplicate consecutive points?)")
        # Cached per-segment geometry for fast projection (arrays are read-only views).
        dx, dy = np.diff(self.x), np.diff(self.y)
        seg_len = np.hypot(dx, dy)
        object.__setattr__(self, "_tx", dx / seg_len)
        object.__setattr__(self, "_ty", dy / seg_len)
        object.__setattr__(self, "_seg_len", seg_len)
        for arr in (self.x, self.y, self.s, self.heading, self.curvature):
            arr.setflags(write=False)

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_samples(
        cls,
        x: ArrayLike,
        y: ArrayLike,
        heading: ArrayLike | None = None,
        curvature: ArrayLike | None = None,
    ) -> ReferencePath:
        """Path from dense samples of a smooth curve. Missing heading/curvature are estimated by
        finite differences (second-order accurate in the interior)."""
        pts = _finite_points(
            np.column_stack([np.asarray(x, float), np.asarray(y, float)]), "path", 2
        )
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        if heading is not None:
            heading = np.asarray(heading, float)[keep]
        if curvature is not None:
            curvature = np.asarray(curvature, float)[keep]
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("path has fewer than 2 distinct points")
        ds = np.hypot(*np.diff(pts, axis=0).T)
        s = np.concatenate([[0.0], np.cumsum(ds)])
        if heading is None:
            if len(pts) == 2:
                h = np.full(2, math.atan2(pts[1, 1] - pts[0, 1], pts[1, 0] - pts[0, 0]))
            else:
                gx = np.gradient(pts[:, 0], s)
                gy = np.gradient(pts[:, 1], s)
                h = np.arctan2(gy, gx)
            heading = np.unwrap(h)
        else:
            heading = np.unwrap(heading)
        if curvature is None:
            curvature = np.gradient(heading, s) if len(s) > 2 else np.zeros(len(s))
        return cls(pts[:, 0].copy(), pts[:, 1].copy(), s, np.asarray(heading, float), curvature)

    @classmethod
    def from_polyline(cls, points: ArrayLike, spacing_m: float | None = None) -> ReferencePath:
        """Path along straight segments through ``points``; resampled every ``spacing_m`` (m) if
        given. Headings are piecewise constant (the segment direction), curvature zero: corners are
        kinks, so use it for straight tracks, or pass dense samples of curves."""
        pts = _finite_points(points, "polyline", 2)
        keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
        pts = pts[keep]
        if len(pts) < 2:
            raise ValueError("polyline has fewer than 2 distinct points")
        if spacing_m is not None:
            if not (math.isfinite(spacing_m) and spacing_m > 0):
                raise ValueError(f"spacing_m must be > 0, got {spacing_m}")
            out = [pts[:1]]
            for a, b in itertools.pairwise(pts):
                n = max(1, math.ceil(np.hypot(*(b - a)) / spacing_m))
                t = np.linspace(0.0, 1.0, n + 1)[1:, None]
                out.append(a + t * (b - a))
            pts = np.vstack(out)
        d = np.diff(pts, axis=0)
        seg_h = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        heading = np.concatenate([seg_h, seg_h[-1:]])
        s = np.concatenate([[0.0], np.cumsum(np.hypot(d[:, 0], d[:, 1]))])
        return cls(pts[:, 0].copy(), pts[:, 1].copy(), s, heading, np.zeros(len(s)))

    @classmethod
    def straight(
        cls, start: Sequence[float], end: Sequence[float], spacing_m: float = 0.5
    ) -> ReferencePath:
        """A straight track from ``start`` to ``end``."""
        return cls.from_polyline(np.array([start, end], dtype=float), spacing_m)

    # ---------------------------------------------------------------- basic queries
    @property
    def length(self) -> float:
        """Total arc length (m)."""
        return float(self.s[-1])

    @property
    def points(self) -> np.ndarray:
        return np.column_stack([self.x, self.y])

    def start_pose(self) -> tuple[float, float, float]:
        return float(self.x[0]), float(self.y[0]), float(self.heading[0])

    def end_pose(self) -> tuple[float, float, float]:
        return float(self.x[-1]), float(self.y[-1]), float(self.heading[-1])

    def interpolate(self, s: ArrayLike) -> dict[str, np.ndarray]:
        """x, y, heading, curvature at arc lengths ``s`` (m). Beyond the ends the path continues
        straight along the end headings (curvature 0)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if not np.all(np.isfinite(s)):
            raise ValueError("s must be finite")
        sc = np.clip(s, 0.0, self.length)
        x = np.interp(sc, self.s, self.x)
        y = np.interp(sc, self.s, self.y)
        h = np.interp(sc, self.s, self.heading)
        k = np.interp(sc, self.s, self.curvature)
        over = s - sc  # negative before the start, positive past the end
        if np.any(over != 0.0):
            x = x + over * np.cos(h)
            y = y + over * np.sin(h)
            k = np.where(over != 0.0, 0.0, k)
        return {"x": x, "y": y, "heading": h, "curvature": k}

    def pose_at(self, s: float) -> tuple[float, float, float]:
        """(x, y, heading) at arc length ``s``; extends straight beyond the ends."""
        d = self.interpolate(s)
        return float(d["x"][0]), float(d["y"][0]), float(d["heading"][0])

    def curvature_at(self, s: ArrayLike) -> np.ndarray:
        """``interpolate(s)["curvature"]`` without the other fields."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if not np.all(np.isfinite(s)):
            raise ValueError("s must be finite")
        sc = np.clip(s, 0.0, self.length)
        k = np.interp(sc, self.s, self.curvature)
        over = s - sc
        if np.any(over != 0.0):
            k = np.where(over != 0.0, 0.0, k)
        return k

    # ---------------------------------------------------------------- projection
    def project(
        self,
        x: float,
        y: float,
        s_hint: float | None = None,
        window_m: float = 10.0,
    ) -> Projection:
        """Project point (x, y) on the path.

        Returns the arc length of the closest point, the signed lateral error (left of the path
        positive), and the path heading/curvature there. With ``s_hint`` (the previous ``s``), only
        segments within ``window_m`` of it are searched (O(window) instead of O(N)). Points
        before the start or past the end project on the straight extensions (``s`` < 0 or > length).
        """
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"point to project must be finite, got ({x}, {y})")
        n_seg = len(self._seg_len)
        if s_hint is None:
            lo, hi = 0, n_seg
        else:
            lo = max(0, int(np.searchsorted(self.s, s_hint - window_m)) - 1)
            hi = min(n_seg, int(np.searchsorted(self.s, s_hint + window_m)) + 1)
            if hi <= lo:
                lo, hi = (n_seg - 1, n_seg) if s_hint > self.length else (0, 1)
        ax = self.x[lo:hi]
        ay = self.y[lo:hi]
        tx = self._tx[lo:hi]
        ty = self._ty[lo:hi]
        ln = self._seg_len[lo:hi]
        px, py = x - ax, y - ay
        t = np.clip(px * tx + py * ty, 0.0, ln)
        ex, ey = px - t * tx, py - t * ty
        d2 = ex * ex + ey * ey
        j = int(np.argmin(d2))
        i = lo + j
        along = float(px[j] * tx[j] + py[j] * ty[j])
        # extend before the start / past the end along the end tangents
        if i == 0 and along < 0.0:
            tj = along
        elif i == n_seg - 1 and along > ln[j]:
            tj = along
        else:
            tj = float(t[j])
        s = float(self.s[i] + tj)
        lateral = float(tx[j] * py[j] - ty[j] * px[j])
        frac = min(max(tj / ln[j], 0.0), 1.0)
        heading = float(self.heading[i] + frac * (self.heading[i + 1] - self.heading[i]))
        curv = float(self.curvature[i] + frac * (self.curvature[i + 1] - self.curvature[i]))
        if s < 0.0 or s > self.length:
            curv = 0.0
        return Projection(s=s, lateral_error=lateral, path_heading=heading, curvature=curv, index=i)

    def lateral_errors(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Signed lateral errors (m) of many points, each sequentially hinted (for metrics)."""
        xs, ys = np.asarray(x, float), np.asarray(y, float)
        out = np.empty(len(xs))
        hint = None
        for k in range(len(xs)):
            p = self.project(float(xs[k]), float(ys[k]), hint)
            out[k] = p.lateral_error
            hint = p.s
        return out

    # ---------------------------------------------------------------- per-step (scalar) queries
    # numpy's per-call overhead dominates on one-point queries: these twins of project and the
    # Euclidean goal_point run compiled (tractor_gym.kernels) or on Python lists (built on first
    # use) with the same formulas.
    _HINT_WINDOW = 3  # segments searched either side of the hint before following the minimum

    def _lists(self) -> tuple[list[float], ...]:
        try:
            return self._py  # type: ignore[attr-defined,has-type]
        except AttributeError:
            py = tuple(
                a.tolist()
                for a in (self.x, self.y, self.s, self.heading, self.curvature, self._tx,
                          self._ty, self._seg_len)
            )
            object.__setattr__(self, "_py", py)
            return py

    def project_near(
        self, x: float, y: float, index_hint: int
    ) -> tuple[float, float, float, float, int]:
        """:meth:`project` as a tuple (s, lateral error, path heading, curvature, segment index),
        searching around segment ``index_hint`` (the previous index): +-3 segments, extended
        while the minimum sits at the window's edge. Agrees with :meth:`project` to rounding when
        both find the same segment."""
        try:
            seg, s, h, k = self._kernel_arrays  # type: ignore[attr-defined,has-type]
        except AttributeError:
            seg, s, h, k = self._kernel_args()
        return kernels.project_near(x, y, index_hint, self._HINT_WINDOW, seg, s, h, k)

    def projection_args(self) -> tuple[int | np.ndarray, ...]:
        """The trailing arguments of :func:`~tractor_gym.kernels.project_near` for this path:
        (search window, segments, s, heading, curvature), as :meth:`project_near` passes them."""
        try:
            arrs = self._kernel_arrays  # type: ignore[attr-defined,has-type]
        except AttributeError:
            arrs = self._kernel_args()
        return (self._HINT_WINDOW, *arrs)

    def _kernel_args(self) -> tuple[np.ndarray, ...]:
        """(segments (n, 5): x, y, unit tangent x, y, length; s; heading; curvature) as the
        writable float64 arrays :func:`~tractor_gym.kernels.project_near` is compiled for (built
        on first use)."""
        seg = np.column_stack([self.x[:-1], self.y[:-1], self._tx, self._ty, self._seg_len])
        f64 = np.float64
        args = (
            np.array(seg, dtype=f64, order="C"), np.array(self.s, dtype=f64),
            np.array(self.heading, dtype=f64), np.array(self.curvature, dtype=f64),
        )
        object.__setattr__(self, "_kernel_arrays", args)
        return args

    def position_at(self, s: float) -> tuple[float, float]:
        """(x, y) at arc length ``s`` (linear between samples, straight beyond the ends)."""
        X, Y, S, H = self._lists()[:4]
        return _position(s, X, Y, S, H)

    def goal_point_near(
        self, s: float, lookahead_m: float, vx: float, vy: float
    ) -> tuple[float, float]:
        """(x, y) of the goal point of ``goal_point(s, lookahead_m, "euclidean", (vx, vy))``, to
        rounding, not bit for bit: points between samples are interpolated as :meth:`position_at`
        does (goal_point: ``np.interp``), and whether the vehicle is at least ``lookahead_m`` from
        the point at ``s`` is decided by ``math.hypot(...) ** 2`` (goal_point: the sum of
        squares), so the two differ in the last bits (184 of 10,000 random queries, by at most
        3.6e-15 m) and, exactly at that distance, may take different branches. Skips the samples
        that provably lie inside the look-ahead circle (arc distance < L_d - distance to the
        point at ``s``). Compiled: :func:`tractor_gym.kernels.goal_point_near`; bit for bit the
        Python it replaced (tests/test_kernels.py)."""
        try:
            X, Y, S, H = self._goal_arrays  # type: ignore[attr-defined,has-type]
        except AttributeError:
            X, Y, S, H = self.sampled_arrays()
        return kernels.goal_point_near(s, lookahead_m, vx, vy, X, Y, S, H)

    def sampled_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, s, heading) as the contiguous float64 arrays the compiled per-step queries
        (:func:`~tractor_gym.kernels.goal_point_near`) take (built on first use)."""
        try:
            return self._goal_arrays  # type: ignore[attr-defined,has-type]
        except AttributeError:
            arrs = tuple(np.array(a, dtype=np.float64, order="C")
                         for a in (self.x, self.y, self.s, self.heading))
            object.__setattr__(self, "_goal_arrays", arrs)
            return arrs  # type: ignore[return-value]

    # ---------------------------------------------------------------- goal point
    def goal_point(
        self,
        s: float,
        lookahead_m: float,
        mode: str = "euclidean",
        from_xy: tuple[float, float] | None = None,
    ) -> tuple[float, float, float]:
        """Pure-pursuit goal point ``lookahead_m`` ahead; returns (x, y, s_goal).

        ``mode="arc"``: the point at arc length ``s + lookahead_m``.
        ``mode="euclidean"``: the first point ahead of ``s`` whose straight-line distance from
        ``from_xy`` (the vehicle, default the path point at ``s``) is ``lookahead_m``. If the vehicle
        is more than ``lookahead_m`` away from the path no such point exists; then the arc-mode
        point is returned, so a controller still steers back towards the path. Beyond the end the
        straight extension is used.
        """
        if not (math.isfinite(lookahead_m) and lookahead_m > 0.0):
            raise ValueError(f"lookahead_m must be > 0, got {lookahead_m}")
        if mode == "arc" or from_xy is None:
            if mode not in ("arc", "euclidean"):
                raise ValueError(f"mode must be 'arc' or 'euclidean', got {mode!r}")
            gx, gy, _ = self.pose_at(s + lookahead_m)
            return gx, gy, s + lookahead_m
        if mode != "euclidean":
            raise ValueError(f"mode must be 'arc' or 'euclidean', got {mode!r}")
        vx, vy = float(from_xy[0]), float(from_xy[1])
        L2 = lookahead_m * lookahead_m
        px, py, _ = self.pose_at(s)
        if (px - vx) ** 2 + (py - vy) ** 2 >= L2:
            # farther than L_d from the path: no intersection ahead; aim at the arc-length point
            gx, gy, _ = self.pose_at(s + lookahead_m)
            return gx, gy, s + lookahead_m
        # Search samples ahead of s, out to s + lookahead + margin (a path can wiggle).
        i0 = int(np.searchsorted(self.s, max(s, 0.0), side="right"))
        i1 = int(np.searchsorted(self.s, s + 3.0 * lookahead_m, side="right"))
        if i0 < len(self.s):
            xs = self.x[i0 : i1 + 1]
            ys = self.y[i0 : i1 + 1]
            d2 = (xs - vx) ** 2 + (ys - vy) ** 2
            outside = np.nonzero(d2 >= L2)[0]
            if len(outside):
                k = int(outside[0])
                j = i0 + k
                # segment from the previous point (or the projection) to sample j
                if k == 0:
                    ax, ay, _ = self.pose_at(max(s, 0.0))
                    sa = max(s, 0.0)
                else:
                    ax, ay, sa = float(self.x[j - 1]), float(self.y[j - 1]), float(self.s[j - 1])
                bx, by, sb = float(self.x[j]), float(self.y[j]), float(self.s[j])
                t = _circle_segment_exit(vx, vy, ax, ay, bx, by, L2)
                if t is not None:
                    return ax + t * (bx - ax), ay + t * (by - ay), sa + t * (sb - sa)
        # Beyond the sampled end (or too far away): intersect with the straight extension.
        ex, ey, eh = self.end_pose()
        base = max(s, self.length) - self.length
        hit = _extension_exit(ex, ey, eh, base, vx, vy, L2)
        if hit is not None:
            return hit[0], hit[1], self.length + base + hit[2]
        gx, gy, _ = self.pose_at(s + lookahead_m)
        return gx, gy, s + lookahead_m

    # ---------------------------------------------------------------- derived paths
    def extended(self, length_m: float, spacing_m: float | None = None) -> ReferencePath:
        """This path followed by a straight extension of ``length_m`` along the final heading."""
        if not (math.isfinite(length_m) and length_m > 0):
            raise ValueError(f"length_m must be > 0, got {length_m}")
        ds = spacing_m or float(np.median(np.diff(self.s)))
        n = max(1, math.ceil(length_m / ds))
        extra = np.linspace(0.0, length_m, n + 1)[1:]
        ex, ey, eh = self.end_pose()
        return ReferencePath(
            np.concatenate([self.x, ex + extra * math.cos(eh)]),
            np.concatenate([self.y, ey + extra * math.sin(eh)]),
            np.concatenate([self.s, self.length + extra]),
            np.concatenate([self.heading, np.full(n, self.heading[-1])]),
            np.concatenate([self.curvature, np.zeros(n)]),
        )

    def resampled(self, spacing_m: float) -> ReferencePath:
        """The same path resampled at (at most) ``spacing_m`` (m)."""
        n = max(2, math.ceil(self.length / spacing_m) + 1)
        s = np.linspace(0.0, self.length, n)
        d = self.interpolate(s)
        return ReferencePath(d["x"], d["y"], s, d["heading"], d["curvature"])

    def to_dict(self) -> dict[str, list[float]]:
        return {k: getattr(self, k).tolist() for k in ("x", "y", "heading", "curvature", "s")}

    @classmethod
    def from_dict(cls, d: dict) -> ReferencePath:
        return cls(*(np.asarray(d[k], float) for k in ("x", "y", "s", "heading", "curvature")))

    def __getstate__(self) -> dict:
        return {k: getattr(self, k) for k in ("x", "y", "s", "heading", "curvature")}

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, np.array(v))
        self.__post_init__()


def _position(
    s: float, X: list[float], Y: list[float], S: list[float], H: list[float]
) -> tuple[float, float]:
    """(x, y) at arc length s of the sampled path (X, Y, S, H): linear between samples, straight
    beyond the ends."""
    length = S[-1]
    if s <= 0.0:
        h = H[0]
        return X[0] + s * math.cos(h), Y[0] + s * math.sin(h)
    if s >= length:
        h = H[-1]
        d = s - length
        return X[-1] + d * math.cos(h), Y[-1] + d * math.sin(h)
    j = bisect.bisect_right(S, s) - 1
    f = (s - S[j]) / (S[j + 1] - S[j])
    return X[j] + f * (X[j + 1] - X[j]), Y[j] + f * (Y[j + 1] - Y[j])


def _extension_exit(
    ex: float, ey: float, eh: float, base: float, vx: float, vy: float, L2: float
) -> tuple[float, float, float] | None:
    """Where the straight extension of a path (end pose (ex, ey, eh)), from ``base`` m beyond the
    end, leaves the circle |p - v|^2 = L2: (x, y, t) with t >= 0 the distance along it, else None.
    Solves |a + t u - v|^2 = L2 for the larger root."""
    ux, uy = math.cos(eh), math.sin(eh)
    ax, ay = ex + base * ux, ey + base * uy
    wx, wy = ax - vx, ay - vy
    b = wx * ux + wy * uy
    c = wx * wx + wy * wy - L2
    disc = b * b - c
    if disc >= 0.0:
        t = -b + math.sqrt(disc)
        if t >= 0.0:
            return ax + t * ux, ay + t * uy, t
    return None


def _circle_segment_exit(
    vx: float, vy: float, ax: float, ay: float, bx: float, by: float, L2: float
) -> float | None:
    """Parameter t in [0, 1] where segment a->b leaves the circle |p - v|^2 = L2 (a inside)."""
    dx, dy = bx - ax, by - ay
    wx, wy = ax - vx, ay - vy
    a = dx * dx + dy * dy
    if a <= 0.0:
        return None
    b = wx * dx + wy * dy
    c = wx * wx + wy * wy - L2
    disc = b * b - a * c
    if disc < 0.0:
        return None
    t = (-b + math.sqrt(disc)) / a
    return min(max(t, 0.0), 1.0)
