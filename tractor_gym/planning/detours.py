"""A group's shortest-tangent detour fitted to the track, and its checks against the field
boundary (floor 3): :func:`fit_detour` (the initial path of Fig. 5 on A..B, steeper tangents where
it would leave the track), :func:`boundary_problem` (the initial path's footprint, widened by the
corridor, against the field boundary) and :func:`apex_leaves` (whether no gentler detour on that
side can fit). Pure functions of a :class:`~tractor_gym.planning.room.TrackRoom` and the paths;
a detour that cannot be built raises :class:`~tractor_gym.planning.room.Infeasible`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tractor_gym.planning.ofc import OFC
from tractor_gym.planning.room import Infeasible, TrackRoom
from tractor_gym.planning.tangent import InitialPath, initial_path
from tractor_gym.planning.verify import swept_boundary_leaves, swept_boundary_margin

__all__ = ["STEEPER_DEPARTURES_DEG", "apex_leaves", "boundary_problem", "fit_detour"]

# steeper departure angles tried when the detour would start before A or end past B (a steeper
# tangent shortens the detour window)
STEEPER_DEPARTURES_DEG = (60.0, 75.0, 90.0)
# sample spacing (m) of the initial paths' boundary checks: the footprints every 25 cm and their
# swept hulls between samples (the hulls make the check exact up to the hull's chord error)
BOUNDARY_SAMPLE_M = 0.25
# the narrower modes' first, coarse pass (m): footprints alone every 1 m, a cheap lower bound
# on the margin (their leaving is leaving); only a path it keeps inside is checked at 25 cm
COARSE_SAMPLE_M = 1.0


def fit_detour(track: TrackRoom, ofcs: Sequence[OFC], members: list[int], side: int,
               radius: float, base: float, rounding: str) -> InitialPath:
    """Initial path around the OFCs ``members`` of ``ofcs`` (the planner's geometry for
    ``rounding``: outer radii kept and inflated) with entry / exit arcs of ``radius`` (m) and
    departure bound ``base`` (rad) that fits on the track, steepening the tangents
    (``STEEPER_DEPARTURES_DEG``) if it would leave A..B."""
    group = [ofcs[i] for i in members]
    reach = [side * o.offset_m + o.outer_radius for o in group]
    if max(reach) <= 1e-9:
        raise Infeasible("the group does not reach the track from this side")
    angles = sorted({base, *[a for a in (math.radians(v) for v in STEEPER_DEPARTURES_DEG)
                             if a > base]})
    th_in = th_out = base
    path = None
    for _ in range(2 * len(angles)):
        path = initial_path(track.origin, track.heading_rad, group, side, track.r_min_m,
                            max_departure_rad=th_in, max_return_rad=th_out, rounding=rounding,
                            turn_radius=radius)
        bad_in, bad_out = path.s_G < -1e-9, path.s_I > track.length_m + 1e-9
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
             f"past B (s_I = {path.s_I:.2f} m > track length {track.length_m:.2f} m)")
    raise Infeasible(f"the detour around obstacle(s) {members} would leave the track {where}")


def boundary_problem(track: TrackRoom, path: InitialPath, grow: float, coarse: bool = False,
                     measure: bool = True) -> str:
    """Why the initial path's footprint, widened by ``grow`` on both sides, leaves the field
    boundary ("" if it does not). ``coarse`` (the narrower modes): first the footprints
    every 1 m alone, whose leaving is leaving; only a path they keep inside is checked on
    the 25 cm samples and their swept hulls. ``measure=False`` (a caller that reads only
    whether the reason is empty): the same decision (:func:`swept_boundary_leaves`), the
    reason without the distance."""
    if track.boundary is None:
        return ""
    wide = [np.column_stack([sh[:, 0], sh[:, 1] + np.sign(sh[:, 1]) * grow])
            for sh in track.shapes]
    for step in (COARSE_SAMPLE_M, BOUNDARY_SAMPLE_M) if coarse else (BOUNDARY_SAMPLE_M,):
        smp = path.sample(step)
        if not measure:
            if swept_boundary_leaves(smp.points[:, 0], smp.points[:, 1], smp.heading, smp.s,
                                     wide, track.boundary):
                return (f"the detour's footprint (+{grow:g} m corridor) leaves the field "
                        f"boundary")
            continue
        margin = swept_boundary_margin(smp.points[:, 0], smp.points[:, 1], smp.heading,
                                       smp.s, wide, track.boundary)
        if margin < 0:  # the 1 m footprints alone bound it from below
            return (f"the detour's footprint (+{grow:g} m corridor) leaves the field "
                    f"boundary by {'at least ' if step > BOUNDARY_SAMPLE_M else ''}{-margin:.3f} m")
    return ""


def apex_leaves(track: TrackRoom, path: InitialPath) -> bool:
    """Whether the footprint at the detour's apex (the pose farthest from the track, on the
    wrap around the OFCs, heading along the track) leaves the field boundary. Every detour
    of any turn radius or departure angle passes that pose - the wrap circles are rounded to
    R_min whatever the turn radius, and the hull's tangent turns from +theta to -theta through
    the track direction - so then no gentler detour can fit on that side."""
    if track.boundary is None:
        return False
    smp = path.sample(BOUNDARY_SAMPLE_M)
    k = int(np.argmax(path.side * ((smp.points - track.origin) @ track.normal)))
    return swept_boundary_margin(smp.points[k:k + 1, 0], smp.points[k:k + 1, 1],
                                 smp.heading[k:k + 1], smp.s[k:k + 1], track.shapes,
                                 track.boundary) < 0
