"""Collision world: the vehicle's body and implement against the obstacles' true shapes (floor 4).

A :class:`CollisionWorld` holds a ``pymunk.Space`` with

- STATIC shapes for every obstacle's *true* shape: ``pymunk.Circle`` for circles, ``pymunk.Poly``
  for convex polygons; a non-convex polygon is split exactly into convex pieces (ear-clipping
  triangulation, then Hertel-Mehlhorn merging of triangles across diagonals while the union stays
  convex). ``pymunk.autogeometry.convex_decomposition`` is *approximate* (to a tolerance), so it
  is not used;
- the field boundary (if any) as static ``pymunk.Segment`` s of radius 0;
- one KINEMATIC body at the rear axle carrying the vehicle body and the implement (rigidly
  mounted, both in the rear-axle frame, x forward, y left) as ``pymunk.Poly`` shapes, plus two
  copies rounded by ``clearance_range_m`` that measure clearance.

Contact means overlap *or touching* (distance <= 0), as Chipmunk's shape query reports it.

Per-step use (the environment): :meth:`CollisionWorld.sweep` checks the physics-substep poses
of one control step and returns the first in contact; a cheap bounding-circle prefilter (the
swept vehicle circle against each obstacle's enclosing circle and each boundary edge) answers
"no contact" in microseconds far from everything; near something, exact closed-form tests
(rectangle-circle distance in the vehicle frame; rectangle-half-plane for boundary edges) skip
the poses that cannot touch and pymunk decides the rest. The prefilter caches a "free disc"
(a point and the distance from it to the nearest obstacle circle or boundary edge), so that
successive sweeps far from everything cost one distance test. :meth:`clearance` gives the distance to
the nearest obstacle (and boundary), capped at ``clearance_range_m``.

pymunk notes (7.4): ``Shape.shapes_collide`` raises an AssertionError for shapes that do not
touch, so only ``Space.shape_query`` is used; the sign of ``ContactPoint.distance`` depends on the
pair's internal order (circle/segment vs poly: positive penetration; poly vs poly: negative),
so depths are taken as absolute values. Spaces pickle in pymunk 7, but a world pickles as its
inputs and pose and is rebuilt on load (smaller, and independent of pymunk's pickle format).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pymunk
from numpy.typing import ArrayLike

from tractor_gym import kernels
from tractor_gym.geometry import box_point_distance, convex_distance, polygon_area
from tractor_gym.scenario import Obstacle, Scenario
from tractor_gym.vehicle import VehicleParams

__all__ = ["CollisionWorld", "Contact", "convex_pieces"]

_VEHICLE_GROUP = 1  # shapes in one non-zero group never collide with each other
_EPS = 1e-12
# A shape whose prefilter lower bound exceeds the best distance so far by more than this (m)
# cannot beat it, whatever the rounding of the two computations.
_PRUNE_MARGIN_M = 1e-9


@dataclass(frozen=True)
class Contact:
    """One contact: which vehicle ``part`` ("body" / "implement") touches which ``target``
    ("obstacle" / "boundary"); ``index`` is the obstacle's index in ``scenario.obstacles`` or the
    boundary edge's index (edge i runs from vertex i to vertex i+1); ``depth_m`` is the
    penetration depth (m, >= 0; 0 = touching; for a decomposed non-convex polygon, the depth
    into its deepest convex piece); ``point`` a world contact point (m)."""

    part: str
    target: str
    index: int
    depth_m: float
    point: tuple[float, float]


# --------------------------------------------------------------------------------------------------
# exact convex decomposition of a simple polygon
# --------------------------------------------------------------------------------------------------
def _cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def _is_convex(pts: np.ndarray) -> bool:
    n = len(pts)
    return all(_cross(pts[i - 1], pts[i], pts[(i + 1) % n]) >= -_EPS for i in range(n))


def _in_triangle(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> bool:
    return (_cross(a, b, p) >= -_EPS and _cross(b, c, p) >= -_EPS
            and _cross(c, a, p) >= -_EPS)


def convex_pieces(vertices: ArrayLike) -> list[np.ndarray]:
    """Exact decomposition of a simple polygon into convex polygons (CCW vertex arrays).

    A convex polygon is returned as is; otherwise ear-clipping triangulation followed by
    Hertel-Mehlhorn merging (at most 4x the minimum number of pieces).
    """
    pts = np.asarray(vertices, dtype=float)
    if polygon_area(pts) < 0:
        pts = pts[::-1].copy()
    if _is_convex(pts):
        return [pts]
    idx = list(range(len(pts)))
    tris: list[list[int]] = []
    while len(idx) > 3:
        m = len(idx)
        for k in range(m):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % m]
            turn = _cross(pts[a], pts[b], pts[c])
            if abs(turn) <= _EPS:  # collinear vertex: drop it, the shape is unchanged
                idx.pop(k)
                break
            if turn < 0:
                continue  # reflex
            if any(_in_triangle(pts[q], pts[a], pts[b], pts[c])
                   for q in idx if q not in (a, b, c)):
                continue
            tris.append([a, b, c])
            idx.pop(k)
            break
        else:  # pragma: no cover - cannot happen for a simple polygon
            raise ValueError(f"polygon is not simple, cannot triangulate: {pts.tolist()}")
    if abs(_cross(pts[idx[0]], pts[idx[1]], pts[idx[2]])) > _EPS:
        tris.append(idx)
    pieces = [list(t) for t in tris]
    merged = True
    while merged:  # Hertel-Mehlhorn: remove diagonals whose removal keeps both sides convex
        merged = False
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                u = _merge(pieces[i], pieces[j], pts)
                if u is not None:
                    pieces[i] = u
                    del pieces[j]
                    merged = True
                    break
            if merged:
                break
    return [pts[p] for p in pieces]


def _merge(p: list[int], q: list[int], pts: np.ndarray) -> list[int] | None:
    """Union of two CCW pieces sharing an edge, if convex."""
    for a in range(len(p)):
        i, j = p[a], p[(a + 1) % len(p)]
        for b in range(len(q)):
            if q[b] == j and q[(b + 1) % len(q)] == i:  # shared edge, opposite direction
                rest = q[b + 1:] + q[:b + 1]  # starts at i, ends at j
                u = p[:a + 1] + rest[1:-1] + p[a + 1:]
                return u if _is_convex(pts[u]) else None
    return None


# --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Piece:  # prefilter data of one convex piece of an obstacle
    cx: float
    cy: float
    r: float


class CollisionWorld:
    """pymunk world of one scenario and vehicle; see the module docstring.

    ``work_width_m`` sets the implement's width (default: the scenario's ``work_width``).
    ``clearance_range_m`` caps :meth:`clearance` (obstacles farther away are not measured).
    """

    def __init__(self, scenario: Scenario, vehicle_params: VehicleParams,
                 work_width_m: float | None = None, clearance_range_m: float = 10.0) -> None:
        if not isinstance(scenario, Scenario):
            raise ValueError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        if not isinstance(vehicle_params, VehicleParams):
            raise ValueError(f"vehicle_params must be a VehicleParams, got "
                             f"{type(vehicle_params).__name__}")
        width = scenario.work_width if work_width_m is None else work_width_m
        if isinstance(width, bool) or not isinstance(width, (int, float, np.floating)) or not (
                math.isfinite(width) and width > 0):
            raise ValueError(f"work_width_m must be a finite number > 0, got {work_width_m!r}")
        if not (isinstance(clearance_range_m, (int, float, np.floating))
                and math.isfinite(clearance_range_m) and clearance_range_m > 0):
            raise ValueError(f"clearance_range_m must be a finite number > 0, got "
                             f"{clearance_range_m!r}")
        self.scenario = scenario
        self.vehicle_params = vehicle_params
        self.work_width_m = float(width)
        self.clearance_range_m = float(clearance_range_m)
        self.last_contact: Contact | None = None

        self.space = pymunk.Space()
        static = self.space.static_body
        self._target: dict[pymunk.Shape, tuple[str, int]] = {}
        # obstacles: coarse (enclosing) circles and per-piece prefilter circles
        self._obs_circles: list[tuple[float, float, float]] = []
        self._obs_is_circle: list[bool] = [obs.kind == "circle" for obs in scenario.obstacles]
        self._obs_pieces: list[list[_Piece]] = []
        # every obstacle shape for the per-step exact distance: its prefilter circle (cx, cy, r),
        # its points as _shape_distance reads them from pymunk, and its radius if a circle
        self._obs_exact: list[tuple[float, float, float, list[tuple[float, float]],
                                    float | None]] = []
        for i, obs in enumerate(scenario.obstacles):
            enc = obs.enclosing_circle
            self._obs_circles.append((float(enc.center[0]), float(enc.center[1]),
                                      float(enc.radius)))
            pieces: list[_Piece] = []
            for shape, piece in self._obstacle_shapes(obs, static):
                self._target[shape] = ("obstacle", i)
                self.space.add(shape)
                pieces.append(piece)
                pts, rad = _shape_points(shape)
                self._obs_exact.append((piece.cx, piece.cy, piece.r, pts, rad))
            self._obs_pieces.append(pieces)
        # boundary: segments, plus (a, b, inward unit normal) for the prefilter
        self._edges: list[tuple[float, float, float, float, float, float]] = []
        if scenario.boundary is not None:
            b = np.asarray(scenario.boundary, dtype=float)
            ccw = polygon_area(b) > 0
            for e in range(len(b)):
                ax, ay = map(float, b[e])
                bx, by = map(float, b[(e + 1) % len(b)])
                seg = pymunk.Segment(static, (ax, ay), (bx, by), 0.0)
                self._target[seg] = ("boundary", e)
                self.space.add(seg)
                ln = math.hypot(bx - ax, by - ay)
                nx, ny = (-(by - ay) / ln, (bx - ax) / ln) if ccw else ((by - ay) / ln,
                                                                        -(bx - ax) / ln)
                self._edges.append((ax, ay, bx, by, nx, ny))

        # the vehicle: one kinematic body, two parts (+ two rounded copies for clearance)
        self.body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.space.add(self.body)
        filt = pymunk.ShapeFilter(group=_VEHICLE_GROUP)
        polys = {"body": vehicle_params.body.polygon(),
                 "implement": vehicle_params.implement.polygon(self.work_width_m)}
        self._parts: list[tuple[str, pymunk.Poly, pymunk.Poly]] = []
        self._part_vertices: list[list[tuple[float, float]]] = []  # rear-axle frame, per part
        self._boxes: list[tuple[float, float, float, float, bool]] = []
        self._rects: list[tuple[float, float, float, float]] = []  # (x0, x1, y0, y1) per part
        self._corners = [(float(px), float(py)) for p in polys.values() for px, py in p]
        #: radius (m) of the circle about the rear axle that holds both parts
        self.vehicle_radius_m = max(math.hypot(px, py) for px, py in self._corners)
        lo = np.min(np.vstack(list(polys.values())), axis=0)
        hi = np.max(np.vstack(list(polys.values())), axis=0)
        for name, poly in polys.items():
            verts = [tuple(map(float, v)) for v in poly]
            shape = pymunk.Poly(self.body, verts)
            rounded = pymunk.Poly(self.body, verts, radius=self.clearance_range_m)
            shape.filter = rounded.filter = filt
            self.space.add(shape, rounded)
            self._parts.append((name, shape, rounded))
            self._part_vertices.append(verts)
            x0, y0 = map(float, poly.min(axis=0))
            x1, y1 = map(float, poly.max(axis=0))
            is_box = abs(abs(polygon_area(poly)) - (x1 - x0) * (y1 - y0)) <= 1e-9 * max(
                1.0, (x1 - x0) * (y1 - y0))
            self._boxes.append((x0, x1, y0, y1, is_box))
            self._rects.append((x0, x1, y0, y1))
        # union bounding circle of both parts in the rear-axle frame
        self._ucx, self._ucy = map(float, (lo + hi) / 2.0)
        self._ur = float(np.hypot(*(hi - lo)) / 2.0)
        self._uoff = math.hypot(self._ucx, self._ucy)
        # the same as arrays for kernels.circle_clearance
        self._k_circles = np.array(self._obs_circles, dtype=np.float64).reshape(-1, 3)
        self._k_is_circle = np.array(self._obs_is_circle, dtype=np.bool_)
        self._k_rects = np.array(self._rects, dtype=np.float64).reshape(-1, 4)
        # ... and for kernels.exact_obstacle_distance: the parts' polygons and every obstacle
        # shape's points, zero-padded, with their counts
        self._k_parts, self._k_n_part = _padded(self._part_vertices)
        self._k_shapes, self._k_n_shape = _padded([e[3] for e in self._obs_exact])
        self._k_shape_circles = np.array(
            [e[:3] for e in self._obs_exact], dtype=np.float64).reshape(-1, 3)
        self._k_shape_radius = np.array(
            [math.nan if e[4] is None else e[4] for e in self._obs_exact], dtype=np.float64)
        # ... and for kernels.could_touch: the boundary edges and the parts' corners
        self._k_edges = np.array(self._edges, dtype=np.float64).reshape(-1, 6)
        self._k_corners = np.array(self._corners, dtype=np.float64).reshape(-1, 2)
        self._pose = (0.0, 0.0, 0.0)
        self._synced = False
        self._free = (0.0, 0.0, -math.inf)  # sweep prefilter cache: (x, y, free radius)
        start = scenario.track.start
        self.set_pose(float(start[0]), float(start[1]), scenario.track.start_heading())

    @staticmethod
    def _obstacle_shapes(obs: Obstacle, static: pymunk.Body
                         ) -> list[tuple[pymunk.Shape, _Piece]]:
        if obs.kind == "circle":
            assert obs.center is not None and obs.radius is not None
            cx, cy = map(float, obs.center)
            return [(pymunk.Circle(static, float(obs.radius), (cx, cy)),
                     _Piece(cx, cy, float(obs.radius)))]
        assert obs.vertices is not None
        out = []
        for piece in convex_pieces(obs.vertices):
            c = piece.mean(axis=0)
            r = float(np.sqrt(((piece - c) ** 2).sum(axis=1)).max())
            out.append((pymunk.Poly(static, [tuple(map(float, v)) for v in piece]),
                        _Piece(float(c[0]), float(c[1]), r)))
        return out

    # ------------------------------------------------------------------ pose
    def set_pose(self, x: float, y: float, heading: float) -> None:
        """Place the rear axle at (x, y) (m) with ``heading`` (rad, CCW from +x)."""
        self._pose = (float(x), float(y), float(heading))
        self._synced = False

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def _sync(self) -> None:
        if not self._synced:
            x, y, h = self._pose
            self.body.position = (x, y)
            self.body.angle = h
            self._synced = True

    # ------------------------------------------------------------------ queries
    def query_all(self) -> list[Contact]:
        """Every (part, target, index) in contact at the current pose, deepest first."""
        self._sync()
        best: dict[tuple[str, str, int], Contact] = {}
        for name, shape, _ in self._parts:
            for info in self.space.shape_query(shape):
                tgt = self._target.get(info.shape)
                if tgt is None:
                    continue
                pts = info.contact_point_set.points
                deep = max(pts, key=lambda p: abs(p.distance))
                depth = abs(float(deep.distance))
                key = (name, tgt[0], tgt[1])
                if key not in best or depth > best[key].depth_m:
                    pa, pb = deep.point_a, deep.point_b
                    best[key] = Contact(name, tgt[0], tgt[1], depth,
                                        ((pa.x + pb.x) / 2.0, (pa.y + pb.y) / 2.0))
        return sorted(best.values(), key=lambda c: -c.depth_m)

    def query(self) -> Contact | None:
        """The deepest contact at the current pose, or None."""
        contacts = self.query_all()
        return contacts[0] if contacts else None

    def clearance(self, include_boundary: bool = True) -> float:
        """Minimum distance (m) from the body and implement to every obstacle (and the boundary
        segments if ``include_boundary``), 0 on contact, capped at ``clearance_range_m``.

        Chipmunk finds the pieces within the range (a query with the parts rounded by it); the
        distance to each is exact (:func:`tractor_gym.geometry.convex_distance`: Chipmunk's
        penetration depth of a rounded part is not exact for an edge parallel to a piece's edge).
        """
        self._sync()
        best = self.clearance_range_m
        x, y, h = self._pose
        c, s = math.cos(h), math.sin(h)
        for (_, _, rounded), local in zip(self._parts, self._part_vertices, strict=True):
            part = None
            for info in self.space.shape_query(rounded):
                tgt = self._target.get(info.shape)
                if tgt is None or (tgt[0] == "boundary" and not include_boundary):
                    continue
                if part is None:
                    part = [(x + c * px - s * py, y + s * px + c * py) for px, py in local]
                d = _shape_distance(part, info.shape)
                if d < best:
                    best = d
        return best

    # ------------------------------------------------------------------ swept test
    def sweep(self, poses: ArrayLike | Sequence[Sequence[float]]) -> int | None:
        """Index of the first pose (rows of ``(x, y, heading)``) in contact, or None.

        Checks every pose (give it the physics-substep poses of a control step). Leaves the
        world at the contact pose (with :attr:`last_contact` set) or at the last pose.
        """
        rows = poses.tolist() if isinstance(poses, np.ndarray) else [list(p) for p in poses]
        self.last_contact = None
        if not rows:
            return None
        if len(rows[0]) != 3:
            raise ValueError(f"poses must be rows of (x, y, heading), got a row {rows[0]!r}")
        x0, y0, h0 = rows[0]
        ext = 0.0
        for x, y, h in rows:
            e = math.hypot(x - x0, y - y0) + self._uoff * abs(h - h0)
            if e > ext:
                ext = e
        if not math.isfinite(ext):
            raise ValueError("poses must be finite")
        c0, s0 = math.cos(h0), math.sin(h0)
        ux = x0 + c0 * self._ucx - s0 * self._ucy
        uy = y0 + s0 * self._ucx + c0 * self._ucy
        reach = self._ur + ext
        last = rows[-1]
        fx, fy, free = self._free
        if math.hypot(ux - fx, uy - fy) + reach < free:  # inside the cached free disc
            self.set_pose(*last)
            return None
        near: list[_Piece] = []
        free = math.inf
        for j, (cx, cy, r) in enumerate(self._obs_circles):
            gap = math.hypot(cx - ux, cy - uy) - r
            free = min(free, gap)
            if gap <= reach:
                near.extend(self._obs_pieces[j])
        edges = []
        for e in self._edges:
            gap = _point_segment_dist(ux, uy, e)
            free = min(free, gap)
            if gap <= reach:
                edges.append(e)
        self._free = (ux, uy, free)  # no obstacle or edge within `free` of (ux, uy)
        if not near and not edges:
            self.set_pose(*last)
            return None
        boxes = self._boxes
        rects = self._rects
        for i, (x, y, h) in enumerate(rows):
            c, s = math.cos(h), math.sin(h)
            maybe = False
            for p in near:
                dx, dy = p.cx - x, p.cy - y
                lx, ly = c * dx + s * dy, c * dy - s * dx
                for rect in rects:
                    if box_point_distance(lx, ly, rect) <= p.r:
                        maybe = True
                        break
                if maybe:
                    break
            if not maybe:
                for ax, ay, _, _, nx, ny in edges:
                    # the part's lowest point along the inward normal vs the edge's line
                    nlx, nly = c * nx + s * ny, c * ny - s * nx
                    base = (x - ax) * nx + (y - ay) * ny
                    for bx0, bx1, by0, by1, _ in boxes:
                        low = base + (nlx * bx0 if nlx > 0 else nlx * bx1) + (
                            nly * by0 if nly > 0 else nly * by1)
                        if low <= _EPS:
                            maybe = True
                            break
                    if maybe:
                        break
            if maybe:
                self.set_pose(x, y, h)
                contact = self.query()
                if contact is not None:
                    self.last_contact = contact
                    return i
        self.set_pose(*last)
        return None

    # ------------------------------------------------------------------ per-step shortcuts
    def obstacle_clearance(self, x: float, y: float, heading: float) -> tuple[float, float]:
        """(clearance, gap lower bound) of the vehicle at pose (x, y, heading) to the obstacles.

        ``clearance`` is the lesser of the closed form for circles (point-box distance in the
        vehicle frame minus the radius) and, when a polygon's enclosing circle could beat it,
        :meth:`clearance` without the boundary (m, capped at ``clearance_range_m``), computed
        without a pymunk query (the same exact distance of each shape that can matter).
        ``gap`` is the least distance from the parts to an obstacle's enclosing circle (exact for
        circles, a lower bound for polygons): the input of :meth:`could_touch`. Moves the world
        to the pose only in the polygon case.
        """
        c, s = math.cos(heading), math.sin(heading)
        best, gap_lb, need_world = kernels.circle_clearance(
            x, y, c, s, self._k_circles, self._k_is_circle, self._k_rects, self.clearance_range_m
        )
        if need_world:
            self.set_pose(x, y, heading)
            best = kernels.exact_obstacle_distance(
                x, y, c, s, best, self._k_parts, self._k_n_part, self._k_rects,
                self._k_shapes, self._k_n_shape, self._k_shape_circles, self._k_shape_radius,
                _PRUNE_MARGIN_M,
            )
        return best, gap_lb

    def could_touch(
        self, x: float, y: float, heading: float, move_m: float, obstacle_gap_m: float
    ) -> bool:
        """False only if no contact is possible while every vehicle point moves at most
        ``move_m`` (m) from pose (x, y, heading).

        Obstacles: ``obstacle_gap_m`` (the gap of :meth:`obstacle_clearance` at this pose, 0 after a
        contact). Boundary edges: a lower bound on the footprint-segment distance is the larger of
        (rear-axle-to-segment distance - vehicle radius) and, when all footprint corners lie on one
        side of the edge's line, their least distance to the line. Either gap > ``move_m`` rules
        contact out.
        """
        return kernels.could_touch(
            float(x), float(y), float(heading), float(move_m), float(obstacle_gap_m),
            self._k_edges, self._k_corners, self.vehicle_radius_m,
        )

    def step_clearance(
        self, x: float, y: float, heading: float, move_m: float, collided: bool
    ) -> tuple[float, bool]:
        """(clearance, could touch) at the end of a control step in one compiled call: the
        clearance of :meth:`obstacle_clearance` (0 after a contact, ``collided``) and
        :meth:`could_touch` with its gap (0 after a contact) for a move of ``move_m``. Moves
        the world to the pose where :meth:`obstacle_clearance` would."""
        best, touch, need = kernels.step_clearance(
            x, y, heading, collided, move_m, self.clearance_range_m, self._k_circles,
            self._k_is_circle, self._k_rects, self._k_parts, self._k_n_part, self._k_shapes,
            self._k_n_shape, self._k_shape_circles, self._k_shape_radius, _PRUNE_MARGIN_M,
            self._k_edges, self._k_corners, self.vehicle_radius_m,
        )
        if need:
            self.set_pose(x, y, heading)
        return best, touch

    def step_arrays(self) -> tuple[list[np.ndarray], list[np.ndarray], float]:
        """The arrays of :meth:`step_clearance` for :func:`tractor_gym.step_kernel.pack`:
        (float arrays: circles, rects, parts, shapes, shape circles, shape radius, edges,
        corners; int arrays: is-circle, part sizes, shape sizes; the prune margin m)."""
        return (
            [self._k_circles, self._k_rects, self._k_parts, self._k_shapes,
             self._k_shape_circles, self._k_shape_radius, self._k_edges, self._k_corners],
            [self._k_is_circle, self._k_n_part, self._k_n_shape],
            _PRUNE_MARGIN_M,
        )

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "vehicle_params": self.vehicle_params,
                "work_width_m": self.work_width_m, "clearance_range_m": self.clearance_range_m,
                "pose": self._pose, "last_contact": self.last_contact}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["scenario"], state["vehicle_params"], state["work_width_m"],
                      state["clearance_range_m"])
        self.set_pose(*state["pose"])
        self.last_contact = state["last_contact"]

    def __repr__(self) -> str:
        x, y, h = self._pose
        return (f"CollisionWorld({self.scenario.name!r}, {self.vehicle_params.name!r}, "
                f"{len(self.scenario.obstacles)} obstacles, pose=({x:.3f}, {y:.3f}, {h:.3f}))")


def _padded(polys: Sequence[Sequence[tuple[float, float]]]) -> tuple[np.ndarray, np.ndarray]:
    """(P, V, 2) float64 array of the point lists (zero-padded to the longest), their lengths."""
    width = max((len(p) for p in polys), default=1)
    out = np.zeros((len(polys), width, 2), dtype=np.float64)
    for k, pts in enumerate(polys):
        out[k, : len(pts)] = pts
    return out, np.array([len(p) for p in polys], dtype=np.int64)


def _shape_points(shape: pymunk.Shape) -> tuple[list[tuple[float, float]], float | None]:
    """(points, circle radius or None) of a static shape: a circle's centre, a segment's ends,
    a polygon's vertices (as pymunk stores them)."""
    if isinstance(shape, pymunk.Circle):
        o = shape.offset
        return [(o.x, o.y)], shape.radius
    if isinstance(shape, pymunk.Segment):
        return [(shape.a.x, shape.a.y), (shape.b.x, shape.b.y)], None
    return [(v.x, v.y) for v in shape.get_vertices()], None


def _shape_distance(part: list[tuple[float, float]], shape: pymunk.Shape) -> float:
    """Exact distance (m) from a part's world polygon to a static obstacle or boundary shape."""
    pts, rad = _shape_points(shape)
    d = convex_distance(part, pts)
    return d if rad is None else max(d - rad, 0.0)


def _point_segment_dist(px: float, py: float,
                        e: tuple[float, float, float, float, float, float]) -> float:
    ax, ay, bx, by = e[0], e[1], e[2], e[3]
    dx, dy = bx - ax, by - ay
    t = ((px - ax) * dx + (py - ay) * dy) / (dx * dx + dy * dy)
    t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    return math.hypot(ax + t * dx - px, ay + t * dy - py)
