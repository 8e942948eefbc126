"""Independent verification of a sampled rear-axle path (floor 3): the swept footprint's exact
distances to the obstacles' true shapes and to the field boundary (:func:`verify_path`).

Pure functions of the path samples, the footprint polygons, the obstacles and the boundary; the
planner (:mod:`tractor_gym.planning.planner`) judges its plans with them and nothing here knows
about planning.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from tractor_gym.geometry import box_point_distance

__all__ = ["swept_boundary_leaves", "swept_boundary_margin", "verify_path", "world_footprints"]


def world_footprints(x: np.ndarray, y: np.ndarray, h: np.ndarray, local: np.ndarray,
                      cos_sin: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, V, 2) world vertices of a local polygon (V, 2) at poses (x, y, h); ``cos_sin``: the
    headings' cosines and sines when the caller has them."""
    c, s = (np.cos(h), np.sin(h)) if cos_sin is None else cos_sin
    c, s = c[:, None], s[:, None]
    lx, ly = local[None, :, 0], local[None, :, 1]
    return np.stack([x[:, None] + c * lx - s * ly, y[:, None] + s * lx + c * ly], axis=2)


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


# _boundary_margin measures up to this many outside vertices with shapely directly (cheaper than
# the closed-form prefilter that picks the candidates for the farthest; the same maximum, as the
# prefilter's 1e-9 m slack is far above either distance's rounding)
_EXIT_PREFILTER_MIN = 256
# swept_boundary_leaves' first, sparse pass: every this many poses (most detours that leave do
# so over metres, and a vertex found outside there settles it)
_LEAVE_STRIDE = 8


def _edge_distances(fp: np.ndarray, inward: np.ndarray, off: np.ndarray) -> np.ndarray:
    """(N, V) signed distance, m, of each footprint vertex ``fp`` (N, V, 2) to the nearest edge
    line of a convex field (``inward`` unit normals, ``off`` offsets): inside > 0."""
    return np.min(fp @ inward.T - off, axis=2)


@functools.lru_cache(maxsize=64)
def _boundary_frame(data: bytes, shape: tuple[int, ...]
                    ) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """A field boundary (the bytes and shape of its float64 (V, 2) array) counter-clockwise, and
    for a strictly convex one its edges' inward unit normals and offsets (None otherwise):
    computed once per boundary (read-only arrays)."""
    poly_pts = np.frombuffer(data, dtype=float).reshape(shape)
    area2 = float(np.sum(poly_pts[:, 0] * np.roll(poly_pts[:, 1], -1)
                         - np.roll(poly_pts[:, 0], -1) * poly_pts[:, 1]))
    ccw = poly_pts if area2 > 0 else poly_pts[::-1]
    if not _convex_ccw(ccw):
        return ccw, None, None
    e = np.roll(ccw, -1, axis=0) - ccw
    inward = np.column_stack([-e[:, 1], e[:, 0]]) / np.hypot(*e.T)[:, None]
    off = np.einsum("ed,ed->e", inward, ccw)
    inward.flags.writeable = False
    off.flags.writeable = False
    return ccw, inward, off


def _boundary_margin(pts: np.ndarray, s: np.ndarray, fps: list[np.ndarray],
                     reach: list[float], boundary: np.ndarray) -> tuple[float, float | None]:
    """Least distance of the swept footprint to the field boundary (negative: how far it leaves)
    and the arc length of the first pose pair that leaves (None if none). Exact on the swept
    hulls: for a convex field in closed form over the footprint vertices (every hull vertex is
    one, and an affine distance to an edge line is least at a vertex), else with shapely on the
    pose pairs whose lower bound (axle distance - reach - step) could hold the minimum."""
    import shapely

    poly_pts = np.asarray(boundary, dtype=float)
    ccw, inward, off = _boundary_frame(poly_pts.tobytes(), poly_pts.shape)
    n = len(pts)
    if inward is not None:
        margin, exit_i = math.inf, None
        outside_v = []
        for fp in fps:
            sd = _edge_distances(fp, inward, off)
            margin = min(margin, float(np.min(sd)))
            out_pose = np.nonzero(np.min(sd, axis=1) < 0)[0]
            if len(out_pose):
                first = max(int(out_pose[0]) - 1, 0)  # the pair (i - 1, i) leaves already
                exit_i = first if exit_i is None else min(exit_i, first)
                outside_v.append(fp[sd < 0])
        if exit_i is None:
            return margin, None
        v = np.concatenate(outside_v)
        if len(v) > _EXIT_PREFILTER_MIN:
            # the farthest of them by shapely, as over all, on the few that can be it: the
            # segments' distances in closed form are shapely's to rounding (1e-9 m of slack)
            a = ccw[None, :, :]
            ab = np.roll(ccw, -1, axis=0)[None, :, :] - a
            t = np.clip(np.einsum("med,med->me", v[:, None, :] - a, ab)
                        / np.einsum("med,med->me", ab, ab), 0.0, 1.0)
            near = np.min(np.hypot(*(v[:, None, :] - a - t[..., None] * ab).transpose(2, 0, 1)),
                          axis=1)
            v = v[near >= float(np.max(near)) - 1e-9]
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


def swept_boundary_margin(x: np.ndarray, y: np.ndarray, heading: np.ndarray, s: np.ndarray,
                           shapes: Sequence[np.ndarray], boundary: np.ndarray) -> float:
    """``verify_path(x, y, heading, [], shapes, boundary=boundary, s=s)["boundary_margin_m"]``,
    the same arithmetic without the obstacle pass (the planner's boundary checks of initial
    paths)."""
    x, y, heading = (np.asarray(v, dtype=float) for v in (x, y, heading))
    locals_ = [np.asarray(sh, dtype=float) for sh in shapes]
    reach = [float(np.max(np.hypot(*sh.T))) for sh in locals_]
    cos_sin = (np.cos(heading), np.sin(heading))
    fps = [world_footprints(x, y, heading, sh, cos_sin) for sh in locals_]
    return _boundary_margin(np.column_stack([x, y]), s, fps, reach, boundary)[0]


def swept_boundary_leaves(x: np.ndarray, y: np.ndarray, heading: np.ndarray, s: np.ndarray,
                          shapes: Sequence[np.ndarray], boundary: np.ndarray) -> bool:
    """``swept_boundary_margin(...) < 0`` (the swept footprint leaves the field boundary),
    without measuring by how far. For a convex field that is "some footprint vertex lies
    outside an edge line" (:func:`_boundary_margin`'s own test, on the same values): tried
    first on every ``_LEAVE_STRIDE``-th pose, a vertex outside there being outside in the full
    test too, then on all; otherwise the margin's sign."""
    poly_pts = np.asarray(boundary, dtype=float)
    _, inward, off = _boundary_frame(poly_pts.tobytes(), poly_pts.shape)
    if inward is None:
        return swept_boundary_margin(x, y, heading, s, shapes, boundary) < 0
    x, y, heading = (np.asarray(v, dtype=float) for v in (x, y, heading))
    locals_ = [np.asarray(sh, dtype=float) for sh in shapes]
    cos, sin = np.cos(heading), np.sin(heading)  # on the whole array, then picked, as there
    for pick in (slice(None, None, _LEAVE_STRIDE), slice(None)):
        cos_sin = (cos[pick], sin[pick])
        for sh in locals_:
            fp = world_footprints(x[pick], y[pick], heading[pick], sh, cos_sin)
            if np.any(_edge_distances(fp, inward, off) < 0):
                return True
    return False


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
    fps = [world_footprints(x, y, heading, sh, cos_sin) for sh in locals_]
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
