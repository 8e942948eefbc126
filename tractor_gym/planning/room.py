"""The room a straight track's field leaves the footprint around each obstacle (floor 3).

:class:`TrackRoom` holds what the narrower detours and the refusal certificate measure with:
the track frame (A, direction, length), the vehicle's footprint shapes, R_min and K_max, the
obstacles' true shapes, the field boundary and clearance_min_m; its methods are pure functions
of those: the footprint's zero-yaw extents, an obstacle's farthest reach towards a side, the free
room beyond it, the boundary's lateral distance, and the stepped-shift path through given levels
(:meth:`TrackRoom.levels_path`, used by the planner's stepped shifts and the certificate's swing
model alike, with :func:`plateau_levels` merging their plateaus into levels and
:func:`least_step` stepping between them). :class:`Infeasible` is what a detour that cannot be
built raises.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tractor_gym.planning.tangent import (
    InitialPath,
    s_curve_radius,
    s_curve_run,
    stepped_shift_path,
)

__all__ = ["LEVEL_TOL_M", "RUN_TOL_M", "Infeasible", "TrackRoom", "least_step", "plateau_levels"]

# offsets (m) closer than this are one level: a level this near 0 is the track itself, two
# consecutive levels this near each other one plateau (float round-off, not a tolerance of the
# physics)
LEVEL_TOL_M = 1e-9
# an S-curve's run (m) may fall short of the run it needs by this much (float round-off of
# s_curve_run(d, r) against the run s_curve_radius(d, run) was solved for)
RUN_TOL_M = 1e-9
# a split of the S's arcs must beat the best so far by this much (m of room) to replace it: equal
# scores up to round-off keep the first (the smaller first radius)
_SPLIT_SCORE_TOL_M = 1e-9


class Infeasible(Exception):
    """A detour (or a model of one) that cannot be built here; the message says why."""


@dataclass(frozen=True, eq=False)
class TrackRoom:
    """A straight track from ``origin`` (A, m) along the unit ``tangent`` (``normal``: to its
    left; ``heading_rad`` its heading, ``length_m`` its length to B), the footprint ``shapes``
    (V, 2) in the rear-axle frame, the vehicle's ``r_min_m`` and ``curvature_max`` (K_max, 1/m),
    the scenario's ``obstacles`` (true shapes), field ``boundary`` ((V, 2) or None) and
    ``clearance_min_m``. Read-only: every method depends on these alone."""

    origin: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    heading_rad: float
    length_m: float
    r_min_m: float
    curvature_max: float
    shapes: tuple[np.ndarray, ...]
    obstacles: Sequence[Any]
    boundary: Any
    clearance_min_m: float

    def frame(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track-frame coordinates (x along A -> B from A, y to its left) of points (N, 2)."""
        rel = np.asarray(p, dtype=float).reshape(-1, 2) - self.origin
        return rel @ self.tangent, rel @ self.normal

    @functools.cached_property
    def extents(self) -> dict[str, Any]:
        """The footprint's extents in the rear-axle frame at zero yaw: ``width`` (m, the widest
        shape), ``left`` / ``right`` (farthest point each side), ``front`` / ``rear`` (ahead of /
        behind the axle), and per side the extent of the front-most and rear-most shapes."""
        xs = [sh[:, 0] for sh in self.shapes]
        ys = [sh[:, 1] for sh in self.shapes]
        fi = int(np.argmax([x.max() for x in xs]))
        ri = int(np.argmin([x.min() for x in xs]))
        return {
            "width": max(float(y.max() - y.min()) for y in ys),
            "left": max(float(y.max()) for y in ys), "right": max(float(-y.min()) for y in ys),
            "front": float(xs[fi].max()), "rear": float(-xs[ri].min()),
            # the extent towards side +1 / -1 of the front-most and rear-most shapes
            "front_side": {1: float(ys[fi].max()), -1: float(-ys[fi].min())},
            "rear_side": {1: float(ys[ri].max()), -1: float(-ys[ri].min())},
        }

    def extreme(self, j: int, side: int) -> tuple[float, float, float, float]:
        """Obstacle ``j``'s true shape in the track frame: its farthest reach towards ``side``
        (side x lateral offset, m), the station of that point, and its along-track extent."""
        obs = self.obstacles[j]
        if obs.kind == "circle":
            x, y = self.frame(np.asarray(obs.center))
            r = float(obs.radius)
            return float(side * y[0] + r), float(x[0]), float(x[0] - r), float(x[0] + r)
        x, y = self.frame(np.asarray(obs.vertices))
        k = int(np.argmax(side * y))
        return float(side * y[k]), float(x[k]), float(x.min()), float(x.max())

    def blocked_side(self, members: tuple[int, ...], side: int) -> str:
        """Why ``side`` is closed to the group ``members`` at any heading ("" if it is not):
        some member's gap cannot hold the footprint at any heading: the free room across the
        track beyond the member's farthest point towards that side is less than the least width
        any footprint shape shows at any yaw (min(width, length) of its rectangle hull: the line
        across the track at that station cuts a crossing rectangle through its centre in at
        least that) plus clearance_min_m (twice next to another obstacle). No detour on such a
        side can pass the verification, so none is tried. Never without a field boundary (the
        room beyond the last obstacle is then unbounded)."""
        if self.boundary is None:
            return ""
        least = max(min(float(np.ptp(sh[:, 0])), float(np.ptp(sh[:, 1]))) for sh in self.shapes)
        out = ""
        for j in members:
            if self.outside_field(j):
                continue
            reach, x_star, _, _ = self.extreme(j, side)
            room, what, _, need = self.room_beyond(j, side, x_star, reach, least)
            if room < need:
                out = (f"the gap between obstacle {j} and {what} is {room:.2f} m at station "
                       f"{x_star:.1f} m (and none wider beyond), less than the footprint's "
                       f"least width at any heading + clearance_min_m ({need:.2f} m)")
                break
        return out

    def outside_field(self, j: int) -> bool:
        """Whether obstacle ``j`` lies wholly outside the field boundary (False without one)."""
        import shapely  # heavy import kept out of module start-up

        if self.boundary is None:
            return False
        obs = self.obstacles[j]
        geom = (shapely.Point(obs.center).buffer(float(obs.radius), 64)
                if obs.kind == "circle" else shapely.Polygon(obs.vertices))
        return not shapely.Polygon(np.asarray(self.boundary, float)).intersects(geom)

    def room_beyond(self, j: int, side: int, station: float, reach: float, width: float
                    ) -> tuple[float, str, float, float]:
        """The free room on the line across the track at ``station`` beyond obstacle ``j``'s
        farthest point (``reach``, towards ``side``): the first gap between it and the field
        boundary, cut by any other obstacle the line crosses, that holds ``width`` plus
        clearance_min_m at each obstacle end. Returns (its length m, what bounds its far end,
        its offset from the point m, the width it needs m); if no gap holds it, the adjacent
        one's figures (offset 0). Length inf if nothing bounds it; negative if the point lies
        that far outside the field."""
        import shapely  # heavy import kept out of module start-up

        clr = self.clearance_min_m
        p0 = self.origin + station * self.tangent + side * reach * self.normal
        u = side * self.normal
        ray = shapely.LineString([p0, p0 + 1e4 * u])
        end, end_what = math.inf, ""
        if self.boundary is not None:
            ring = shapely.LinearRing(np.asarray(self.boundary, float))
            if not shapely.Polygon(ring).covers(shapely.Point(p0)):
                return (-float(shapely.distance(shapely.Point(p0), ring)), "the field boundary",
                        0.0, width + clr)
            hit = ray.intersection(ring)
            if not hit.is_empty:
                end, end_what = float(shapely.distance(shapely.Point(p0), hit)), \
                    "the field boundary"
        cuts = []  # (from, to, obstacle) along the ray
        for k, obs in enumerate(self.obstacles):
            if k == j:
                continue
            geom = (shapely.Point(obs.center).buffer(float(obs.radius), 64)
                    if obs.kind == "circle" else shapely.Polygon(obs.vertices))
            hit = ray.intersection(geom)
            if not hit.is_empty:
                along = (shapely.get_coordinates(hit) - p0) @ u
                if float(along.min()) < end:
                    cuts.append((max(float(along.min()), 0.0), float(along.max()), k))
        cuts.sort()
        first = None
        lo = 0.0
        for a, b, k in [*cuts, (end, end, -1)]:
            if a > lo - 1e-12:
                what = end_what if k < 0 else f"obstacle {k}"
                need = width + clr + (clr if k >= 0 else 0.0)
                gap = (a - lo, what, lo, need)
                first = first or gap
                if a - lo >= need:
                    return gap
            lo = max(lo, b)
        return first if first is not None else (0.0, end_what, 0.0, width + clr)

    def boundary_limit(self, side: int, x0: float, x1: float) -> float:
        """Least lateral distance (m) of the field boundary from the track towards ``side`` over
        stations [x0, x1] (inf without a boundary)."""
        import shapely  # heavy import kept out of module start-up

        if self.boundary is None:
            return math.inf
        xs = np.linspace(x0, x1, max(2, math.ceil((x1 - x0) / 0.5) + 1))
        p0 = self.origin + xs[:, None] * self.tangent
        rays = shapely.linestrings(np.stack([p0, p0 + side * 1e4 * self.normal], axis=1))
        hits = shapely.intersection(rays, shapely.LinearRing(np.asarray(self.boundary, float)))
        d = shapely.distance(shapely.points(p0), hits)
        return float(np.min(np.where(np.isfinite(d), d, math.inf)))

    def levels_path(self, levels: list[tuple[float, float, float]], members: Sequence[int],
                    cap: float, approach: float, balanced: bool) -> InitialPath:
        """The stepped shift through ``levels`` [(signed offset m, start, end)] in station order
        (levels at offset 0 before the first / after the last shifted one only bound where the
        shift may start / must end): per step the gentlest two-arc S in the room between the
        levels (radius >= 1 / K_max, at most ``cap``; ``approach`` m of track kept after A and
        before B where that still fits), its arcs split by :meth:`split_radii` if
        ``balanced``. Raises Infeasible if a step has too little room."""
        levels = list(levels)
        x_first, x_last = 0.0, self.length_m  # the shift starts after / ends before these
        while levels and abs(levels[0][0]) < LEVEL_TOL_M:  # on the track: the shift after it
            x_first = levels.pop(0)[2]
        while levels and abs(levels[-1][0]) < LEVEL_TOL_M:
            x_last = levels.pop()[1]
        if not levels:
            raise Infeasible("a stepped shift is the track itself here")
        r_eff = 1.0 / self.curvature_max
        radii = []
        ys = [0.0, *[v[0] for v in levels], 0.0]
        for k in range(len(levels) + 1):
            x_a = levels[k - 1][2] if k else x_first
            x_b = levels[k][1] if k < len(levels) else x_last
            dy = abs(ys[k + 1] - ys[k])
            run = x_b - x_a
            at_end = (k == 0 and x_first == 0.0) or (k == len(levels) and x_last == self.length_m)
            if at_end and run - approach >= s_curve_run(dy, r_eff):
                run -= approach
            if run < s_curve_run(dy, r_eff) - RUN_TOL_M:
                raise Infeasible(
                    f"a stepped shift by {dy:.2f} m between stations {x_a:.1f} and {x_b:.1f} m "
                    f"needs {s_curve_run(dy, r_eff):.2f} m along the track, there are "
                    f"{max(run, 0.0):.2f} m")
            try:
                rad = min(cap, max(r_eff, s_curve_radius(dy, run)))
            except ValueError:
                rad = r_eff
            if balanced and dy > 0 and self.boundary is not None:
                radii.append(self.split_radii(ys[k], ys[k + 1], x_a, x_b, rad, r_eff, cap))
            else:
                radii.append(rad)
        try:
            return stepped_shift_path(self.origin, self.heading_rad, levels, radii, self.r_min_m,
                                      members)
        except ValueError as exc:
            raise Infeasible(f"a stepped shift does not fit: {exc}") from exc

    def split_radii(self, y_a: float, y_b: float, x_a: float, x_b: float, rad: float,
                    r_eff: float, cap: float) -> tuple[float, float]:
        """The two arcs' radii (r1 + r2 = 2 ``rad``, each in [1 / K_max, cap]) of the S from
        offset ``y_a`` (left of ``x_a``) to ``y_b`` (from ``x_b``) that best keeps the footprint's
        swing inside the field at zero-yaw room: on the first arc the rear overhang b swings
        about b^2 / 2 r1 back past ``y_a``, on the second the front one a^2 / 2 r2 past ``y_b``
        (the room each has: the field boundary's distance beyond the footprint at that level)."""
        ext = self.extents
        sg = 1 if y_b > y_a else -1
        mid = 0.5 * (x_a + x_b)

        def room(side: int, y: float, x0: float, x1: float) -> float:
            edge = side * y + ext["left" if side == 1 else "right"]
            return self.boundary_limit(side, max(0.0, x0), min(self.length_m, x1)) - edge

        lo_x, hi_x = max(0.0, x_a - 0.0), mid
        r_start = room(-sg, y_a, lo_x - ext["rear"], hi_x + ext["front"])
        r_end = room(sg, y_b, mid - ext["rear"], min(self.length_m, x_b) + ext["front"])
        b2, a2 = ext["rear"] ** 2, ext["front"] ** 2
        both = 2.0 * rad
        lo, hi = max(r_eff, both - cap), min(cap, both - r_eff)
        if not (math.isfinite(r_start) or math.isfinite(r_end)):
            return rad, rad
        if hi <= lo:
            return rad, rad
        best, pick = -math.inf, (rad, rad)
        for r1 in np.linspace(lo, hi, 41):
            score = min(r_start - b2 / (2.0 * r1), r_end - a2 / (2.0 * (both - r1)))
            if score > best + _SPLIT_SCORE_TOL_M:
                best, pick = score, (float(r1), float(both - r1))
        return pick


def plateau_levels(plateaus: Iterable[tuple[float, float, int, float, Any]]
                   ) -> list[tuple[float, float, float, float, list[Any]]]:
    """Stepped-shift plateaus [(start m, end m, side, offset needed m, tag)] in the caller's order
    merged into levels: a plateau starting at or before the last level's end joins it (the end
    the later of the two). Per level (start m, end m, least signed rear-axle offset m, greatest,
    tags): a plateau passed on its left (side +1) raises the least offset to its need, one on its
    right lowers the greatest to minus its need (-inf / inf where none)."""
    levels: list[list[Any]] = []
    for x0, x1, side, need, tag in plateaus:
        if levels and x0 <= levels[-1][1]:
            lv = levels[-1]
            lv[1] = max(lv[1], x1)
        else:
            lv = [x0, x1, -math.inf, math.inf, []]
            levels.append(lv)
        if side == 1:
            lv[2] = max(lv[2], need)
        else:
            lv[3] = min(lv[3], -need)
        lv[4].append(tag)
    return [(x0, x1, lo, hi, tags) for x0, x1, lo, hi, tags in levels]


def least_step(y_prev_m: float, lo_m: float, hi_m: float) -> float:
    """The offset in [``lo_m``, ``hi_m``] nearest the previous level's ``y_prev_m`` (m): the least
    step from it (``lo_m`` <= ``hi_m``)."""
    return min(max(y_prev_m, lo_m), hi_m)
