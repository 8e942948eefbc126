"""The paper's obstacle-avoidance planner, end to end, with verification (floor 4).

``plan(scenario)`` turns a scenario into a verified reference path A -> B:

1. **OFC** (section 2.1.2, Fig. 4): three layers per obstacle, conflict test and side choice
   (:mod:`tractor_gym.planning.ofc`).
2. **Grouping**: one detour per group of interfering OFCs. Each conflicting OFC starts its own
   group; groups whose detours (plus their straight approaches) come within ``group_gap_m`` are
   merged, and an OFC whose layer the detour would cut joins that group; repeated until stable.
   A group passes on the un-worked side if any member's centre lies in the working track, otherwise
   on the side needing the smaller excursion; a side the field boundary closes is never taken.
3. **Initial path** (Fig. 5): the shortest-tangent detour G-H-E-F-J-I around the group's OFCs
   (:mod:`tractor_gym.planning.tangent`). If the field boundary closes both sides to the tightest
   one (R_min arcs swing a rear-mounted implement and the body's front overhang outward), gentler
   ones (larger entry / exit radii, shallower departures) are tried before "infeasible"; the
   attempt used is reported (``diagnostics["detour_attempts"]``, ``["detour_turn_radius_m"]``).
4. **Minimum snap** (section 2.1.3, eq. 1-17; :mod:`tractor_gym.planning.minsnap`): knots every
   ``knot_spacing_m`` along [G - approach, I + approach] of the initial path, boundary conditions
   eq. 4-5 on the track (unit tangent along the track, zero acceleration and jerk), continuity up
   to jerk (eq. 6), a corridor in the path's frame (eq. 8; "axis" = the paper's box) whose
   obstacle-side bound never lets the path into an OFC's middle layer plus ``clearance_min_m``,
   and the sound curvature bound ``K_max = curvature_margin / R_min`` (eq. 9/14).
5. **Verification** on the dense result (<= ``dense_spacing_m`` apart): exact curvature, swept
   footprint (body and implement, implement width = the scenario's work width) against each
   obstacle's *true* shape, field boundary, end poses. A plan failing any check is
   ``"infeasible"`` with the check and the numbers in ``reason``; solver failures too, and a spent
   OSQP iteration budget (``max_qp_iterations``: the tail is bounded by work, never the clock).
   Every reported clearance is the true minimum over the swept footprint (:func:`verify_path`).

A plan depends only on its scenario, vehicle and config: nothing is kept between calls (the
degree's constant QP blocks, :class:`~tractor_gym.planning.minsnap.PolynomialBasis`, live in the
per-call planner object; no warm start crosses plans).
"""

from __future__ import annotations

import difflib
import functools
import itertools
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from tractor_gym.geometry import ReferencePath, box_point_distance
from tractor_gym.planning.minsnap import MinSnapSettings, PolynomialBasis, minimum_snap
from tractor_gym.planning.ofc import OFC, obstacle_feature_circles, side_name, with_side
from tractor_gym.planning.tangent import InitialPath, initial_path
from tractor_gym.utils import to_plain

__all__ = ["Detour", "Plan", "PlannerConfig", "plan", "verify_path"]

_FRAMES = ("path", "axis")
_KNOT_FACTORS = (1.0, 0.75, 1.5)  # knot spacings tried when a QP fails
# A failing OFC is inflated by GAIN x the clearance deficit + EXTRA: the re-planned path moves as
# well, so inflating by the deficit alone often falls short again; EXTRA keeps a tiny deficit
# from moving the path by less than the verification can resolve.
_INFLATION_GAIN = 1.5
_INFLATION_EXTRA_M = 0.1
# shapely reports any overlap of a polygon footprint as distance 0, so its depth is unknown: the
# inflation then assumes this much (about the footprint's step between two 5 cm samples x 6)
_UNKNOWN_OVERLAP_DEPTH_M = 0.3
# the QP aims a hair below K_max so that the 5 cm verification, denser than the QP's own curvature
# check points, cannot find a 1e-6 excess between them
_QP_CURVATURE_FACTOR = 1.0 - 5e-4
# steeper departure angles tried when the detour would start before A or end past B (a steeper
# tangent shortens the detour window)
_STEEPER_DEPARTURES_DEG = (60.0, 75.0, 90.0)
# Gentler detours tried, in order, when the tightest one (R_min arcs at max_departure_deg) leaves
# the field boundary on both sides: (entry / exit arc radius / R_min, departure-angle bound in deg,
# None = max_departure_deg); the first repeats the tightest, judged on its exact footprint instead
# of one widened by the corridor. A larger radius swings a rear-mounted implement and the body's
# front overhang less far out of the turn (the nose swing on the return arc ~ overhang^2 / 2R); a
# shallower departure turns less far.
_GENTLER_DETOURS: tuple[tuple[float, float | None], ...] = (
    (1.0, None), (1.5, None), (2.0, None), (3.0, None), (4.0, None), (6.0, None), (8.0, None),
    (4.0, 20.0))
_ROUNDING = ("concentric", "tangent")


# ----------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlannerConfig:
    """Planner settings (SI units).

    curvature_margin: K_max = curvature_margin / R_min (1.0 reproduces eq. 9 exactly; < 1 leaves
        steering reserve for tracking).
    clearance_min_m: least distance of the swept footprint to any obstacle's true shape.
    knot_spacing_m: polynomial knots along the initial detour, separate from the corridor-sample
        spacing (eq. 7's 0.5 m read as knot spacing makes the QP 5-10x slower; the constraints
        keep eq. 7's density through ``sample_spacing_m``).
    sample_spacing_m: corridor and curvature samples along each segment (eq. 7's density, <= the
        corridor half size r).
    corridor_frame: "path" (box in the initial path's frame) or "axis" (eq. 8's axis-aligned box).
    corridor_half_size_m: r of eq. 8 (0.5 m); the outward lateral bound.
    degree: polynomial degree (7: snap-minimising with continuity to jerk).
    dense_spacing_m: spacing of the returned reference samples.
    approach_m: straight track kept before G and after I inside the QP, so the optimised path may
        start leaving the track before G (needed: eq. 4's zero acceleration at G against the
        initial path's curvature jump there).
    max_departure_deg: bound on the initial path's departure angle (see tangent.py).
    rounding: "concentric" (the paper: small OFCs become circles of radius R_min) or "tangent".
    group_gap_m: detours closer than this (approaches included) are merged into one.
    window_margin_m: detour windows extend this far before G and after I.
    max_retries: re-plans after a failed check (clearance: the failing OFC inflated; QP failure:
        another knot spacing; a gentler detour's boundary: the next gentler one).
    gentler_detours: when the tightest detour (R_min arcs) leaves the field boundary on both
        sides, try gentler ones (larger entry / exit radii, shallower departures) before giving up;
        False keeps the paper's tightest detour only.
    max_qp_iterations: OSQP iterations one plan may spend over all its QPs (detours, refinements,
        knot spacings, retries); spent, the plan is infeasible and says so. The seeded benchmark
        set's plans need at most ~1,000 at ``qp_eps`` 1e-4 (about 13,000 at 1e-6): this only
        bounds pathological cases (before it, up to 20,000 per solve x 9 refinement rounds x 3
        knot spacings x 6 retries), by work done, not by the clock (results must not depend on
        the machine).
    qp_eps: OSQP's absolute and relative tolerance. 1e-4 halves the solve time against 1e-5 at a
        relative objective error near 1e-5; corridor and curvature are verified densely on the
        result either way, so a looser tolerance can never pass a bad path.
    """

    curvature_margin: float = 0.9
    clearance_min_m: float = 0.2
    knot_spacing_m: float = 2.0
    sample_spacing_m: float = 0.5
    corridor_frame: str = "path"
    corridor_half_size_m: float = 0.5
    degree: int = 7
    dense_spacing_m: float = 0.05
    approach_m: float = 3.0
    max_departure_deg: float = 45.0
    rounding: str = "concentric"
    group_gap_m: float = 1.0
    window_margin_m: float = 5.0
    max_retries: int = 5
    qp_eps: float = 1e-4
    gentler_detours: bool = True
    max_qp_iterations: int = 50000

    def __post_init__(self) -> None:
        def pos(name: str, upper: float = math.inf, strict: bool = True) -> None:
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or (v <= 0 if strict else v < 0) or v > upper:
                rule = ("> 0" if strict else ">= 0") + (f" and <= {upper}" if upper < math.inf
                                                        else "")
                raise ValueError(f"planner.{name} must be {rule}, got {v!r}")

        pos("curvature_margin", 1.0)
        pos("clearance_min_m", strict=False)
        pos("knot_spacing_m")
        pos("sample_spacing_m")
        pos("corridor_half_size_m")
        pos("dense_spacing_m")
        pos("approach_m", strict=False)
        pos("max_departure_deg", 90.0)
        pos("group_gap_m", strict=False)
        pos("window_margin_m", strict=False)
        pos("qp_eps", 1e-2)
        if self.sample_spacing_m > self.corridor_half_size_m + 1e-12:
            raise ValueError(
                f"planner.sample_spacing_m must be <= corridor_half_size_m "
                f"({self.corridor_half_size_m}) (eq. 7 density), got {self.sample_spacing_m}"
            )
        if self.corridor_frame not in _FRAMES:
            raise ValueError(f"planner.corridor_frame must be one of {_FRAMES}, got "
                             f"{self.corridor_frame!r}")
        if self.rounding not in _ROUNDING:
            raise ValueError(f"planner.rounding must be one of {_ROUNDING}, got {self.rounding!r}")
        if not isinstance(self.degree, int) or isinstance(self.degree, bool) or self.degree < 5:
            raise ValueError(f"planner.degree must be an int >= 5, got {self.degree!r}")
        if not isinstance(self.gentler_detours, bool):
            raise ValueError(f"planner.gentler_detours must be true or false, got "
                             f"{self.gentler_detours!r}")
        if (not isinstance(self.max_qp_iterations, int) or isinstance(self.max_qp_iterations, bool)
                or self.max_qp_iterations < 1):
            raise ValueError(f"planner.max_qp_iterations must be an int >= 1, got "
                             f"{self.max_qp_iterations!r}")
        if not isinstance(self.max_retries, int) or self.max_retries < 0:
            raise ValueError(f"planner.max_retries must be an int >= 0, got {self.max_retries!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> PlannerConfig:
        """Build from a mapping; unknown keys raise ValueError with the nearest valid key."""
        names = [f.name for f in fields(cls)]
        for key in values:
            if key not in names:
                close = difflib.get_close_matches(str(key), names, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {names}"
                raise ValueError(f"unknown key planner.{key}{hint}")
        return cls(**dict(values))

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Detour:
    """One optimised detour (world frame).

    ``s_range_m`` = (s_G, s_I) and ``qp_range_m`` = (start, end) of the optimised part along the
    track (approaches included); ``initial`` the shortest-tangent path; ``qp`` the QP diagnostics;
    ``coefficients`` / ``durations`` the polynomial (see ``MinSnapResult``; empty if it failed);
    ``knots`` (K, 2); the corridor at its samples: reference points ``corridor_points`` (M, 2), left
    normals ``corridor_normals`` (M, 2) and allowed offsets ``corridor_right_m`` /
    ``corridor_left_m`` (M,).
    """

    s_range_m: tuple[float, float]
    qp_range_m: tuple[float, float]
    side: int
    ofc_indices: tuple[int, ...]
    initial: InitialPath
    qp: dict[str, Any]
    coefficients: np.ndarray
    durations: np.ndarray
    knots: np.ndarray
    corridor_points: np.ndarray
    corridor_normals: np.ndarray
    corridor_right_m: np.ndarray
    corridor_left_m: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "s_range_m": [float(v) for v in self.s_range_m],
            "qp_range_m": [float(v) for v in self.qp_range_m],
            "side": side_name(self.side),
            "ofc_indices": [int(i) for i in self.ofc_indices],
            "initial": self.initial.to_dict(),
            "qp": to_plain(self.qp, nonfinite="none"),
            "knots": self.knots.tolist(),
        }


@dataclass(frozen=True, eq=False)
class Plan:
    """A planned (and verified) reference A -> B.

    ``status`` is "ok" or "infeasible" (``reason`` says why; the paths of an infeasible plan are
    for inspection only). ``track`` is the straight track, ``initial`` the track with the initial
    detours, ``reference`` the optimised path (samples <= ``dense_spacing_m`` apart, exact
    curvature); ``detour_windows`` (start, end) arc lengths along ``reference`` from
    ``window_margin_m`` before G to after I (merged where they overlap).
    """

    status: str
    reason: str
    ofcs: tuple[OFC, ...]
    detours: tuple[Detour, ...]
    track: ReferencePath
    initial: ReferencePath
    reference: ReferencePath
    detour_windows: tuple[tuple[float, float], ...]
    diagnostics: dict[str, Any] = field(default_factory=dict)
    config: PlannerConfig = field(default_factory=PlannerConfig)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        ref = self.reference
        return {
            "status": self.status,
            "reason": self.reason,
            "samples": {k: getattr(ref, k).tolist() for k in ("x", "y", "heading", "curvature",
                                                              "s")},
            "detour_windows": [[float(a), float(b)] for a, b in self.detour_windows],
            "diagnostics": to_plain(self.diagnostics, nonfinite="none"),
            "ofcs": [o.to_dict() for o in self.ofcs],
            "detours": [d.to_dict() for d in self.detours],
            "config": self.config.to_dict(),
        }


# ----------------------------------------------------------------------------------------------
# small geometry helpers
# ----------------------------------------------------------------------------------------------
def _straight(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    n = max(1, math.ceil(float(np.hypot(*(b - a))) / spacing - 1e-9))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def _world_footprints(x: np.ndarray, y: np.ndarray, h: np.ndarray, local: np.ndarray,
                      cos_sin: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, V, 2) world vertices of a local polygon (V, 2) at poses (x, y, h); ``cos_sin``: the
    headings' cosines and sines when the caller has them."""
    c, s = (np.cos(h), np.sin(h)) if cos_sin is None else cos_sin
    c, s = c[:, None], s[:, None]
    lx, ly = local[None, :, 0], local[None, :, 1]
    return np.stack([x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly], axis=2)


def _path_from(points: np.ndarray, heading: np.ndarray, curvature: np.ndarray) -> ReferencePath:
    d = np.hypot(*np.diff(points, axis=0).T)
    keep = np.concatenate([[True], d > 1e-9])
    points, heading, curvature = points[keep], heading[keep], curvature[keep]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    return ReferencePath(points[:, 0].copy(), points[:, 1].copy(), s, np.unwrap(heading),
                         curvature.copy())


# ----------------------------------------------------------------------------------------------
# verification
# ----------------------------------------------------------------------------------------------
def _rect_of(local: np.ndarray) -> tuple[float, float, float, float] | None:
    """(x0, x1, y0, y1) if the local polygon is an axis-aligned rectangle, else None."""
    if local.shape != (4, 2):
        return None
    xs, ys = np.unique(local[:, 0]), np.unique(local[:, 1])
    if len(xs) != 2 or len(ys) != 2:
        return None
    corners = {(float(a), float(b)) for a in xs for b in ys}
    if corners != {(float(a), float(b)) for a, b in local}:
        return None
    return float(xs[0]), float(xs[1]), float(ys[0]), float(ys[1])


def _sample_distances(x: np.ndarray, y: np.ndarray, cos_sin: tuple[np.ndarray, np.ndarray],
                      idx: np.ndarray, rect: tuple[float, float, float, float] | None,
                      fp: np.ndarray, obs: Any) -> np.ndarray:
    """Distance of the footprint at poses ``idx`` to the obstacle's true shape. Overlaps give <= 0
    (rectangle-circle: minus the depth of the overlap, up to the radius; shapely: 0). ``rect``:
    the footprint as an axis-aligned rectangle (:func:`_rect_of`) or None; ``cos_sin``: the
    cosines and sines of every pose's heading."""
    import shapely

    if obs.kind == "circle" and rect is not None:
        cx, cy = obs.center
        dx, dy = cx - x[idx], cy - y[idx]
        c, s = cos_sin[0][idx], cos_sin[1][idx]
        qx, qy = c * dx + s * dy, -s * dx + c * dy
        return box_point_distance(qx, qy, rect) - float(obs.radius)
    polys = shapely.polygons(fp[idx])
    if obs.kind == "circle":
        return shapely.distance(polys, shapely.Point(*obs.center)) - obs.radius
    return shapely.distance(polys, shapely.Polygon(obs.vertices))


def _smallest3(v: np.ndarray) -> np.ndarray:
    """``np.argsort(v, kind="stable")[:3]`` (the three least, ties by index) without a full sort."""
    if len(v) <= 3:
        return np.argsort(v, kind="stable")
    third = float(np.max(v[np.argpartition(v, 2)[:3]]))
    cand = np.flatnonzero(v <= third)
    return cand[np.argsort(v[cand], kind="stable")][:3]


def _convex_ccw(poly: np.ndarray) -> bool:
    """True if the closed polygon (V, 2), counter-clockwise, is strictly convex."""
    e = np.roll(poly, -1, axis=0) - poly
    cross = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    return bool(np.all(cross > 0))


def _pair_hulls(fp: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Convex hulls (shapely) of the footprints at poses i and i + 1, for i in ``idx``: the area
    swept between the samples, up to the arc sagitta."""
    import shapely

    j = np.minimum(idx + 1, len(fp) - 1)
    return shapely.convex_hull(shapely.multipoints(np.concatenate([fp[idx], fp[j]], axis=1)))


def _boundary_margin(pts: np.ndarray, s: np.ndarray, fps: list[np.ndarray],
                     reach: list[float], boundary: np.ndarray) -> tuple[float, float | None]:
    """Least distance of the swept footprint to the field boundary (negative: how far it leaves)
    and the arc length of the first pose pair that leaves (None if none). Exact on the swept
    hulls: for a convex field in closed form over the footprint vertices (every hull vertex is
    one, and an affine distance to an edge line is least at a vertex), else with shapely on the
    pose pairs whose lower bound (axle distance - reach - step) could hold the minimum."""
    import shapely

    poly_pts = np.asarray(boundary, dtype=float)
    area2 = float(np.sum(poly_pts[:, 0] * np.roll(poly_pts[:, 1], -1)
                         - np.roll(poly_pts[:, 0], -1) * poly_pts[:, 1]))
    ccw = poly_pts if area2 > 0 else poly_pts[::-1]
    n = len(pts)
    if _convex_ccw(ccw):
        e = np.roll(ccw, -1, axis=0) - ccw
        inward = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(*e.T)[:, None]
        off = np.einsum("ed,ed->e", inward, ccw)
        margin, exit_i = math.inf, None
        outside_v = []
        for fp in fps:
            sd = np.min(fp @ inward.T - off, axis=2)  # (N, V): signed distance, inside > 0
            margin = min(margin, float(np.min(sd)))
            out_pose = np.nonzero(np.min(sd, axis=1) < 0)[0]
            if len(out_pose):
                first = max(int(out_pose[0]) - 1, 0)  # the pair (i - 1, i) leaves already
                exit_i = first if exit_i is None else min(exit_i, first)
                outside_v.append(fp[sd < 0])
        if exit_i is None:
            return margin, None
        v = np.concatenate(outside_v)
        far = float(np.max(shapely.distance(shapely.points(v), shapely.LinearRing(ccw))))
        return -max(far, 1e-9), float(s[exit_i])
    poly = shapely.Polygon(ccw)
    ring = poly.exterior
    shapely.prepare(poly)
    d_pts = shapely.distance(shapely.points(pts), ring)
    inside = shapely.contains_xy(poly, pts[:, 0], pts[:, 1])
    step = np.concatenate([np.hypot(*np.diff(pts, axis=0).T), [0.0]])
    d_pair = np.minimum(d_pts, np.concatenate([d_pts[1:], d_pts[-1:]])) - step
    in_pair = inside & np.concatenate([inside[1:], inside[-1:]])
    margin, exit_s = math.inf, None
    for fp, rch in zip(fps, reach):
        lb = np.where(in_pair, d_pair - rch, -math.inf)
        probe = _smallest3(lb)
        upper = float(np.min(shapely.distance(_pair_hulls(fp, probe), ring)))
        risky = np.nonzero(lb <= upper)[0]
        hull = _pair_hulls(fp, risky)
        covered = shapely.covered_by(hull, poly)
        if np.all(covered):
            margin = min(margin, float(np.min(shapely.distance(hull, ring))))
            continue
        bad = risky[~covered]
        exit_s = float(s[bad[0]]) if exit_s is None else min(exit_s, float(s[bad[0]]))
        v = np.concatenate([fp[bad], fp[np.minimum(bad + 1, n - 1)]]).reshape(-1, 2)
        outside = ~shapely.contains_xy(poly, v[:, 0], v[:, 1])
        far = (float(np.max(shapely.distance(shapely.points(v[outside]), ring)))
               if np.any(outside) else 0.0)
        margin = min(margin, -max(far, 1e-9))
    return margin, exit_s


def verify_path(
    x: np.ndarray,
    y: np.ndarray,
    heading: np.ndarray,
    obstacles: Sequence[Any],
    shapes: Sequence[np.ndarray],
    *,
    boundary: np.ndarray | None = None,
    s: np.ndarray | None = None,
    enclosing: Sequence[tuple[tuple[float, float], float]] | None = None,
) -> dict[str, Any]:
    """Swept-footprint distances of a sampled rear-axle path.

    ``shapes``: footprint polygons (V, 2) in the rear-axle frame (body, implement). For each
    obstacle and shape, a pose's distance is bounded below by its axle's distance to the
    obstacle's enclosing circle minus the radius and the shape's reach; distances are computed
    exactly (rectangle-to-circle in closed form, shapely otherwise) at every pose whose bound does
    not exceed an exact distance found near the closest pose (plus the largest vertex step), so the
    sampled minimum is exact. Then consecutive poses that could hold the minimum (their distance,
    or its bound, minus the largest vertex displacement between them does not exceed it) are
    joined by the convex hull of their two footprints - the swept area between the samples, up to
    a negligible arc sagitta - and the minimum is taken over those hulls too. Returns
    ``clearance_m`` per obstacle (distance of the swept footprint to the obstacle's true shape, 0
    if it touches; the true minimum, whatever its size), ``clearance_s`` (arc length where it is
    smallest), ``clearance_signed_m`` and, with a boundary, ``boundary_margin_m`` (least distance of
    the swept footprint to the boundary, negative if it leaves) and ``boundary_exit_s``.
    ``enclosing``: the obstacles' enclosing circles ((centre, radius) each) when the caller has
    them (the planner: its OFCs' inner layers), else computed here.
    """
    import shapely

    x, y, heading = (np.asarray(v, dtype=float) for v in (x, y, heading))
    n = len(x)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))]) if s is None else s
    locals_ = [np.asarray(sh, dtype=float) for sh in shapes]
    reach = [float(np.max(np.hypot(*sh.T))) for sh in locals_]
    pts = np.column_stack([x, y])
    out: dict[str, Any] = {"clearance_m": [], "clearance_s": [], "clearance_signed_m": []}
    cos_sin = (np.cos(heading), np.sin(heading))
    fps = [_world_footprints(x, y, heading, sh, cos_sin) for sh in locals_]
    rects = [_rect_of(sh) for sh in locals_]
    # largest vertex displacement from pose i to i+1, per shape
    steps = [fp[1:] - fp[:-1] for fp in fps]
    disp = [np.max(np.hypot(st[..., 0], st[..., 1]), axis=1) if n > 1 else np.zeros(0)
            for st in steps]
    all_poses = np.arange(n)

    if enclosing is None:
        enclosing = [(o.enclosing_circle.center, o.enclosing_circle.radius) for o in obstacles]
    elif len(enclosing) != len(obstacles):
        raise ValueError(f"enclosing must hold one circle per obstacle ({len(obstacles)}), got "
                         f"{len(enclosing)}")
    for obs, (circ_c, circ_r) in zip(obstacles, enclosing):
        cen = np.asarray(circ_c, dtype=float)
        dist_c = np.hypot(pts[:, 0] - cen[0], pts[:, 1] - cen[1]) - float(circ_r)
        geom = (shapely.Point(float(cen[0]), float(cen[1])) if obs.kind == "circle"
                else shapely.Polygon(obs.vertices))
        rad = float(obs.radius) if obs.kind == "circle" else 0.0
        best, best_s, signed = math.inf, 0.0, math.inf
        for rect, fp, dp, rch in zip(rects, fps, disp, reach):
            lb = dist_c - rch  # the footprint lies within `rch` of the axle
            step = float(np.max(dp)) if len(dp) else 0.0
            # an upper bound on the minimum without shapely: footprint vertices and edge
            # midpoints of the 3 closest poses against the obstacle (circle: exact point
            # distance; polygon: its nearest vertex)
            probe = _smallest3(lb)
            fpp = fp[probe]
            cand = np.concatenate([fpp, 0.5 * (fpp + np.roll(fpp, -1, axis=1))], axis=1)
            cand = cand.reshape(-1, 2)
            if obs.kind == "circle":
                upper = float(np.min(np.hypot(*(cand - cen).T))) - rad
            else:
                vv = np.asarray(obs.vertices, dtype=float)
                upper = float(np.sqrt(np.min(np.sum((cand[:, None, :] - vv[None]) ** 2, axis=2))))
            near = np.nonzero(lb <= max(upper, 0.0) + step)[0]
            d = lb.copy()  # a lower bound where not computed (> the minimum + step there)
            d[near] = _sample_distances(x, y, cos_sin, near, rect, fp, obs)
            k = int(near[np.argmin(d[near])])
            signed = min(signed, float(d[k]))
            d = np.maximum(d, 0.0)
            dmin = float(d[k])
            if dmin < best:
                best, best_s = dmin, float(s[k])
            if n > 1:
                # a hull point is within b D of footprint i and (1 - b) D of footprint i + 1
                # (D = the largest vertex step, b its weight on i + 1), so its distance is at
                # least max(d_i - b D, d_i+1 - (1 - b) D) >= this, for any b and any shape
                lo_, hi_ = np.minimum(d[:-1], d[1:]), np.maximum(d[:-1], d[1:])
                pair = np.where(hi_ - lo_ <= dp, 0.5 * (lo_ + hi_ - dp), lo_)
                cand = all_poses[:-1][pair <= dmin + 1e-12]
                if len(cand):
                    hd = np.maximum(shapely.distance(_pair_hulls(fp, cand), geom) - rad, 0.0)
                    kk = int(np.argmin(hd))
                    if hd[kk] < best:
                        best, best_s = float(hd[kk]), float(s[cand[kk]])
        out["clearance_m"].append(best)
        out["clearance_signed_m"].append(min(signed, best))
        out["clearance_s"].append(best_s)
    if boundary is not None:
        out["boundary_margin_m"], out["boundary_exit_s"] = _boundary_margin(pts, s, fps, reach,
                                                                            boundary)
    return out


# ----------------------------------------------------------------------------------------------
# planning
# ----------------------------------------------------------------------------------------------
class _Infeasible(Exception):
    pass


@dataclass
class _Group:
    members: list[int]
    side: int = 1
    reason: str = ""
    path: InitialPath | None = None
    attempt: int = 0  # index into _Planner._attempts() of the detour used
    exact: bool = False  # accepted on its exact footprint (the verification judges the boundary)


@functools.lru_cache(maxsize=16)
def _preset(name: str) -> Any:
    from tractor_gym.vehicle import load_vehicle

    return load_vehicle(name)[0]  # VehicleParams is frozen: sharing it is safe


def _vehicle_params(scenario: Any, vehicle: Any) -> Any:
    from tractor_gym.vehicle import VehicleParams, load_vehicle

    if vehicle is None:
        vehicle = scenario.vehicle
    if isinstance(vehicle, VehicleParams):
        return vehicle
    if isinstance(vehicle, str):
        return _preset(vehicle)
    return load_vehicle(vehicle)[0]


def plan(scenario: Any, vehicle: Any = None, config: PlannerConfig | None = None) -> Plan:
    """Plan and verify the obstacle-avoiding reference for ``scenario`` (see the module docstring).

    ``vehicle``: a ``VehicleParams``, a preset name / mapping, or None for ``scenario.vehicle``.
    Never raises for a hard scenario: an impossible one gives ``status == "infeasible"`` with the
    reason. Raises ValueError only for invalid arguments (e.g. an unknown vehicle).
    """
    cfg = PlannerConfig() if config is None else config
    if not isinstance(cfg, PlannerConfig):
        raise ValueError(f"config must be a PlannerConfig, got {type(cfg).__name__}")
    t0 = time.perf_counter()
    veh = _vehicle_params(scenario, vehicle)
    return _Planner(scenario, veh, cfg, t0).run()


class _Planner:
    def __init__(self, scenario: Any, veh: Any, cfg: PlannerConfig, t0: float) -> None:
        self.sc, self.veh, self.cfg, self.t0 = scenario, veh, cfg, t0
        self.R = float(veh.min_turning_radius_m)
        self.kmax = cfg.curvature_margin / self.R
        pts = np.asarray(scenario.track.points, dtype=float)
        self.A, self.B = pts[0].copy(), pts[-1].copy()
        d = self.B - self.A
        self.L = float(np.hypot(*d))
        self.h = math.atan2(d[1], d[0])
        self.t = np.array([math.cos(self.h), math.sin(self.h)])
        self.nrm = np.array([-self.t[1], self.t[0]])
        rel = pts - self.A
        along, lat = rel @ self.t, rel @ self.nrm
        self.straight = bool(np.all(np.abs(lat) < 1e-6) and np.all(np.diff(along) > 0))
        self.shapes = [np.asarray(veh.body.polygon(), float),
                       np.asarray(veh.implement.polygon(scenario.work_width), float)]
        body_w = float(veh.body.width_m)
        self.ofcs = obstacle_feature_circles(
            scenario.obstacles, pts, work_width=float(scenario.work_width), body_width=body_w,
            safety_margin=float(scenario.safety_margin), worked_side=scenario.worked_side,
            clearance_m=cfg.clearance_min_m)
        if not self.straight:
            self.ofcs = tuple(self._curved_conflict(o) for o in self.ofcs)
        self.infl = np.zeros(len(self.ofcs))
        self._set_geometry()
        self.timing: dict[str, float] = {"ofc_tangent_ms": 0.0, "qp_ms": 0.0, "verify_ms": 0.0}
        self.retries = 0
        self.qp_failed = False
        self.knot_try = 0
        self.qp_iterations = 0  # spent over the whole plan (max_qp_iterations)
        self.basis: PolynomialBasis | None = None  # built by the first QP, reused by the rest
        self.exact_floor = 0  # first gentler attempt the exact-footprint ladder may use
        self.forced: set[int] = set()
        self.part_s: list[tuple[float, float]] = []
        self.part_s_total = 0.0
        self.track_path = (ReferencePath.straight(self.A, self.B, cfg.dense_spacing_m)
                           if self.straight else scenario.track.path(cfg.dense_spacing_m))

    def _set_geometry(self) -> None:
        """Radii the geometry keeps: the outer layer, at least middle + clearance_min_m (so the
        footprint clearance holds with a small safety margin), plus the retry inflation."""
        clr = self.cfg.clearance_min_m
        geo = []
        for o, f in zip(self.ofcs, self.infl):
            base = max(o.outer_radius, o.middle_radius + clr)
            if f > 0 and self.cfg.rounding == "concentric":
                base = max(base, self.R)  # inflate the circle actually followed
            geo.append(replace(o, outer_radius=base + float(f)))
        self.geo = tuple(geo)

    def _curved_conflict(self, o: OFC) -> OFC:
        path = self.sc.track.path(0.25)
        dist = np.hypot(path.x - o.center[0], path.y - o.center[1])
        reach = max(o.outer_radius, o.middle_radius + self.cfg.clearance_min_m)
        return replace(o, conflicts=bool(np.min(dist) < reach))

    # ------------------------------------------------------------------ public driver
    def run(self) -> Plan:
        """Plan; on a failed clearance check inflate the failing OFCs by the shortfall (the
        paper's OFC models the vehicle by its half width only: a long body or implement can still
        touch a large obstacle when the path turns towards it) and plan again."""
        cfg = self.cfg
        for attempt in range(cfg.max_retries + 1):
            t_geo = time.perf_counter()
            try:
                groups = self._groups()
            except _Infeasible as exc:
                self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
                return self._fail(str(exc), groups=[])
            except (ValueError, ArithmeticError) as exc:  # degenerate geometry: never crash
                self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
                return self._fail(f"initial path construction failed: {exc}", groups=[])
            self.timing["ofc_tangent_ms"] += 1e3 * (time.perf_counter() - t_geo)
            out = self._optimise_and_verify(groups)
            detours, init_parts, ref, reason, checks, short = out
            if not reason or attempt == cfg.max_retries:
                break
            if self.qp_failed:  # another knot spacing (a different QP) before giving up
                if (self.knot_try + 1 >= len(_KNOT_FACTORS)
                        or self.qp_iterations >= cfg.max_qp_iterations):
                    break
                self.knot_try += 1
                continue
            if not short:
                # a gentler detour accepted on its exact footprint whose optimised path leaves
                # the boundary: walk on to the next gentler attempt
                exact = [g.attempt for g in groups if g.exact]
                margin = checks.get("boundary_margin_m")
                if (exact and margin is not None and margin < 0
                        and max(exact) + 1 < len(self._attempts())):
                    self.exact_floor = max(exact) + 1
                    continue
                break
            grouped = {i for g in groups for i in g.members}
            for j, deficit in short.items():
                self.infl[j] += _INFLATION_GAIN * deficit + _INFLATION_EXTRA_M
                if j not in grouped:  # a detour's swinging body touched an obstacle off the
                    self.forced.add(j)  # track: wrap it with the nearest detour from now on
            self._set_geometry()
        self.retries = attempt
        if reason and self.qp_iterations >= cfg.max_qp_iterations:
            reason += (f"; OSQP iteration budget spent ({self.qp_iterations} of "
                       f"max_qp_iterations = {cfg.max_qp_iterations})")
        initial = (self.track_path if init_parts is None
                   else self._assemble(init_parts)[0])
        return self._finish(groups, detours, initial, initial if ref is None else ref, reason,
                            checks)

    # ------------------------------------------------------------------ grouping and sides
    def _groups(self) -> list[_Group]:
        conflicting = [i for i, o in enumerate(self.ofcs) if o.conflicts]
        if not conflicting:
            return []
        if not self.straight:
            raise _Infeasible(
                f"obstacles {conflicting} conflict with a curved (polyline) track; the planner "
                f"builds detours on straight tracks only")
        groups = [_Group([i]) for i in conflicting]
        for j in sorted(self.forced - set(conflicting)):
            s_j = self.ofcs[j].s_along_m
            near = min(groups, key=lambda g: min(abs(self.ofcs[i].s_along_m - s_j)
                                                 for i in g.members))
            near.members = sorted([*near.members, j])
        for _ in range(4 * len(self.ofcs) + 4):
            for g in groups:
                if g.path is None:
                    self._solve_group(g)
            groups.sort(key=lambda g: g.path.s_G if g.path else 0.0)
            changed = False
            # merge detours that come too close
            gap = 2.0 * self.cfg.approach_m + self.cfg.group_gap_m
            for a, b in itertools.pairwise(groups):
                if b.path.s_G - a.path.s_I < gap:
                    groups.remove(b)
                    groups[groups.index(a)] = _Group(sorted(a.members + b.members))
                    changed = True
                    break
            if changed:
                continue
            # OFCs a detour would cut join its group
            for g in groups:
                smp = g.path.sample(0.25).points
                for j, o in enumerate(self.geo):
                    if j in g.members:
                        continue
                    d = float(np.min(np.hypot(*(smp - np.asarray(o.center)).T)))
                    if d < o.outer_radius - 1e-6:
                        others = [h for h in groups if j in h.members]
                        merged = set(g.members) | {j}
                        for h in others:
                            merged |= set(h.members)
                            groups.remove(h)
                        groups[groups.index(g)] = _Group(sorted(merged))
                        changed = True
                        break
                if changed:
                    break
            if not changed:
                return groups
        raise _Infeasible("obstacle grouping did not settle (too many interfering obstacles)")

    def _preferred(self, members: list[int]) -> tuple[int, str]:
        ofcs = [self.ofcs[i] for i in members]
        if len(ofcs) == 1:
            return ofcs[0].side, ofcs[0].side_reason
        w = float(self.sc.work_width)
        inside = [o.obstacle_index for o in ofcs if abs(o.offset_m) <= w / 2]
        if inside:
            side = -1 if self.sc.worked_side == "left" else 1
            return side, (f"group {members}: centre of obstacle(s) {inside} inside the working "
                          f"track: pass on the un-worked side ({side_name(side)})")
        exc = {}
        for sd in (1, -1):
            exc[sd] = max(sd * self.geo[i].offset_m + max(self.geo[i].outer_radius, self.R)
                          for i in members)
        side = 1 if exc[1] < exc[-1] else -1
        return side, (f"group {members}: smaller excursion on the {side_name(side)} "
                      f"({exc[side]:.2f} m vs {exc[-side]:.2f} m)")

    def _attempts(self) -> list[tuple[float, float]]:
        """(turn radius m, departure bound rad) per detour attempt: the tightest first, then the
        gentler ones of ``_GENTLER_DETOURS`` (if ``gentler_detours``)."""
        base = math.radians(self.cfg.max_departure_deg)
        out = [(self.R, base)]
        if self.cfg.gentler_detours:
            for factor, deg in _GENTLER_DETOURS:
                out.append((self.R * factor, base if deg is None else min(base, math.radians(deg))))
        return out

    def _solve_group(self, g: _Group) -> None:
        """Side and initial path of a group: the tightest detour on the preferred side, then on
        the other; if the field boundary closes both, gentler detours (larger entry / exit radii,
        shallower departures) in the same order. Each is first checked with its footprint widened
        by the corridor half size (the optimised path may move that far); if the boundary closes
        every one that way, the ladder is walked again from ``self.exact_floor`` with the exact
        footprint (``g.exact``), leaving the optimised path's boundary to the verification, which
        moves on to the next attempt if it fails (see :meth:`run`)."""
        pref, why = self._preferred(g.members)
        failures: list[str] = []
        attempts = self._attempts()
        ladder = [(0, self.cfg.corridor_half_size_m)]
        if self.cfg.gentler_detours and self.sc.boundary is not None:
            ladder += [(k, 0.0) for k in range(self.exact_floor, len(attempts))]
        tightest: dict[int, InitialPath] = {}
        hopeless: set[int] = set()  # sides no gentler detour can open (see _apex_leaves)
        for attempt, widen in ladder:
            radius, theta = attempts[attempt]
            closed = 0
            for side in (pref, -pref):
                if not widen and side in hopeless:
                    closed += 1
                    continue
                try:
                    path = (tightest[side] if attempt == 0 and side in tightest
                            else self._fit(g.members, side, radius, theta))
                except _Infeasible as exc:
                    if attempt == 0 and widen:
                        failures.append(f"{side_name(side)}: {exc}")
                    continue
                if attempt == 0:
                    tightest[side] = path
                msg = self._boundary_problem(path, widen)
                if msg and widen and self._apex_leaves(path):
                    hopeless.add(side)
                if msg:
                    closed += 1
                    if attempt == 0 and widen:
                        failures.append(f"{side_name(side)}: {msg}")
                    continue
                g.side, g.path, g.attempt, g.exact = side, path, attempt, not widen
                g.reason = why if side == pref else (
                    f"{why}; that side is closed ({failures[0]}), passing on the "
                    f"{side_name(side)}")
                if attempt:
                    g.reason += (f"; gentler detour (attempt {attempt}: turn radius "
                                 f"{radius:.2f} m, departure <= {math.degrees(theta):.0f} deg)")
                return
            if closed == 0:  # nothing the boundary closed: a gentler (longer) one cannot help
                break
        tried = ""
        if len(attempts) > 1 and failures and all("boundary" in f for f in failures):
            tried = (f"; gentler detours (turn radius up to {attempts[-1][0]:.2f} m, departure "
                     f"down to {math.degrees(attempts[-1][1]):.0f} deg) do not fit either")
        raise _Infeasible(f"no feasible side for obstacle(s) {g.members}: "
                          + "; ".join(failures) + tried)

    def _apex_leaves(self, path: InitialPath) -> bool:
        """Whether the footprint at the detour's apex (the pose farthest from the track, on the
        wrap around the OFCs, heading along the track) leaves the field boundary. Every detour
        of any turn radius or departure angle passes that pose - the wrap circles are rounded to
        R_min whatever the turn radius, and the hull's tangent turns from +theta to -theta through
        the track direction - so then no gentler detour can fit on that side."""
        if self.sc.boundary is None:
            return False
        smp = path.sample(0.25)
        k = int(np.argmax(path.side * ((smp.points - self.A) @ self.nrm)))
        res = verify_path(smp.points[k:k + 1, 0], smp.points[k:k + 1, 1], smp.heading[k:k + 1],
                          [], self.shapes, boundary=self.sc.boundary)
        return res["boundary_margin_m"] < 0

    def _fit(self, members: list[int], side: int, radius: float, base: float) -> InitialPath:
        """Initial path with entry / exit arcs of ``radius`` and departure bound ``base`` (rad)
        that fits on the track, steepening the tangents if it would leave A..B."""
        group = [self.geo[i] for i in members]
        reach = [side * o.offset_m + o.outer_radius for o in group]
        if max(reach) <= 1e-9:
            raise _Infeasible("the group does not reach the track from this side")
        angles = sorted({base, *[a for a in (math.radians(v) for v in _STEEPER_DEPARTURES_DEG)
                                 if a > base]})
        th_in = th_out = base
        path = None
        for _ in range(2 * len(angles)):
            path = initial_path(self.A, self.h, group, side, self.R, max_departure_rad=th_in,
                                max_return_rad=th_out, rounding=self.cfg.rounding,
                                turn_radius=radius)
            bad_in, bad_out = path.s_G < -1e-9, path.s_I > self.L + 1e-9
            if not (bad_in or bad_out):
                return path
            if bad_in and th_in < angles[-1]:
                th_in = angles[angles.index(th_in) + 1]
            elif bad_out and th_out < angles[-1]:
                th_out = angles[angles.index(th_out) + 1]
            else:
                break
        assert path is not None
        where = (f"before A (s_G = {path.s_G:.2f} m)" if path.s_G < 0 else
                 f"past B (s_I = {path.s_I:.2f} m > track length {self.L:.2f} m)")
        raise _Infeasible(f"the detour around obstacle(s) {members} would leave the track {where}")

    def _boundary_problem(self, path: InitialPath, grow: float) -> str:
        """Why the initial path's footprint, widened by ``grow`` on both sides, leaves the field
        boundary ("" if it does not)."""
        if self.sc.boundary is None:
            return ""
        smp = path.sample(0.25)
        wide = [np.column_stack([sh[:, 0], sh[:, 1] + np.sign(sh[:, 1]) * grow])
                for sh in self.shapes]
        res = verify_path(smp.points[:, 0], smp.points[:, 1], smp.heading, [], wide,
                          boundary=self.sc.boundary, s=smp.s)
        if res["boundary_margin_m"] < 0:
            return (f"the detour's footprint (+{grow:g} m corridor) leaves the field boundary by "
                    f"{-res['boundary_margin_m']:.3f} m")
        return ""

    # ------------------------------------------------------------------ QP
    def _bounds_fn(self, ref_pts: np.ndarray):
        seg = np.diff(ref_pts, axis=0)
        seg_len = np.hypot(*seg.T)
        s_ref = np.concatenate([[0.0], np.cumsum(seg_len)])
        tan = seg / seg_len[:, None]
        cen = np.array([o.center for o in self.ofcs], dtype=float).reshape(-1, 2)
        keep = np.array([o.middle_radius + self.cfg.clearance_min_m + f
                         for o, f in zip(self.ofcs, self.infl)])
        hs = self.cfg.corridor_half_size_m
        # an OFC farther than keep + hs from every point of the reference caps nothing (its cap
        # is hs there): left out, exactly (a point between two vertices is at most half the
        # longest step closer than both)
        if len(cen):
            near = np.min(np.hypot(ref_pts[:, None, 0] - cen[None, :, 0],
                                   ref_pts[:, None, 1] - cen[None, :, 1]), axis=0)
            reach = keep + hs + 0.5 * float(np.max(seg_len)) + 1e-6
            cen, keep = cen[near < reach], keep[near < reach]

        def bounds(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            s = np.asarray(s, dtype=float)
            i = np.clip(np.searchsorted(s_ref, s, side="right") - 1, 0, len(seg) - 1)
            f = (s - s_ref[i]) / seg_len[i]
            p = ref_pts[i] + f[..., None] * seg[i]
            nn = np.stack([-tan[i, 1], tan[i, 0]], axis=-1)
            right = np.full(s.shape, hs)
            left = np.full(s.shape, hs)
            for c, k in zip(cen, keep):
                v = c - p
                dist = np.hypot(v[..., 0], v[..., 1])
                cap = np.clip(dist - k, 0.0, hs)
                on_left = (v[..., 0] * nn[..., 0] + v[..., 1] * nn[..., 1]) > 0
                left = np.where(on_left, np.minimum(left, cap), left)
                right = np.where(on_left, right, np.minimum(right, cap))
            return right, left

        return bounds

    def _detour(self, g: _Group, lo: float, hi: float, ref_pts: np.ndarray
                ) -> tuple[Detour, dict | None]:
        """The QP of one detour over ``ref_pts`` (the initial path from ``lo`` to ``hi`` along
        the track, samples <= dense_spacing_m apart)."""
        cfg = self.cfg
        ip = g.path
        assert ip is not None
        step = np.hypot(*np.diff(ref_pts, axis=0).T)
        ref_pts = ref_pts[np.concatenate([[True], step > 1e-9])]  # as _path_from keeps them
        ref_s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(ref_pts, axis=0).T))])
        ref_len = float(ref_s[-1])
        spacing = cfg.knot_spacing_m * _KNOT_FACTORS[self.knot_try]
        n = max(2, math.ceil(ref_len / spacing - 1e-9))
        sk = np.linspace(0.0, ref_len, n + 1)
        knots = np.column_stack([np.interp(sk, ref_s, ref_pts[:, 0]),
                                 np.interp(sk, ref_s, ref_pts[:, 1])])
        knots[0], knots[-1] = ref_pts[0], ref_pts[-1]
        bounds = self._bounds_fn(ref_pts)
        # the QP aims a hair below K_max so that the 5 cm verification, denser than its own
        # curvature check, cannot find a 1e-6 excess between its check points
        st = MinSnapSettings(degree=cfg.degree, continuity=3, sample_spacing_m=cfg.sample_spacing_m,
                             corridor_frame=cfg.corridor_frame,
                             corridor_half_size_m=cfg.corridor_half_size_m,
                             curvature_max=self.kmax * _QP_CURVATURE_FACTOR,
                             eps_abs=cfg.qp_eps, eps_rel=cfg.qp_eps)
        tq = time.perf_counter()
        if self.basis is None:
            self.basis = PolynomialBasis.of(cfg.degree, st.check_points_per_segment)
        try:
            res = minimum_snap(knots, start_tangent=self.t, end_tangent=self.t, reference=ref_pts,
                               lateral_bounds=bounds, settings=st, basis=self.basis,
                               knot_arclength=sk,
                               iteration_budget=cfg.max_qp_iterations - self.qp_iterations)
            self.qp_iterations += res.iterations
            status = res.status
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            res, status = None, f"error: {exc}"
        self.timing["qp_ms"] += 1e3 * (time.perf_counter() - tq)
        cs = np.linspace(0.0, ref_len, max(2, math.ceil(ref_len / cfg.sample_spacing_m)) + 1)
        right, left = bounds(cs)
        cp = np.column_stack([np.interp(cs, ref_s, ref_pts[:, 0]),
                              np.interp(cs, ref_s, ref_pts[:, 1])])
        i = np.clip(np.searchsorted(ref_s, cs, side="right") - 1, 0, len(ref_s) - 2)
        tv = ref_pts[i + 1] - ref_pts[i]
        tv /= np.hypot(*tv.T)[:, None]
        qp = {"status": status, "n_knots": len(knots), "knot_spacing_m": spacing}
        samples = None
        if res is not None:
            qp.update(iterations=res.iterations, refinements=res.refinements,
                      n_variables=res.n_variables, n_constraints=res.n_constraints,
                      build_time_ms=res.build_time_ms, solve_time_ms=res.solve_time_ms,
                      check_time_ms=res.check_time_ms,
                      objective=res.objective, max_curvature=res.max_curvature,
                      max_corridor_violation_m=res.max_corridor_violation_m)
            if res.ok:
                samples = res.sample(cfg.dense_spacing_m)
        det = Detour(
            s_range_m=(ip.s_G, ip.s_I), qp_range_m=(lo, hi), side=g.side,
            ofc_indices=tuple(g.members), initial=ip, qp=qp,
            coefficients=(res.coefficients if res is not None and res.ok else np.zeros((0, 0, 2))),
            durations=(res.durations if res is not None and res.ok else np.zeros(0)),
            knots=knots, corridor_points=cp, corridor_normals=np.column_stack([-tv[:, 1], tv[:, 0]]),
            corridor_right_m=right, corridor_left_m=left)
        return det, samples

    def _ranges(self, groups: list[_Group]) -> list[tuple[float, float]]:
        out = []
        prev_end = 0.0
        for k, g in enumerate(groups):
            ip = g.path
            lo = max(prev_end, ip.s_G - self.cfg.approach_m)
            nxt = groups[k + 1].path.s_G if k + 1 < len(groups) else self.L
            hi = min(self.L, ip.s_I + self.cfg.approach_m,
                     0.5 * (ip.s_I + nxt) if k + 1 < len(groups) else self.L)
            out.append((max(0.0, lo), hi))
            prev_end = hi
        return out

    def _assemble(self, parts: list[tuple[float, float, np.ndarray, np.ndarray, np.ndarray]]
                  ) -> tuple[ReferencePath, list[tuple[float, float]]]:
        """Track pieces between the detours' (lo, hi) ranges, plus the detours' samples; also the
        reference arc lengths where each detour part starts and ends."""
        sp = self.cfg.dense_spacing_m
        P, Hh, K = [], [], []
        cur = 0.0
        marks = []  # (index of first sample, index of last sample) of each detour part
        count = 0
        for lo, hi, pts, hd, kk in parts:
            if lo > cur + 1e-9:
                seg = _straight(self.A + self.t * cur, self.A + self.t * lo, sp)
                P.append(seg[:-1])
                Hh.append(np.full(len(seg) - 1, self.h))
                K.append(np.zeros(len(seg) - 1))
                count += len(seg) - 1
            u = np.unwrap(np.asarray(hd, float) - self.h)
            u -= 2 * np.pi * np.round(u[0] / (2 * np.pi))
            P.append(pts)
            Hh.append(self.h + u)
            K.append(kk)
            marks.append((count, count + len(pts) - 1))
            count += len(pts)
            cur = hi
        seg = _straight(self.A + self.t * cur, self.B, sp)
        if parts:
            seg = seg[1:]
        P.append(seg)
        Hh.append(np.full(len(seg), self.h))
        K.append(np.zeros(len(seg)))
        pts = np.vstack(P)
        s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        bounds = [(float(s[a]), float(s[b])) for a, b in marks]
        return _path_from(pts, np.concatenate(Hh), np.concatenate(K)), bounds

    def _optimise_and_verify(self, groups: list[_Group]) -> tuple:
        """Detours, the initial reference's parts (None: the track; assembled only for the
        pass that makes the plan, :meth:`_initial_reference`), the reference (None where a QP
        failed), the failure reason, the checks and the clearance deficits."""
        cfg = self.cfg
        ranges = self._ranges(groups)
        # initial reference (exact arcs)
        init_parts = []
        for g, (lo, hi) in zip(groups, ranges):
            smp = g.path.sample(cfg.dense_spacing_m)
            pre = _straight(self.A + self.t * lo, g.path.G, cfg.dense_spacing_m)[:-1]
            post = _straight(g.path.I, self.A + self.t * hi, cfg.dense_spacing_m)[1:]
            init_parts.append((lo, hi, np.vstack([pre, smp.points, post]),
                               np.concatenate([np.full(len(pre), self.h), smp.heading,
                                               np.full(len(post), self.h)]),
                               np.concatenate([np.zeros(len(pre)), smp.curvature,
                                               np.zeros(len(post))])))
        if not groups:  # nothing conflicts: the straight track, still verified
            tv = time.perf_counter()
            checks, reason, short = self._verify(self.track_path)
            self.timing["verify_ms"] += 1e3 * (time.perf_counter() - tv)
            return [], None, self.track_path, reason, checks, short
        detours, parts, reason = [], [], ""
        self.qp_failed = False
        for g, (lo, hi), part in zip(groups, ranges, init_parts):
            det, smp = self._detour(g, lo, hi, part[2])
            detours.append(det)
            if smp is None:
                self.qp_failed = True
                reason = reason or (
                    f"minimum-snap QP for the detour around obstacle(s) {g.members} failed: "
                    f"{det.qp['status']}")
                continue
            pts = np.column_stack([smp["x"], smp["y"]])
            parts.append((lo, hi, pts, smp["heading"], smp["curvature"]))
        if reason:
            return detours, init_parts, None, reason, {}, {}
        ref, self.part_s = self._assemble(parts)
        tv = time.perf_counter()
        checks, reason, short = self._verify(ref)
        self.timing["verify_ms"] += 1e3 * (time.perf_counter() - tv)
        return detours, init_parts, ref, reason, checks, short

    def _verify(self, ref: ReferencePath) -> tuple[dict[str, Any], str, dict[int, float]]:
        cfg = self.cfg
        fails = []
        kabs = np.abs(ref.curvature)
        kmax_found = float(kabs.max()) if len(kabs) else 0.0
        if kmax_found > self.kmax * (1 + 1e-6):
            i = int(np.argmax(kabs))
            fails.append(f"curvature check failed: max |curvature| {kmax_found:.5f} 1/m > K_max "
                         f"{self.kmax:.5f} 1/m at s = {ref.s[i]:.2f} m")
        res = verify_path(ref.x, ref.y, ref.heading, self.sc.obstacles, self.shapes,
                          boundary=self.sc.boundary, s=ref.s,
                          enclosing=[(o.center, o.inner_radius) for o in self.ofcs])
        short: dict[int, float] = {}
        for j, (c, s_at, sg) in enumerate(zip(res["clearance_m"], res["clearance_s"],
                                              res["clearance_signed_m"])):
            if c < cfg.clearance_min_m - 1e-9:
                # the inflation that should clear it: the deficit, the overlap depth included
                short[j] = (cfg.clearance_min_m - sg if sg < 0 or c > 0
                            else cfg.clearance_min_m + _UNKNOWN_OVERLAP_DEPTH_M)
                fails.append(f"clearance check failed: obstacle {j} swept-footprint clearance "
                             f"{c:.3f} m < clearance_min_m {cfg.clearance_min_m} m at s = "
                             f"{s_at:.2f} m")
        if self.sc.boundary is not None and res["boundary_margin_m"] < 0:
            fails.append(f"boundary check failed: the footprint leaves the field boundary by "
                         f"{-res['boundary_margin_m']:.3f} m (from s = {res['boundary_exit_s']} m)")
        e0 = float(np.hypot(ref.x[0] - self.A[0], ref.y[0] - self.A[1]))
        e1 = float(np.hypot(ref.x[-1] - self.B[0], ref.y[-1] - self.B[1]))
        end_h = self.track_path.heading[-1]
        h0 = abs(float((ref.heading[0] - self.track_path.heading[0] + np.pi) % (2 * np.pi) - np.pi))
        h1 = abs(float((ref.heading[-1] - end_h + np.pi) % (2 * np.pi) - np.pi))
        if max(e0, e1) > 1e-6 or max(h0, h1) > 1e-6:
            fails.append(f"endpoint check failed: start error {e0:.2e} m / {h0:.2e} rad, end "
                         f"error {e1:.2e} m / {h1:.2e} rad")
        step = float(np.max(np.diff(ref.s))) if len(ref.s) > 1 else 0.0
        pts = ref.points
        path_clear = []
        for o in self.ofcs:
            path_clear.append(float(np.min(np.hypot(*(pts - np.asarray(o.center)).T))
                                    - o.inner_radius))
        checks = {
            "max_curvature": kmax_found,
            "min_clearance_per_obstacle_m": res["clearance_m"],
            "min_clearance_m": min(res["clearance_m"]) if res["clearance_m"] else None,
            "min_path_clearance_m": path_clear,
            "boundary_margin_m": res.get("boundary_margin_m"),
            "endpoint_error_m": max(e0, e1),
            "endpoint_heading_error_rad": max(h0, h1),
            "max_sample_spacing_m": step,
        }
        return checks, "; ".join(fails), short

    def _windows(self, detours: list[Detour]) -> tuple[tuple[float, float], ...]:
        if not detours:
            return ()
        m = self.cfg.window_margin_m
        length = self.part_s_total
        out: list[list[float]] = []
        for det, (a, b) in zip(detours, self.part_s):
            lo, hi = det.qp_range_m
            g_s, i_s = det.s_range_m
            out.append([max(0.0, a + (g_s - lo) - m), min(length, b - (hi - i_s) + m)])
        merged: list[list[float]] = []
        for w in out:
            if merged and w[0] <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], w[1])
            else:
                merged.append(w)
        return tuple((float(a), float(b)) for a, b in merged)

    def _fail(self, reason: str, groups: list[_Group]) -> Plan:
        tr = self.track_path
        return self._plan("infeasible", reason, (), tr, tr, (), {}, groups)

    def _finish(self, groups: list[_Group], detours: list[Detour], initial: ReferencePath,
                ref: ReferencePath, reason: str, checks: dict[str, Any]) -> Plan:
        status = "ok" if not reason else "infeasible"
        self.part_s_total = ref.length
        windows = self._windows(detours) if status == "ok" else ()
        return self._plan(status, reason, tuple(detours), initial, ref, windows, checks, groups)

    def _plan(self, status: str, reason: str, detours: tuple[Detour, ...], initial: ReferencePath,
              ref: ReferencePath, windows: tuple, checks: dict[str, Any],
              groups: list[_Group]) -> Plan:
        ofcs = list(self.ofcs)
        rounded = [False] * len(ofcs)
        for g in groups:
            if g.path is None:
                continue
            for i in g.members:
                why = g.reason if len(g.members) > 1 or g.side != ofcs[i].side else \
                    ofcs[i].side_reason
                ofcs[i] = with_side(ofcs[i], g.side, why)
            clr = self.cfg.clearance_min_m
            for i in g.path.ofc_indices:  # judged on the true OFC (before any retry inflation)
                rounded[i] = max(ofcs[i].outer_radius, ofcs[i].middle_radius + clr) < self.R
        qps = [d.qp for d in detours]

        def tot(key: str) -> float:
            return float(sum(q.get(key, 0) or 0 for q in qps))

        diag: dict[str, Any] = {
            "status": status,
            "r_min_m": self.R,
            "curvature_limit": self.kmax,
            "max_curvature": checks.get("max_curvature"),
            "min_clearance_m": checks.get("min_clearance_m"),
            "min_clearance_per_obstacle_m": checks.get("min_clearance_per_obstacle_m"),
            "min_path_clearance_m": checks.get("min_path_clearance_m"),
            "clearance_limit_m": self.cfg.clearance_min_m,
            "boundary_margin_m": checks.get("boundary_margin_m"),
            "endpoint_error_m": checks.get("endpoint_error_m"),
            "endpoint_heading_error_rad": checks.get("endpoint_heading_error_rad"),
            "max_sample_spacing_m": checks.get("max_sample_spacing_m"),
            "extra_length_m": ref.length - self.track_path.length,
            "initial_extra_length_m": initial.length - self.track_path.length,
            "n_detours": len(detours),
            "qp_variables": int(tot("n_variables")),
            "qp_constraints": int(tot("n_constraints")),
            "qp_iterations": int(tot("iterations")),
            "qp_refinements": int(tot("refinements")),
            "qp_build_time_ms": tot("build_time_ms"),
            "solve_time_ms": tot("solve_time_ms"),
            "qp_check_time_ms": tot("check_time_ms"),
            "rounded": rounded,
            "ofc_inflation_m": [float(e) for e in self.infl],
            "retries": int(self.retries),
            "detour_attempts": [int(g.attempt) for g in groups if g.path is not None],
            "detour_turn_radius_m": [float(g.path.turn_radius) for g in groups
                                     if g.path is not None],
            "forced_into_detour": sorted(int(j) for j in self.forced),
            **self.timing,
            "total_time_ms": 1e3 * (time.perf_counter() - self.t0),
        }
        return Plan(status=status, reason=reason, ofcs=tuple(ofcs), detours=detours,
                    track=self.track_path, initial=initial, reference=ref,
                    detour_windows=windows, diagnostics=diag, config=self.cfg)
