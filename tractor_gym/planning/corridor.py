"""The minimum-snap QP's lateral corridor (eq. 8, floor 3): per reference arc length the bounds
(right, left) the optimised path may move off the initial path, so that it never enters an OFC's
middle layer plus clearance_min_m (and the retry inflation), and, for the narrower detours, never
moves the footprint towards the field boundary by more than a share of its distance there
(:func:`corridor_bounds`, :func:`boundary_caps`). Pure functions of a
:class:`~tractor_gym.planning.room.TrackRoom`, the OFCs and their inflation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from tractor_gym.planning.ofc import OFC
from tractor_gym.planning.room import TrackRoom
from tractor_gym.planning.verify import world_footprints

__all__ = ["boundary_caps", "corridor_bounds"]

_CAP_GAP_M = 0.05  # boundary_caps keeps the footprint this far inside the field
# boundary_caps' slack (m) on its line-distance prefilter: far above the rounding of either
# distance (~1e-12 m on field coordinates of ~100 m), so the prefilter never changes a cap
_CAP_SLACK_M = 1e-6


def boundary_caps(track: TrackRoom, ref_pts: np.ndarray, tan: np.ndarray, share: float,
                  half_size_m: float) -> np.ndarray:
    """Per reference vertex: ``share`` x (the footprint's distance to the field boundary at
    that pose, path heading, less 5 cm), clipped to [0, ``half_size_m``]. Moving the
    footprint by delta lowers its distance by at most delta, so an outward corridor bound of
    this keeps a translated footprint inside (rotation is left to the verification)."""
    import shapely  # heavy import kept out of module start-up

    hd = np.arctan2(tan[:, 1], tan[:, 0])
    hd = np.concatenate([hd, hd[-1:]])
    ring = shapely.LinearRing(np.asarray(track.boundary, dtype=float))
    # A vertex whose distance to every edge's line is at least ``far`` is at least that far
    # from the ring (a segment is no nearer than its line), so it leaves the cap at
    # half_size_m: only the others are measured (by shapely, as before), the rest count as inf.
    coords = shapely.get_coordinates(ring)
    edge = np.diff(coords, axis=0)
    edge_len = np.hypot(*edge.T)
    ok = edge_len > 0.0
    unit_n = np.column_stack([-edge[ok, 1], edge[ok, 0]]) / edge_len[ok, None]
    offset = np.einsum("ed,ed->e", unit_n, coords[:-1][ok])
    far = (_CAP_GAP_M + half_size_m / share + _CAP_SLACK_M) if share > 0.0 else math.inf
    dist = np.full(len(ref_pts), math.inf)
    for sh in track.shapes:
        fp = world_footprints(ref_pts[:, 0], ref_pts[:, 1], hd, sh)
        verts = fp.reshape(-1, 2)
        line = np.min(np.abs(verts @ unit_n.T - offset), axis=1)
        near = np.flatnonzero(line < far)
        d = np.full(len(verts), math.inf)
        if len(near):
            d[near] = shapely.distance(shapely.points(verts[near]), ring)
        dist = np.minimum(dist, d.reshape(fp.shape[:2]).min(axis=1))
    return np.clip(share * (dist - _CAP_GAP_M), 0.0, half_size_m)


def corridor_bounds(track: TrackRoom, ofcs: Sequence[OFC], infl: np.ndarray, ref_pts: np.ndarray,
                    half_size_m: float, outward: int = 0, share: float = 1.0,
                    true_shapes: bool = False
                    ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """Lateral corridor bounds (right, left) along the reference polyline ``ref_pts``; with
    ``outward`` (+1 left / -1 right; 2 both) and a field boundary, that side's bound is also
    capped by :func:`boundary_caps` (the narrower detour modes, which pass close to it). With
    ``true_shapes`` (lateral shifts) a polygon obstacle keeps the path its middle layer's
    width (middle - inner radius) + clearance_min_m from the polygon itself instead of from
    its enclosing circle: the same argument on the true shape, which a shift passes closely."""
    import shapely  # heavy import kept out of module start-up

    seg = np.diff(ref_pts, axis=0)
    seg_len = np.hypot(*seg.T)
    s_ref = np.concatenate([[0.0], np.cumsum(seg_len)])
    tan = seg / seg_len[:, None]
    caps = (boundary_caps(track, ref_pts, tan, share, half_size_m)
            if outward and track.boundary is not None else None)
    cen = np.array([o.center for o in ofcs], dtype=float).reshape(-1, 2)
    keep = np.array([o.middle_radius + track.clearance_min_m + f
                     for o, f in zip(ofcs, infl)])
    # per OFC: its polygon (true_shapes) and the distance kept from it, else None
    polys = [shapely.Polygon(ob.vertices) if true_shapes and ob.kind != "circle" else None
             for ob in track.obstacles]
    inner = np.array([o.inner_radius for o in ofcs])
    hs = half_size_m
    # an OFC farther than keep + hs from every point of the reference caps nothing (its cap
    # is hs there): left out, exactly (a point between two vertices is at most half the
    # longest step closer than both)
    if len(cen):
        near = np.min(np.hypot(ref_pts[:, None, 0] - cen[None, :, 0],
                               ref_pts[:, None, 1] - cen[None, :, 1]), axis=0)
        reach = keep + hs + 0.5 * float(np.max(seg_len)) + 1e-6
        sel = np.flatnonzero(near < reach)
        cen, keep = cen[sel], keep[sel]
        polys, inner = [polys[k] for k in sel], inner[sel]

    def bounds(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=float)
        i = np.clip(np.searchsorted(s_ref, s, side="right") - 1, 0, len(seg) - 1)
        f = (s - s_ref[i]) / seg_len[i]
        p = ref_pts[i] + f[..., None] * seg[i]
        nn = np.stack([-tan[i, 1], tan[i, 0]], axis=-1)
        right = np.full(s.shape, hs)
        left = np.full(s.shape, hs)
        if caps is not None:  # the lower of the two vertices' caps around s
            cap = np.minimum(caps[i], caps[i + 1])
            if outward > 1:  # both (a stepped shift: the boundary may lie either way)
                left, right = np.minimum(left, cap), np.minimum(right, cap)
            elif outward > 0:
                left = np.minimum(left, cap)
            else:
                right = np.minimum(right, cap)
        for c, k, poly, r_in in zip(cen, keep, polys, inner):
            v = c - p
            if poly is None:
                dist = np.hypot(v[..., 0], v[..., 1])
            else:  # distance to the polygon, kept (middle - inner) + clearance + inflation
                pts = shapely.points(p.reshape(-1, 2))
                dist = shapely.distance(pts, poly).reshape(s.shape) + r_in
            cap = np.clip(dist - k, 0.0, hs)
            on_left = (v[..., 0] * nn[..., 0] + v[..., 1] * nn[..., 1]) > 0
            left = np.where(on_left, np.minimum(left, cap), left)
            right = np.where(on_left, right, np.minimum(right, cap))
        return right, left

    return bounds
